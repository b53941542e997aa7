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
use mavteam_msgs::mav_team_msgs::{EpisodeResult, MavCommand, MavStatus, TargetState, TeamCommand, TeamState};
use mavteam_msgs::nav_msgs::Odometry;
use mavteam_msgs::rosgraph_msgs::Clock;
use mavteam_msgs::sensor_msgs::{BatteryState, Range};
use mavteam_msgs::tf2_msgs::TFMessage;
use mavteam_msgs::visualization_msgs::MarkerArray;

use crate::convert;
use crate::convert::topics::{self, Message, StateOf};
use crate::gate::{Gate, GateSettings, Note};
use crate::ros::{self, qos_state, spawn_forward, NodeSpec, RosError, RosNode, Writer};
use mavteam_msgs::RosMessage;

/// How the sim advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Lockstep,
    Realtime,
}

/// What the sim runs with: its declared parameters, the mode they name, and the scenario settings
/// they name, loaded and checked.
#[derive(Debug, Clone)]
pub struct SimParams {
    pub mode: Mode,
    pub settings: ScenarioSettings,
    pub declared: SimParameters,
}

pub const ABOUT: &str = "mav_sim: the world of a MAV team. Steps it in lockstep with the controllers (default) or in real time, publishes odometry, battery, status, sonar ranges, /tf, /clock, markers and episode results.";

crate::parameters! {
    /// mav_sim's parameters as declared (docs/parameters.md); [`SimParams`] is what the sim runs with.
    pub struct SimParameters {
        /// How steps are paced: in lockstep with the controllers' commands, or in real time at rate_hz.
        mode: String = "lockstep".into(), "", ros::Range::OneOf(&["lockstep", "realtime"]), Startup;
        /// Real-time step rate; sim time advances 1/rate_hz per step in both modes.
        rate_hz: f64 = topics::DEFAULT_RATE_HZ, "Hz", ros::Range::Above(0.0, 100_000.0), Startup;
        /// Wait this long for a step's commands, then fly the missing MAVs straight.
        lockstep_timeout_ms: u64 = 1000, "ms", ros::Range::Between(0.0, 3_600_000.0), Startup;
        /// Re-send the state to MAVs that have not answered this often.
        resend_ms: u64 = 50, "ms", ros::Range::Between(1.0, 60_000.0), Startup;
        /// After this many missed steps in a row, stop waiting for that MAV until it answers again.
        dropout_steps: u32 = 3, "steps", ros::Range::Between(1.0, 1_000_000.0), Startup;
        /// Episodes to run, then exit; 0 = forever.
        episodes: u32 = 1, "", ros::Range::Between(0.0, mavteam_core::MAX_EPISODES as f64), Startup;
        /// Seed of episode 0; episode i uses seed + i.
        seed: u64 = 1, "", ros::Range::AtLeast(0.0), Startup;
        /// MAVs, topics /mav_0 .. /mav_{N-1}.
        team_size: usize = 4, "", ros::Range::Between(1.0, mavteam_core::scenario::MAX_TEAM_SIZE as f64), Startup;
        /// Scenario settings or evolution config; "" = the paper's scenario.
        settings_file: String = String::new(), "path", ros::Range::Any, Startup;
        /// Lockstep: /sim/markers every this many steps and at episode ends.
        markers_every: u32 = topics::DEFAULT_MARKERS_EVERY, "steps", ros::Range::AtLeast(0.0), Startup;
        /// Wait up to this long for a publisher on every /mav_N/cmd before episode 0.
        startup_wait_s: f64 = 10.0, "s", ros::Range::Between(0.0, 3600.0), Startup;
        /// World file replacing the settings' world; "" = the settings' world.
        world_file: String = String::new(), "path", ros::Range::Any, Startup;
        /// Publish /mav_N/sonar_0..8 every step and their frames on /tf_static.
        publish_sonar: bool = true, "", ros::Range::Any, Startup;
        /// Before episode 0, also wait until every topic of the sim has this many matched readers.
        wait_for_readers: usize = 0, "", ros::Range::Between(0.0, 10_000.0), Startup;
    }
}

pub fn spec() -> NodeSpec {
    NodeSpec::of::<SimParameters>("mav_sim", "/")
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
        Self::of(node.parameters::<SimParameters>()?)
    }

    /// The declared values with the settings they name loaded and checked.
    pub fn of(p: SimParameters) -> Result<Self> {
        let mode = if p.mode == "realtime" { Mode::Realtime } else { Mode::Lockstep };
        let mut settings = load_settings(&p.settings_file)?;
        settings.team_size = p.team_size;
        // A world file given here replaces the settings' world (read relative to the working folder).
        if !p.world_file.is_empty() {
            settings.world = mavteam_core::worldmap::WorldSetting::Unresolved(p.world_file.clone());
            settings.resolve_world(std::path::Path::new(".")).map_err(|e| anyhow::anyhow!("parameter world_file: {e}"))?;
        }
        settings.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
        // A finite run's seeds must not wrap (endless runs, `episodes: 0`, go on past them).
        if p.episodes > 0 {
            mavteam_core::check_episodes(p.seed, p.episodes.into(), "parameters seed and episodes").map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        Ok(SimParams { mode, settings, declared: p })
    }

    /// Sim time per step, ns (1 / rate_hz, in both modes).
    pub fn step_period_ns(&self) -> u64 {
        topics::step_period_ns(self.declared.rate_hz)
    }
}

struct MavIo {
    odom: Writer<Odometry>,
    battery: Writer<BatteryState>,
    status: Writer<MavStatus>,
    /// `/mav_N/sonar_k`, k = 0..8 (empty with `publish_sonar: false`).
    sonar: Vec<Writer<Range>>,
}

struct Io {
    clock: Writer<Clock>,
    target: Writer<PointStamped>,
    target_state: Writer<TargetState>,
    tf: Writer<TFMessage>,
    tf_static: Writer<TFMessage>,
    obstacles: Writer<MarkerArray>,
    markers: Writer<MarkerArray>,
    episode: Writer<EpisodeResult>,
    /// `/sim/settings` (latched) and its JSON: published at start-up, again at every episode start,
    /// and every second while a step waits long for a command (`gate::SETTINGS_RESEND`), so a
    /// reader that missed the latched copy still gets it (seen: a late-matched transient-local
    /// reader that never received the start-up sample, docs/reliability.md).
    settings: Writer<mavteam_msgs::std_msgs::String>,
    settings_json: String,
    mavs: Vec<MavIo>,
    /// `/sim/team_state`: every step's state of the whole team in one message, for containers.
    team_state: Writer<TeamState>,
    commands: smol::channel::Receiver<(usize, MavCommand)>,
}

/// A publisher on the topic `probe` names ([`Message::topic`]: name and QoS written once, the
/// offline export's too).
fn open<M: RosMessage>(node: &mut RosNode, probe: Message) -> Result<Writer<M>> {
    let topic = probe.topic();
    if topic.ros_type != M::ros_type() {
        bail!("{} carries {}, not {}", topic.name, topic.ros_type, M::ros_type());
    }
    node.publisher(&topic.name, topic.qos)
}

impl Io {
    fn publish_settings(&self, node: &RosNode) {
        self.publish(node, Message::Settings(mavteam_msgs::std_msgs::String { data: self.settings_json.clone() }));
    }

    /// Matched readers of each of the sim's writers (a kind of topic once: the fewest of its MAVs').
    fn reader_counts(&self, node: &RosNode) -> Vec<(&'static str, usize)> {
        let n = node;
        let per_mav = |f: &dyn Fn(&MavIo) -> usize| self.mavs.iter().map(f).min().unwrap_or(usize::MAX);
        vec![
            ("/clock", self.clock.readers(n)),
            ("/sim/target", self.target.readers(n)),
            ("/sim/target_state", self.target_state.readers(n)),
            ("/tf", self.tf.readers(n)),
            ("/sim/markers", self.markers.readers(n)),
            ("/sim/episode", self.episode.readers(n)),
            ("/sim/settings", self.settings.readers(n)),
            ("/mav_N/odom", per_mav(&|m| m.odom.readers(n))),
            ("/mav_N/battery", per_mav(&|m| m.battery.readers(n))),
            ("/mav_N/status", per_mav(&|m| m.status.readers(n))),
            ("/mav_N/sonar_k", per_mav(&|m| m.sonar.iter().map(|p| p.readers(n)).min().unwrap_or(usize::MAX))),
        ]
    }

    /// `m` on its topic; a failure is logged. A per-MAV message no reader has matched is not
    /// written: those topics are volatile, so its sample would reach no reader matched later
    /// either, and at 64 MAVs they are most of a step's writes (docs/performance.md, "Real time,
    /// 64 MAVs").
    fn publish(&self, node: &RosNode, m: Message) {
        let readers = match &m {
            Message::Odom { mav, .. } => Some(self.mavs[*mav].odom.readers(node)),
            Message::Battery { mav, .. } => Some(self.mavs[*mav].battery.readers(node)),
            Message::Status { mav, .. } => Some(self.mavs[*mav].status.readers(node)),
            Message::Range { mav, k, .. } => self.mavs[*mav].sonar.get(*k).map(|p| p.readers(node)),
            _ => None,
        };
        if readers == Some(0) {
            return;
        }
        let what = m.name();
        let r = match m {
            Message::Clock(m) => self.clock.publish(m),
            Message::Settings(m) => self.settings.publish(m),
            Message::TfStatic(m) => self.tf_static.publish(m),
            Message::Obstacles(m) => self.obstacles.publish(m),
            Message::Target(m) => self.target.publish(m),
            Message::TargetState(m) => self.target_state.publish(m),
            Message::Tf(m) => self.tf.publish(m),
            Message::Markers(m) => self.markers.publish(m),
            Message::Episode(m) => self.episode.publish(m),
            Message::Range { mav, k, msg } => match self.mavs[mav].sonar.get(k) {
                Some(p) => p.publish(msg),
                None => Err(RosError("sonar ranges are off (publish_sonar: false)".into())),
            },
            Message::Odom { mav, msg } => self.mavs[mav].odom.publish(*msg),
            Message::Battery { mav, msg } => self.mavs[mav].battery.publish(msg),
            Message::Status { mav, msg } => self.mavs[mav].status.publish(msg),
            Message::Command { .. } | Message::Fix(_) | Message::Signal { .. } => Err(RosError("not a topic of the sim's".into())),
        };
        if let Err(e) = r {
            node.logger.warn(&format!("publishing {what} failed: {e}"));
        }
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
            odom: open(&mut node, Message::Odom { mav: i, msg: Default::default() })?,
            battery: open(&mut node, Message::Battery { mav: i, msg: Default::default() })?,
            status: open(&mut node, Message::Status { mav: i, msg: Default::default() })?,
            sonar: if params.declared.publish_sonar {
                (0..mavteam_core::sonar::SONAR_COUNT).map(|k| open(&mut node, Message::Range { mav: i, k, msg: Default::default() })).collect::<Result<_>>()?
            } else {
                Vec::new()
            },
        });
        let sub = node.subscribe::<MavCommand>(&format!("/mav_{i}/cmd"), qos_state())?;
        let tx = tx.clone();
        let logger = node.logger.clone();
        spawn_forward(&executor, sub, move |cmd| tx.try_send((i, cmd)).is_ok(), move |e| logger.malformed(&format!("/mav_{i}/cmd"), e));
    }
    // A container's commands, many MAVs' in one message: each as if it had come on its /mav_N/cmd.
    let team_cmd = topics::TEAM_COMMAND_TOPIC;
    let sub = node.subscribe::<TeamCommand>(team_cmd, crate::convert::wire::Qos::team())?;
    let (logger, bad) = (node.logger.clone(), node.logger.clone());
    spawn_forward(
        &executor,
        sub,
        move |team| match convert::commands_of(team, n) {
            Ok(commands) => commands.into_iter().all(|c| tx.try_send(c).is_ok()),
            Err(e) => {
                logger.warn(&format!("{team_cmd}: {e}; message dropped"));
                true
            }
        },
        move |e| bad.malformed(team_cmd, e),
    );
    // The scenario settings as JSON (the provenance schema), latched: controllers check theirs against it.
    let settings_json = topics::settings_message(&params.settings)?.data;
    let io = Io {
        settings: open(&mut node, Message::Settings(Default::default()))?,
        settings_json,
        clock: open(&mut node, Message::Clock(Default::default()))?,
        target: open(&mut node, Message::Target(Default::default()))?,
        target_state: open(&mut node, Message::TargetState(Default::default()))?,
        tf: open(&mut node, Message::Tf(Default::default()))?,
        tf_static: open(&mut node, Message::TfStatic(Default::default()))?,
        obstacles: open(&mut node, Message::Obstacles(Default::default()))?,
        markers: open(&mut node, Message::Markers(Default::default()))?,
        episode: open(&mut node, Message::Episode(Default::default()))?,
        mavs,
        team_state: node.publisher(topics::TEAM_STATE_TOPIC, crate::convert::wire::Qos::team())?,
        commands: rx,
    };
    // Latched, once: the settings, the sonar frames and the buildings (late joiners still get them).
    for m in topics::start_messages(&params.settings, params.declared.publish_sonar)? {
        io.publish(&node, m);
    }
    node.logger.info(&format!(
        "{} MAVs, mode {:?}, {} episode(s) from seed {}, {} Hz sim time per step",
        n,
        params.mode,
        if params.declared.episodes == 0 { "endless".to_string() } else { params.declared.episodes.to_string() },
        params.declared.seed,
        params.declared.rate_hz
    ));
    wait_for_controllers(&node, &io, &params).await;
    let gate = Gate::new(
        n,
        GateSettings {
            timeout: Duration::from_millis(params.declared.lockstep_timeout_ms),
            resend: Duration::from_millis(params.declared.resend_ms),
            dropout_steps: params.declared.dropout_steps,
            first_timeout: Duration::from_secs_f64(params.declared.startup_wait_s),
        },
        Instant::now(),
    );
    let cmd_topics = (0..n).map(|i| node.topic_name(&format!("/mav_{i}/cmd"))).collect();
    let mut sim = Sim {
        node,
        params,
        io,
        global_step: 0,
        last_commands: vec![None; n],
        episode_start: Time::default(),
        gate,
        cmd_topics,
        repeats: ros::Repeats::new(ros::REPEATS_PERIOD),
    };
    let mut episode = 0u32;
    while sim.params.declared.episodes == 0 || episode < sim.params.declared.episodes {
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
/// ... and until every topic of the sim has `wait_for_readers` matched readers (so that a recorder
/// started first misses nothing of episode 0), and discovery has settled: no new endpoint for
/// [`DISCOVERY_QUIET`] (256 MAVs' containers, still discovering each other's thousands of
/// endpoints, missed steps of episode 0).
async fn wait_for_controllers(node: &RosNode, io: &Io, params: &SimParams) {
    if params.declared.startup_wait_s <= 0.0 {
        return;
    }
    let deadline = Instant::now() + Duration::from_secs_f64(params.declared.startup_wait_s);
    let n = params.settings.team_size;
    let (mut endpoints, mut changed) = (node.discovered_endpoints(), Instant::now());
    loop {
        let missing: Vec<usize> = (0..n).filter(|i| node.publisher_count(&format!("/mav_{i}/cmd")) == 0).collect();
        let unread: Vec<&str> = io.reader_counts(node).into_iter().filter(|(_, k)| *k < params.declared.wait_for_readers).map(|(t, _)| t).collect();
        let now_known = node.discovered_endpoints();
        if now_known != endpoints {
            (endpoints, changed) = (now_known, Instant::now());
        }
        if missing.is_empty() && unread.is_empty() && changed.elapsed() >= DISCOVERY_QUIET {
            return;
        }
        if Instant::now() >= deadline {
            if !missing.is_empty() {
                node.logger
                    .warn(&format!("no controller publishes /mav_N/cmd for MAVs {missing:?} after {} s; starting anyway", params.declared.startup_wait_s));
            }
            if !unread.is_empty() {
                node.logger.warn(&format!(
                    "fewer than {} readers on {} after {} s; starting anyway",
                    params.declared.wait_for_readers,
                    unread.join(", "),
                    params.declared.startup_wait_s
                ));
            }
            return;
        }
        smol::Timer::after(Duration::from_millis(50)).await;
    }
}

/// How long no new endpoint must have been discovered before episode 0 starts.
const DISCOVERY_QUIET: Duration = Duration::from_millis(300);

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
    /// Repeated warnings about bad commands, per MAV and kind (each refusal's reason, or ahead).
    repeats: ros::Repeats<(usize, String)>,
}

impl Sim {
    fn stamp(&self) -> Time {
        convert::sim_time(self.global_step, self.params.step_period_ns())
    }

    /// What the state messages of the current step are built from.
    fn state<'a>(&'a self, world: &'a World, episode: u32) -> StateOf<'a> {
        StateOf {
            world,
            episode,
            stamp: self.stamp(),
            step_period_s: self.params.step_period_ns() as f64 * 1e-9,
            last_commands: &self.last_commands,
            sonar: self.params.declared.publish_sonar,
        }
    }

    /// Everything about the current state ([`StateOf::all`]), then the team's in one message.
    fn publish_state(&self, world: &World, episode: u32) {
        let markers = topics::markers_due(world, self.params.declared.markers_every, self.params.mode == Mode::Realtime);
        let team = self.state(world, episode).all(markers, &mut |m| self.io.publish(&self.node, m));
        self.publish_team(team);
    }

    /// `/sim/team_state`; a failure is logged.
    fn publish_team(&self, team: TeamState) {
        if let Err(e) = self.io.team_state.publish(team) {
            self.node.logger.warn(&format!("publishing {} failed: {e}", topics::TEAM_STATE_TOPIC));
        }
    }

    async fn run_episode(&mut self, episode: u32) -> Result<EpisodeResult> {
        let seed = self.params.declared.seed.wrapping_add(episode as u64);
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
            result.stale_commands = self.gate.stale();
        }
        self.io.publish(&self.node, Message::Episode(result.clone()));
        self.node.logger.info(&format!(
            "episode {episode} (seed {seed}) ended after {} steps: {}",
            world.steps(),
            if world.progress.success { "target neutralised" } else { "not neutralised" }
        ));
        if ticker.missed > 0 {
            self.node.logger.warn(&format!("episode {episode}: {} real-time ticks missed (the sim was late and skipped them)", ticker.missed));
        }
        if result.substituted_commands > 0 || result.stale_commands > 0 {
            self.node.logger.warn(&format!(
                "episode {episode} (seed {seed}) is not the model's: {} commands were substituted for controllers that did not answer, {} computed on stale inputs",
                result.substituted_commands, result.stale_commands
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
            if self.gate.due_settings(now) {
                self.io.publish_settings(&self.node);
            }
            let resend = self.gate.due_resends(now);
            if !resend.is_empty() {
                // Someone is late: ask DDS who is still there, then re-send to the rest.
                self.gate.on_presence(&self.node.publishers_present(&self.cmd_topics));
                let state = self.state(world, episode);
                let out = &mut |m| self.io.publish(&self.node, m);
                state.target(out);
                let waiting = self.gate.waiting().into_iter().map(|i| state.mav(i, out)).collect();
                self.publish_team(state.team(waiting));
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
        let timeout = self.params.declared.lockstep_timeout_ms;
        for note in self.gate.take_notes() {
            // What a flood of bad commands repeats is said once per REPEATS_PERIOD per MAV, with
            // the count held back meanwhile.
            let held = |repeats: &mut ros::Repeats<(usize, String)>, mav: usize, kind: &str| {
                repeats
                    .admit((mav, kind.to_string()), Instant::now())
                    .map(|n| if n > 0 { format!(" ({n} more such since the last line)") } else { String::new() })
            };
            let line = match note {
                Note::Refused { mav, why } => match held(&mut self.repeats, mav, &why) {
                    Some(more) => format!("/mav_{mav}/cmd: {why}; dropped{more}"),
                    None => continue,
                },
                Note::Ahead { mav, stamp, step } => match held(&mut self.repeats, mav, "ahead") {
                    Some(more) => format!("/mav_{mav}/cmd: stamp {stamp:?} is ahead of the current step {step:?} (another run's?); dropped{more}"),
                    None => continue,
                },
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
                Ok(cmd) => self.last_commands[i] = Some(cmd),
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
