//! `target_tracker`: the paper's satellite-like tracking system. Reads the ground truth on
//! `/sim/target` and broadcasts `/target/position` to every MAV. Rate, noise, latency and dropout are
//! parameters, all off by default: then each broadcast equals the truth, with the truth's stamp.
//!
//! A broadcast is stamped with the sim time of the truth message that triggered it (the step it is
//! meant for); with `latency_s > 0` it carries the truth of `latency_s` earlier.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use anyhow::Result;
use futures::StreamExt;
use mavteam_msgs::geometry_msgs::PointStamped;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use ros2_client::ParameterValue;

use crate::ros::{qos_state, NodeSpec, ParamCallback, RosNode};

pub const ABOUT: &str =
    "target_tracker: the satellite-like tracker. Broadcasts /target/position from the sim's truth, with optional rate, noise, latency and dropout.";

pub fn spec() -> NodeSpec {
    NodeSpec {
        name: "target_tracker",
        namespace: "/",
        parameters: vec![
            ("rate_hz", ParameterValue::Double(0.0)),
            ("noise_std_gu", ParameterValue::Double(0.0)),
            ("latency_s", ParameterValue::Double(0.0)),
            ("dropout_probability", ParameterValue::Double(0.0)),
            ("seed", ParameterValue::Integer(0)),
        ],
        read_only: vec![],
    }
}

/// Range checks for every parameter, at start-up and on `ros2 param set`.
pub fn validator() -> ParamCallback {
    Box::new(|name, value| {
        let v = match value {
            ParameterValue::Double(d) => *d,
            ParameterValue::Integer(i) => *i as f64,
            _ => return Ok(()),
        };
        let ok = match name {
            "rate_hz" | "noise_std_gu" | "latency_s" => v.is_finite() && v >= 0.0,
            "dropout_probability" => (0.0..=1.0).contains(&v),
            _ => true,
        };
        if ok {
            Ok(())
        } else {
            Err(format!("{name}: {v} is out of range ({})", if name == "dropout_probability" { "0..=1" } else { ">= 0" }))
        }
    })
}

/// The broadcast model, pure: feed it each truth, get what goes out (if anything).
pub struct Tracker {
    pub rate_hz: f64,
    pub noise_std_gu: f64,
    pub latency_s: f64,
    pub dropout_probability: f64,
    rng: ChaCha8Rng,
    history: VecDeque<PointStamped>,
    last_broadcast_ns: Option<i64>,
}

impl Tracker {
    pub fn new(rate_hz: f64, noise_std_gu: f64, latency_s: f64, dropout_probability: f64, seed: u64) -> Self {
        Tracker {
            rate_hz,
            noise_std_gu,
            latency_s,
            dropout_probability,
            rng: ChaCha8Rng::seed_from_u64(seed),
            history: VecDeque::new(),
            last_broadcast_ns: None,
        }
    }

    pub fn on_truth(&mut self, truth: PointStamped) -> Option<PointStamped> {
        let now = truth.header.stamp.to_nanos();
        if self.last_broadcast_ns.is_some_and(|l| now < l) {
            // Sim time went backwards (a restarted sim): start afresh.
            self.history.clear();
            self.last_broadcast_ns = None;
        }
        self.history.push_back(truth.clone());
        let latency_ns = (self.latency_s * 1e9) as i64;
        while self.history.len() > 1 && self.history[1].header.stamp.to_nanos() <= now - latency_ns {
            self.history.pop_front();
        }
        if self.rate_hz > 0.0 {
            if let Some(last) = self.last_broadcast_ns {
                if ((now - last) as f64) < 1e9 / self.rate_hz {
                    return None;
                }
            }
        }
        let measured = self.history.front().filter(|m| m.header.stamp.to_nanos() <= now - latency_ns)?.clone();
        self.last_broadcast_ns = Some(now);
        if self.dropout_probability > 0.0 && rand::Rng::random::<f64>(&mut self.rng) < self.dropout_probability {
            return None;
        }
        let mut out = PointStamped { header: truth.header, point: measured.point };
        if self.noise_std_gu > 0.0 {
            if let Ok(normal) = Normal::new(0.0, self.noise_std_gu) {
                out.point.x += normal.sample(&mut self.rng);
                out.point.y += normal.sample(&mut self.rng);
                out.point.z += normal.sample(&mut self.rng);
            }
        }
        Some(out)
    }
}

pub async fn run(mut node: RosNode, executor: Arc<smol::Executor<'static>>, changed: Arc<Mutex<bool>>) -> Result<()> {
    for p in ["rate_hz", "noise_std_gu", "latency_s", "dropout_probability"] {
        validator()(p, &node.param(p)).map_err(|e| anyhow::anyhow!("parameter {e}"))?;
    }
    node.spawn_background(&executor)?;
    let publisher = node.publisher::<PointStamped>("/target/position", qos_state())?;
    let sub = node.subscribe::<PointStamped>("/sim/target", qos_state())?;
    let make = |node: &RosNode| {
        Tracker::new(
            node.param_f64("rate_hz"),
            node.param_f64("noise_std_gu"),
            node.param_f64("latency_s"),
            node.param_f64("dropout_probability"),
            node.param_i64("seed") as u64,
        )
    };
    let mut tracker = make(&node);
    // Declaring the parameters at start-up ran the set action; nothing has changed since.
    *changed.lock().unwrap_or_else(|e| e.into_inner()) = false;
    node.logger.info(&format!(
        "broadcasting /target/position: rate {} Hz (0 = every truth), noise {} GU, latency {} s, dropout {}",
        tracker.rate_hz, tracker.noise_std_gu, tracker.latency_s, tracker.dropout_probability
    ));
    let mut stream = Box::pin(sub.async_stream());
    while let Some(m) = stream.next().await {
        if std::mem::take(&mut *changed.lock().unwrap_or_else(|e| e.into_inner())) {
            tracker = make(&node);
            node.logger.info("parameters changed; tracker restarted with the new settings");
        }
        match m {
            Ok((truth, _)) => {
                let p = truth.point;
                if ![p.x, p.y, p.z].iter().all(|v| v.is_finite()) {
                    node.logger.warn("/sim/target: non-finite position dropped");
                    continue;
                }
                if let Some(out) = tracker.on_truth(truth) {
                    if let Err(e) = publisher.publish(out) {
                        node.logger.warn(&format!("publishing /target/position failed: {e:?}"));
                    }
                }
            }
            Err(e) => node.logger.warn(&format!("/sim/target: malformed message dropped: {e:?}")),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavteam_msgs::builtin_interfaces::Time;
    use mavteam_msgs::geometry_msgs::Point;
    use mavteam_msgs::std_msgs::Header;

    fn truth(step: i64, x: f64) -> PointStamped {
        PointStamped { header: Header { stamp: Time::from_nanos(step * 20_000_000), frame_id: "map".into() }, point: Point { x, y: 1.0, z: 15.0 } }
    }

    #[test]
    fn defaults_relay_the_truth_exactly() {
        let mut t = Tracker::new(0.0, 0.0, 0.0, 0.0, 0);
        for k in 0..10 {
            assert_eq!(t.on_truth(truth(k, k as f64 * 1.5)), Some(truth(k, k as f64 * 1.5)));
        }
    }

    #[test]
    fn latency_rate_dropout_and_noise() {
        let mut t = Tracker::new(0.0, 0.0, 0.04, 0.0, 0);
        assert_eq!(t.on_truth(truth(0, 0.0)), None, "nothing is 40 ms old yet");
        assert_eq!(t.on_truth(truth(1, 1.0)), None);
        let out = t.on_truth(truth(2, 2.0)).unwrap();
        assert_eq!((out.point.x, out.header.stamp), (0.0, truth(2, 0.0).header.stamp), "truth of step 0, stamped step 2");
        assert_eq!(t.on_truth(truth(3, 3.0)).unwrap().point.x, 1.0);

        let mut r = Tracker::new(10.0, 0.0, 0.0, 0.0, 0);
        let sent = (0..50).filter(|&k| r.on_truth(truth(k, 0.0)).is_some()).count();
        assert_eq!(sent, 10, "50 steps of 20 ms at 10 Hz");

        let mut d = Tracker::new(0.0, 0.0, 0.0, 0.5, 7);
        let sent = (0..1000).filter(|&k| d.on_truth(truth(k, 0.0)).is_some()).count();
        assert!((400..600).contains(&sent), "{sent}");

        let mut n = Tracker::new(0.0, 2.0, 0.0, 0.0, 7);
        let xs: Vec<f64> = (0..2000).map(|k| n.on_truth(truth(k, 100.0)).unwrap().point.x - 100.0).collect();
        let sd = (xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64).sqrt();
        assert!((sd - 2.0).abs() < 0.2, "{sd}");
    }

    #[test]
    fn validator_refuses_out_of_range() {
        let v = validator();
        assert!(v("dropout_probability", &ParameterValue::Double(1.5)).unwrap_err().contains("dropout_probability"));
        assert!(v("noise_std_gu", &ParameterValue::Double(-1.0)).is_err());
        assert!(v("rate_hz", &ParameterValue::Double(5.0)).is_ok());
    }
}
