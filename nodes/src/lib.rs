//! mavteam-nodes: thin ROS 2 (DDS, ros2-client) shells over mavteam-core.
//!
//! - [`ros`]: the only module that names ros2-client or RustDDS: context, node, typed parameters
//!   ([`ros::params`]), QoS, readers and writers, rosout with full names, `/clock`, and the ROS
//!   command line and environment ([`ros::args`]; ros2-client reads none of it).
//! - [`convert`]: core <-> messages, REP 103 frames.
//! - [`sim`], [`tracker`], [`controller`], [`container`], [`recorder`], [`bridge`]: the nodes' rules;
//!   each binary's `main()` only sets up I/O.

pub mod bridge;
pub mod container;
pub mod controller;
pub use mavteam_convert as convert;
pub mod gate;
pub mod inbox;
pub mod recorder;
pub mod ros;
pub mod sim;
pub mod teammates;
pub mod topic_plan;
pub mod tracker;
