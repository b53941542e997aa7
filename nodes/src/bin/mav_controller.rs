//! `mav_controller`: one MAV's controller. See mavteam_nodes::controller.
use std::sync::{Arc, Mutex};

use mavteam_nodes::controller;
use mavteam_nodes::ros::{node_main, RosNode};

fn main() {
    let pending = Arc::new(Mutex::new(None));
    let slot = pending.clone();
    let validated: controller::Validated = Arc::new(Mutex::new(None));
    node_main(
        "mav_controller",
        controller::ABOUT,
        controller::spec(),
        |spec| RosNode::new(spec, Some(controller::validator(validated.clone())), Some(controller::on_set(validated, slot))),
        |node, ex| controller::run(node, ex, pending),
    );
}
