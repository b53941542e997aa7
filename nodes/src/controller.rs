//! `mav_controller` (one process per MAV, node `/mav_N/mav_controller`): reads its odometry, the
//! tracker's broadcast and (for a genome that reads them) its nine sonar ranges, computes the inputs
//! with the core's code, applies the genome and publishes the command. What it waits for before it
//! answers a step is [`crate::inbox`]. A signalling genome also hears its teammates' `/mav_j/signal`
//! ([`crate::teammates`]) and publishes its own on `signal` (docs/model.md "Signals between
//! teammates"). Genome swaps through the `genome_file` parameter are validated first (a bad
//! file is refused with the reason and the old genome keeps flying) and take effect between two steps.

use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use futures::{FutureExt, StreamExt};
use mavteam_core::architecture::CONTEXT_INPUTS;
use mavteam_core::episode::{announcement, command_of, inputs};
use mavteam_core::signal::{self, Heard};
use mavteam_core::{GenomeFile, ScenarioSettings};
use mavteam_msgs::builtin_interfaces::Time;
use mavteam_msgs::geometry_msgs::PointStamped;
use mavteam_msgs::mav_team_msgs::{GenomeInfo, MavCommand, MavStatus, Signal};
use mavteam_msgs::nav_msgs::Odometry;
use mavteam_msgs::sensor_msgs::Range;
use sha2::{Digest, Sha256};

use crate::convert::topics::SIGNAL_DEPTH;
use crate::convert::{self, header};
use crate::inbox::{Event as InboxEvent, Inbox, Ready};
use crate::ros::{self, qos_latched, qos_state, NodeSpec, ParamValue, RosNode};

pub const ABOUT: &str = "mav_controller: one MAV's evolved neural controller. Answers each odometry with a MavCommand computed from the genome, the tracker's target broadcast and (for a sonar genome) its nine ranges.";

crate::parameters! {
    /// mav_controller's parameters (docs/parameters.md).
    pub struct ControllerParameters {
        /// Genome flown; settable at run time (validated first; a bad one is refused and the old one flies on). Must lie in one of genome_dirs.
        genome_file: String = "params/genomes/default.genome.json".into(), "path", ros::Range::Any, Settable;
        /// Directories (and their subdirectories) genome_file may name; a path outside is refused without being opened. Empty: params/genomes and the directory of the start-up genome_file.
        genome_dirs: Vec<String> = Vec::new(), "paths", ros::Range::Any, Startup;
        /// MAV index; -1 = from the namespace /mav_N.
        mav_id: i64 = -1, "", ros::Range::OrBetween(-1.0, 0.0, (mavteam_core::scenario::MAX_TEAM_SIZE - 1) as f64), Startup;
        /// Scenario settings or evolution config; must match the sim's.
        settings_file: String = String::new(), "path", ros::Range::Any, Startup;
        /// Answer a step only when a broadcast stamped for it (or later) has arrived.
        wait_for_target: bool = true, "", ros::Range::Any, Settable;
        /// ... or after this long, with the latest broadcast and sonar readings (stale).
        target_timeout_ms: u64 = 500, "ms", ros::Range::Between(0.0, 3_600_000.0), Settable;
    }
}

pub fn spec() -> NodeSpec {
    NodeSpec::of::<ControllerParameters>("mav_controller", "/mav_0")
}

/// A genome as loaded from its file, with what GenomeInfo reports.
#[derive(Debug, Clone)]
pub struct LoadedGenome {
    pub path: String,
    pub file: GenomeFile,
    pub sha256: String,
}

/// The directories a controller may read genomes from (`genome_dirs`), canonical: a genome swap
/// is a file read on behalf of any peer on the domain, so it must not reach the rest of the host.
#[derive(Debug, Clone, PartialEq)]
pub struct GenomeDirs(Vec<std::path::PathBuf>);

/// Where the default genome directory lies, relative to the working directory.
pub const SHIPPED_GENOME_DIR: &str = "params/genomes";

impl GenomeDirs {
    /// `dirs` as given (relative ones from the working directory); empty: [`SHIPPED_GENOME_DIR`]
    /// and the directory of `startup_genome`. A directory that does not exist allows nothing; the
    /// error names a listed one that is not a directory.
    pub fn new(dirs: &[String], startup_genome: &str) -> Result<Self, String> {
        let defaults;
        let dirs: &[String] = if dirs.is_empty() {
            let of_genome = Path::new(startup_genome).parent().map(|p| if p.as_os_str().is_empty() { Path::new(".") } else { p });
            defaults = [Some(SHIPPED_GENOME_DIR.to_string()), of_genome.map(|p| p.display().to_string())].into_iter().flatten().collect::<Vec<_>>();
            &defaults
        } else {
            dirs
        };
        let mut canonical = Vec::new();
        for d in dirs {
            match std::fs::canonicalize(d) {
                Ok(c) if c.is_dir() => canonical.push(c),
                Ok(_) => return Err(format!("genome_dirs: {} is not a directory", mavteam_core::clip(d, 300))),
                Err(_) => {} // not there (yet): allows nothing
            }
        }
        Ok(GenomeDirs(canonical))
    }

    /// `path` if it lies inside one of the directories, after `..` and symbolic links are resolved;
    /// else why not. A path that is outside as written is refused before anything is looked up, so
    /// the answer tells nothing of what exists there.
    pub fn check(&self, path: &str) -> Result<std::path::PathBuf, String> {
        let shown = mavteam_core::clip(path, 300);
        let outside = || format!("{shown}: outside genome_dirs (the directories this controller reads genomes from); not opened");
        let absolute = std::env::current_dir().map(|cwd| cwd.join(path)).map_err(|_| outside())?;
        let mut lexical = std::path::PathBuf::new();
        for c in absolute.components() {
            match c {
                std::path::Component::ParentDir => {
                    lexical.pop();
                }
                std::path::Component::CurDir => {}
                other => lexical.push(other),
            }
        }
        let inside = |p: &Path| self.0.iter().any(|d| p.starts_with(d));
        // The allowed directories are canonical; a path written through a link to one is refused.
        if !inside(&lexical) {
            return Err(outside());
        }
        let resolved = std::fs::canonicalize(&lexical).map_err(|_| format!("{shown}: cannot read: not found"))?;
        if !inside(&resolved) {
            return Err(outside());
        }
        Ok(resolved)
    }
}

/// Load and validate a genome file; the error names the file and the field.
pub fn load_genome(path: &str) -> Result<LoadedGenome, String> {
    let shown = mavteam_core::clip(path, 300);
    let bytes = mavteam_core::read_input(Path::new(path)).map_err(|e| format!("{shown}: cannot read: {e}"))?;
    let file = GenomeFile::from_bytes(&bytes, Path::new(shown.as_ref())).map_err(|e| e.to_string())?;
    let sha256 = Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect();
    Ok(LoadedGenome { path: path.to_string(), file, sha256 })
}

/// Longest a genome swap waits for its file. The parameter service answers on the node's
/// executor, which also moves the commands: a file system that hangs (a dead network mount) must
/// cost a refused swap, not the MAV.
pub const GENOME_READ_LIMIT: Duration = Duration::from_secs(2);

/// [`load_genome`] on a thread of its own, waited for at most `limit`; past it the swap is refused
/// (the reader thread is left to finish or hang on its own). A path outside `dirs` (when known) is
/// refused without being opened.
pub fn load_genome_within(path: &str, limit: Duration, dirs: Option<&GenomeDirs>) -> Result<LoadedGenome, String> {
    if let Some(d) = dirs {
        d.check(path)?;
    }
    let owned = path.to_string();
    within(limit, &mavteam_core::clip(path, 300), move || load_genome(&owned))
}

/// `work` on a thread of its own, its answer waited for at most `limit`.
fn within<T: Send + 'static>(limit: Duration, shown: &str, work: impl FnOnce() -> Result<T, String> + Send + 'static) -> Result<T, String> {
    let (tx, rx) = std::sync::mpsc::sync_channel(1);
    std::thread::Builder::new()
        .name("genome read".into())
        .spawn(move || {
            let _ = tx.send(work());
        })
        .map_err(|e| format!("{shown}: cannot start a reader thread: {e}"))?;
    rx.recv_timeout(limit).map_err(|_| format!("{shown}: cannot read: no answer within {} ms (a hung file system?)", limit.as_millis()))?
}

fn genome_info(g: &LoadedGenome, stamp: Time) -> GenomeInfo {
    GenomeInfo {
        header: header(stamp, ""),
        genome_file: g.path.clone(),
        architecture: g.file.architecture.clone(),
        genes: g.file.genes.clone(),
        sha256: g.sha256.clone(),
        provenance_json: serde_json::to_string(&g.file.provenance).unwrap_or_default(),
    }
}

/// The pure part: the command of MAV `id` for one odometry message with its target position, sonar
/// ranges (read only by a sonar architecture) and what it heard of its teammates (read only by a
/// signalling one): [`command_of`], as offline. With the step's status, also the signal it sends.
pub fn command_for(
    genome: &GenomeFile,
    settings: &ScenarioSettings,
    ready: &Ready,
    context: [f64; CONTEXT_INPUTS],
    id: usize,
    frame: &str,
) -> (MavCommand, Option<Signal>) {
    let (position, attitude) = convert::pose_of(&ready.odom);
    let t = ready.target.point;
    let broadcast = glam::DVec3::new(t.x, t.y, t.z);
    let x = inputs(position, attitude, broadcast, settings.gray_code);
    let heard = || match &ready.status {
        Some(s) => signal::heard(id, position, attitude, &ready.said, s.seed, s.step, &settings.signals),
        None => Heard::default(),
    };
    let network = genome.network();
    let c = command_of(&network, &x, || ready.sonar, &settings.sonar, context, heard);
    let stamp = ready.odom.header.stamp;
    let said = match &ready.status {
        Some(s) if network.architecture().uses_signals() => {
            Some(convert::signal(&announcement(id, position, broadcast, c.signal, &settings.signals), s, stamp))
        }
        _ => None,
    };
    (convert::command(&c, stamp, frame, ready.stale), said)
}

/// A Jordan genome's context units over DDS: the outputs this controller sent for the previous step
/// of the same episode, found by the MAV's status (seed, episode, step); 0 at step 0, as offline. A
/// step whose predecessor this controller did not answer (it started or restarted mid-episode)
/// starts from 0 and says so: that episode is then not the offline one.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Memory {
    /// (seed, episode, step) of our last answer, and its yaw, pitch, roll.
    last: Option<((u64, u32, u32), [f64; CONTEXT_INPUTS])>,
}

impl Memory {
    /// The context units for the step of `status`: Err (with why) when they are unknown, and the
    /// step flies on zeros.
    pub fn context(&self, status: Option<&MavStatus>) -> Result<[f64; CONTEXT_INPUTS], String> {
        let Some(s) = status else { return Err("no status of this step arrived in time".into()) };
        if s.step == 0 {
            return Ok([0.0; CONTEXT_INPUTS]);
        }
        match self.last {
            Some(((seed, episode, step), c)) if (seed, episode, step + 1) == (s.seed, s.episode, s.step) => Ok(c),
            _ => Err(format!("we did not answer step {} of episode {} (seed {})", s.step - 1, s.episode, s.seed)),
        }
    }

    /// We answered the step of `status` with `cmd`.
    pub fn answered(&mut self, status: Option<&MavStatus>, cmd: &MavCommand) {
        if let Some(s) = status {
            self.last = Some(((s.seed, s.episode, s.step), [cmd.yaw, cmd.pitch, cmd.roll]));
        }
    }
}

/// The settings fields a controller computes with (the others are the sim's business): the Gray
/// code of the inputs, the sonar levels and how signals are heard.
const CONTROLLER_FIELDS: [&str; 3] = ["gray_code", "sonar", "signals"];

/// The first field, as a path (`sonar.levels`), in which the sim's settings (`/sim/settings`, JSON)
/// differ from ours where a controller depends on them; `None` when they agree.
pub fn settings_difference(sim_json: &str, ours: &ScenarioSettings) -> Result<Option<String>, String> {
    let sim: serde_json::Value = serde_json::from_str(sim_json).map_err(|e| format!("/sim/settings: not JSON: {e}"))?;
    let ours = serde_json::to_value(ours).map_err(|e| e.to_string())?;
    fn first(a: Option<&serde_json::Value>, b: Option<&serde_json::Value>, path: String) -> Option<String> {
        match (a, b) {
            (Some(serde_json::Value::Object(x)), Some(serde_json::Value::Object(y))) => {
                let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
                keys.into_iter().find_map(|k| first(x.get(k), y.get(k), format!("{path}.{k}")))
            }
            (a, b) if a == b => None,
            _ => Some(path),
        }
    }
    Ok(CONTROLLER_FIELDS.iter().find_map(|f| first(sim.get(*f), ours.get(*f), f.to_string())))
}

/// The team size in the sim's settings (`/sim/settings`, JSON).
pub fn team_size_of(sim_json: &str) -> Option<usize> {
    let v: serde_json::Value = serde_json::from_str(sim_json).ok()?;
    v.get("team_size")?.as_u64().and_then(|n| usize::try_from(n).ok()).filter(|&n| (1..=mavteam_core::scenario::MAX_TEAM_SIZE).contains(&n))
}

/// MAV id from `mav_id` or, when it is -1, from a namespace `/mav_N`.
pub fn mav_id(param: i64, namespace: &str) -> Result<usize> {
    if param >= 0 {
        return Ok(param as usize);
    }
    namespace
        .trim_start_matches('/')
        .strip_prefix("mav_")
        .and_then(|n| n.parse().ok())
        .with_context(|| format!("parameter mav_id is -1 and the namespace {namespace:?} is not /mav_N: set one of them"))
}

/// One of a controller's own inputs of a step, as it came (or what was wrong with it): from its
/// per-MAV topics, or from its container's `/sim/team_state` ([`TeamPort`]).
pub enum Own {
    /// Boxed: an odometry message is ten times the size of the others.
    Odom(std::result::Result<Box<Odometry>, String>),
    Status(std::result::Result<MavStatus, String>),
    Sonar(usize, std::result::Result<Range, String>),
}

/// A container member's link to the container's team topics ([`run_container`]): its own inputs
/// come from the container's `/sim/team_state`, and its commands go out in the container's
/// `/sim/team_cmd`, not on its `odom`, `status`, `sonar_k` and `cmd` topics.
pub struct TeamPort {
    pub inputs: smol::channel::Receiver<Own>,
    pub commands: smol::channel::Sender<(usize, MavCommand)>,
}

/// Subscribe our own per-MAV inputs (`odom`, `status`, `sonar_0..8`), each message forwarded as
/// [`Own`].
fn own_topics(node: &mut RosNode, executor: &smol::Executor<'static>) -> Result<smol::channel::Receiver<Own>> {
    let (tx, rx) = smol::channel::unbounded::<Own>();
    forward_to(executor, node.subscribe::<Odometry>("odom", qos_state())?, &tx, |m| Own::Odom(m.map(Box::new)));
    forward_to(executor, node.subscribe::<MavStatus>("status", qos_state())?, &tx, Own::Status);
    for k in 0..mavteam_core::sonar::SONAR_COUNT {
        forward_to(executor, node.subscribe::<Range>(&format!("sonar_{k}"), qos_state())?, &tx, move |r| Own::Sonar(k, r));
    }
    Ok(rx)
}

pub async fn run(mut node: RosNode, executor: Arc<smol::Executor<'static>>, slots: GenomeSlots, team: Option<TeamPort>) -> Result<()> {
    // Read again after every `ros2 param set` (below); the start-up-only ones never change.
    let mut now: ControllerParameters = node.parameters()?;
    let id = mav_id(now.mav_id, &node.namespace)?;
    let frame = convert::body_frame(id);
    let settings = crate::sim::load_settings(&now.settings_file)?;
    let dirs = GenomeDirs::new(&now.genome_dirs, &now.genome_file).map_err(|e| anyhow::anyhow!("parameter {e}"))?;
    dirs.check(&now.genome_file).map_err(|e| anyhow::anyhow!("parameter genome_file: {e}"))?;
    *slots.dirs.lock().map_err(|_| anyhow::anyhow!("internal lock poisoned"))? = Some(dirs);
    let pending = slots.pending;
    let mut genome = load_genome(&now.genome_file).map_err(|e| anyhow::anyhow!("parameter genome_file: {e}"))?;
    node.spawn_background(&executor)?;
    // In a container on its team topics, the command goes out in the container's /sim/team_cmd; the
    // `cmd` publisher still shows the sim (and `ros2 topic info`) who flies this MAV.
    let cmd_pub = node.publisher::<MavCommand>("cmd", qos_state())?;
    let genome_pub = node.publisher::<GenomeInfo>("genome", qos_latched(1))?;
    let (own, team_commands) = match team {
        Some(port) => (port.inputs, Some(port.commands)),
        None => (own_topics(&mut node, &executor)?, None),
    };
    let target_sub = node.subscribe::<PointStamped>("/target/position", qos_state())?;
    let settings_sub = node.subscribe::<mavteam_msgs::std_msgs::String>("/sim/settings", qos_latched(1))?;
    let (clock, logger) = (node.clock.clone(), node.logger.clone());
    let publish_genome = |g: &LoadedGenome| {
        if let Err(e) = genome_pub.publish(genome_info(g, clock.now())) {
            logger.warn(&format!("publishing genome info failed: {e}"));
        }
    };
    publish_genome(&genome);
    node.logger.info(&format!("flying {} ({}) as mav_{id}", genome.path, &genome.sha256[..12]));

    let mut own = Box::pin(own);
    let mut targets = Box::pin(target_sub.stream());
    let mut sim_settings = Box::pin(settings_sub.stream_with_writer());
    // The teammates' signals and statuses, subscribed when a signalling genome first flies.
    let (mate_tx, mate_rx) = smol::channel::unbounded::<MateMessage>();
    let mut mates = Box::pin(mate_rx);
    let mut signal_pub: Option<ros::Writer<Signal>> = None;
    // The sim's team size, from its /sim/settings.
    let mut sim_team: Option<usize> = None;
    let mut memory = Memory::default();
    // Set while the sim's settings differ from ours where they matter: we do not fly then.
    let mut mismatch: Option<String> = None;
    let mut inbox = Inbox::default();
    let mut last: Option<(MavCommand, Odometry, PointStamped)> = None;
    let mut warned_no_target = false;
    let mut refused_fixes = 0u64;
    let mut repeats = crate::ros::Repeats::new(Duration::from_secs(5));
    loop {
        if let Some(g) = swap_between_steps(&pending, &genome, inbox.waiting_stamp().is_some()) {
            node.logger.info(&format!("genome_file now {} ({})", g.path, &g.sha256[..12]));
            genome = g;
            publish_genome(&genome);
        }
        // A `ros2 param set` takes effect at the next message.
        if node.take_parameter_change() {
            now = node.parameters()?;
        }
        let wait_for_target = now.wait_for_target;
        let architecture = genome.file.architecture();
        let needs_sonar = architecture.uses_sonar();
        inbox.needs_status = architecture.uses_context() || architecture.uses_signals();
        // The team is the sim's (its /sim/settings): a signalling genome listens once it is known.
        if let (true, None, Some(team)) = (architecture.uses_signals(), &signal_pub, sim_team) {
            signal_pub = Some(listen_to_teammates(&mut node, &executor, id, team, &mate_tx)?);
        }
        match (architecture.uses_signals(), sim_team, inbox.teammates.as_ref().map(|t| t.team_size())) {
            (true, Some(team), had) if had != Some(team) => inbox.teammates = Some(crate::teammates::Teammates::new(id, team)),
            (false, _, Some(_)) => inbox.teammates = None,
            _ => {}
        }
        let timeout = Duration::from_millis(now.target_timeout_ms);
        let wake = inbox.deadline().unwrap_or_else(|| Instant::now() + Duration::from_secs(3600));
        let mut ready: Option<Ready> = None;
        futures::select! {
            m = own.next().fuse() => match m {
                Some(Own::Odom(Ok(odom))) => {
                    let pose = odom.pose.pose;
                    let q = pose.orientation;
                    if ![pose.position.x, pose.position.y, pose.position.z, q.x, q.y, q.z, q.w].iter().all(|v| v.is_finite()) {
                        node.logger.warn(&format!("{}: non-finite pose dropped", node.topic_name("odom")));
                    } else {
                        if inbox.target().is_none() && !warned_no_target {
                            // Usual at start-up (the tracker answers the sim's first state a moment
                            // after the sim sent it): news, not a fault. A tracker that never comes
                            // shows as the sim's lockstep timeouts.
                            node.logger.info("odometry arrived before any target broadcast; waiting for one");
                            warned_no_target = true;
                        }
                        ready = inbox.on_odom(*odom, Instant::now(), timeout, wait_for_target, needs_sonar);
                    }
                }
                Some(Own::Sonar(k, Ok(r))) => ready = inbox.on_sonar(k, r, wait_for_target, needs_sonar),
                Some(Own::Status(Ok(s))) => {
                    if inbox.needs_status {
                        ready = inbox.on_status(s, wait_for_target, needs_sonar);
                    }
                }
                Some(Own::Odom(Err(e))) => node.logger.malformed(&node.topic_name("odom"), e),
                Some(Own::Sonar(k, Err(e))) => node.logger.malformed(&node.topic_name(&format!("sonar_{k}")), e),
                Some(Own::Status(Err(e))) => node.logger.malformed(&node.topic_name("status"), e),
                None => break,
            },
            m = targets.next().fuse() => match m {
                Some(Ok(t)) => {
                    let p = t.point;
                    if settings.fix_is_plausible([p.x, p.y, p.z]) {
                        ready = inbox.on_target(t, wait_for_target, needs_sonar);
                    } else {
                        refused_fixes += 1;
                        if repeats.admit("fix outside", Instant::now()).is_some() {
                            node.logger.warn(&format!(
                                "/target/position: a fix outside the arena dropped ({refused_fixes} so far; a faulty or forged tracker: steps wait for a valid fix, then fly stale)"
                            ));
                        }
                    }
                }
                Some(Err(e)) => node.logger.malformed("/target/position", e),
                None => break,
            },
            m = mates.next().fuse() => match m {
                Some(MateMessage::Signal(j, Ok(s))) => match convert::announcement_of(&s, sim_team.unwrap_or(0)) {
                    Ok(a) if a.mav == j => ready = inbox.on_signal(&s, a, wait_for_target, needs_sonar),
                    Ok(a) => node.logger.warn(&format!("/mav_{j}/signal: message of mav_id {} dropped (not mav_{j}'s)", a.mav)),
                    Err(e) => node.logger.warn(&format!("/mav_{j}/signal: message dropped: {e}")),
                },
                Some(MateMessage::Status(_, Ok(s))) => ready = inbox.on_teammate_status(&s, wait_for_target, needs_sonar),
                Some(MateMessage::Signal(j, Err(e))) => node.logger.malformed(&format!("/mav_{j}/signal"), e),
                Some(MateMessage::Status(j, Err(e))) => node.logger.malformed(&format!("/mav_{j}/status"), e),
                None => break,
            },
            m = sim_settings.next().fuse() => match m {
                Some(Ok((s, writer))) => match settings_difference(&s.data, &settings).inspect(|_| {
                    sim_team = team_size_of(&s.data);
                    inbox.on_settings(writer);
                }) {
                    Ok(d) if d != mismatch => {
                        match &d {
                            Some(field) => node.logger.log(
                                crate::ros::Level::Error,
                                &format!("settings differ from the sim's in {field} (our settings_file: {:?}); not flying until they agree", now.settings_file),
                            ),
                            None => node.logger.info("settings agree with the sim's"),
                        }
                        mismatch = d;
                    }
                    Ok(_) => {}
                    Err(e) => node.logger.warn(&format!("{e}; ignored")),
                },
                Some(Err(e)) => node.logger.malformed("/sim/settings", e),
                None => break,
            },
            _ = FutureExt::fuse(smol::Timer::at(wake)) => {
                let missing = inbox.waiting_stamp().and_then(|stamp| inbox.missing(stamp, wait_for_target, needs_sonar));
                ready = inbox.on_deadline(Instant::now());
                if let Some(r) = &ready {
                    node.logger.warn(&format!("inputs for step {:?} incomplete within the timeout ({missing:?}); answering with the latest (stale)", r.odom.header.stamp));
                }
            }
        }
        for event in inbox.take_events() {
            match event {
                InboxEvent::TrackerSilent => {
                    node.logger.warn("no target broadcast for this step within target_timeout_ms: flying on the last fix (commands flagged inputs_stale) until the tracker is back")
                }
                InboxEvent::TrackerBack => node.logger.info("target broadcasts are back"),
                InboxEvent::NewRun { from, to } => node.logger.warn(&format!(
                    "a new run: the sim's settings came again and step {to:?} is not newer than {from:?}; the old run's target and sonar readings are dropped"
                )),
                InboxEvent::NotThisRun { stamp, newest } => {
                    if let Some(more) = repeats.admit("old state", Instant::now()) {
                        node.logger.warn(&format!(
                            "a state stamped {stamp:?}, older than the newest {newest:?}, without new /sim/settings: not a new run (forged or stray); dropped ({more} more such since the last line)"
                        ));
                    }
                }
            }
        }
        let Some(ready) = ready else { continue };
        if mismatch.is_some() {
            continue;
        }
        if architecture.uses_signals() && inbox.teammates.is_none() {
            node.logger.warn("a signalling genome needs the sim's team (/sim/settings), which has not come: step not answered");
            continue;
        }
        // A re-sent step (the same odometry and fix) gets the same answer (its signal went out
        // with the first). The stamp alone is not the step: a sim restarted during step 0 stamps
        // its own step 0 as the last run's was, and that answer would fly the old run's inputs.
        let cmd = match &last {
            Some((c, odom, fix)) if *odom == ready.odom && *fix == ready.target => c.clone(),
            _ => {
                let context = if inbox.needs_status {
                    memory.context(ready.status.as_ref()).unwrap_or_else(|why| {
                        node.logger.warn(&format!(
                            "context units for step {:?} unknown ({why}): they start from 0, so this episode is not the offline one",
                            ready.odom.header.stamp
                        ));
                        [0.0; CONTEXT_INPUTS]
                    })
                } else {
                    [0.0; CONTEXT_INPUTS]
                };
                let (cmd, said) = command_for(&genome.file, &settings, &ready, context, id, &frame);
                memory.answered(ready.status.as_ref(), &cmd);
                if let (Some(said), Some(publisher)) = (said, &signal_pub) {
                    if let Err(e) = publisher.publish(said) {
                        node.logger.warn(&format!("publishing the signal failed: {e}"));
                    }
                }
                cmd
            }
        };
        let sent = match &team_commands {
            Some(tx) => tx.try_send((id, cmd.clone())).map_err(|e| e.to_string()),
            None => cmd_pub.publish(cmd.clone()).map_err(|e| e.to_string()),
        };
        if let Err(e) = sent {
            node.logger.warn(&format!("publishing the command failed: {e}"));
        }
        last = Some((cmd, ready.odom, ready.target));
    }
    Ok(())
}

/// A teammate's message, by MAV index.
enum MateMessage {
    Signal(usize, std::result::Result<Signal, String>),
    Status(usize, std::result::Result<MavStatus, String>),
}

/// Subscribe every teammate's `/mav_j/signal` and `/mav_j/status` (forwarded to `tx`) and open our
/// own `signal` topic: what a signalling genome needs.
fn listen_to_teammates(
    node: &mut RosNode,
    executor: &smol::Executor<'static>,
    id: usize,
    team_size: usize,
    tx: &smol::channel::Sender<MateMessage>,
) -> Result<ros::Writer<Signal>> {
    for j in (0..team_size).filter(|&j| j != id) {
        let sub = node.subscribe::<Signal>(&format!("/mav_{j}/signal"), qos_latched(SIGNAL_DEPTH))?;
        forward_to(executor, sub, tx, move |m| MateMessage::Signal(j, m));
        let sub = node.subscribe::<MavStatus>(&format!("/mav_{j}/status"), qos_state())?;
        forward_to(executor, sub, tx, move |m| MateMessage::Status(j, m));
    }
    node.publisher::<Signal>("signal", qos_latched(SIGNAL_DEPTH))
}

/// Every message of `sub` (or what was wrong with it) to `tx`, as `wrap` makes it.
fn forward_to<M: mavteam_msgs::RosMessage, T: Send + 'static>(
    executor: &smol::Executor<'static>,
    sub: ros::Reader<M>,
    tx: &smol::channel::Sender<T>,
    wrap: impl Fn(std::result::Result<M, String>) -> T + Clone + Send + 'static,
) {
    let (good, bad, on_error) = (tx.clone(), tx.clone(), wrap.clone());
    ros::spawn_forward(
        executor,
        sub,
        move |m| good.try_send(wrap(Ok(m))).is_ok(),
        move |e| {
            let _ = bad.try_send(on_error(Err(e)));
        },
    );
}

/// A genome the validator loaded, for the set action that follows (the file is read once, and what
/// was checked is what flies).
pub type Validated = Arc<Mutex<Option<LoadedGenome>>>;

/// The node's [`GenomeDirs`], set by [`run`] once the node's parameters are read: the start-up
/// `genome_file` is the operator's (declared before `genome_dirs` is known); every later set is
/// confined.
pub type Dirs = Arc<Mutex<Option<GenomeDirs>>>;

fn dirs_now(dirs: &Dirs) -> Result<Option<GenomeDirs>, String> {
    dirs.lock().map(|d| d.clone()).map_err(|_| "internal lock poisoned".to_string())
}

/// The parameter validator: `genome_file` must lie in `genome_dirs` and load (within
/// [`GENOME_READ_LIMIT`]); the reason names the file, the field and the kind of error, never the
/// file's content.
pub fn validator(validated: Validated, dirs: Dirs) -> crate::ros::ParamCallback {
    Box::new(move |name, value| match (name, value) {
        ("genome_file", ParamValue::String(path)) => {
            let g = load_genome_within(path, GENOME_READ_LIMIT, dirs_now(&dirs)?.as_ref())?;
            *validated.lock().map_err(|_| "internal lock poisoned".to_string())? = Some(g);
            Ok(())
        }
        _ => Ok(()),
    })
}

/// The genome that replaces `current` now, if any: a pending one is taken up only between two steps
/// (never while a step waits for its inputs, `mid_step`), and one equal to `current` (same file,
/// same bytes: declaring the parameter at start-up also passes through the set action) is not news.
pub fn swap_between_steps(pending: &Mutex<Option<LoadedGenome>>, current: &LoadedGenome, mid_step: bool) -> Option<LoadedGenome> {
    if mid_step {
        return None;
    }
    pending.lock().ok().and_then(|mut p| p.take()).filter(|g| g.sha256 != current.sha256 || g.path != current.path)
}

/// The set action: the validated genome goes to the pending slot, taken up between two steps.
pub fn on_set(validated: Validated, pending: Arc<Mutex<Option<LoadedGenome>>>, dirs: Dirs) -> crate::ros::ParamCallback {
    Box::new(move |name, value| {
        if let ("genome_file", ParamValue::String(path)) = (name, value) {
            let checked = validated.lock().map_err(|_| "internal lock poisoned".to_string())?.take().filter(|g| &g.path == path);
            let g = match checked {
                Some(g) => g,
                None => load_genome_within(path, GENOME_READ_LIMIT, dirs_now(&dirs)?.as_ref())?,
            };
            *pending.lock().map_err(|_| "internal lock poisoned".to_string())? = Some(g);
        }
        Ok(())
    })
}

/// `controller_container`: many MAV controllers in one process (as rclcpp composes nodes in a
/// container), on one DDS participant and one executor.
/// A controller node's parameter callbacks (validator, set action) and the slot where a swapped
/// genome waits for [`run`]: one set per node, process or container member alike.
pub fn genome_callbacks() -> (Option<crate::ros::ParamCallback>, Option<crate::ros::ParamCallback>, GenomeSlots) {
    let slots = GenomeSlots { pending: Arc::new(Mutex::new(None)), dirs: Arc::new(Mutex::new(None)) };
    let validated: Validated = Arc::new(Mutex::new(None));
    (Some(validator(validated.clone(), slots.dirs.clone())), Some(on_set(validated, slots.pending.clone(), slots.dirs.clone())), slots)
}

/// What a controller's parameter callbacks share with [`run`]: the genome a swap left for the next
/// step, and the directories swaps are confined to.
#[derive(Clone)]
pub struct GenomeSlots {
    pub pending: Arc<Mutex<Option<LoadedGenome>>>,
    pub dirs: Dirs,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_swapped_genome_waits_for_the_end_of_the_step_and_the_same_one_is_not_news() {
        let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/../params/genomes/default.genome.json");
        let other = concat!(env!("CARGO_MANIFEST_DIR"), "/../params/genomes/paper.genome.json");
        let current = load_genome(shipped).unwrap();
        let pending = Mutex::new(Some(load_genome(other).unwrap()));
        assert!(swap_between_steps(&pending, &current, true).is_none(), "not while a step waits");
        let taken = swap_between_steps(&pending, &current, false).expect("between steps");
        assert_eq!(taken.path, other);
        assert!(swap_between_steps(&pending, &current, false).is_none(), "taken once");
        *pending.lock().unwrap() = Some(current.clone());
        assert!(swap_between_steps(&pending, &current, false).is_none(), "the genome already flying");
        assert!(pending.lock().unwrap().is_none(), "and it is cleared");
    }

    #[test]
    fn context_units_follow_our_answers_within_an_episode() {
        let status = |seed: u64, episode: u32, step: u32| MavStatus { seed, episode, step, ..Default::default() };
        let cmd = |yaw: f64| MavCommand { yaw, pitch: -yaw, roll: 0.5, ..Default::default() };
        let mut m = Memory::default();
        assert_eq!(m.context(Some(&status(1, 0, 0))), Ok([0.0; 3]), "a test starts from 0");
        m.answered(Some(&status(1, 0, 0)), &cmd(0.25));
        assert_eq!(m.context(Some(&status(1, 0, 1))), Ok([0.25, -0.25, 0.5]));
        m.answered(Some(&status(1, 0, 1)), &cmd(0.75));
        assert_eq!(m.context(Some(&status(1, 0, 2))), Ok([0.75, -0.75, 0.5]));
        assert!(m.context(Some(&status(1, 0, 5))).unwrap_err().contains("step 4"), "a step we did not answer");
        assert!(m.context(Some(&status(2, 1, 3))).is_err(), "another episode");
        assert_eq!(m.context(Some(&status(2, 1, 0))), Ok([0.0; 3]), "the next episode starts from 0");
        assert!(m.context(None).is_err());
    }

    #[test]
    fn the_settings_a_controller_uses_must_agree_with_the_sims() {
        let ours = ScenarioSettings::default();
        let same = serde_json::to_string(&ScenarioSettings { team_size: 7, ..ours.clone() }).unwrap();
        assert_eq!(settings_difference(&same, &ours).unwrap(), None, "team size and the world are the sim's business");
        let gray = ScenarioSettings { gray_code: mavteam_core::sensors::GrayCode::Gray16, ..ours.clone() };
        assert_eq!(settings_difference(&serde_json::to_string(&gray).unwrap(), &ours).unwrap().as_deref(), Some("gray_code"));
        let mut sonar = ours.clone();
        sonar.sonar.levels += 1;
        assert_eq!(settings_difference(&serde_json::to_string(&sonar).unwrap(), &ours).unwrap().as_deref(), Some("sonar"));
        let mut both = sonar.clone();
        let theirs = serde_json::to_string(&both).unwrap();
        both.sonar.levels += 1;
        assert_eq!(settings_difference(&theirs, &both).unwrap().as_deref(), Some("sonar.levels"));
        assert!(settings_difference("{", &ours).unwrap_err().contains("/sim/settings"));
        assert_eq!(team_size_of(&same), Some(7), "a signalling controller hears the sim's team");
        assert_eq!(team_size_of(r#"{"team_size": 0}"#), None);
        assert_eq!(team_size_of("{"), None);
    }

    #[test]
    fn mav_id_from_namespace() {
        assert_eq!(mav_id(-1, "/mav_3").unwrap(), 3);
        assert_eq!(mav_id(2, "/whatever").unwrap(), 2);
        assert!(mav_id(-1, "/team").unwrap_err().to_string().contains("/team"));
    }

    /// A read that does not answer within the limit is a refusal naming the file, at the limit, not
    /// a stalled parameter service; one that answers in time is used.
    #[test]
    fn a_read_that_hangs_is_refused_at_the_limit() {
        let started = Instant::now();
        let hung = within(Duration::from_millis(100), "slow.genome.json", || {
            std::thread::sleep(Duration::from_secs(5));
            Ok(())
        });
        assert!(started.elapsed() < Duration::from_secs(4), "waited for the hung read");
        let e = hung.unwrap_err();
        assert!(e.contains("slow.genome.json") && e.contains("no answer within 100 ms"), "{e}");
        let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/../params/genomes/default.genome.json");
        assert_eq!(load_genome_within(shipped, GENOME_READ_LIMIT, None).unwrap().sha256, load_genome(shipped).unwrap().sha256);
    }

    #[test]
    fn bad_genome_reason_names_file_and_field() {
        let dir = std::env::temp_dir().join(format!("mavteam-ctl-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("bad.genome.json");
        std::fs::write(&p, r#"{"format":"mavteam-genome","format_version":1,"architecture":"paper3d-8in-4out","genes":[1,2],"provenance":{"tool":"x"}}"#)
            .unwrap();
        let e = load_genome(p.to_str().unwrap()).unwrap_err();
        assert!(e.contains("bad.genome.json") && e.contains("genes: expected 29"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
