//! `mav_controller`: one MAV's controller. See mavteam_nodes::controller.
use std::sync::{Arc, Mutex};

use mavteam_nodes::controller;

fn main() {
    let result = (|| {
        let pending = Arc::new(Mutex::new(None));
        let node = mavteam_nodes::ros::RosNode::new(controller::spec(), Some(controller::validator()), Some(controller::on_set(pending.clone())))?;
        let executor = Arc::new(smol::Executor::new());
        mavteam_nodes::ros::run_node(executor.clone(), controller::run(node, executor, pending))
    })();
    if let Err(e) = result {
        eprintln!("mav_controller: error: {e:#}");
        std::process::exit(1);
    }
}
