//! Many episodes at once, one MAV per lane: the state of every flying MAV of several episodes sits
//! in structure-of-arrays vectors of N lanes, each lane carrying its episode's genes and target, and
//! every step is computed for N MAVs per instruction with [`crate::kernel`] over [`Lanes`]. A lane
//! is freed the step its MAV ends and refilled with a MAV of the next episode in the queue, so the
//! vectors stay full of flying MAVs (dead team members cost nothing) until the queue drains.
//!
//! The arithmetic is the kernel's, the same functions [`crate::episode::World::step`] calls on one
//! `f64`; the vector pass finds each lane's rare event (a detonation, an exit, a crash into a
//! building, an empty battery) and the end-of-step rules are [`crate::rules`]'s, the scalar path's
//! own, run per episode: an episode gives the same bits here as in the scalar path for any lane
//! count, batch size or thread count (`core/equivalence/tests/batch.rs` compares them).
//!
//! Lane width is picked at run time: 8 lanes compiled for AVX-512 or 4 for AVX2 where the CPU has
//! them, else 4 lanes of the target's baseline SIMD (SSE2 on x86-64, NEON on aarch64). Same bits.

use std::sync::atomic::{AtomicUsize, Ordering};

use glam::{DQuat, DVec3};

use crate::architecture::{Architecture, InputLayout, CONTEXT_INPUTS, PAPER_INPUTS};
use crate::controller::*;
use crate::episode::{self, Cause, Detonation, Mav, World};
use crate::fitness::TestSummary;
use crate::kernel::{self, Axes, Quat, V3};
use crate::lanes::{LaneMask, Lanes, Mask, Real};
use crate::rules::{Event, Progress, Team};
use crate::scenario::ScenarioSettings;
use crate::sensors::TableEdges;
use crate::signal::{self, Announcement, Heard, EXPLICIT_SIGNAL_INPUTS, SELF_ORGANISED_SIGNAL_INPUTS};
use crate::sonar::{self, SONAR_COUNT};
use crate::worldmap::WorldMap;

/// One episode to run: a team of clones of `network`, the test with this seed. The jobs of one run
/// share an architecture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Job<'a> {
    pub network: &'a Network,
    pub seed: u64,
}

/// The end state of an episode: what the scalar [`World`] holds at its end, with the closest
/// detonation instead of the list of all of them.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeEnd {
    pub seed: u64,
    pub success: bool,
    /// Steps completed.
    pub steps: u32,
    /// The detonation closest to the target (first one on ties).
    pub closest: Option<Detonation>,
    /// Hits on the target.
    pub hits: u32,
    /// The target's true centre at the end.
    pub target: DVec3,
    pub mavs: Vec<Mav>,
}

impl EpisodeEnd {
    /// The end state of a scalar episode, for comparison.
    pub fn of(world: &World) -> Self {
        EpisodeEnd {
            seed: world.seed,
            success: world.progress.success,
            steps: world.progress.step,
            closest: world.closest_detonation().copied(),
            hits: world.progress.target.hits,
            target: world.target(),
            mavs: world.mavs.clone(),
        }
    }

    /// What the GA needs of it.
    pub fn summary(&self) -> TestSummary {
        TestSummary::from_parts(self.success, self.closest.as_ref(), self.hits, &self.mavs)
    }
}

/// The instruction set a batch is compiled for (all give the same bits).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Isa {
    /// The target's baseline SIMD (SSE2 on x86-64, NEON on aarch64), 4 lanes.
    Baseline,
    /// AVX2, 4 lanes (x86-64).
    Avx2,
    /// AVX-512F, 8 lanes (x86-64).
    Avx512,
}

impl Isa {
    /// The widest one this CPU runs.
    pub fn detect() -> Isa {
        [Isa::Avx512, Isa::Avx2].into_iter().find(|isa| isa.available()).unwrap_or(Isa::Baseline)
    }

    pub fn available(self) -> bool {
        match self {
            Isa::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Lanes per vector.
    pub fn lanes(self) -> usize {
        match self {
            Isa::Baseline => BASELINE_LANES,
            Isa::Avx2 => AVX2_LANES,
            Isa::Avx512 => AVX512_LANES,
        }
    }
}

/// `$body` with `$pools` the module of `$architecture`'s pools ([`pools`]).
macro_rules! per_architecture {
    ($architecture:expr, |$pools:ident| $body:expr) => {
        match $architecture {
            Architecture::Paper => {
                use crate::batch::pools::paper as $pools;
                $body
            }
            Architecture::Sonar9 => {
                use crate::batch::pools::sonar9 as $pools;
                $body
            }
            Architecture::Hidden4Sonar9 => {
                use crate::batch::pools::hidden4_sonar9 as $pools;
                $body
            }
            Architecture::JordanSonar9 => {
                use crate::batch::pools::jordan_sonar9 as $pools;
                $body
            }
            Architecture::ExplicitSonar9 => {
                use crate::batch::pools::explicit_sonar9 as $pools;
                $body
            }
            Architecture::SelfOrgSonar9 => {
                use crate::batch::pools::selforg_sonar9 as $pools;
                $body
            }
            Architecture::JordanSelfOrgSonar9 => {
                use crate::batch::pools::jordan_selforg_sonar9 as $pools;
                $body
            }
        }
    };
}

/// Run every job to its end; results in job order. Picks the widest lane type the CPU runs.
pub fn run(settings: &ScenarioSettings, jobs: &[Job]) -> Vec<EpisodeEnd> {
    in_job_order(jobs.len(), run_claiming(Isa::detect(), settings, jobs, &AtomicUsize::new(0)))
}

/// Run the jobs whose indices this caller claims from `next` (shared by several threads, each
/// taking the next unclaimed job whenever it has room for one), compiled for `isa` (one the CPU
/// runs, else the baseline); returns (job index, end) of the jobs it ran. Which thread or
/// instruction set runs a job does not change its result.
pub fn run_claiming(isa: Isa, settings: &ScenarioSettings, jobs: &[Job], next: &AtomicUsize) -> Vec<(usize, EpisodeEnd)> {
    let Some(architecture) = architecture_of(jobs) else { return Vec::new() };
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx512 && isa.available() {
        // SAFETY: the CPU has AVX-512F, checked just above.
        return per_architecture!(architecture, |pools| unsafe { pools::avx512(settings, jobs, next) });
    }
    #[cfg(target_arch = "x86_64")]
    if isa == Isa::Avx2 && isa.available() {
        // SAFETY: the CPU has AVX2, checked just above.
        return per_architecture!(architecture, |pools| unsafe { pools::avx2(settings, jobs, next) });
    }
    let _ = isa;
    per_architecture!(architecture, |pools| pools::baseline(settings, jobs, next))
}

/// Every team (clones of one of `networks`) through `tests` tests, test `t` of team `k` with the seed
/// `seed(k, t)`, on the batched path on the current rayon pool, scored with equation (1): one
/// evaluation per network, in order. The GA and the Python package evaluate through this.
#[cfg(feature = "parallel")]
pub fn evaluate_teams(
    isa: Isa,
    scenario: &ScenarioSettings,
    networks: &[Network],
    tests: usize,
    seed: &(dyn Fn(usize, usize) -> u64 + Sync),
    fitness: &crate::FitnessSettings,
) -> Vec<crate::TeamEvaluation> {
    let summaries = test_summaries(isa, scenario, networks, tests, seed);
    summaries.chunks(tests.max(1)).map(|team_tests| crate::fitness::evaluate_tests(team_tests, fitness)).collect()
}

/// The tests of [`evaluate_teams`], unscored: team by team, test by test.
#[cfg(feature = "parallel")]
pub fn test_summaries(
    isa: Isa,
    scenario: &ScenarioSettings,
    networks: &[Network],
    tests: usize,
    seed: &(dyn Fn(usize, usize) -> u64 + Sync),
) -> Vec<TestSummary> {
    use rayon::prelude::*;
    let jobs: Vec<Job> = networks.iter().enumerate().flat_map(|(team, network)| (0..tests).map(move |test| Job { network, seed: seed(team, test) })).collect();
    // One lane pool per thread, each claiming the next episode whenever it has room: the threads
    // stay busy to the end of the generation.
    let next = AtomicUsize::new(0);
    let ends = (0..rayon::current_num_threads()).into_par_iter().flat_map_iter(|_| run_claiming(isa, scenario, &jobs, &next)).collect::<Vec<_>>();
    in_job_order(jobs.len(), ends).iter().map(|end| end.summary()).collect()
}

/// Put (job index, end) pairs covering 0..count in job order.
pub fn in_job_order(count: usize, ends: impl IntoIterator<Item = (usize, EpisodeEnd)>) -> Vec<EpisodeEnd> {
    let mut results: Vec<Option<EpisodeEnd>> = vec![None; count];
    for (job, end) in ends {
        results[job] = Some(end);
    }
    results.into_iter().map(|r| r.expect("every job ran to its end")).collect()
}

/// The pool loops, one module per architecture, each with one function per instruction set (and
/// one generic in the lane count, for tests): each module is compiled on its own, so the build
/// spreads over the cores (with the release profile's 16 codegen units for this crate), and no
/// function holds more than one pool (all six inlined into one function per instruction set kept
/// one core busy for 4-10 minutes of the core crate's build).
mod pools {
    use std::sync::atomic::AtomicUsize;

    use super::{run_pool, EpisodeEnd, Job, AVX2_LANES, AVX512_LANES, BASELINE_LANES};
    #[allow(unused_imports)]
    use crate::architecture::{HIDDEN_UNITS, PAPER_INPUTS};
    use crate::controller::*;
    use crate::scenario::ScenarioSettings;

    type Ends = Vec<(usize, EpisodeEnd)>;

    macro_rules! pools {
        ($($module:ident: $genes:expr, $inputs:expr, $hidden:expr;)*) => {$(
            pub mod $module {
                use super::*;
                const G: usize = $genes;
                const I: usize = $inputs;
                const H: usize = $hidden;

                /// # Safety
                /// The CPU must have AVX-512F.
                #[cfg(target_arch = "x86_64")]
                #[target_feature(enable = "avx512f")]
                pub unsafe fn avx512(settings: &ScenarioSettings, jobs: &[Job], next: &AtomicUsize) -> Ends {
                    run_pool::<AVX512_LANES, G, I, H>(settings, jobs, next)
                }

                /// # Safety
                /// The CPU must have AVX2.
                #[cfg(target_arch = "x86_64")]
                #[target_feature(enable = "avx2")]
                pub unsafe fn avx2(settings: &ScenarioSettings, jobs: &[Job], next: &AtomicUsize) -> Ends {
                    run_pool::<AVX2_LANES, G, I, H>(settings, jobs, next)
                }

                pub fn baseline(settings: &ScenarioSettings, jobs: &[Job], next: &AtomicUsize) -> Ends {
                    run_pool::<BASELINE_LANES, G, I, H>(settings, jobs, next)
                }

                pub fn lanes<const N: usize>(settings: &ScenarioSettings, jobs: &[Job], next: &AtomicUsize) -> Ends {
                    run_pool::<N, G, I, H>(settings, jobs, next)
                }
            }
        )*};
    }

    pools! {
        paper: GENE_COUNT, PAPER_INPUTS, 0;
        sonar9: SONAR_GENE_COUNT, SONAR_INPUTS, 0;
        hidden4_sonar9: HIDDEN_GENE_COUNT, SONAR_INPUTS, HIDDEN_UNITS;
        jordan_sonar9: JORDAN_GENE_COUNT, JORDAN_INPUTS, 0;
        explicit_sonar9: EXPLICIT_GENE_COUNT, EXPLICIT_INPUTS, 0;
        selforg_sonar9: SELFORG_GENE_COUNT, SELFORG_INPUTS, 0;
        jordan_selforg_sonar9: JORDAN_SELFORG_GENE_COUNT, JORDAN_SELFORG_INPUTS, 0;
    }
}

const BASELINE_LANES: usize = 4;
const AVX2_LANES: usize = 4;
const AVX512_LANES: usize = 8;

/// Run every job with N lanes (any N gives the same results; [`run`] picks one).
pub fn run_lanes<const N: usize>(settings: &ScenarioSettings, jobs: &[Job]) -> Vec<EpisodeEnd> {
    let Some(architecture) = architecture_of(jobs) else { return Vec::new() };
    let next = AtomicUsize::new(0);
    in_job_order(jobs.len(), per_architecture!(architecture, |pools| pools::lanes::<N>(settings, jobs, &next)))
}

/// The architecture the jobs share (`None`: no jobs).
fn architecture_of(jobs: &[Job]) -> Option<Architecture> {
    let architecture = jobs.first()?.network.architecture();
    assert!(jobs.iter().all(|j| j.network.architecture() == architecture), "the jobs of one batch share an architecture");
    Some(architecture)
}

/// The pool loop of one architecture: G genes, I inputs.
#[inline(always)]
fn run_pool<const N: usize, const G: usize, const I: usize, const H: usize>(
    settings: &ScenarioSettings,
    jobs: &[Job],
    next: &AtomicUsize,
) -> Vec<(usize, EpisodeEnd)> {
    let mut pool = Pool::<N, G, I, H>::new(settings, jobs[0].network.architecture());
    let mut ends = Vec::new();
    let mut drained = false;
    loop {
        while !drained && pool.free.len() >= settings.team_size {
            let index = next.fetch_add(1, Ordering::Relaxed);
            if index >= jobs.len() {
                drained = true;
                break;
            }
            pool.load(index, &jobs[index]);
        }
        if pool.running.is_empty() {
            break;
        }
        ends.extend(pool.step());
    }
    ends
}

/// Lanes in the pool: enough for several episodes, and at least one team.
fn lane_count<const N: usize>(team_size: usize) -> usize {
    (128usize.max(2 * team_size)).div_ceil(N) * N
}

/// N MAV lanes flying networks of G genes on I inputs.
#[derive(Clone, Copy)]
struct Vector<const N: usize, const G: usize, const I: usize> {
    /// A flying MAV occupies the lane.
    flying: LaneMask<N>,
    position: V3<Lanes<N>>,
    /// Position at the start of the current step.
    before: V3<Lanes<N>>,
    attitude: Quat<Lanes<N>>,
    axes: Axes<Lanes<N>>,
    energy: Lanes<N>,
    genes: [Lanes<N>; G],
    /// The target the lane's MAV senses: its episode's broadcast.
    target: V3<Lanes<N>>,
    /// The network's inputs when it was last evaluated, and what it gave then: outputs are a
    /// function of the inputs (and the lane's genes), and the discretised inputs often stay the same
    /// for several steps, so the network and the turn's sines are recomputed only for a vector
    /// where some lane's inputs changed. `remembered` is false until a lane's first step.
    last_inputs: [Lanes<N>; I],
    remembered: LaneMask<N>,
    /// A Jordan network's context units: the lane's outputs of the previous step (0 at the start).
    context: [Lanes<N>; CONTEXT_INPUTS],
    /// The self-organised signal output of the lane's last evaluation (0 without one).
    signal: Lanes<N>,
    detonate: LaneMask<N>,
    turn: [Quat<Lanes<N>>; 3],
}

/// One running episode.
struct Running {
    job: usize,
    seed: u64,
    /// Every MAV's state; flying ones are read from their lanes when they end.
    mavs: Vec<Mav>,
    /// The lane of each flying MAV (None once it ended).
    lanes: Vec<Option<usize>>,
    progress: Progress,
    /// This step's events from the vector pass (MAV, event).
    events: Vec<(usize, Event)>,
    /// What its MAVs flying at the start of the last step announced ([`World::said`]).
    said: Vec<Announcement>,
}

struct Pool<'s, const N: usize, const G: usize, const I: usize, const H: usize> {
    settings: &'s ScenarioSettings,
    tables: &'static TableEdges,
    vectors: Vec<Vector<N, G, I>>,
    /// (running episode index, MAV) of each occupied lane.
    owner: Vec<(usize, usize)>,
    /// Free lanes as a stack: loads take the most recently freed (the lowest ones at the start).
    free: Vec<usize>,
    running: Vec<Running>,
    /// Rules states of ended episodes, reused by the next ones loaded (no allocation per episode).
    spare: Vec<Progress>,
    /// Sonar levels of every lane at the start of the step, per vector of lanes and sensor (sonar
    /// architectures only).
    sonar: Vec<[Lanes<N>; SONAR_COUNT]>,
    /// The buildings near every lane at the start of the step (sonar architectures only).
    near: Vec<sonar::NearBuildings>,
    /// The sonar levels' steps ([`sonar::LevelSteps`]).
    level_steps: sonar::LevelSteps,
    /// Where the architecture's inputs are.
    layout: InputLayout,
    signals: bool,
    /// What every lane hears at the start of the step (signalling architectures only).
    heard: Vec<Heard>,
}

/// The lanes of one episode, as the rules see its team.
struct LaneTeam<'a, const N: usize, const G: usize, const I: usize> {
    vectors: &'a mut [Vector<N, G, I>],
    owner: &'a mut [(usize, usize)],
    free: &'a mut Vec<usize>,
    mavs: &'a mut [Mav],
    lanes: &'a mut [Option<usize>],
}

impl<const N: usize, const G: usize, const I: usize> Team for LaneTeam<'_, N, G, I> {
    fn segment(&self, m: usize) -> (DVec3, DVec3) {
        let lane = self.lanes[m].expect("a flying MAV has a lane");
        let v = &self.vectors[lane / N];
        (get_v3(&v.before, lane % N), get_v3(&v.position, lane % N))
    }

    /// The MAV's state goes to its episode, the lane is freed.
    fn end(&mut self, m: usize, cause: Cause, step: u32) {
        let lane = self.lanes[m].take().expect("a flying MAV has a lane");
        let v = &mut self.vectors[lane / N];
        let l = lane % N;
        set_mask(&mut v.flying, l, false);
        self.mavs[m] =
            Mav { position: get_v3(&v.position, l), attitude: get_quat(&v.attitude, l), energy: v.energy.0[l] as u32, cause: Some(cause), steps: step };
        self.owner[lane] = (usize::MAX, 0);
        self.free.push(lane);
    }
}

fn set<const N: usize>(lanes: &mut Lanes<N>, lane: usize, v: f64) {
    lanes.0[lane] = v;
}

fn set_v3<const N: usize>(v: &mut V3<Lanes<N>>, lane: usize, p: DVec3) {
    set(&mut v.x, lane, p.x);
    set(&mut v.y, lane, p.y);
    set(&mut v.z, lane, p.z);
}

fn get_v3<const N: usize>(v: &V3<Lanes<N>>, lane: usize) -> DVec3 {
    DVec3::new(v.x.0[lane], v.y.0[lane], v.z.0[lane])
}

fn get_quat<const N: usize>(q: &Quat<Lanes<N>>, lane: usize) -> DQuat {
    DQuat::from_xyzw(q.x.0[lane], q.y.0[lane], q.z.0[lane], q.w.0[lane])
}

fn set_mask<const N: usize>(m: &mut LaneMask<N>, lane: usize, v: bool) {
    m.0[lane] = if v { u64::MAX } else { 0 };
}

/// How much farther than a step every building must be for a lane to skip the crash test, GU: far
/// above the rounding of a step's length and of box distances (~1e-13 GU in the arena).
const CLEAR_MARGIN_GU: f64 = 1e-6;

impl<'s, const N: usize, const G: usize, const I: usize, const H: usize> Pool<'s, N, G, I, H> {
    fn new(settings: &'s ScenarioSettings, architecture: Architecture) -> Self {
        let lanes = lane_count::<N>(settings.team_size);
        // Free lanes hold a harmless pose (finite numbers) and never count.
        let idle = Vector {
            flying: LaneMask::splat(false),
            position: V3::splat(1.0, 1.0, 1.0),
            before: V3::splat(1.0, 1.0, 1.0),
            attitude: Quat { x: Lanes::splat(0.0), y: Lanes::splat(0.0), z: Lanes::splat(0.0), w: Lanes::splat(1.0) },
            axes: Axes { forward: V3::splat(1.0, 0.0, 0.0), left_z: Lanes::splat(0.0), up_z: Lanes::splat(1.0) },
            energy: Lanes::splat(0.0),
            genes: [Lanes::splat(0.0); G],
            target: V3::splat(0.0, 0.0, 0.0),
            last_inputs: [Lanes::splat(0.0); I],
            remembered: LaneMask::splat(false),
            context: [Lanes::splat(0.0); CONTEXT_INPUTS],
            signal: Lanes::splat(0.0),
            detonate: LaneMask::splat(false),
            turn: [Quat { x: Lanes::splat(0.0), y: Lanes::splat(0.0), z: Lanes::splat(0.0), w: Lanes::splat(1.0) }; 3],
        };
        Pool {
            settings,
            tables: TableEdges::get(settings.gray_code),
            vectors: vec![idle; lanes / N],
            owner: vec![(usize::MAX, 0); lanes],
            free: (0..lanes).rev().collect(),
            running: Vec::new(),
            spare: Vec::new(),
            sonar: if I > PAPER_INPUTS { vec![[Lanes::splat(0.0); SONAR_COUNT]; lanes / N] } else { Vec::new() },
            near: if I > PAPER_INPUTS { vec![sonar::NearBuildings::default(); lanes] } else { Vec::new() },
            level_steps: sonar::LevelSteps::new(&settings.sonar),
            layout: architecture.input_layout(),
            signals: architecture.uses_signals(),
            heard: if architecture.uses_signals() { vec![Heard::default(); lanes] } else { Vec::new() },
        }
    }

    /// Start job `index`: its MAVs take the lowest free lanes, at the scalar path's start poses.
    fn load(&mut self, index: usize, job: &Job) {
        let scenario = self.settings.scenario(job.seed);
        let team = self.settings.team_size;
        let episode = self.running.len();
        let progress = match self.spare.pop() {
            Some(mut p) => {
                p.reset(self.settings, &scenario);
                p
            }
            None => Progress::new(self.settings, &scenario),
        };
        let mut lanes = Vec::with_capacity(team);
        for (m, start) in scenario.starts.iter().enumerate() {
            let lane = self.free.pop().expect("a free lane per MAV");
            let v = &mut self.vectors[lane / N];
            let l = lane % N;
            set_mask(&mut v.flying, l, true);
            set_v3(&mut v.position, l, start.position);
            let q = start.attitude;
            set(&mut v.attitude.x, l, q.x);
            set(&mut v.attitude.y, l, q.y);
            set(&mut v.attitude.z, l, q.z);
            set(&mut v.attitude.w, l, q.w);
            let axes = kernel::axes(Quat::from(q));
            set_v3(&mut v.axes.forward, l, axes.forward.into());
            set(&mut v.axes.left_z, l, axes.left_z);
            set(&mut v.axes.up_z, l, axes.up_z);
            set(&mut v.energy, l, self.settings.energy_fu as f64);
            for (g, value) in v.genes.iter_mut().zip(job.network.genes()) {
                set(g, l, *value);
            }
            set_v3(&mut v.target, l, progress.target.broadcast);
            set_mask(&mut v.remembered, l, false);
            for c in &mut v.context {
                set(c, l, 0.0);
            }
            set(&mut v.signal, l, 0.0);
            self.owner[lane] = (episode, m);
            lanes.push(Some(lane));
        }
        let mavs = scenario
            .starts
            .iter()
            .map(|s| Mav { position: s.position, attitude: s.attitude, energy: self.settings.energy_fu, cause: None, steps: 0 })
            .collect();
        self.running.push(Running { job: index, seed: job.seed, mavs, lanes, progress, events: Vec::new(), said: Vec::new() });
    }

    /// Every flying lane's sonar levels, from the start-of-step positions of it and its teammates
    /// ([`crate::episode::World::sonar_readings`], lane by lane).
    #[inline(always)]
    fn sense_sonar(&mut self) {
        let s = self.settings;
        let map = s.world.map();
        for run in &self.running {
            for lane in run.lanes.iter().flatten() {
                self.near[*lane].find(get_v3(&self.vectors[lane / N].position, lane % N), map, &s.sonar);
            }
        }
        // One list of each team's flying MAVs, split around each of them.
        let mut team = Vec::with_capacity(s.team_size);
        for run in &self.running {
            team.clear();
            team.extend(run.lanes.iter().flatten().map(|o| get_v3(&self.vectors[o / N].position, o % N)));
            for (me, lane) in run.lanes.iter().flatten().enumerate() {
                let (v, l) = (&self.vectors[lane / N], lane % N);
                let readings = sonar::readings_near(team[me], get_quat(&v.attitude, l), &s.surroundings(sonar::others(&team, me)), &s.sonar, &self.near[*lane]);
                for (k, level) in self.level_steps.levels(&readings).into_iter().enumerate() {
                    self.sonar[lane / N][k].0[lane % N] = level;
                }
            }
        }
    }

    /// What every flying lane hears of its teammates' announcements of the last step
    /// ([`World::heard`], lane by lane).
    fn sense_signals(&mut self) {
        let s = self.settings;
        for run in &self.running {
            for (m, lane) in run.lanes.iter().enumerate() {
                let Some(lane) = *lane else { continue };
                let (v, l) = (&self.vectors[lane / N], lane % N);
                self.heard[lane] = signal::heard(m, get_v3(&v.position, l), get_quat(&v.attitude, l), &run.said, run.seed, run.progress.step, &s.signals);
            }
        }
    }

    /// What every running episode's flying MAVs announce at this step, from their lanes at the start
    /// of it ([`episode::announcement`]).
    fn announce(&mut self) {
        for run in &mut self.running {
            run.said.clear();
            for (m, lane) in run.lanes.iter().enumerate() {
                let Some(lane) = *lane else { continue };
                let (v, l) = (&self.vectors[lane / N], lane % N);
                run.said.push(episode::announcement(m, get_v3(&v.before, l), get_v3(&v.target, l), v.signal.0[l], &self.settings.signals));
            }
        }
    }

    /// One step of every running episode; returns the episodes it ended.
    #[inline(always)]
    fn step(&mut self) -> Vec<(usize, EpisodeEnd)> {
        let s = self.settings;
        let c = Lanes::<N>::splat;
        let min_energy = c(s.move_cost_fu.max(1) as f64);
        let map: &WorldMap = s.world.map();
        let may_crash = !map.is_empty();
        let dynamic = crate::target::TargetState::dynamic(s);
        // Sonars and signals come with inputs beyond the paper's 8: the paper network's pools compile
        // without them (I is a constant), so their code cannot change the paper scenario's.
        let (sonar, signals) = (I > PAPER_INPUTS && self.layout.sonar.is_some(), I > PAPER_INPUTS && self.signals);
        if sonar {
            self.sense_sonar();
        }
        if signals {
            self.sense_signals();
        }
        // The vector pass: sense, act, detonate, turn, fly, exit, for every flying lane at once; then
        // per lane, the rare events and (in a world with buildings) the crash test.
        for (index, v) in self.vectors.iter_mut().enumerate() {
            let flying = v.flying;
            if !flying.any() {
                continue;
            }
            let (paper, _) = kernel::sense(v.position, &v.axes, v.target, self.tables);
            // The inputs are compared with the last ones where they are (the sonar levels stored
            // before this pass, the context in the lanes) and arranged only for a network to run:
            // arranged first, their fresh copies were read back at once, a tenth of the urban step.
            let zeros = [Lanes::splat(0.0); SONAR_COUNT];
            let levels = self.sonar.get(index).unwrap_or(&zeros);
            let (mut explicit, mut mean) = ([Lanes::splat(0.0); EXPLICIT_SIGNAL_INPUTS], [Lanes::splat(0.0); SELF_ORGANISED_SIGNAL_INPUTS]);
            if I > PAPER_INPUTS {
                for (l, heard) in self.heard.iter().skip(index * N).take(N).enumerate() {
                    for (lanes, value) in explicit.iter_mut().zip(heard.explicit).chain(mean.iter_mut().zip(heard.mean)) {
                        lanes.0[l] = value;
                    }
                }
            }
            let mut same = Lanes::all_same_bits(&paper, &v.last_inputs[..PAPER_INPUTS]);
            if I > PAPER_INPUTS {
                for (at, values) in episode::extra_input_parts(&self.layout, levels, &v.context, &explicit, &mean) {
                    same = same & Lanes::all_same_bits(values, &v.last_inputs[at..at + values.len()]);
                }
            }
            let changed = !(v.remembered & same);
            if (changed & flying).any() {
                let mut x = [Lanes::splat(0.0); I];
                x[..PAPER_INPUTS].copy_from_slice(&paper);
                if I > PAPER_INPUTS {
                    // Whole vectors, as the scalar path arranges single inputs.
                    episode::extra_inputs(&self.layout, levels, &v.context, &explicit, &mean, &mut x);
                }
                let out = kernel::act::<_, G, I, H>(&v.genes, &x);
                // What these outputs leave for the next step (unchanged lanes keep theirs: the same
                // inputs gave the same outputs).
                if self.layout.context.is_some() {
                    for (kept, new) in v.context.iter_mut().zip([out.yaw, out.pitch, out.roll]) {
                        *kept = Lanes::select(changed, new, *kept);
                    }
                }
                v.signal = Lanes::select(changed, out.signal, v.signal);
                let (about_x, about_y, about_z) = kernel::flu_rotation(&out, s.max_turn_deg);
                let turn = kernel::turn(about_x, about_y, about_z);
                for (kept, new) in v.turn.iter_mut().zip(turn) {
                    *kept = Quat::select(changed, new, *kept);
                }
                v.detonate = (changed & out.detonate) | (!changed & v.detonate);
                v.last_inputs = x;
                v.remembered = LaneMask::splat(true);
            }
            let detonates = v.detonate & flying;
            let movers = flying & !detonates;
            v.before = v.position;
            let attitude = kernel::apply_turn(v.attitude, &v.turn);
            let axes = kernel::axes(attitude);
            let position = v.position.add(axes.forward.scale(c(s.speed_gu_per_step)));
            // Only movers keep flying past this step, so the axes and position are stored for every
            // lane: a detonating lane's position is restored from `before` when it ends, and free
            // lanes' values are never read.
            v.attitude = Quat::select(movers, attitude, v.attitude);
            v.axes = axes;
            v.position = position;
            let spent = v.energy - c(s.move_cost_fu as f64);
            v.energy = Lanes::select(movers, Lanes::select(spent.lt(c(0.0)), c(0.0), spent), v.energy);
            let exited = movers & !kernel::inside_box(v.position, s.arena_extent());
            let exhausted = movers & !exited & v.energy.lt(min_energy);
            // The movers whose step may enter a building: all of them, but for those the sonars
            // found farther from every building than a step (and a hair for rounding) reaches.
            let may_enter = if !may_crash {
                LaneMask::splat(false)
            } else if sonar {
                let clear = Lanes(std::array::from_fn(|l| self.near[index * N + l].clear_squared()));
                movers & !clear.gt(c((s.speed_gu_per_step + CLEAR_MARGIN_GU).powi(2)))
            } else {
                movers
            };
            if (detonates | exited | exhausted | may_enter).any() {
                for l in 0..N {
                    let (episode, m) = self.owner[index * N + l];
                    let event = if detonates.lane(l) {
                        // It did not move: its position is restored from the start of the step.
                        let unmoved = get_v3(&v.before, l);
                        set_v3(&mut v.position, l, unmoved);
                        let progress = &self.running[episode].progress;
                        // Measured from the true target (the lane senses the broadcast).
                        let distance_gu = kernel::distance::<f64>(unmoved.into(), progress.target.position.into());
                        Event::Detonated(Detonation { mav: m, step: progress.step + 1, position: unmoved, distance_gu, energy_fu: v.energy.0[l] as u32 })
                    } else if exited.lane(l) {
                        Event::Exited
                    } else if may_enter.lane(l) && map.segment_hits(get_v3(&v.before, l).to_array(), get_v3(&v.position, l).to_array()) {
                        Event::Crashed
                    } else if exhausted.lane(l) {
                        Event::Exhausted
                    } else {
                        continue;
                    };
                    self.running[episode].events.push((m, event));
                }
            }
        }
        if signals {
            self.announce();
        }
        // The rules, episode by episode, on its events.
        let mut any_ended = false;
        for run in &mut self.running {
            let mut team = LaneTeam { vectors: &mut self.vectors, owner: &mut self.owner, free: &mut self.free, mavs: &mut run.mavs, lanes: &mut run.lanes };
            let ended = run.progress.resolve(s, &run.events, &mut team);
            any_ended |= ended;
            run.events.clear();
            if dynamic && !ended {
                // The target moved or a new fix came: its lanes sense it from the next step.
                let broadcast = run.progress.target.broadcast;
                for lane in run.lanes.iter().flatten() {
                    set_v3(&mut self.vectors[lane / N].target, lane % N, broadcast);
                }
            }
        }
        let mut ended = Vec::new();
        let mut episode = 0;
        while any_ended && episode < self.running.len() {
            if !self.running[episode].progress.ended {
                episode += 1;
                continue;
            }
            // Swap-removal moves the last episode here: its lanes take the new index.
            let run = self.running.swap_remove(episode);
            if let Some(moved) = self.running.get(episode) {
                for lane in moved.lanes.iter().flatten() {
                    self.owner[*lane].0 = episode;
                }
            }
            let p = &run.progress;
            ended.push((
                run.job,
                EpisodeEnd {
                    seed: run.seed,
                    success: p.success,
                    steps: p.step,
                    closest: p.closest,
                    hits: p.target.hits,
                    target: p.target.position,
                    mavs: run.mavs,
                },
            ));
            self.spare.push(run.progress);
        }
        ended
    }
}
