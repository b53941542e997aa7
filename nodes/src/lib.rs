//! mavteam-nodes: thin ROS 2 (DDS, ros2-client) shells over mavteam-core.
//!
//! - [`ros_args`]: the ROS command line and environment (ros2-client reads none of it).
//! - [`ros`]: context, node, parameters, QoS, rosout with full names, `/clock`.
//! - [`convert`]: core <-> messages, REP 103 frames.
//! - [`sim`], [`tracker`], [`controller`]: the three nodes; each binary's `main()` only sets up I/O.

pub mod bridge;
pub mod controller;
pub use mavteam_convert as convert;
pub mod gate;
pub mod inbox;
pub mod recorder;
pub mod ros;
pub mod ros_args;
pub mod sim;
pub mod tracker;
