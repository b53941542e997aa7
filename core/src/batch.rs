//! Many episodes at once: structure of arrays across episodes ("lanes"), one episode per lane, the
//! team's MAVs as separate arrays, every step computed for N lanes per instruction with
//! [`crate::kernel`] over [`Lanes`]. A lane whose episode ends is refilled with the next episode of
//! the queue, so lanes stay busy until the queue is drained.
//!
//! The arithmetic is the kernel's, the same functions [`crate::episode::World::step`] calls on one
//! `f64`, and the step's rules (detonate, move, exit, collide, out of energy, end) are applied in the
//! same order with lane masks instead of branches: an episode gives the same bits here as in the
//! scalar path for any lane count, batch size or thread count (`tests/batch.rs` compares them).
//!
//! Lane width is picked at run time: 8 lanes compiled for AVX2 where the CPU has it, else 4 lanes of
//! the target's baseline SIMD (SSE2 on x86-64, NEON on aarch64). Same bits either way.

use glam::{DQuat, DVec3};

use crate::controller::GENE_COUNT;
use crate::episode::{Cause, Detonation, Mav, World};
use crate::fitness::TestSummary;
use crate::kernel::{self, Axes, Quat, V3};
use crate::lanes::{LaneMask, Lanes, Mask, Real};
use crate::scenario::ScenarioSettings;
use crate::sensors::{TableEdges, INPUT_COUNT};

/// One episode to run: a team of clones of `genes`, the test with this seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Job<'a> {
    pub genes: &'a [f64; GENE_COUNT],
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
    pub mavs: Vec<Mav>,
}

impl EpisodeEnd {
    /// The end state of a scalar episode, for comparison.
    pub fn of(world: &World) -> Self {
        EpisodeEnd { seed: world.seed, success: world.success, steps: world.step, closest: world.closest_detonation().copied(), mavs: world.mavs.clone() }
    }

    /// What the GA needs of it.
    pub fn summary(&self) -> TestSummary {
        let mut causes = [0u32; 5];
        for c in self.mavs.iter().filter_map(|m| m.cause) {
            causes[c.index()] += 1;
        }
        TestSummary {
            success: self.success,
            closest: self.closest.map(|d| (d.distance_gu, d.energy_fu)),
            causes,
            mav_steps: self.mavs.iter().map(|m| m.steps as u64).sum(),
        }
    }
}

/// Run every job to its end; results in job order. Picks the widest lane type the CPU runs.
pub fn run(settings: &ScenarioSettings, jobs: &[Job]) -> Vec<EpisodeEnd> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512F, checked just above.
        return unsafe { run_avx512(settings, jobs) };
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { run_avx2(settings, jobs) };
    }
    run_lanes::<4>(settings, jobs)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn run_avx512(settings: &ScenarioSettings, jobs: &[Job]) -> Vec<EpisodeEnd> {
    run_lanes::<AVX512_LANES>(settings, jobs)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2(settings: &ScenarioSettings, jobs: &[Job]) -> Vec<EpisodeEnd> {
    run_lanes::<AVX2_LANES>(settings, jobs)
}

const AVX2_LANES: usize = 4;
const AVX512_LANES: usize = 8;

/// Lane width [`run`] uses on this CPU.
pub fn lane_width() -> usize {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        return AVX512_LANES;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        return AVX2_LANES;
    }
    4
}

/// Run every job with N lanes (any N gives the same results; [`run`] picks one).
#[inline(always)]
pub fn run_lanes<const N: usize>(settings: &ScenarioSettings, jobs: &[Job]) -> Vec<EpisodeEnd> {
    let mut batch = Batch::<N>::new(settings);
    let mut results: Vec<Option<EpisodeEnd>> = vec![None; jobs.len()];
    let mut next = 0;
    for lane in 0..N {
        if next < jobs.len() {
            batch.load(lane, next, &jobs[next]);
            next += 1;
        }
    }
    while batch.active.any() {
        let ended = batch.step();
        for lane in 0..N {
            if ended.lane(lane) {
                let (job, end) = batch.unload(lane);
                results[job] = Some(end);
                if next < jobs.len() {
                    batch.load(lane, next, &jobs[next]);
                    next += 1;
                }
            }
        }
    }
    results.into_iter().map(|r| r.expect("every job ran to its end")).collect()
}

/// Per-MAV cause codes in lanes: 0 while flying, else 1 + [`Cause::index`].
fn cause_code(c: Cause) -> f64 {
    (c.index() + 1) as f64
}

/// One MAV slot of the team across the lanes.
#[derive(Clone, Copy)]
struct MavLanes<const N: usize> {
    position: V3<Lanes<N>>,
    attitude: Quat<Lanes<N>>,
    axes: Axes<Lanes<N>>,
    energy: Lanes<N>,
    flying: LaneMask<N>,
    cause: Lanes<N>,
    steps: Lanes<N>,
    /// The network's inputs of the last step it was evaluated, and what it gave then: the outputs
    /// are a function of the inputs (and the lane's genes), and the discretised inputs often stay
    /// the same for many steps, so the network and the turn's sines are only recomputed for a
    /// slot where some lane's inputs changed. `remembered` is false until a lane's first step.
    last_inputs: [Lanes<N>; INPUT_COUNT],
    remembered: LaneMask<N>,
    detonate: LaneMask<N>,
    turn: [Quat<Lanes<N>>; 3],
}

struct Batch<'s, const N: usize> {
    settings: &'s ScenarioSettings,
    tables: &'static TableEdges,
    mavs: Vec<MavLanes<N>>,
    genes: [Lanes<N>; GENE_COUNT],
    target: V3<Lanes<N>>,
    step: Lanes<N>,
    success: LaneMask<N>,
    has_detonation: LaneMask<N>,
    closest_distance: Lanes<N>,
    closest_energy: Lanes<N>,
    closest_mav: Lanes<N>,
    closest_step: Lanes<N>,
    closest_position: V3<Lanes<N>>,
    active: LaneMask<N>,
    job: [usize; N],
    seed: [u64; N],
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

fn set_mask<const N: usize>(m: &mut LaneMask<N>, lane: usize, v: bool) {
    m.0[lane] = if v { u64::MAX } else { 0 };
}

impl<'s, const N: usize> Batch<'s, N> {
    fn new(settings: &'s ScenarioSettings) -> Self {
        // Idle lanes hold a harmless pose (finite numbers) and never count.
        let idle = MavLanes {
            position: V3::splat(1.0, 1.0, 1.0),
            attitude: Quat { x: Lanes::splat(0.0), y: Lanes::splat(0.0), z: Lanes::splat(0.0), w: Lanes::splat(1.0) },
            axes: Axes { forward: V3::splat(1.0, 0.0, 0.0), left_z: Lanes::splat(0.0), up_z: Lanes::splat(1.0) },
            energy: Lanes::splat(0.0),
            flying: LaneMask::splat(false),
            cause: Lanes::splat(0.0),
            steps: Lanes::splat(0.0),
            last_inputs: [Lanes::splat(0.0); INPUT_COUNT],
            remembered: LaneMask::splat(false),
            detonate: LaneMask::splat(false),
            turn: [Quat { x: Lanes::splat(0.0), y: Lanes::splat(0.0), z: Lanes::splat(0.0), w: Lanes::splat(1.0) }; 3],
        };
        Batch {
            settings,
            tables: TableEdges::get(settings.gray_code),
            mavs: vec![idle; settings.team_size],
            genes: [Lanes::splat(0.0); GENE_COUNT],
            target: V3::splat(0.0, 0.0, 0.0),
            step: Lanes::splat(0.0),
            success: LaneMask::splat(false),
            has_detonation: LaneMask::splat(false),
            closest_distance: Lanes::splat(0.0),
            closest_energy: Lanes::splat(0.0),
            closest_mav: Lanes::splat(0.0),
            closest_step: Lanes::splat(0.0),
            closest_position: V3::splat(0.0, 0.0, 0.0),
            active: LaneMask::splat(false),
            job: [0; N],
            seed: [0; N],
        }
    }

    /// Put job `index` into `lane`, at the start of its test (the scalar path's scenario).
    fn load(&mut self, lane: usize, index: usize, job: &Job) {
        let scenario = self.settings.scenario(job.seed);
        for (slot, start) in self.mavs.iter_mut().zip(&scenario.starts) {
            set_v3(&mut slot.position, lane, start.position);
            let q = start.attitude;
            set(&mut slot.attitude.x, lane, q.x);
            set(&mut slot.attitude.y, lane, q.y);
            set(&mut slot.attitude.z, lane, q.z);
            set(&mut slot.attitude.w, lane, q.w);
            let axes = kernel::axes(Quat::from(q));
            set_v3(&mut slot.axes.forward, lane, axes.forward.into());
            set(&mut slot.axes.left_z, lane, axes.left_z);
            set(&mut slot.axes.up_z, lane, axes.up_z);
            set(&mut slot.energy, lane, self.settings.energy_fu as f64);
            set_mask(&mut slot.flying, lane, true);
            set(&mut slot.cause, lane, 0.0);
            set(&mut slot.steps, lane, 0.0);
            set_mask(&mut slot.remembered, lane, false);
        }
        for (g, v) in self.genes.iter_mut().zip(job.genes) {
            set(g, lane, *v);
        }
        set_v3(&mut self.target, lane, scenario.target);
        set(&mut self.step, lane, 0.0);
        set_mask(&mut self.success, lane, false);
        set_mask(&mut self.has_detonation, lane, false);
        set_mask(&mut self.active, lane, true);
        self.job[lane] = index;
        self.seed[lane] = job.seed;
    }

    /// Take the ended episode out of `lane`.
    fn unload(&mut self, lane: usize) -> (usize, EpisodeEnd) {
        set_mask(&mut self.active, lane, false);
        let mavs = self
            .mavs
            .iter()
            .map(|m| {
                let code = m.cause.0[lane];
                let a = &m.attitude;
                Mav {
                    position: get_v3(&m.position, lane),
                    attitude: DQuat::from_xyzw(a.x.0[lane], a.y.0[lane], a.z.0[lane], a.w.0[lane]),
                    energy: m.energy.0[lane] as u32,
                    cause: (code > 0.0).then(|| Cause::ALL[code as usize - 1]),
                    steps: m.steps.0[lane] as u32,
                }
            })
            .collect();
        let closest = self.has_detonation.lane(lane).then(|| Detonation {
            mav: self.closest_mav.0[lane] as usize,
            step: self.closest_step.0[lane] as u32,
            position: get_v3(&self.closest_position, lane),
            distance_gu: self.closest_distance.0[lane],
            energy_fu: self.closest_energy.0[lane] as u32,
        });
        let end = EpisodeEnd { seed: self.seed[lane], success: self.success.lane(lane), steps: self.step.0[lane] as u32, closest, mavs };
        (self.job[lane], end)
    }

    /// One step of every active lane ([`World::step`]'s rules, masked); returns the lanes whose
    /// episode ended with it.
    #[inline(always)]
    fn step(&mut self) -> LaneMask<N> {
        let s = self.settings;
        let c = Lanes::<N>::splat;
        let step_index = self.step + c(1.0);
        let mut hit = LaneMask::splat(false);
        let mut moved = Vec::with_capacity(self.mavs.len());
        let mut before = Vec::with_capacity(self.mavs.len());
        for (m, mav) in self.mavs.iter_mut().enumerate() {
            let flying = mav.flying & self.active;
            before.push(mav.position);
            if !flying.any() {
                moved.push(LaneMask::splat(false));
                continue;
            }
            mav.steps = Lanes::select(flying, step_index, mav.steps);
            let (x, distance_gu) = kernel::sense(mav.position, &mav.axes, self.target, self.tables);
            let mut unchanged = mav.remembered;
            for (now, before) in x.iter().zip(&mav.last_inputs) {
                unchanged = unchanged & now.same_bits(*before);
            }
            let changed = !unchanged;
            if (changed & flying).any() {
                let out = kernel::act(&self.genes, &x);
                let (about_x, about_y, about_z) = kernel::flu_rotation(&out, s.max_turn_deg);
                let turn = kernel::turn(about_x, about_y, about_z);
                for (kept, new) in mav.turn.iter_mut().zip(turn) {
                    *kept = Quat::select(changed, new, *kept);
                }
                mav.detonate = (changed & out.detonate) | (!changed & mav.detonate);
                mav.last_inputs = x;
                mav.remembered = LaneMask::splat(true);
            }
            // 1. Detonation where it is; the closest one so far (first on ties) is kept.
            let detonates = mav.detonate & flying;
            hit = hit | (detonates & distance_gu.le(c(s.success_radius_gu)));
            let closer = detonates & (!self.has_detonation | distance_gu.lt(self.closest_distance));
            self.closest_distance = Lanes::select(closer, distance_gu, self.closest_distance);
            self.closest_energy = Lanes::select(closer, mav.energy, self.closest_energy);
            self.closest_mav = Lanes::select(closer, c(m as f64), self.closest_mav);
            self.closest_step = Lanes::select(closer, step_index, self.closest_step);
            self.closest_position = V3::select(closer, mav.position, self.closest_position);
            self.has_detonation = self.has_detonation | detonates;
            mav.cause = Lanes::select(detonates, c(cause_code(Cause::Detonated)), mav.cause);
            // 2. Rotate and fly.
            let movers = flying & !detonates;
            let attitude = kernel::apply_turn(mav.attitude, &mav.turn);
            let axes = kernel::axes(attitude);
            let position = mav.position.add(axes.forward.scale(c(s.speed_gu_per_step)));
            mav.attitude = Quat::select(movers, attitude, mav.attitude);
            mav.axes = Axes {
                forward: V3::select(movers, axes.forward, mav.axes.forward),
                left_z: Lanes::select(movers, axes.left_z, mav.axes.left_z),
                up_z: Lanes::select(movers, axes.up_z, mav.axes.up_z),
            };
            mav.position = V3::select(movers, position, mav.position);
            let spent = mav.energy - c(s.move_cost_fu as f64);
            mav.energy = Lanes::select(movers, Lanes::select(spent.lt(c(0.0)), c(0.0), spent), mav.energy);
            // 3. Exits.
            let exited = movers & !kernel::inside_box(mav.position, s.arena_extent());
            mav.cause = Lanes::select(exited, c(cause_code(Cause::Exited)), mav.cause);
            moved.push(movers & !exited);
        }
        // 4. Collisions of the movers still inside, pair by pair.
        let limit_sq = c(s.collision_distance_gu * s.collision_distance_gu);
        let near = s.collision_distance_gu + 2.0 * s.speed_gu_per_step + 1.0;
        let near_sq = c(near * near);
        let mut collided = vec![LaneMask::<N>::splat(false); self.mavs.len()];
        for a in 0..self.mavs.len() {
            for b in a + 1..self.mavs.len() {
                // Two points that start more than limit + both steps (+1 GU for rounding) apart
                // cannot come within the limit during the step: skip the exact test (and its
                // division) unless some lane's pair is that near.
                let start_gap = before[a].sub(before[b]);
                let both = moved[a] & moved[b] & start_gap.dot(start_gap).lt(near_sq);
                if !both.any() {
                    continue;
                }
                let close = both & kernel::closest_approach_sq(before[a], self.mavs[a].position, before[b], self.mavs[b].position).lt(limit_sq);
                collided[a] = collided[a] | close;
                collided[b] = collided[b] | close;
            }
        }
        // 5. Out of energy; and who flies on.
        let min_energy = c(s.move_cost_fu.max(1) as f64);
        let mut any_flying = LaneMask::splat(false);
        for ((mav, moved), collided) in self.mavs.iter_mut().zip(&moved).zip(&collided) {
            mav.cause = Lanes::select(*collided, c(cause_code(Cause::Collided)), mav.cause);
            let still = *moved & !*collided;
            let exhausted = still & mav.energy.lt(min_energy);
            mav.cause = Lanes::select(exhausted, c(cause_code(Cause::OutOfEnergy)), mav.cause);
            mav.flying = still & !exhausted;
            any_flying = any_flying | mav.flying;
        }
        // 6. The end of the episode.
        self.step = Lanes::select(self.active, step_index, self.step);
        self.success = self.success | hit;
        let ended = self.active & (hit | !any_flying | self.step.ge(c(s.max_steps as f64)));
        for mav in self.mavs.iter_mut() {
            mav.cause = Lanes::select(ended & mav.flying, c(cause_code(Cause::Survived)), mav.cause);
            mav.flying = mav.flying & !ended;
        }
        ended
    }
}
