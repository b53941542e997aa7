//! `mavteam_echo`: republishes every std_msgs/msg/Header from `ping` on `pong`, unchanged; the Rust
//! side of the round-trip latency benchmark (tests/interop/bench_pingpong.py).
use std::sync::Arc;

use anyhow::Result;
use futures::StreamExt;
use mavteam_msgs::std_msgs::Header;
use mavteam_nodes::ros::{qos_state, NodeSpec, RosNode};

async fn run(mut node: RosNode, executor: Arc<smol::Executor<'static>>) -> Result<()> {
    node.spawn_background(&executor)?;
    let pong = node.publisher::<Header>("pong", qos_state())?;
    let ping = node.subscribe::<Header>("ping", qos_state())?;
    let mut pings = Box::pin(ping.stream());
    while let Some(m) = pings.next().await {
        match m {
            Ok(h) => {
                if let Err(e) = pong.publish(h) {
                    node.logger.warn(&format!("pong failed: {e}"));
                }
            }
            Err(e) => node.logger.malformed("ping", e),
        }
    }
    Ok(())
}

fn main() {
    let spec = NodeSpec { name: "mavteam_echo", namespace: "/", parameters: vec![] };
    let about = "mavteam_echo: republishes every std_msgs/msg/Header from `ping` on `pong` (latency benchmark).";
    mavteam_nodes::ros::node_main("mavteam_echo", about, spec, |spec| RosNode::new(spec, None, None), run);
}
