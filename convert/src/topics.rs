//! What a run puts on which topic, written once: the sim node publishes these messages over DDS, and
//! the offline export (`mav-evolve episode --mcap`) writes the same ones, built by the same functions,
//! into a recording. docs/topics.md lists the topics; this is their code.

use mavteam_core::episode::World;
use mavteam_core::{Command, ScenarioSettings};
use mavteam_msgs::builtin_interfaces::Time;
use mavteam_msgs::geometry_msgs::PointStamped;
use mavteam_msgs::mav_team_msgs::{EpisodeResult, MavCommand, MavState, MavStatus, Signal, TargetState, TeamState};
use mavteam_msgs::nav_msgs::Odometry;
use mavteam_msgs::rosgraph_msgs::Clock;
use mavteam_msgs::sensor_msgs::{BatteryState, Range};
use mavteam_msgs::tf2_msgs::TFMessage;
use mavteam_msgs::visualization_msgs::MarkerArray;
use mavteam_msgs::RosMessage;

use crate::wire::{cdr, Qos, TopicName};

/// One message of a run, with what names its topic (MAV index, sonar index).
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    Clock(Clock),
    /// `/sim/settings`: the scenario settings as JSON (latched).
    Settings(mavteam_msgs::std_msgs::String),
    /// `/tf_static`: the sonar frames (latched).
    TfStatic(TFMessage),
    /// `/sim/obstacles`: the buildings (latched).
    Obstacles(MarkerArray),
    /// `/sim/target`: the target's truth.
    Target(PointStamped),
    TargetState(TargetState),
    Tf(TFMessage),
    Range {
        mav: usize,
        k: usize,
        msg: Range,
    },
    /// Boxed: an odometry message is four times the size of any other.
    Odom {
        mav: usize,
        msg: Box<Odometry>,
    },
    Battery {
        mav: usize,
        msg: BatteryState,
    },
    Status {
        mav: usize,
        msg: MavStatus,
    },
    Markers(MarkerArray),
    /// `/sim/episode` (latched, depth 100).
    Episode(EpisodeResult),
    /// `/mav_N/cmd`: a controller's answer.
    Command {
        mav: usize,
        msg: MavCommand,
    },
    /// `/target/position`: the tracker's satellite fix.
    Fix(PointStamped),
    /// `/mav_N/signal`: what a signalling controller says to its teammates.
    Signal {
        mav: usize,
        msg: Signal,
    },
}

/// A topic of a run: its name, ROS type and the QoS its writer offers.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    pub name: String,
    pub ros_type: String,
    pub qos: Qos,
}

impl TopicInfo {
    fn of<M: RosMessage>(name: String, qos: Qos) -> Self {
        TopicInfo { name, ros_type: M::ros_type(), qos }
    }
}

impl Message {
    /// The topic's name ([`Message::topic`] has its type and QoS too).
    pub fn name(&self) -> TopicName {
        use Message::*;
        use TopicName::Fixed;
        match self {
            Clock(_) => Fixed("/clock"),
            Settings(_) => Fixed("/sim/settings"),
            TfStatic(_) => Fixed("/tf_static"),
            Obstacles(_) => Fixed("/sim/obstacles"),
            Target(_) => Fixed("/sim/target"),
            TargetState(_) => Fixed("/sim/target_state"),
            Tf(_) => Fixed("/tf"),
            Range { mav, k, .. } => TopicName::Sonar { mav: *mav, k: *k },
            Odom { mav, .. } => TopicName::Mav { mav: *mav, leaf: "odom" },
            Battery { mav, .. } => TopicName::Mav { mav: *mav, leaf: "battery" },
            Status { mav, .. } => TopicName::Mav { mav: *mav, leaf: "status" },
            Markers(_) => Fixed("/sim/markers"),
            Episode(_) => Fixed("/sim/episode"),
            Command { mav, .. } => TopicName::Mav { mav: *mav, leaf: "cmd" },
            Fix(_) => Fixed("/target/position"),
            Signal { mav, .. } => TopicName::Mav { mav: *mav, leaf: "signal" },
        }
    }

    /// The topic, its type and QoS.
    pub fn topic(&self) -> TopicInfo {
        use Message::*;
        let name = self.name().to_string();
        let state = Qos::state();
        match self {
            Clock(_) => TopicInfo::of::<mavteam_msgs::rosgraph_msgs::Clock>(name, state),
            Settings(_) => TopicInfo::of::<mavteam_msgs::std_msgs::String>(name, Qos::latched(1)),
            TfStatic(_) => TopicInfo::of::<TFMessage>(name, Qos::latched(1)),
            Obstacles(_) => TopicInfo::of::<MarkerArray>(name, Qos::latched(1)),
            Target(_) | Fix(_) => TopicInfo::of::<PointStamped>(name, state),
            TargetState(_) => TopicInfo::of::<mavteam_msgs::mav_team_msgs::TargetState>(name, state),
            Tf(_) => TopicInfo::of::<TFMessage>(name, state),
            Range { .. } => TopicInfo::of::<mavteam_msgs::sensor_msgs::Range>(name, state),
            Odom { .. } => TopicInfo::of::<Odometry>(name, state),
            Battery { .. } => TopicInfo::of::<BatteryState>(name, state),
            Status { .. } => TopicInfo::of::<MavStatus>(name, state),
            Markers(_) => TopicInfo::of::<MarkerArray>(name, state),
            Episode(_) => TopicInfo::of::<EpisodeResult>(name, Qos::latched(100)),
            Command { .. } => TopicInfo::of::<MavCommand>(name, state),
            // Transient local: a teammate whose reader matches late still hears the last steps.
            Signal { .. } => TopicInfo::of::<mavteam_msgs::mav_team_msgs::Signal>(name, Qos::latched(SIGNAL_DEPTH)),
        }
    }

    /// The CDR payload (little endian, with its encapsulation header), as the sim's writer sends it.
    pub fn cdr(&self) -> Result<Vec<u8>, cdr_encoding::Error> {
        use Message::*;
        match self {
            Clock(m) => cdr(m),
            Settings(m) => cdr(m),
            TfStatic(m) | Tf(m) => cdr(m),
            Obstacles(m) | Markers(m) => cdr(m),
            Target(m) | Fix(m) => cdr(m),
            TargetState(m) => cdr(m),
            Range { msg, .. } => cdr(msg),
            Odom { msg, .. } => cdr(msg.as_ref()),
            Battery { msg, .. } => cdr(msg),
            Status { msg, .. } => cdr(msg),
            Episode(m) => cdr(m),
            Command { msg, .. } => cdr(msg),
            Signal { msg, .. } => cdr(msg),
        }
    }
}

/// History of `/mav_N/signal` (transient local): the steps a teammate whose reader matched late
/// can still hear.
pub const SIGNAL_DEPTH: u32 = 8;

/// The team topics (docs/topics.md, "Team topics"): many MAVs' state in one message per step
/// (`mav_team_msgs/TeamState`, the sim's) and many MAVs' commands in one
/// (`mav_team_msgs/TeamCommand`, a controller container's), with [`Qos::team`]. They carry what
/// the per-MAV topics carry, for a process hosting many controllers; a run's recording has the
/// per-MAV topics, not these.
pub const TEAM_STATE_TOPIC: &str = "/sim/team_state";
pub const TEAM_COMMAND_TOPIC: &str = "/sim/team_cmd";

/// Every topic a run of `team_size` MAVs has (with or without sonar ranges), in the order the sim
/// creates them: what `mavteam run --record` asks the recorder for.
pub fn run_topics(team_size: usize, sonar: bool) -> Vec<TopicInfo> {
    let mut out = vec![
        Message::Settings(Default::default()),
        Message::Obstacles(Default::default()),
        Message::Clock(Default::default()),
        Message::Target(Default::default()),
        Message::TargetState(Default::default()),
        Message::Tf(Default::default()),
        Message::Markers(Default::default()),
        Message::Episode(Default::default()),
        Message::Fix(Default::default()),
    ];
    if sonar {
        out.push(Message::TfStatic(Default::default()));
    }
    for mav in 0..team_size {
        out.push(Message::Odom { mav, msg: Default::default() });
        out.push(Message::Battery { mav, msg: Default::default() });
        out.push(Message::Status { mav, msg: Default::default() });
        out.push(Message::Command { mav, msg: Default::default() });
        out.push(Message::Signal { mav, msg: Default::default() });
        if sonar {
            out.extend((0..mavteam_core::sonar::SONAR_COUNT).map(|k| Message::Range { mav, k, msg: Range::default() }));
        }
    }
    out.iter().map(Message::topic).collect()
}

/// `/sim/settings`: the scenario settings as JSON (the provenance schema), what controllers and the
/// tracker check theirs against.
pub fn settings_message(settings: &ScenarioSettings) -> Result<mavteam_msgs::std_msgs::String, serde_json::Error> {
    Ok(mavteam_msgs::std_msgs::String { data: serde_json::to_string(settings)? })
}

/// The latched messages a run starts with: its settings, the sonar frames (with sonars) and the
/// buildings.
pub fn start_messages(settings: &ScenarioSettings, sonar: bool) -> Result<Vec<Message>, serde_json::Error> {
    let mut out = vec![Message::Settings(settings_message(settings)?)];
    if sonar {
        out.push(Message::TfStatic(crate::messages::sonar_transforms(settings.team_size, Time::default())));
    }
    out.push(Message::Obstacles(crate::messages::obstacles(settings.world.map(), Time::default())));
    Ok(out)
}

/// The run topic called `name` (`/mav_N/...` for any MAV index of a team), with its type and QoS.
pub fn run_topic(name: &str) -> Option<TopicInfo> {
    let mav = name.strip_prefix("/mav_").and_then(|rest| rest.split('/').next()).and_then(|n| n.parse::<usize>().ok());
    let team = match mav {
        Some(i) if i < mavteam_core::scenario::MAX_TEAM_SIZE => i + 1,
        Some(_) => return None,
        None => 0,
    };
    run_topics(team, true).into_iter().find(|t| t.name == name)
}

/// What the state messages of one step are built from.
pub struct StateOf<'a> {
    pub world: &'a World,
    pub episode: u32,
    pub stamp: Time,
    /// Sim time per step, s (the twist's rates).
    pub step_period_s: f64,
    /// The command each MAV flew in the previous step (the odometry's body rates).
    pub last_commands: &'a [Option<Command>],
    /// Publish the nine sonar ranges of each flying MAV.
    pub sonar: bool,
}

impl StateOf<'_> {
    /// MAV `i`: its sonar ranges (when flying) before its odometry, then battery and status; returns
    /// its `/sim/team_state` entry, taken from these very messages (each built once: the ranges are
    /// nine ray casts).
    pub fn mav(&self, i: usize, out: &mut impl FnMut(Message)) -> MavState {
        let w = self.world;
        let ranges = (self.sonar && w.mavs[i].flying()).then(|| crate::messages::ranges(w, i, self.stamp));
        let odom = crate::messages::odometry(w, i, self.stamp, self.step_period_s, self.last_commands[i].as_ref());
        let status = crate::messages::status(w, i, self.episode, self.stamp);
        let entry = crate::messages::mav_state(&odom, &status, ranges.as_ref().map(|r| &r[..]));
        for (k, msg) in ranges.into_iter().flatten().enumerate() {
            out(Message::Range { mav: i, k, msg });
        }
        out(Message::Odom { mav: i, msg: Box::new(odom) });
        out(Message::Battery { mav: i, msg: crate::messages::battery(w, i, self.stamp) });
        out(Message::Status { mav: i, msg: status });
        entry
    }

    /// `/sim/team_state` of these entries ([`Self::mav`]'s).
    pub fn team(&self, mavs: Vec<MavState>) -> TeamState {
        TeamState {
            header: crate::messages::header(self.stamp, crate::messages::MAP_FRAME),
            episode: self.episode,
            seed: self.world.seed,
            step: self.world.steps(),
            mavs,
        }
    }

    /// The target's truth and state (the tracker's input).
    pub fn target(&self, out: &mut impl FnMut(Message)) {
        out(Message::Target(crate::messages::target(self.world, self.stamp)));
        out(Message::TargetState(crate::messages::target_state(self.world, self.episode, self.stamp)));
    }

    /// Everything about the state, in the order a controller needs it: clock, target, /tf, each MAV,
    /// then the markers when `markers` says so; returns the team's `/sim/team_state` (not a
    /// message of a recording: the per-MAV topics carry the same).
    pub fn all(&self, markers: bool, out: &mut impl FnMut(Message)) -> TeamState {
        out(Message::Clock(Clock { clock: self.stamp }));
        self.target(out);
        out(Message::Tf(crate::messages::transforms(self.world, self.stamp)));
        let mavs = (0..self.world.mavs.len()).map(|i| self.mav(i, out)).collect();
        if markers {
            out(Message::Markers(crate::messages::markers(self.world, self.stamp)));
        }
        self.team(mavs)
    }
}

/// Whether a step's state carries the markers: every `every` steps, at the end, and always in real
/// time (where steps are not waited for).
pub fn markers_due(world: &World, every: u32, realtime: bool) -> bool {
    world.steps().is_multiple_of(every.max(1)) || world.ended() || realtime
}

/// How a run is published, beyond its scenario settings: the sim's `rate_hz`, `markers_every` and
/// `publish_sonar` (docs/parameters.md), with the sim's defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunShape {
    /// Sim time per step, ns (the sim's `1e9 / rate_hz`, rounded).
    pub step_period_ns: u64,
    pub markers_every: u32,
    pub sonar: bool,
    /// The controllers publish `/mav_N/signal` (a signalling genome).
    pub signals: bool,
}

impl RunShape {
    /// The sim's defaults for a team flying `genome` in `settings`, as `mavteam run` starts it: sonar
    /// ranges on, unless a network that reads none flies in a world without buildings.
    pub fn of(genome: &mavteam_core::GenomeFile, settings: &ScenarioSettings) -> Self {
        let a = genome.architecture();
        RunShape { sonar: a.uses_sonar() || !settings.world.map().is_empty(), signals: a.uses_signals(), ..Default::default() }
    }
}

/// The sim's default rate, Hz.
pub const DEFAULT_RATE_HZ: f64 = 50.0;
/// The sim's default marker period, steps.
pub const DEFAULT_MARKERS_EVERY: u32 = 10;

/// Sim time per step at `rate_hz`, ns.
pub fn step_period_ns(rate_hz: f64) -> u64 {
    (1e9 / rate_hz).round() as u64
}

impl Default for RunShape {
    fn default() -> Self {
        RunShape { step_period_ns: step_period_ns(DEFAULT_RATE_HZ), markers_every: DEFAULT_MARKERS_EVERY, sonar: true, signals: false }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavteam_core::{run_episode, GenomeFile};

    #[test]
    fn every_run_topic_has_a_schema_and_is_found_by_name() {
        for t in run_topics(3, true) {
            mavteam_msgs::definitions::ros2msg_schema(&t.ros_type).unwrap_or_else(|e| panic!("{}: {e}", t.name));
            assert_eq!(run_topic(&t.name).as_ref(), Some(&t));
        }
        assert_eq!(run_topic("/mav_255/sonar_8").map(|t| t.ros_type), Some("sensor_msgs/msg/Range".to_string()));
        assert_eq!(run_topic("/mav_256/odom"), None);
        assert_eq!(run_topic("/chatter"), None);
    }

    /// Each entry of `/sim/team_state` stands for exactly what the per-MAV topics of the same step
    /// carry where a controller reads them, at every step of an urban episode with sonars, ended MAVs
    /// too; a resend's subset keeps its MAVs' entries; bad entries are refused by name.
    #[test]
    fn team_state_entries_are_the_per_mav_messages() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let genome = GenomeFile::load(&root.join("params/genomes/urban.genome.json")).unwrap();
        let settings: ScenarioSettings = serde_json::from_value(genome.provenance.settings.clone().unwrap()["scenario"].clone()).unwrap();
        let mut settings = settings;
        settings.resolve_world(&root).unwrap();
        let (mut checked, mut ended) = (0, 0);
        let mut observe = |world: &World, _: Option<&[mavteam_core::Command]>| {
            let last = vec![None; world.mavs.len()];
            let state = StateOf {
                world,
                episode: 2,
                stamp: crate::messages::sim_time(world.steps() as u64, 20_000_000),
                step_period_s: 0.02,
                last_commands: &last,
                sonar: true,
            };
            let mut published = Vec::new();
            let team = state.all(false, &mut |m| published.push(m));
            for entry in &team.mavs {
                let i = entry.mav_id as usize;
                let (odom, status, ranges) = crate::messages::per_mav_of(&team, entry).unwrap();
                let mut sent_odom = None;
                let mut sent_ranges = Vec::new();
                for m in &published {
                    match m {
                        Message::Odom { mav, msg } if *mav == i => sent_odom = Some(msg.as_ref().clone()),
                        Message::Status { mav, msg } if *mav == i => assert_eq!(&status, msg),
                        Message::Range { mav, msg, .. } if *mav == i => sent_ranges.push(msg.range.to_bits()),
                        _ => {}
                    }
                }
                let sent = sent_odom.unwrap();
                assert_eq!((&odom.header, &odom.child_frame_id, odom.pose.pose), (&sent.header, &sent.child_frame_id, sent.pose.pose));
                assert_eq!(odom.twist.twist.linear.x.to_bits(), sent.twist.twist.linear.x.to_bits());
                assert_eq!(crate::messages::flying(&odom), crate::messages::flying(&sent));
                assert_eq!(ranges.iter().map(|r| r.range.to_bits()).collect::<Vec<_>>(), sent_ranges);
                assert_eq!(
                    ranges.iter().map(|r| r.header.frame_id.clone()).collect::<Vec<_>>(),
                    (0..ranges.len()).map(|k| crate::messages::sonar_frame(i, k)).collect::<Vec<_>>()
                );
                checked += 1;
                ended += usize::from(!crate::messages::flying(&odom));
            }
        };
        let world = run_episode(&settings, &genome.network(), 5, Some(&mut observe));
        assert!(checked > 100 && ended > 0, "{checked} entries, {ended} of ended MAVs");
        let last = vec![None; world.mavs.len()];
        let state = StateOf { world: &world, episode: 2, stamp: Time::default(), step_period_s: 0.02, last_commands: &last, sonar: false };
        let resend = state.team([2, 0].into_iter().map(|i| state.mav(i, &mut |_| {})).collect());
        assert_eq!(resend.mavs.iter().map(|m| m.mav_id).collect::<Vec<_>>(), [2, 0]);
        let mut bad = resend.mavs[0].clone();
        bad.ranges = vec![1.0; 3];
        assert_eq!(crate::messages::per_mav_of(&resend, &bad).unwrap_err(), "mav_id 2: 3 sonar ranges, expected 0 or 9");
        bad.ranges.clear();
        bad.pose.position.y = f64::NAN;
        assert!(crate::messages::per_mav_of(&resend, &bad).unwrap_err().contains("non-finite"));
    }

    #[test]
    fn team_commands_are_refused_whole_when_malformed() {
        use mavteam_msgs::mav_team_msgs::TeamCommand;
        let cmd = |yaw| MavCommand { yaw, ..Default::default() };
        let ok = crate::messages::commands_of(TeamCommand { mav_ids: vec![3, 1], commands: vec![cmd(0.5), cmd(-0.5)] }, 4).unwrap();
        assert_eq!(ok, vec![(3, cmd(0.5)), (1, cmd(-0.5))]);
        assert_eq!(crate::messages::commands_of(TeamCommand { mav_ids: vec![3], commands: vec![] }, 4).unwrap_err(), "1 mav_ids but 0 commands");
        assert_eq!(
            crate::messages::commands_of(TeamCommand { mav_ids: vec![4], commands: vec![cmd(0.0)] }, 4).unwrap_err(),
            "mav_id 4 is not one of the team's 4 MAVs"
        );
    }
}
