//! `mav_sim`: the world. See mavteam_nodes::sim.
use std::sync::Arc;

fn main() {
    let result = (|| {
        let node = mavteam_nodes::ros::RosNode::new(mavteam_nodes::sim::spec(), Some(mavteam_nodes::sim::validator()), None)?;
        let executor = Arc::new(smol::Executor::new());
        mavteam_nodes::ros::run_node(executor.clone(), mavteam_nodes::sim::run(node, executor))
    })();
    if let Err(e) = result {
        eprintln!("mav_sim: error: {e:#}");
        std::process::exit(1);
    }
}
