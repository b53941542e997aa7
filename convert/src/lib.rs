//! Core model <-> ROS messages, written once for the sim node and the offline tools (the evolver's
//! `episode --mcap`), so that neither core nor msgs knows the other. Its modules are layers, each
//! using only those before it (the order is checked by tests/layers.rs): [`wire`] (CDR, QoS),
//! [`messages`] (one function per message), [`topics`] (what a run puts on which topic),
//! [`record`] (rosbag2-compatible MCAP) and [`export`] (a run written as a recording).

pub mod export;
pub mod messages;
pub mod record;
pub mod topics;
pub mod wire;

pub use messages::*;
