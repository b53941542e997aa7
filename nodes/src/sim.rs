//! `mav_sim`: owns the world and steps it with the core's `World::step`, the function the evolver
//! uses. Lockstep (default): publish step k, wait until every flying MAV's command for step k has
//! arrived (re-sending the state to the ones that have not answered), then step. Real time: step at a
//! fixed rate with the latest command of each MAV.

use std::io::Write;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use futures::FutureExt;
use mavteam_core::{Command, ScenarioSettings, World};
use mavteam_msgs::builtin_interfaces::Time;
use mavteam_msgs::geometry_msgs::PointStamped;
use mavteam_msgs::mav_team_msgs::{EpisodeResult, MavCommand, MavStatus, TargetState};
use mavteam_msgs::nav_msgs::Odometry;
use mavteam_msgs::rosgraph_msgs::Clock;
use mavteam_msgs::sensor_msgs::{BatteryState, Range};
use mavteam_msgs::tf2_msgs::TFMessage;
use mavteam_msgs::visualization_msgs::MarkerArray;
use ros2_client::{ParameterValue, Publisher};

use crate::convert;
use crate::gate::{Gate, GateSettings, Note};
use crate::ros::{qos_latched, qos_state, spawn_forward, NodeSpec, RosNode};

/// How the sim advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Lockstep,
    Realtime,
}

/// The sim's parameters (docs/parameters.md).
#[derive(Debug, Clone)]
pub struct SimParams {
    pub mode: Mode,
    pub rate_hz: f64,
    pub lockstep_timeout_ms: u64,
    pub resend_ms: u64,
    pub dropout_steps: u32,
    pub episodes: u32,
    pub seed: u64,
    pub settings: ScenarioSettings,
    pub markers_every: u32,
    pub startup_wait_s: f64,
    pub publish_sonar: bool,
}

pub const ABOUT: &str = "mav_sim: the world of a MAV team. Steps it in lockstep with the controllers (default) or in real time, publishes odometry, battery, status, sonar ranges, /tf, /clock, markers and episode results.";

pub fn spec() -> NodeSpec {
    NodeSpec {
        name: "mav_sim",
        namespace: "/",
        parameters: vec![
            ("mode", ParameterValue::String("lockstep".into())),
            ("rate_hz", ParameterValue::Double(50.0)),
            ("lockstep_timeout_ms", ParameterValue::Integer(1000)),
            ("resend_ms", ParameterValue::Integer(50)),
            ("dropout_steps", ParameterValue::Integer(3)),
            ("episodes", ParameterValue::Integer(1)),
            ("seed", ParameterValue::Integer(1)),
            ("team_size", ParameterValue::Integer(4)),
            ("settings_file", ParameterValue::String(String::new())),
            ("markers_every", ParameterValue::Integer(10)),
            ("startup_wait_s", ParameterValue::Double(10.0)),
            ("world_file", ParameterValue::String(String::new())),
            ("publish_sonar", ParameterValue::Boolean(true)),
        ],
        read_only: vec![
            "mode",
            "lockstep_timeout_ms",
            "resend_ms",
            "dropout_steps",
            "episodes",
            "seed",
            "team_size",
            "settings_file",
            "markers_every",
            "startup_wait_s",
            "rate_hz",
            "world_file",
            "publish_sonar",
        ],
    }
}

/// Scenario settings from a file path parameter ("" = the paper's defaults): a scenario settings file
/// or an evolution config, read by the core's one loader.
pub fn load_settings(path: &str) -> Result<ScenarioSettings> {
    if path.is_empty() {
        return Ok(ScenarioSettings::default());
    }
    mavteam_core::load_settings(std::path::Path::new(path)).map_err(|e| anyhow::anyhow!("settings_file: {e}"))
}

impl SimParams {
    pub fn from_node(node: &RosNode) -> Result<Self> {
        let mode = match node.param_str("mode").as_str() {
            "lockstep" => Mode::Lockstep,
            "realtime" => Mode::Realtime,
            other => bail!("parameter mode: expected lockstep or realtime, got {other:?}"),
        };
        let rate_hz = node.param_f64("rate_hz");
        if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 100_000.0) {
            bail!("parameter rate_hz: expected 0 < rate_hz <= 100000, got {rate_hz}");
        }
        let non_negative = |name: &str| -> Result<i64> {
            let v = node.param_i64(name);
            if v < 0 {
                bail!("parameter {name}: expected >= 0, got {v}");
            }
            Ok(v)
        };
        let mut settings = load_settings(&node.param_str("settings_file"))?;
        let team_size = node.param_i64("team_size");
        let max = mavteam_core::scenario::MAX_TEAM_SIZE;
        if !(1..=max as i64).contains(&team_size) {
            bail!("parameter team_size: expected 1..={max}, got {team_size}");
        }
        settings.team_size = team_size as usize;
        // A world file given here replaces the settings' world (read relative to the working folder).
        let world_file = node.param_str("world_file");
        if !world_file.is_empty() {
            settings.world = mavteam_core::worldmap::WorldSetting::Unresolved(world_file.clone());
            settings.resolve_world(std::path::Path::new(".")).map_err(|e| anyhow::anyhow!("parameter world_file: {e}"))?;
        }
        settings.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(SimParams {
            mode,
            rate_hz,
            lockstep_timeout_ms: non_negative("lockstep_timeout_ms")? as u64,
            resend_ms: non_negative("resend_ms")?.max(1) as u64,
            dropout_steps: non_negative("dropout_steps")?.max(1) as u32,
            episodes: non_negative("episodes")? as u32,
            seed: non_negative("seed")? as u64,
            settings,
            markers_every: non_negative("markers_every")? as u32,
            startup_wait_s: node.param_f64("startup_wait_s").max(0.0),
            publish_sonar: node.param_bool("publish_sonar"),
        })
    }

    /// Sim time per step, ns (1 / rate_hz, in both modes).
    pub fn step_period_ns(&self) -> u64 {
        (1e9 / self.rate_hz).round() as u64
    }
}

struct MavIo {
    odom: Publisher<Odometry>,
    battery: Publisher<BatteryState>,
    status: Publisher<MavStatus>,
    /// `/mav_N/sonar_k`, k = 0..8 (empty with `publish_sonar: false`).
    sonar: Vec<Publisher<Range>>,
}

struct Io {
    clock: Publisher<Clock>,
    target: Publisher<PointStamped>,
    target_state: Publisher<TargetState>,
    tf: Publisher<TFMessage>,
    markers: Publisher<MarkerArray>,
    episode: Publisher<EpisodeResult>,
    /// `/sim/settings` (latched) and its JSON: published at start-up and again at every episode
    /// start, so a reader that missed the latched copy still gets it (seen: a late-matched
    /// transient-local reader that never received the start-up sample, docs/reliability.md).
    settings: Publisher<mavteam_msgs::std_msgs::String>,
    settings_json: String,
    mavs: Vec<MavIo>,
    commands: smol::channel::Receiver<(usize, MavCommand)>,
}

impl Io {
    fn publish_settings(&self, node: &RosNode) {
        warn_publish(node, "/sim/settings", self.settings.publish(mavteam_msgs::std_msgs::String { data: self.settings_json.clone() }));
    }
}

fn warn_publish<T, E: std::fmt::Debug>(node: &RosNode, what: &str, r: std::result::Result<T, E>) {
    if let Err(e) = r {
        node.logger.warn(&format!("publishing {what} failed: {e:?}"));
    }
}

/// Run the sim until its episodes are done (or forever with `episodes: 0`).
pub async fn run(mut node: RosNode, executor: Arc<smol::Executor<'static>>) -> Result<()> {
    let params = SimParams::from_node(&node)?;
    node.spawn_background(&executor)?;
    let n = params.settings.team_size;
    let (tx, rx) = smol::channel::unbounded();
    let mut mavs = Vec::new();
    for i in 0..n {
        mavs.push(MavIo {
            odom: node.publisher(&format!("/mav_{i}/odom"), qos_state())?,
            battery: node.publisher(&format!("/mav_{i}/battery"), qos_state())?,
            status: node.publisher(&format!("/mav_{i}/status"), qos_state())?,
            sonar: if params.publish_sonar {
                (0..mavteam_core::sonar::SONAR_COUNT).map(|k| node.publisher(&convert::sonar_topic(i, k), qos_state())).collect::<Result<_>>()?
            } else {
                Vec::new()
            },
        });
        let sub = node.subscribe::<MavCommand>(&format!("/mav_{i}/cmd"), qos_state())?;
        let tx = tx.clone();
        let logger = node.logger.clone();
        spawn_forward(&executor, sub, move |cmd| tx.try_send((i, cmd)).is_ok(), move |e| logger.warn(&format!("/mav_{i}/cmd: malformed message dropped: {e}")));
    }
    // The scenario settings as JSON (the provenance schema), latched: controllers check theirs against it.
    let settings_json = serde_json::to_string(&params.settings)?;
    let io = Io {
        settings: node.publisher("/sim/settings", qos_latched(1))?,
        settings_json,
        clock: node.publisher("/clock", qos_state())?,
        target: node.publisher("/sim/target", qos_state())?,
        target_state: node.publisher("/sim/target_state", qos_state())?,
        tf: node.publisher("/tf", qos_state())?,
        markers: node.publisher("/sim/markers", qos_state())?,
        episode: node.publisher("/sim/episode", qos_latched(100))?,
        mavs,
        commands: rx,
    };
    // Latched, once: the sonar frames and the buildings (late joiners still get them).
    let tf_static: Publisher<TFMessage> = node.publisher("/tf_static", qos_latched(1))?;
    let obstacles: Publisher<MarkerArray> = node.publisher("/sim/obstacles", qos_latched(1))?;
    io.publish_settings(&node);
    if params.publish_sonar {
        warn_publish(&node, "/tf_static", tf_static.publish(convert::sonar_transforms(n, Time::default())));
    }
    warn_publish(&node, "/sim/obstacles", obstacles.publish(convert::obstacles(params.settings.world.map(), Time::default())));
    node.logger.info(&format!(
        "{} MAVs, mode {:?}, {} episode(s) from seed {}, {} Hz sim time per step",
        n,
        params.mode,
        if params.episodes == 0 { "endless".to_string() } else { params.episodes.to_string() },
        params.seed,
        params.rate_hz
    ));
    wait_for_controllers(&node, &params).await;
    let gate = Gate::new(
        n,
        GateSettings {
            timeout: Duration::from_millis(params.lockstep_timeout_ms),
            resend: Duration::from_millis(params.resend_ms),
            dropout_steps: params.dropout_steps,
        },
        Instant::now(),
    );
    let cmd_topics = (0..n).map(|i| node.topic_name(&format!("/mav_{i}/cmd"))).collect();
    let mut sim = Sim { node, params, io, global_step: 0, last_commands: vec![None; n], episode_start: Time::default(), gate, cmd_topics };
    let mut episode = 0u32;
    while sim.params.episodes == 0 || episode < sim.params.episodes {
        let result = sim.run_episode(episode).await?;
        // stdout carries each episode's EpisodeResult as one JSON line, the launcher's typed channel
        // (its logs go to stderr); a closed pipe is logged.
        let line = serde_json::to_string(&result)?;
        if let Err(e) = writeln!(std::io::stdout().lock(), "{line}") {
            sim.node.logger.warn(&format!("stdout: {e}; episode result still on /sim/episode"));
        }
        episode += 1;
    }
    // Let reliable writers deliver the last results before the participant goes away.
    smol::Timer::after(Duration::from_millis(300)).await;
    Ok(())
}

/// Wait (bounded by `startup_wait_s`) until every MAV's command topic has a publisher, so that the
/// first step does not start before the controllers are there (in either mode).
async fn wait_for_controllers(node: &RosNode, params: &SimParams) {
    if params.startup_wait_s <= 0.0 {
        return;
    }
    let deadline = Instant::now() + Duration::from_secs_f64(params.startup_wait_s);
    let n = params.settings.team_size;
    loop {
        let missing: Vec<usize> = (0..n).filter(|i| node.node.publisher_count(&format!("/mav_{i}/cmd")) == 0).collect();
        if missing.is_empty() {
            return;
        }
        if Instant::now() >= deadline {
            node.logger.warn(&format!("no controller publishes /mav_N/cmd for MAVs {missing:?} after {} s; starting anyway", params.startup_wait_s));
            return;
        }
        smol::Timer::after(Duration::from_millis(50)).await;
    }
}

struct Sim {
    node: RosNode,
    params: SimParams,
    io: Io,
    global_step: u64,
    last_commands: Vec<Option<Command>>,
    /// Stamp of the current episode's first step: older commands belong to an earlier episode.
    episode_start: Time,
    gate: Gate,
    /// `/mav_N/cmd`, resolved (for asking DDS who publishes them).
    cmd_topics: Vec<String>,
}

impl Sim {
    fn stamp(&self) -> Time {
        convert::sim_time(self.global_step, self.params.step_period_ns())
    }

    fn publish_mav(&self, world: &World, i: usize, episode: u32, stamp: Time) {
        let io = &self.io.mavs[i];
        if !io.sonar.is_empty() && world.mavs[i].flying() {
            for (publisher, range) in io.sonar.iter().zip(convert::ranges(world, i, stamp)) {
                warn_publish(&self.node, "sonar range", publisher.publish(range));
            }
        }
        let odom = convert::odometry(world, i, stamp, self.params.step_period_ns() as f64 * 1e-9, self.last_commands[i].as_ref());
        warn_publish(&self.node, "odometry", io.odom.publish(odom));
        warn_publish(&self.node, "battery", io.battery.publish(convert::battery(world, i, stamp)));
        warn_publish(&self.node, "status", io.status.publish(convert::status(world, i, episode, stamp)));
    }

    /// The target's truth (`/sim/target`) and state (`/sim/target_state`, the tracker's input).
    fn publish_target(&self, world: &World, episode: u32, stamp: Time) {
        warn_publish(&self.node, "/sim/target", self.io.target.publish(convert::target(world, stamp)));
        warn_publish(&self.node, "/sim/target_state", self.io.target_state.publish(convert::target_state(world, episode, stamp)));
    }

    /// Everything about the current state, in the order a controller needs it: clock, target, then
    /// each MAV (odometry last, so a controller has the target before the pose it answers).
    fn publish_state(&self, world: &World, episode: u32) {
        let stamp = self.stamp();
        warn_publish(&self.node, "/clock", self.io.clock.publish(Clock { clock: stamp }));
        self.publish_target(world, episode, stamp);
        warn_publish(&self.node, "/tf", self.io.tf.publish(convert::transforms(world, stamp)));
        for i in 0..world.mavs.len() {
            self.publish_mav(world, i, episode, stamp);
        }
        let every = self.params.markers_every.max(1);
        if world.steps().is_multiple_of(every) || world.ended() || self.params.mode == Mode::Realtime {
            warn_publish(&self.node, "/sim/markers", self.io.markers.publish(convert::markers(world, stamp)));
        }
    }

    async fn run_episode(&mut self, episode: u32) -> Result<EpisodeResult> {
        let seed = self.params.seed.wrapping_add(episode as u64);
        let mut world = World::from_seed(&self.params.settings, seed);
        let n = world.mavs.len();
        self.last_commands = vec![None; n];
        self.episode_start = self.stamp();
        self.gate.begin_episode();
        self.io.publish_settings(&self.node);
        let mut ticker = Ticker::new(Duration::from_nanos(self.params.step_period_ns()), Instant::now());
        self.node.logger.info(&format!("episode {episode} (seed {seed}) starts"));
        while !world.ended() {
            self.publish_state(&world, episode);
            let commands = match self.params.mode {
                Mode::Lockstep => self.collect_lockstep(&world, episode).await,
                Mode::Realtime => {
                    smol::Timer::at(ticker.next).await;
                    ticker.tick(Instant::now());
                    self.collect_latest(&world)
                }
            };
            world.step(&commands);
            for (i, c) in commands.iter().enumerate() {
                self.last_commands[i] = Some(*c);
            }
            self.global_step += 1;
        }
        self.publish_state(&world, episode);
        let mut result = convert::episode_result(&world, episode, self.stamp());
        if self.params.mode == Mode::Lockstep {
            result.substituted_commands = self.gate.substituted();
        }
        warn_publish(&self.node, "/sim/episode", self.io.episode.publish(result.clone()));
        self.node.logger.info(&format!(
            "episode {episode} (seed {seed}) ended after {} steps: {}",
            world.steps(),
            if world.progress.success { "target neutralised" } else { "not neutralised" }
        ));
        if ticker.missed > 0 {
            self.node.logger.warn(&format!("episode {episode}: {} real-time ticks missed (the sim was late and skipped them)", ticker.missed));
        }
        if result.substituted_commands > 0 {
            self.node.logger.warn(&format!(
                "episode {episode} (seed {seed}) is not the model's: {} commands were substituted for controllers that did not answer",
                result.substituted_commands
            ));
        }
        self.global_step += 1;
        Ok(result)
    }

    /// Lockstep: wait for the step's commands as the gate rules (crate::gate), re-sending the state
    /// to the MAVs that have not answered; the commands the step then uses.
    async fn collect_lockstep(&mut self, world: &World, episode: u32) -> Vec<Command> {
        let stamp = self.stamp();
        let flying: Vec<bool> = world.mavs.iter().map(|m| m.flying()).collect();
        self.gate.begin_step(stamp, &flying, Instant::now());
        loop {
            self.log_notes();
            let now = Instant::now();
            if self.gate.ready(now) {
                break;
            }
            let resend = self.gate.due_resends(now);
            if !resend.is_empty() {
                // Someone is late: ask DDS who is still there, then re-send to the rest.
                self.gate.on_presence(&self.node.publishers_present(&self.cmd_topics));
                self.publish_target(world, episode, stamp);
                for i in self.gate.waiting() {
                    self.publish_mav(world, i, episode, stamp);
                }
                continue;
            }
            futures::select! {
                m = self.io.commands.recv().fuse() => {
                    if let Ok((i, msg)) = m {
                        self.gate.on_command(i, &msg);
                    }
                }
                _ = FutureExt::fuse(smol::Timer::at(self.gate.wake_at())) => {}
            }
        }
        // Commands that arrived together (e.g. from MAVs no longer waited for) still count.
        while let Ok((i, msg)) = self.io.commands.try_recv() {
            self.gate.on_command(i, &msg);
        }
        let commands = self.gate.finish(world.steps());
        self.log_notes();
        commands
    }

    fn log_notes(&mut self) {
        let timeout = self.params.lockstep_timeout_ms;
        for note in self.gate.take_notes() {
            let line = match note {
                Note::Clamped { mav, what } => format!("/mav_{mav}/cmd: {what}"),
                Note::Refused { mav, why } => format!("/mav_{mav}/cmd: {why}; dropped"),
                Note::Ahead { mav, stamp, step } => {
                    format!("/mav_{mav}/cmd: stamp {stamp:?} is ahead of the current step {step:?} (another run's?); dropped")
                }
                Note::Missed { mav, step } => format!("mav_{mav}: no command for step {step} within {timeout} ms; it flies straight without detonating"),
                Note::Dropped { mav, missed } => format!("mav_{mav}: {missed} steps without a command; no longer waiting for it"),
                Note::Gone { mav } => format!("mav_{mav}: no publisher on /mav_{mav}/cmd any more; no longer waiting for it"),
                Note::Back { mav } => {
                    self.node.logger.info(&format!("mav_{mav} answers again; waiting for it again"));
                    continue;
                }
            };
            self.node.logger.warn(&line);
        }
    }

    /// Real time: the newest valid command of each MAV (any stamp not from the future).
    fn collect_latest(&mut self, world: &World) -> Vec<Command> {
        let n = world.mavs.len();
        let stamp = self.stamp();
        while let Ok((i, msg)) = self.io.commands.try_recv() {
            if i >= n || msg.header.stamp > stamp || msg.header.stamp < self.episode_start {
                continue;
            }
            match crate::gate::sanitise(&msg) {
                Ok((cmd, _)) => self.last_commands[i] = Some(cmd),
                Err(e) => self.node.logger.warn(&format!("/mav_{i}/cmd: {e}; dropped")),
            }
        }
        (0..n).map(|i| self.last_commands[i].unwrap_or_default()).collect()
    }
}

/// Real-time pacing: the next tick's time, and how many ticks were skipped because a step ended
/// after the following tick was already due (never caught up in a burst).
#[derive(Debug)]
pub struct Ticker {
    pub next: Instant,
    period: Duration,
    pub missed: u64,
}

impl Ticker {
    pub fn new(period: Duration, now: Instant) -> Self {
        Ticker { next: now + period, period, missed: 0 }
    }

    /// The tick at `self.next` was taken at `now`.
    pub fn tick(&mut self, now: Instant) {
        self.next += self.period;
        if now > self.next {
            let late = now.duration_since(self.next);
            self.missed += 1 + (late.as_nanos() / self.period.as_nanos().max(1)) as u64;
            self.next = now + self.period;
        }
    }
}

/// Value checks of parameter changes (the read-only list refuses the rest after start-up).
pub fn validator() -> crate::ros::ParamCallback {
    Box::new(|name, value| match (name, value) {
        ("rate_hz", ParameterValue::Double(r)) if !(r.is_finite() && *r > 0.0) => Err(format!("rate_hz: expected > 0, got {r}")),
        _ => Ok(()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn late_ticks_are_skipped_and_counted() {
        let start = Instant::now();
        let ms = Duration::from_millis;
        let mut t = Ticker::new(ms(20), start);
        t.tick(start + ms(21));
        assert_eq!((t.next, t.missed), (start + ms(40), 0), "on time");
        t.tick(start + ms(95));
        assert_eq!((t.next, t.missed), (start + ms(115), 2), "ticks at 60 and 80 were skipped");
    }
}
