//! `controller_container`: many MAV controllers in one process. See mavteam_nodes::container.
use anyhow::Context as _;
use mavteam_nodes::container::{self, ContainerArgs};
use mavteam_nodes::controller;
use mavteam_nodes::ros::{help_text, process_main, Dds};

fn main() {
    let help = help_text("controller_container", container::ABOUT, &controller::spec());
    process_main("controller_container", &help, |executor| {
        let argv: Vec<String> = std::env::args().collect();
        let args = ContainerArgs::parse(&argv)?;
        mavteam_nodes::ros::check_ros_args(&argv)?;
        let dds = Dds::from_env().context("controller_container")?;
        let members = args.mavs.iter().map(|&id| container::member(&dds, &argv, id)).collect::<anyhow::Result<Vec<_>>>()?;
        Ok(container::run_container(members, executor, args.team_topics))
    });
}
