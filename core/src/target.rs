//! Beyond the paper's static target: the 2D study's four tasks (paper section II: "a more 'robust'
//! one, as it requires two consecutive (i.e., taking place within a limited amount of time) hits",
//! "a moveable target, able to move away from the approaching MAVs", "attacked individually or
//! cooperatively"), and the satellite fix the MAVs fly (paper section III: "a satellite-like tracking
//! system"; here late, noisy and sometimes missing when set so). Written once: the rules
//! ([`crate::rules`]) own a [`TargetState`] in both paths, and the tracker node runs the same [`Fix`].
//! The choices are quoted and argued in docs/model.md, "Targets" and "The satellite fix".

use std::collections::VecDeque;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::rng::{derive_seed, ModelRng};
use crate::scenario::ScenarioSettings;
use crate::ModelError;

/// What the target does and what neutralises it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Behaviour {
    /// The paper's: stands still, one hit neutralises it.
    #[default]
    Static,
    /// Stands still; `hits_required` hits (default 2) within `window_steps` neutralise it.
    Robust,
    /// Moves away from the nearest MAV within `reaction_range_gu`; one hit neutralises it.
    Escaping,
    /// Escaping, and `hits_required` hits (default 2) within `window_steps` neutralise it.
    Cooperative,
}

impl Behaviour {
    pub const ALL: [Behaviour; 4] = [Behaviour::Static, Behaviour::Robust, Behaviour::Escaping, Behaviour::Cooperative];

    pub fn as_str(self) -> &'static str {
        match self {
            Behaviour::Static => "static",
            Behaviour::Robust => "robust",
            Behaviour::Escaping => "escaping",
            Behaviour::Cooperative => "cooperative",
        }
    }

    pub fn moves(self) -> bool {
        matches!(self, Behaviour::Escaping | Behaviour::Cooperative)
    }

    /// Does it take more than one hit?
    pub fn needs_several_hits(self) -> bool {
        matches!(self, Behaviour::Robust | Behaviour::Cooperative)
    }
}

/// The target's task settings (`target:` in scenario settings). Defaults: the paper's static target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TargetSettings {
    /// `static` (default), `robust`, `escaping` or `cooperative`.
    pub behaviour: Behaviour,
    /// Hits that neutralise a `robust` or `cooperative` target, at least 2 (default 2); `static` and
    /// `escaping` take 1 and refuse any other value.
    pub hits_required: Option<u32>,
    /// The hits must fall within this many steps: hits at steps a <= b count together when
    /// b - a < window_steps. Steps; default 200 (a fifth of a MAV's energy). Used when
    /// hits_required > 1.
    pub window_steps: u32,
    /// Ground speed of a moving target, GU per step, below the MAVs' `speed_gu_per_step`.
    /// Default 1.5 (half a MAV's).
    pub speed_gu_per_step: f64,
    /// A moving target flees the nearest flying MAV whose centre is within this distance of its
    /// centre, GU. Default 150.
    pub reaction_range_gu: f64,
}

impl Default for TargetSettings {
    fn default() -> Self {
        TargetSettings { behaviour: Behaviour::Static, hits_required: None, window_steps: 200, speed_gu_per_step: 1.5, reaction_range_gu: 150.0 }
    }
}

impl TargetSettings {
    pub fn is_default(&self) -> bool {
        *self == TargetSettings::default()
    }

    /// Hits that neutralise the target.
    pub fn hits_required(&self) -> u32 {
        self.hits_required.unwrap_or(if self.behaviour.needs_several_hits() { 2 } else { 1 })
    }

    pub fn validate(&self, mav_speed_gu_per_step: f64, team_size: usize) -> Result<(), ModelError> {
        let k = self.hits_required();
        if self.behaviour.needs_several_hits() {
            if k < 2 || k as usize > team_size {
                return Err(ModelError::setting(
                    "target.hits_required",
                    format!("a {} target needs 2..=team_size ({team_size}) hits, got {k}", self.behaviour.as_str()),
                ));
            }
            if self.window_steps == 0 {
                return Err(ModelError::setting("target.window_steps", "expected >= 1 step".into()));
            }
        } else if k != 1 {
            return Err(ModelError::setting("target.hits_required", format!("a {} target takes 1 hit, got {k}", self.behaviour.as_str())));
        }
        let v = self.speed_gu_per_step;
        if !(v.is_finite() && v >= 0.0 && v < mav_speed_gu_per_step) {
            return Err(ModelError::setting(
                "target.speed_gu_per_step",
                format!("expected 0 <= speed < the MAVs' speed_gu_per_step ({mav_speed_gu_per_step}), got {v}"),
            ));
        }
        let r = self.reaction_range_gu;
        if !(r.is_finite() && (0.0..=crate::scenario::MAX_LENGTH_GU).contains(&r)) {
            return Err(ModelError::setting("target.reaction_range_gu", format!("expected 0..=1e9 GU, got {r}")));
        }
        Ok(())
    }
}

/// The satellite fix (`fix:` in scenario settings): what the tracker broadcasts. The defaults relay
/// the truth exactly, every step (the paper's tracker).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FixSettings {
    /// A fix is taken every this many steps (at steps 0, P, 2P, ...). Steps, >= 1; default 1.
    pub period_steps: u32,
    /// A fix taken at step s reaches the MAVs at step s + latency_steps. Steps; default 0.
    pub latency_steps: u32,
    /// Gaussian noise of each horizontal coordinate (x and y; a ground target's height is known),
    /// standard deviation, GU. Default 0.
    pub noise_std_gu: f64,
    /// Probability that a fix is lost (the MAVs keep flying the previous one), 0..=1. The briefing
    /// fix of step 0 is never lost. Default 0.
    pub dropout_probability: f64,
}

impl Default for FixSettings {
    fn default() -> Self {
        FixSettings { period_steps: 1, latency_steps: 0, noise_std_gu: 0.0, dropout_probability: 0.0 }
    }
}

/// Most steps a fix may be late.
pub const MAX_LATENCY_STEPS: u32 = 100_000;

impl FixSettings {
    /// The broadcast is the truth, every step.
    pub fn is_exact(&self) -> bool {
        *self == FixSettings::default()
    }

    pub fn validate(&self) -> Result<(), ModelError> {
        if self.period_steps == 0 || self.period_steps > MAX_LATENCY_STEPS {
            return Err(ModelError::setting("fix.period_steps", format!("expected 1..={MAX_LATENCY_STEPS}, got {}", self.period_steps)));
        }
        if self.latency_steps > MAX_LATENCY_STEPS {
            return Err(ModelError::setting("fix.latency_steps", format!("expected 0..={MAX_LATENCY_STEPS}, got {}", self.latency_steps)));
        }
        let n = self.noise_std_gu;
        if !(n.is_finite() && (0.0..=crate::scenario::MAX_LENGTH_GU).contains(&n)) {
            return Err(ModelError::setting("fix.noise_std_gu", format!("expected 0..=1e9 GU, got {n}")));
        }
        if !(0.0..=1.0).contains(&self.dropout_probability) {
            return Err(ModelError::setting("fix.dropout_probability", format!("expected 0..=1, got {}", self.dropout_probability)));
        }
        Ok(())
    }
}

/// The satellite fix of one test: feed it the truth of every step in order, get the position the
/// MAVs fly. Each fix's loss and noise are drawn from its own stream (the episode seed and the fix's
/// step), so a tracker that sees only some of the steps still broadcasts what the offline path flies.
#[derive(Debug, Clone, PartialEq)]
pub struct Fix {
    settings: FixSettings,
    seed: u64,
    /// Truths of steps not yet delivered, (step, position), oldest first.
    pending: VecDeque<(u32, DVec3)>,
    /// Step of the fix the MAVs fly now, and its position.
    held_step: u32,
    held: DVec3,
    last_step: Option<u32>,
}

impl Fix {
    pub fn new(settings: &FixSettings, episode_seed: u64) -> Self {
        Fix {
            settings: settings.clone(),
            seed: derive_seed(episode_seed, "fix", &[]),
            pending: VecDeque::new(),
            held_step: 0,
            held: DVec3::ZERO,
            last_step: None,
        }
    }

    /// Was the fix of step `s` lost, and its noise (x, y)? Draw order: loss, then two uniforms for
    /// a Box-Muller pair.
    fn draws(&self, s: u32) -> (bool, f64, f64) {
        let mut rng = ModelRng::from_seed(derive_seed(self.seed, "fix-step", &[s as u64]));
        let lost = rng.chance(self.settings.dropout_probability);
        let sd = self.settings.noise_std_gu;
        if sd == 0.0 {
            return (lost, 0.0, 0.0);
        }
        let (u1, u2) = (rng.unit(), rng.unit());
        let r = libm::sqrt(-2.0 * libm::log(1.0 - u1)) * sd;
        let a = 2.0 * std::f64::consts::PI * u2;
        (lost, r * libm::cos(a), r * libm::sin(a))
    }

    fn measured(&self, s: u32, truth: DVec3) -> DVec3 {
        let (_, nx, ny) = self.draws(s);
        DVec3::new(truth.x + nx, truth.y + ny, truth.z)
    }

    /// The truth at step `step` (steps completed; 0 = the start); returns the broadcast the MAVs fly
    /// at this step: the newest fix taken at a multiple of `period_steps`, at least `latency_steps`
    /// old and not lost, or the briefing fix of step 0. A step before the last starts a new test.
    pub fn observe(&mut self, step: u32, truth: DVec3) -> DVec3 {
        if self.settings.is_exact() {
            return truth;
        }
        if self.last_step.is_none_or(|l| step < l) {
            self.pending.clear();
            self.held_step = step;
            self.held = self.measured(step, truth);
            self.last_step = Some(step);
            return self.held;
        }
        self.last_step = Some(step);
        let (p, latency) = (self.settings.period_steps, self.settings.latency_steps);
        if step.is_multiple_of(p) && step > self.held_step && self.pending.back().is_none_or(|&(s, _)| s < step) {
            self.pending.push_back((step, truth));
        }
        let Some(due) = step.checked_sub(latency) else { return self.held };
        // The newest deliverable fix that was not lost wins; older ones are then never needed.
        let newest = self.pending.iter().rposition(|&(s, _)| s <= due && !self.draws(s).0);
        if let Some(i) = newest {
            let (s, t) = self.pending[i];
            self.held = self.measured(s, t);
            self.held_step = s;
            self.pending.drain(..=i);
        }
        while self.pending.front().is_some_and(|&(s, _)| s <= due) {
            // Lost fixes that are due.
            self.pending.pop_front();
        }
        self.held
    }
}

/// The target of one test as the rules see it: where it is, its hits, whether it is neutralised,
/// and the fix the MAVs fly.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetState {
    /// True centre, GU.
    pub position: DVec3,
    /// Steps of the hits still within the window, oldest first.
    recent_hits: VecDeque<u32>,
    /// Hits so far (a detonation within the success radius).
    pub hits: u32,
    pub neutralised: bool,
    fix: Fix,
    /// The fix the MAVs fly at the current step.
    pub broadcast: DVec3,
}

impl TargetState {
    pub fn new(s: &ScenarioSettings, seed: u64, position: DVec3) -> Self {
        let mut fix = Fix::new(&s.fix, seed);
        let broadcast = fix.observe(0, position);
        TargetState { position, recent_hits: VecDeque::new(), hits: 0, neutralised: false, fix, broadcast }
    }

    /// Does the target change during a test (it moves, or the fix is not the truth)?
    pub fn dynamic(s: &ScenarioSettings) -> bool {
        s.target.behaviour.moves() || !s.fix.is_exact()
    }

    /// A hit at `step`: neutralised when `hits_required` hits fall within `window_steps`.
    pub fn hit(&mut self, s: &TargetSettings, step: u32) {
        self.hits += 1;
        let k = s.hits_required();
        if k <= 1 {
            self.neutralised = true;
            return;
        }
        while self.recent_hits.front().is_some_and(|&h| step - h >= s.window_steps) {
            self.recent_hits.pop_front();
        }
        self.recent_hits.push_back(step);
        self.neutralised |= self.recent_hits.len() as u32 >= k;
    }

    /// The end of step `step` of a test that goes on: a moving target moves away from the nearest
    /// flying MAV in range (`flying` gives their centres), then the fix observes it.
    pub fn advance(&mut self, s: &ScenarioSettings, step: u32, flying: impl Iterator<Item = DVec3>) {
        if s.target.behaviour.moves() {
            self.position = flee(s, self.position, flying);
        }
        self.broadcast = self.fix.observe(step, self.position);
    }
}

/// One step of a moving target: away (on the ground) from the nearest MAV whose centre is within
/// the reaction range (the lower index on ties), else it stays. It tries the straight way, then 45
/// degrees left, right, then 90 degrees left, right, and takes the first that keeps its sphere
/// inside the arena and clear of every building footprint; if none does, it stays.
pub fn flee(s: &ScenarioSettings, target: DVec3, flying: impl Iterator<Item = DVec3>) -> DVec3 {
    let t = &s.target;
    if t.speed_gu_per_step == 0.0 {
        return target;
    }
    let range_sq = t.reaction_range_gu * t.reaction_range_gu;
    let mut nearest: Option<(f64, DVec3)> = None;
    for p in flying {
        let d = p.distance_squared(target);
        if d <= range_sq && nearest.is_none_or(|(best, _)| d < best) {
            nearest = Some((d, p));
        }
    }
    let Some((_, mav)) = nearest else { return target };
    let (dx, dy) = (target.x - mav.x, target.y - mav.y);
    let len = (dx * dx + dy * dy).sqrt();
    // Straight above: flee towards +x.
    let (ux, uy) = if len > 0.0 { (dx / len, dy / len) } else { (1.0, 0.0) };
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let ways = [(ux, uy), (h * (ux - uy), h * (ux + uy)), (h * (ux + uy), h * (uy - ux)), (-uy, ux), (uy, -ux)];
    let r = s.target_radius_gu;
    let map = s.world.map();
    for (wx, wy) in ways {
        let x = target.x + wx * t.speed_gu_per_step;
        let y = target.y + wy * t.speed_gu_per_step;
        let inside = x >= r && x <= s.arena_x_gu - r && y >= r && y <= s.arena_y_gu - r;
        if inside && map.nearest_footprint(x, y, r).is_none() {
            return DVec3::new(x, y, target.z);
        }
    }
    target
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_fix_is_the_truth() {
        let mut f = Fix::new(&FixSettings::default(), 3);
        for k in 0..10 {
            let t = DVec3::new(k as f64, 2.0, 15.0);
            assert_eq!(f.observe(k, t), t);
        }
    }

    #[test]
    fn a_late_fix_is_the_truth_of_latency_steps_ago_taken_every_period() {
        let settings = FixSettings { period_steps: 2, latency_steps: 3, ..Default::default() };
        let mut f = Fix::new(&settings, 3);
        let truth = |k: u32| DVec3::new(k as f64, 0.0, 15.0);
        let got: Vec<f64> = (0..10).map(|k| f.observe(k, truth(k)).x).collect();
        // Fixes at 0 (briefing), 2, 4, 6 arrive at 0, 5, 7, 9.
        assert_eq!(got, [0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 2.0, 4.0, 4.0, 6.0]);
        // A new test (step 0 again) starts afresh.
        assert_eq!(f.observe(0, truth(7)).x, 7.0);
    }

    #[test]
    fn lost_fixes_keep_the_last_one_and_noise_has_its_spread() {
        let lossy = FixSettings { dropout_probability: 0.5, ..Default::default() };
        let mut f = Fix::new(&lossy, 9);
        let mut updates = 0;
        let mut last = f.observe(0, DVec3::ZERO);
        for k in 1..2000 {
            let now = f.observe(k, DVec3::new(k as f64, 0.0, 0.0));
            assert!(now.x == k as f64 || now == last, "either this step's fix or the previous broadcast");
            updates += (now != last) as u32;
            last = now;
        }
        assert!((850..1150).contains(&updates), "{updates}");
        let noisy = FixSettings { noise_std_gu: 10.0, ..Default::default() };
        let mut f = Fix::new(&noisy, 9);
        let errors: Vec<DVec3> = (0..4000).map(|k| f.observe(k, DVec3::new(500.0, 300.0, 15.0)) - DVec3::new(500.0, 300.0, 15.0)).collect();
        let sd = (errors.iter().map(|e| e.x * e.x).sum::<f64>() / errors.len() as f64).sqrt();
        assert!((sd - 10.0).abs() < 0.5, "{sd}");
        assert!(errors.iter().all(|e| e.z == 0.0), "the height is known");
    }

    #[test]
    fn a_tracker_that_misses_steps_broadcasts_what_offline_flies() {
        let s = FixSettings { period_steps: 3, latency_steps: 4, noise_std_gu: 5.0, dropout_probability: 0.3 };
        let mut all = Fix::new(&s, 11);
        let mut some = Fix::new(&s, 11);
        let truth = |k: u32| DVec3::new(k as f64 * 0.5, 100.0, 15.0);
        for k in 0..300 {
            let full = all.observe(k, truth(k));
            // `some` misses every step that is neither a fix step nor a multiple of 5.
            if k % 3 == 0 || k % 5 == 0 {
                assert_eq!(some.observe(k, truth(k)), full, "step {k}");
            }
        }
    }

    #[test]
    fn hits_neutralise_within_the_window_only() {
        let robust = TargetSettings { behaviour: Behaviour::Robust, window_steps: 10, ..Default::default() };
        let s = ScenarioSettings { target: robust.clone(), ..Default::default() };
        let mut t = TargetState::new(&s, 1, DVec3::new(500.0, 300.0, 15.0));
        t.hit(&robust, 5);
        assert!(!t.neutralised);
        t.hit(&robust, 15);
        assert!(!t.neutralised, "10 steps apart is outside a window of 10");
        t.hit(&robust, 24);
        assert!(t.neutralised && t.hits == 3);
        let mut once = TargetState::new(&ScenarioSettings::default(), 1, DVec3::ZERO);
        once.hit(&TargetSettings::default(), 1);
        assert!(once.neutralised);
    }

    #[test]
    fn an_escaping_target_flees_the_nearest_mav_slowly_and_stays_in_the_arena() {
        let s = ScenarioSettings { target: TargetSettings { behaviour: Behaviour::Escaping, ..Default::default() }, ..Default::default() };
        let t = DVec3::new(500.0, 300.0, 15.0);
        assert_eq!(flee(&s, t, [DVec3::new(900.0, 300.0, 100.0)].into_iter()), t, "out of range");
        let moved = flee(&s, t, [DVec3::new(450.0, 300.0, 100.0), DVec3::new(500.0, 200.0, 50.0)].into_iter());
        assert_eq!(moved, DVec3::new(501.5, 300.0, 15.0), "away from the nearer one");
        // Cornered against the east wall: it slides along it.
        let wall = DVec3::new(985.0, 300.0, 15.0);
        let slid = flee(&s, wall, [DVec3::new(900.0, 300.0, 100.0)].into_iter());
        assert!(slid.x <= 985.0 && (slid.y - 300.0).abs() > 0.5, "{slid}");
    }

    #[test]
    fn settings_are_checked() {
        let bad = TargetSettings { behaviour: Behaviour::Static, hits_required: Some(2), ..Default::default() };
        assert!(bad.validate(3.0, 4).unwrap_err().to_string().contains("target.hits_required"));
        let bad = TargetSettings { behaviour: Behaviour::Cooperative, hits_required: Some(5), ..Default::default() };
        assert!(bad.validate(3.0, 4).unwrap_err().to_string().contains("team_size"));
        let bad = TargetSettings { speed_gu_per_step: 3.0, ..Default::default() };
        assert!(bad.validate(3.0, 4).unwrap_err().to_string().contains("target.speed_gu_per_step"));
        assert!(FixSettings { period_steps: 0, ..Default::default() }.validate().unwrap_err().to_string().contains("fix.period_steps"));
        assert!(FixSettings { dropout_probability: 1.5, ..Default::default() }.validate().is_err());
    }
}
