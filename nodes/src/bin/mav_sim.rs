//! `mav_sim`: the world. See mavteam_nodes::sim.
use mavteam_nodes::ros::{node_main, RosNode};
use mavteam_nodes::sim;

fn main() {
    node_main("mav_sim", || RosNode::new(sim::spec(), Some(sim::validator()), None), sim::run);
}
