//! `target_tracker`: the satellite-like broadcast. See mavteam_nodes::tracker.
use mavteam_nodes::ros::{node_main, RosNode};
use mavteam_nodes::tracker;

fn main() {
    node_main("target_tracker", tracker::ABOUT, tracker::spec(), |spec| RosNode::new(spec, None, None), tracker::run);
}
