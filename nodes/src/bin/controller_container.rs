//! `controller_container`: many MAV controllers in one process. See mavteam_nodes::controller.
use anyhow::Context as _;
use mavteam_nodes::controller;
use mavteam_nodes::ros::{help_text, process_main, Dds};

fn main() {
    let help = help_text("controller_container", controller::CONTAINER_ABOUT, &controller::spec());
    process_main("controller_container", &help, |executor| {
        let argv: Vec<String> = std::env::args().collect();
        let own: Vec<&String> = argv.iter().skip(1).take_while(|a| *a != "--ros-args").collect();
        let (list, team_topics) = match own.as_slice() {
            [flag, list] if *flag == "--mavs" => (list.as_str(), true),
            [flag, list, per_mav] | [per_mav, flag, list] if *flag == "--mavs" && *per_mav == "--per-mav-topics" => (list.as_str(), false),
            _ => anyhow::bail!("expected --mavs LIST [--per-mav-topics] before --ros-args (see --help), got {own:?}"),
        };
        let ids = controller::parse_mavs(list)?;
        mavteam_nodes::ros::check_ros_args(&argv)?;
        let dds = Dds::from_env().context("controller_container")?;
        let members = ids.iter().map(|&id| controller::member(&dds, &argv, id)).collect::<anyhow::Result<Vec<_>>>()?;
        Ok(controller::run_container(members, executor, team_topics))
    });
}
