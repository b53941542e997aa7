//! `mav_bridge`: a live view with no ROS install. Serves the Foxglove WebSocket protocol (the
//! `foxglove` crate's server): every topic of the run (or a list) as a channel with its `ros2msg`
//! schema and CDR payloads as they came off the wire, and the sim time (`/clock`) as the server's
//! time, so the Foxglove app shows the team in 3D (/tf, /sim/markers, /sim/obstacles) and plots
//! anything. Which topics are read when is [`crate::topic_plan::Plan`], as for the recorder; this node only moves samples.

use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context as _, Result};
use foxglove::websocket::Capability;
use foxglove::{ChannelBuilder, PartialMetadata, Schema, WebSocketServer};
use mavteam_convert::topics::TopicInfo;
use mavteam_msgs::definitions::ros2msg_schema;
use mavteam_msgs::rosgraph_msgs::Clock;

use crate::ros::{decode_sample, NodeSpec, Range, RosNode};
use crate::topic_plan::{Plan, Selection};

pub const ABOUT: &str = "mav_bridge: the Foxglove WebSocket protocol for the Foxglove app (no ROS install needed): the run's topics with their ros2msg schemas and CDR payloads, sim time from /clock.";

/// What the bridge's start-up log line says once it serves (the launcher waits for it).
pub const READY: &str = "serving the Foxglove WebSocket protocol on ";

crate::parameters! {
    /// mav_bridge's parameters (docs/parameters.md).
    pub struct BridgeParameters {
        /// HOST:PORT to listen on; open ws://HOST:PORT in the app.
        address: String = "127.0.0.1:8765".into(), "", Range::Any, Startup;
        /// all, or topic names separated by commas (as mav_recorder's).
        topics: String = "all".into(), "", Range::Any, Startup;
    }
}

pub fn spec() -> NodeSpec {
    NodeSpec::of::<BridgeParameters>("mav_bridge", "/")
}

/// `HOST:PORT` of the `address` parameter.
pub fn parse_address(s: &str) -> Result<(String, u16), String> {
    let expected = || format!("parameter address: expected HOST:PORT (127.0.0.1:8765), got {s:?}");
    let (host, port) = s.rsplit_once(':').ok_or_else(expected)?;
    let port: u16 = port.parse().map_err(|_| expected())?;
    if host.is_empty() {
        return Err(expected());
    }
    Ok((host.trim_start_matches('[').trim_end_matches(']').to_string(), port))
}

/// The last samples of each latched (transient local) topic, re-sent to each client that
/// subscribes: the Foxglove server forwards only what is logged while a client listens, and a late
/// viewer must still get the buildings, the settings and the episode results, as a late ROS reader
/// does.
#[derive(Default)]
struct Latched {
    topics: std::sync::Mutex<std::collections::HashMap<foxglove::ChannelId, Kept>>,
}

/// A latched topic's channel, its depth and its last samples (payload, log time).
type Kept = (Arc<foxglove::RawChannel>, usize, std::collections::VecDeque<(Vec<u8>, u64)>);

impl Latched {
    fn register(&self, channel: &Arc<foxglove::RawChannel>, depth: usize) {
        if let Ok(mut t) = self.topics.lock() {
            t.insert(channel.id(), (channel.clone(), depth, Default::default()));
        }
    }

    fn keep(&self, channel: &foxglove::RawChannel, payload: &[u8], log_time: u64) {
        if let Ok(mut t) = self.topics.lock() {
            if let Some((_, depth, samples)) = t.get_mut(&channel.id()) {
                if samples.len() == *depth {
                    samples.pop_front();
                }
                samples.push_back((payload.to_vec(), log_time));
            }
        }
    }
}

impl foxglove::websocket::ServerListener for Latched {
    fn on_subscribe(&self, client: foxglove::websocket::Client, channel: foxglove::websocket::ChannelView) {
        let Ok(t) = self.topics.lock() else { return };
        if let Some((raw, _, samples)) = t.get(&channel.id()) {
            for (payload, log_time) in samples {
                raw.log_with_meta_to_sink(payload, PartialMetadata { log_time: Some(*log_time) }, client.sink_id());
            }
        }
    }
}

/// Serve until stopped.
pub async fn run(mut node: RosNode, executor: Arc<smol::Executor<'static>>) -> Result<()> {
    let params: BridgeParameters = node.parameters()?;
    let (host, port) = parse_address(&params.address).map_err(anyhow::Error::msg)?;
    let selection = Selection::parse(&params.topics).map_err(anyhow::Error::msg)?;
    node.spawn_background(&executor)?;
    let latched = Arc::new(Latched::default());
    let server = WebSocketServer::new()
        .name("mavteam")
        .bind(host.clone(), port)
        .capabilities([Capability::Time])
        .listener(latched.clone())
        .start_blocking()
        .with_context(|| format!("parameter address: serving on {host}:{port}"))?;
    let server = Arc::new(server);
    let mut plan = Plan::new(selection);
    let open = |node: &mut RosNode, topic| serve(node, &executor, &server, &latched, topic);
    let n = plan.open_new(&mut node, true, open)?;
    node.logger.info(&format!("{READY}ws://{host}:{} ({n} topics so far)", server.port()));
    loop {
        smol::Timer::after(Duration::from_millis(100)).await;
        plan.open_new(&mut node, false, open)?;
    }
}

/// A channel for `topic`, fed by a raw reader; `/clock` also sets the server's time.
fn serve(
    node: &mut RosNode,
    executor: &smol::Executor<'static>,
    server: &Arc<foxglove::WebSocketServerHandle>,
    latched: &Arc<Latched>,
    topic: TopicInfo,
) -> Result<()> {
    let schema = ros2msg_schema(&topic.ros_type)?;
    let channel = ChannelBuilder::new(&topic.name)
        .message_encoding("cdr")
        .schema(Schema::new(topic.ros_type.clone(), "ros2msg", schema.into_bytes()))
        .build_raw()
        .map_err(|e| anyhow::anyhow!("channel {}: {e}", topic.name))?;
    let is_clock = topic.name == "/clock";
    if is_clock && topic.ros_type != "rosgraph_msgs/msg/Clock" {
        bail!("/clock carries {}, not rosgraph_msgs/msg/Clock", topic.ros_type);
    }
    let keep = topic.qos.transient_local.then(|| latched.clone());
    if keep.is_some() {
        latched.register(&channel, topic.qos.depth as usize);
    }
    let (clock, logger, server, name) = (node.clock.clone(), node.logger.clone(), server.clone(), topic.name.clone());
    let warn = logger.clone();
    node.forward_raw(
        executor,
        &topic.name,
        &topic.ros_type,
        topic.qos,
        move |sample| {
            if is_clock {
                match decode_sample::<Clock>(&sample.0) {
                    Ok(c) => server.broadcast_time(c.clock.to_nanos().max(0) as u64),
                    Err(e) => logger.malformed("/clock", e),
                }
            }
            let log_time = clock.now().to_nanos().max(0) as u64;
            if let Some(latched) = &keep {
                latched.keep(&channel, &sample.0, log_time);
            }
            channel.log_with_meta(&sample.0, PartialMetadata { log_time: Some(log_time) });
        },
        move |e| warn.warn(&format!("{name}: sample dropped: {e}")),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_parse_or_name_the_parameter() {
        assert_eq!(parse_address("127.0.0.1:8765"), Ok(("127.0.0.1".into(), 8765)));
        assert_eq!(parse_address("[::1]:9000"), Ok(("::1".into(), 9000)));
        for bad in ["8765", "localhost:", ":8765", "host:99999"] {
            assert!(parse_address(bad).unwrap_err().contains("parameter address"), "{bad}");
        }
    }
}
