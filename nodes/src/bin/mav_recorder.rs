//! `mav_recorder`: topics to an MCAP file. See mavteam_nodes::recorder.
use mavteam_nodes::recorder;
use mavteam_nodes::ros::{node_main, RosNode};

fn main() {
    node_main("mav_recorder", recorder::ABOUT, recorder::spec(), |spec| RosNode::new(spec, None, None), recorder::run);
}
