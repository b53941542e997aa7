//! `mav_controller`: one MAV's controller. See mavteam_nodes::controller.
use mavteam_nodes::controller;
use mavteam_nodes::ros::{node_main, RosNode};

fn main() {
    let (validate, set, slots) = controller::genome_callbacks();
    node_main(
        "mav_controller",
        controller::ABOUT,
        controller::spec(),
        |spec| RosNode::new(spec, validate, set),
        |node, ex| controller::run(node, ex, slots, None),
    );
}
