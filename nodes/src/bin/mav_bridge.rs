//! `mav_bridge`: the Foxglove live view. See mavteam_nodes::bridge.
use mavteam_nodes::bridge;
use mavteam_nodes::ros::{node_main, RosNode};

fn main() {
    node_main("mav_bridge", bridge::ABOUT, bridge::spec(), |spec| RosNode::new(spec, None, None), bridge::run);
}
