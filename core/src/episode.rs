//! One test ("epoch") of a team: the world state, the scalar step (the evolver's reference path
//! and the sim node) and the episode outcome.
//!
//! A step: every flying MAV whose command says detonate detonates where it is (no move, no energy
//! spent); every other one rotates (yaw, then pitch, then roll about its body axes), flies `speed`
//! GU along its new nose and spends `move_cost` FU; then the end-of-step rules of [`crate::rules`]
//! (exit, crash, collision, energy, end of the test), which the batched path runs too.

use std::fmt;

use glam::{DQuat, DVec3};
use serde::Serialize;

use crate::architecture::{InputLayout, CONTEXT_INPUTS, MAX_INPUTS, PAPER_INPUTS};
use crate::controller::{Command, Network};
use crate::flight::{body_axes, horizontal_angle_deg, pitch_deg, roll_deg};
use crate::kernel::{self, V3};
use crate::rules::{Event, Progress, Team};
use crate::scenario::{Scenario, ScenarioSettings};
use crate::sensors::{GrayCode, Inputs, RawInputs, TableEdges};
use crate::signal::{self, Announcement, Heard, SignalSettings, EXPLICIT_SIGNAL_INPUTS, SELF_ORGANISED_SIGNAL_INPUTS};
use crate::sonar::{self, SonarSettings, SONAR_COUNT};

/// How a MAV's test ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cause {
    Detonated,
    Exited,
    OutOfEnergy,
    Collided,
    /// Flew into a building (beyond the paper's empty arena: section VI.A's no-fly zones).
    Crashed,
    Survived,
}

impl Cause {
    /// Number of causes (the length of per-cause tallies).
    pub const COUNT: usize = 6;
    pub const ALL: [Cause; Cause::COUNT] = [Cause::Detonated, Cause::Exited, Cause::OutOfEnergy, Cause::Collided, Cause::Crashed, Cause::Survived];

    pub fn as_str(self) -> &'static str {
        match self {
            Cause::Detonated => "detonated",
            Cause::Exited => "exited",
            Cause::OutOfEnergy => "out_of_energy",
            Cause::Collided => "collided",
            Cause::Crashed => "crashed",
            Cause::Survived => "survived",
        }
    }

    pub fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for Cause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// State of one MAV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mav {
    /// Centre, world ENU, GU.
    pub position: DVec3,
    /// Body (FLU) to world (ENU).
    pub attitude: DQuat,
    /// Remaining energy, FU.
    pub energy: u32,
    /// `None` while flying.
    pub cause: Option<Cause>,
    /// Steps this MAV took part in (its ending step included).
    pub steps: u32,
}

impl Mav {
    pub fn flying(&self) -> bool {
        self.cause.is_none()
    }
}

/// A detonation that happened.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detonation {
    pub mav: usize,
    pub step: u32,
    pub position: DVec3,
    pub distance_gu: f64,
    pub energy_fu: u32,
}

/// The raw sensor quantities of a MAV at `position`/`attitude` for a target centre: the single
/// function both the offline runner and the DDS controller use.
pub fn raw_inputs(position: DVec3, attitude: DQuat, target: DVec3) -> RawInputs {
    let (forward, left, up) = body_axes(attitude);
    RawInputs {
        psi_deg: horizontal_angle_deg(forward, position, target),
        pitch_deg: pitch_deg(forward),
        roll_deg: roll_deg(left, up),
        delta_h_gu: target.z - position.z,
        distance_gu: position.distance(target),
    }
}

/// Discretised inputs for a MAV pose ([`kernel::sense`], what every path computes).
pub fn inputs(position: DVec3, attitude: DQuat, target: DVec3, code: GrayCode) -> Inputs {
    let (x, _) = kernel::sense(position.into(), &kernel::axes(attitude.into()), target.into(), TableEdges::get(code));
    Inputs::from_vector(&x)
}

/// A network's command from the paper's inputs, the sonar readings (asked for only where the
/// architecture reads them), its context units (the previous step's outputs, [`context_of`]; read
/// only by a Jordan network) and what it heard of its teammates (asked for only by a signalling
/// one): the one function offline and the DDS controller use.
pub fn command_of(
    network: &Network,
    inputs: &Inputs,
    readings: impl FnOnce() -> [f32; SONAR_COUNT],
    sonar: &SonarSettings,
    context: [f64; CONTEXT_INPUTS],
    heard: impl FnOnce() -> Heard,
) -> Command {
    let a = network.architecture();
    if a.is_paper() {
        return network.act(inputs);
    }
    let layout = a.input_layout();
    let levels = if layout.sonar.is_some() { sonar.levels(&readings()) } else { [0.0; SONAR_COUNT] };
    let heard = if a.uses_signals() { heard() } else { Heard::default() };
    let mut x = [0.0; MAX_INPUTS];
    x[..PAPER_INPUTS].copy_from_slice(&inputs.as_array());
    extra_inputs(&layout, &levels, &context, &heard.explicit, &heard.mean, &mut x);
    network.act_on(&x[..layout.count])
}

/// The inputs after the paper's 8, each kind where the architecture's layout puts it: the one
/// arrangement the scalar, batched and DDS paths use (the batched path arranges whole vectors of
/// lanes, `T` = [`crate::lanes::Lanes`]). `x` holds the layout's inputs.
pub fn extra_inputs<T: Copy>(
    layout: &InputLayout,
    levels: &[T; SONAR_COUNT],
    context: &[T; CONTEXT_INPUTS],
    explicit: &[T; EXPLICIT_SIGNAL_INPUTS],
    mean: &[T; SELF_ORGANISED_SIGNAL_INPUTS],
    x: &mut [T],
) {
    for (at, values) in extra_input_parts(layout, levels, context, explicit, mean) {
        x[at..at + values.len()].copy_from_slice(values);
    }
}

/// Where [`extra_inputs`] puts each kind of input the layout has: (first index, values). The
/// batched path compares them in place with the last inputs, without arranging them first.
#[inline(always)]
pub fn extra_input_parts<'a, T>(
    layout: &InputLayout,
    levels: &'a [T; SONAR_COUNT],
    context: &'a [T; CONTEXT_INPUTS],
    explicit: &'a [T; EXPLICIT_SIGNAL_INPUTS],
    mean: &'a [T; SELF_ORGANISED_SIGNAL_INPUTS],
) -> impl Iterator<Item = (usize, &'a [T])> {
    let parts: [(Option<usize>, &'a [T]); 4] = [(layout.sonar, levels), (layout.context, context), (layout.explicit, explicit), (layout.heard, mean)];
    parts.into_iter().filter_map(|(at, values)| Some((at?, values)))
}

/// The context units a command leaves for the next step: its yaw, pitch and roll outputs (0 at the
/// start of a test).
pub fn context_of(c: &Command) -> [f64; CONTEXT_INPUTS] {
    [c.yaw, c.pitch, c.roll]
}

/// What MAV `mav` at `position`, flying at `broadcast`, announces with its command's `signal` output
/// ([`crate::signal`]).
pub fn announcement(mav: usize, position: DVec3, broadcast: DVec3, signal: f64, signals: &SignalSettings) -> Announcement {
    let attacking = signals.attacking(kernel::distance(position.into(), broadcast.into()));
    Announcement { mav, position, attacking, values: [signal] }
}

/// The world of one test.
#[derive(Debug, Clone)]
pub struct World {
    pub settings: ScenarioSettings,
    pub seed: u64,
    pub mavs: Vec<Mav>,
    /// Every detonation, in step and MAV order.
    pub detonations: Vec<Detonation>,
    /// Steps completed, hit, end, closest detonation ([`crate::rules`]).
    pub progress: Progress,
    /// Each MAV's context units: its previous step's outputs ([`context_of`]).
    pub context: Vec<[f64; CONTEXT_INPUTS]>,
    /// What the MAVs flying at the start of the last step announced then, in MAV order (heard at
    /// this step, [`crate::signal`]).
    pub said: Vec<Announcement>,
    /// Scratch of the step: each MAV's position at its start, the motion pass's events.
    before: Vec<DVec3>,
    events: Vec<(usize, Event)>,
}

/// The scalar path's team as the rules see it.
struct Movers<'a> {
    mavs: &'a mut [Mav],
    before: &'a [DVec3],
}

impl Team for Movers<'_> {
    fn segment(&self, m: usize) -> (DVec3, DVec3) {
        (self.before[m], self.mavs[m].position)
    }
    fn end(&mut self, m: usize, cause: Cause, _step: u32) {
        self.mavs[m].cause = Some(cause);
    }
}

impl World {
    pub fn new(settings: &ScenarioSettings, scenario: &Scenario) -> Self {
        let mavs: Vec<Mav> =
            scenario.starts.iter().map(|s| Mav { position: s.position, attitude: s.attitude, energy: settings.energy_fu, cause: None, steps: 0 }).collect();
        World {
            settings: settings.clone(),
            seed: scenario.seed,
            progress: Progress::new(settings, scenario),
            before: mavs.iter().map(|m| m.position).collect(),
            context: vec![[0.0; CONTEXT_INPUTS]; mavs.len()],
            said: Vec::new(),
            mavs,
            detonations: Vec::new(),
            events: Vec::new(),
        }
    }

    /// The world of the test with this seed.
    pub fn from_seed(settings: &ScenarioSettings, seed: u64) -> Self {
        World::new(settings, &settings.scenario(seed))
    }

    /// Has the test ended?
    pub fn ended(&self) -> bool {
        self.progress.ended
    }

    /// Steps completed.
    pub fn steps(&self) -> u32 {
        self.progress.step
    }

    /// The target's true centre now (it moves with an `escaping` or `cooperative` behaviour).
    pub fn target(&self) -> DVec3 {
        self.progress.target.position
    }

    /// The satellite fix the MAVs fly at the current step (the truth unless `fix` says otherwise).
    pub fn broadcast(&self) -> DVec3 {
        self.progress.target.broadcast
    }

    /// Inputs of MAV `i` at the current state: its pose against the broadcast, never the truth.
    pub fn inputs(&self, i: usize) -> Inputs {
        let m = &self.mavs[i];
        inputs(m.position, m.attitude, self.broadcast(), self.settings.gray_code)
    }

    /// The nine sonar readings of MAV `i` at the current state ([`crate::sonar`]): buildings, ground,
    /// walls and the other flying MAVs.
    pub fn sonar_readings(&self, i: usize) -> [f32; SONAR_COUNT] {
        let s = &self.settings;
        let team: Vec<DVec3> = self.mavs.iter().enumerate().filter(|(j, m)| *j == i || m.flying()).map(|(_, m)| m.position).collect();
        let me = self.mavs[..i].iter().filter(|m| m.flying()).count();
        let m = &self.mavs[i];
        sonar::readings(m.position, m.attitude, &s.surroundings(sonar::others(&team, me)), &s.sonar)
    }

    /// What MAV `i` hears at the current state: its teammates' announcements of the last step.
    pub fn heard(&self, i: usize) -> Heard {
        let m = &self.mavs[i];
        signal::heard(i, m.position, m.attitude, &self.said, self.seed, self.progress.step, &self.settings.signals)
    }

    /// Command of MAV `i` from `network` at the current state.
    pub fn command(&self, i: usize, network: &Network) -> Command {
        command_of(network, &self.inputs(i), || self.sonar_readings(i), &self.settings.sonar, self.context[i], || self.heard(i))
    }

    /// Advance one step. `commands[i]` is MAV i's command for this step (ignored for MAVs no longer
    /// flying). Does nothing once the test has ended.
    pub fn step(&mut self, commands: &[Command]) {
        if self.progress.ended {
            return;
        }
        let s = &self.settings;
        let map = s.world.map();
        let step_index = self.progress.step + 1;
        let min_energy = s.move_cost_fu.max(1);
        self.events.clear();
        let broadcast = self.progress.target.broadcast;
        self.said.clear();
        // The motion pass (the kernel's arithmetic, as the batched path's vector pass).
        for (i, mav) in self.mavs.iter_mut().enumerate() {
            if !mav.flying() {
                continue;
            }
            mav.steps = step_index;
            let command = commands.get(i).copied().unwrap_or_default();
            self.context[i] = context_of(&command);
            self.said.push(announcement(i, mav.position, broadcast, command.signal, &s.signals));
            if command.detonate {
                let distance_gu = kernel::distance(mav.position.into(), self.progress.target.position.into());
                let d = Detonation { mav: i, step: step_index, position: mav.position, distance_gu, energy_fu: mav.energy };
                self.detonations.push(d);
                self.events.push((i, Event::Detonated(d)));
                continue;
            }
            let before = mav.position;
            let outputs = kernel::Outputs { yaw: command.yaw, pitch: command.pitch, roll: command.roll, detonate: false, signal: 0.0 };
            let (about_x, about_y, about_z) = kernel::flu_rotation(&outputs, s.max_turn_deg);
            let attitude = kernel::rotate_body(mav.attitude.into(), about_x, about_y, about_z);
            let forward = kernel::axes(attitude).forward;
            mav.attitude = attitude.into();
            mav.position = V3::from(before).add(forward.scale(s.speed_gu_per_step)).into();
            mav.energy = mav.energy.saturating_sub(s.move_cost_fu);
            self.before[i] = before;
            let event = if !s.inside_arena(mav.position) {
                Event::Exited
            } else if map.segment_hits(before.to_array(), mav.position.to_array()) {
                Event::Crashed
            } else if mav.energy < min_energy {
                Event::Exhausted
            } else {
                continue;
            };
            self.events.push((i, event));
        }
        let mut team = Movers { mavs: &mut self.mavs, before: &self.before };
        self.progress.resolve(s, &self.events, &mut team);
    }

    /// The closest detonation to the target, if any (the earlier one on ties).
    pub fn closest_detonation(&self) -> Option<&Detonation> {
        self.progress.closest.as_ref()
    }

    /// The result so far (final once ended).
    pub fn outcome(&self) -> EpisodeOutcome {
        let closest = self.closest_detonation();
        EpisodeOutcome {
            seed: self.seed,
            success: self.progress.success,
            steps: self.progress.step,
            closest_detonation_gu: closest.map(|d| d.distance_gu),
            energy_retained: closest.map(|d| d.energy_fu),
            hits: self.progress.target.hits,
            target: self.target().to_array(),
            mavs: self
                .mavs
                .iter()
                .enumerate()
                .map(|(id, m)| MavOutcome { id, cause: m.cause, steps: m.steps, energy: m.energy, position: m.position.to_array() })
                .collect(),
        }
    }
}

/// One MAV's line of the episode result (`mav-evolve episode` schema).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MavOutcome {
    pub id: usize,
    /// `null` only for an unfinished episode.
    pub cause: Option<Cause>,
    pub steps: u32,
    pub energy: u32,
    pub position: [f64; 3],
}

/// The result of one test (`mav-evolve episode` schema).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeOutcome {
    pub seed: u64,
    pub success: bool,
    pub steps: u32,
    /// Distance from the target centre of the detonation closest to it, GU; `null` if none.
    pub closest_detonation_gu: Option<f64>,
    /// Energy of that MAV when it detonated, FU; `null` if none.
    pub energy_retained: Option<u32>,
    /// Detonations within the success radius of the target (the paper's target needs 1).
    pub hits: u32,
    /// The target's true centre at the end, GU (it moves with `escaping` and `cooperative`).
    pub target: [f64; 3],
    pub mavs: Vec<MavOutcome>,
}

/// Observer of an episode, called before every step with the commands chosen for it, and once at the
/// end with no commands.
pub trait StepObserver {
    fn observe(&mut self, world: &World, commands: Option<&[Command]>);
}

impl<F: FnMut(&World, Option<&[Command]>)> StepObserver for F {
    fn observe(&mut self, world: &World, commands: Option<&[Command]>) {
        self(world, commands)
    }
}

/// Commands of every MAV for the current state (ended MAVs get the zero command).
pub fn team_commands(world: &World, network: &Network, out: &mut Vec<Command>) {
    out.clear();
    out.extend(world.mavs.iter().enumerate().map(|(i, m)| if m.flying() { world.command(i, network) } else { Command::default() }));
}

/// Run one test to its end: a pure function of (settings, network, seed).
pub fn run_episode(settings: &ScenarioSettings, network: &Network, seed: u64, mut observer: Option<&mut dyn StepObserver>) -> World {
    let mut world = World::from_seed(settings, seed);
    let mut commands = Vec::with_capacity(world.mavs.len());
    while !world.ended() {
        team_commands(&world, network, &mut commands);
        if let Some(o) = observer.as_deref_mut() {
            o.observe(&world, Some(&commands));
        }
        world.step(&commands);
    }
    if let Some(o) = observer {
        o.observe(&world, None);
    }
    world
}

/// Writes the per-step CSV trace of `mav-evolve episode --trace`: one row per MAV flying at the start
/// of each step (state before the step, and the command it chose), plus one row per MAV at the step
/// it ended, with its cause.
pub struct CsvTrace<W: std::io::Write> {
    out: W,
    reported: Vec<bool>,
    pub error: Option<std::io::Error>,
}

impl<W: std::io::Write> CsvTrace<W> {
    pub const HEADER: &'static str = "step,mav,status,x,y,z,qw,qx,qy,qz,energy,yaw,pitch,roll,detonate";

    pub fn new(mut out: W) -> Self {
        let error = writeln!(out, "{}", Self::HEADER).err();
        CsvTrace { out, reported: Vec::new(), error }
    }

    pub fn into_inner(self) -> Result<W, std::io::Error> {
        match self.error {
            Some(e) => Err(e),
            None => Ok(self.out),
        }
    }
}

impl<W: std::io::Write> StepObserver for CsvTrace<W> {
    fn observe(&mut self, world: &World, commands: Option<&[Command]>) {
        if self.error.is_some() {
            return;
        }
        self.reported.resize(world.mavs.len(), false);
        for (i, m) in world.mavs.iter().enumerate() {
            let status = match m.cause {
                None => "flying",
                Some(_) if self.reported[i] => continue,
                Some(c) => {
                    self.reported[i] = true;
                    c.as_str()
                }
            };
            let (p, q) = (m.position, m.attitude);
            let command = match commands {
                Some(c) if m.flying() => {
                    let c = c[i];
                    format!("{},{},{},{}", c.yaw, c.pitch, c.roll, c.detonate as u8)
                }
                _ => ",,,".to_string(),
            };
            let row = writeln!(self.out, "{},{i},{status},{},{},{},{},{},{},{},{},{command}", world.progress.step, p.x, p.y, p.z, q.w, q.x, q.y, q.z, m.energy);
            if let Err(e) = row {
                self.error = Some(e);
                return;
            }
        }
    }
}
