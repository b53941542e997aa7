//! Messages as they go on the wire: their topic names, their CDR encoding and the QoS their writers
//! offer; the layer below messages, topics and recordings, so that all use one of each.

use serde::Serialize;

/// The CDR payload of a message as our (RustDDS) writers send it: encapsulation CDR_LE
/// (`00 01 00 00`), the little-endian body, zeros to a multiple of 4 bytes (RTPS aligns serialized
/// payloads so; RustDDS leaves the options zero).
pub fn cdr<M: Serialize>(message: &M) -> Result<Vec<u8>, cdr_encoding::Error> {
    let mut out = vec![0, 1, 0, 0];
    out.extend(cdr_encoding::to_vec::<M, byteorder::LittleEndian>(message)?);
    out.resize(out.len().next_multiple_of(4), 0);
    Ok(out)
}

/// The QoS a writer offers, as much of it as our topics use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    pub reliable: bool,
    /// Transient local ("latched"): late joiners get the last `depth` samples.
    pub transient_local: bool,
    pub depth: u32,
}

impl Qos {
    /// Reliable, volatile, keep last 100: the state and command topics (nodes' `qos_state`).
    pub fn state() -> Self {
        Qos { reliable: true, transient_local: false, depth: 100 }
    }

    /// Best effort, volatile, keep last 100: the team topics (topics::TEAM_STATE_TOPIC). A lost
    /// sample is not repaired by DDS (a reliable reader holds every later one back until the
    /// writer's next heartbeat, up to 1 s: longer than a lockstep step may wait); the sim re-sends
    /// a step's state every `resend_ms` until each MAV has answered, and a controller answers a
    /// re-sent state again.
    pub fn team() -> Self {
        Qos { reliable: false, transient_local: false, depth: 100 }
    }

    /// Reliable, transient local, keep last `depth`: latched topics (nodes' `qos_latched`).
    pub fn latched(depth: u32) -> Self {
        Qos { reliable: true, transient_local: true, depth }
    }

    /// rosbag2's `offered_qos_profiles` YAML (a list of one profile; infinite durations as rmw's
    /// "infinite" of 2^63 - 1 ns).
    pub fn offered_qos_profiles(&self) -> String {
        let infinite = "\n    sec: 9223372036\n    nsec: 854775807";
        format!(
            "- history: keep_last\n  depth: {}\n  reliability: {}\n  durability: {}\n  deadline:{infinite}\n  lifespan:{infinite}\n  liveliness: automatic\n  liveliness_lease_duration:{infinite}\n  avoid_ros_namespace_conventions: false",
            self.depth,
            if self.reliable { "reliable" } else { "best_effort" },
            if self.transient_local { "transient_local" } else { "volatile" },
        )
    }
}

/// A message's topic name, not yet written out: `topics::Message::name` costs no allocation, so a
/// node's per-step publishing can keep it for an error message (Display writes the name).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TopicName {
    Fixed(&'static str),
    /// `/mav_{mav}/{leaf}`.
    Mav {
        mav: usize,
        leaf: &'static str,
    },
    /// `/mav_{mav}/sonar_{k}`.
    Sonar {
        mav: usize,
        k: usize,
    },
}

impl std::fmt::Display for TopicName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TopicName::Fixed(name) => f.write_str(name),
            TopicName::Mav { mav, leaf } => write!(f, "/mav_{mav}/{leaf}"),
            TopicName::Sonar { mav, k } => write!(f, "/mav_{mav}/sonar_{k}"),
        }
    }
}
