//! `mav_sim`: the world. See mavteam_nodes::sim.
use mavteam_nodes::ros::{node_main, RosNode};
use mavteam_nodes::sim;

fn main() {
    node_main("mav_sim", sim::ABOUT, sim::spec(), |spec| RosNode::new(spec, None, None), sim::run);
}
