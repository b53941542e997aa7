//! The end-of-step rules, written once (docs/model.md, "A step"): detonations and hits, exits,
//! crashes into buildings, MAV-MAV collisions, energy, the end of the test, their priority and tie
//! rules. Both paths call [`Progress::resolve`]: the scalar [`crate::episode::World::step`] (the sim
//! node and the reference evaluation) and the batched [`crate::batch`] runner, after their motion
//! pass has moved every flying MAV (the kernel's arithmetic) and found what happened to each.
//!
//! Priority within a step, for one MAV: detonated (it did not move) > exited (its centre left the
//! arena box) > crashed (its segment entered a building) > collided > out of energy. A MAV that
//! exited or crashed takes no part in the step's collisions. Collisions are tested pair by pair on
//! the movers still flying; two whose segments came closer than `collision_distance_gu` both end
//! `collided`, whatever else they collided with. A mover that can no longer pay for a move ends
//! `out_of_energy` unless it collided. A detonation within `success_radius_gu` of the target's true
//! centre is a hit ([`TargetState::hit`]: one neutralises the paper's target, `hits_required`
//! within `window_steps` a robust or cooperative one). Then the test ends if the target is
//! neutralised, or no MAV flies, or `max_steps` are done; MAVs still flying then end `survived`.
//! Otherwise a moving target moves ([`crate::target::flee`], from the MAVs' end-of-step centres)
//! and the satellite fix observes it: what the MAVs sense at the next step.
//!
//! The rules do not depend on the order in which a path reports its events: the closest detonation
//! is the one nearest the target, the earlier step then the lower MAV index winning ties.

use glam::DVec3;

use crate::episode::{Cause, Detonation};
use crate::kernel;
use crate::scenario::{Scenario, ScenarioSettings};
use crate::target::TargetState;

/// What the motion pass found for one flying MAV this step, beyond "moved and flies on".
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// It detonated where it stood (no move, no energy spent).
    Detonated(Detonation),
    /// It moved, and its centre is outside the arena box.
    Exited,
    /// It moved, inside the arena, and its step segment entered a building.
    Crashed,
    /// It moved, inside the arena and clear of buildings, and cannot pay for another move.
    Exhausted,
}

/// A path's team, as the rules see it.
pub trait Team {
    /// Start and end of MAV `m`'s segment this step (asked only of MAVs that moved and still fly).
    fn segment(&self, m: usize) -> (DVec3, DVec3);
    /// MAV `m` ends with `cause` at step `step` (steps counted from 1).
    fn end(&mut self, m: usize, cause: Cause, step: u32);
}

/// The rules' state of one test: step count, hit, end, closest detonation, who flies, and when each
/// pair of MAVs must next be tested for a collision.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// Steps completed.
    pub step: u32,
    /// The target is neutralised.
    pub success: bool,
    pub ended: bool,
    /// The detonation closest to the target so far.
    pub closest: Option<Detonation>,
    flying: Vec<bool>,
    flying_count: usize,
    /// Per pair (a < b, row-major a * team + b): the first step at which it must be tested again. A
    /// pair whose start-of-step gap is at least `collision_distance + 2 * speed + 1` GU cannot touch
    /// within the step, nor in the steps it takes the gap to close by 2 * speed per step: those tests
    /// would be false, so they are skipped (the same results, far fewer tests in large teams).
    pair_due: Vec<u32>,
    next_pair_check: u32,
    /// Scratch: MAVs that collided this step, out-of-energy candidates.
    collided: Vec<bool>,
    exhausted: Vec<usize>,
    /// The target: true centre, hits, the fix the MAVs fly.
    pub target: TargetState,
    /// The target moves or its fix is not the truth: it is advanced every step.
    dynamic: bool,
}

impl Progress {
    pub fn new(s: &ScenarioSettings, scenario: &Scenario) -> Self {
        let team_size = scenario.starts.len();
        Progress {
            step: 0,
            success: false,
            ended: false,
            closest: None,
            flying: vec![true; team_size],
            flying_count: team_size,
            pair_due: vec![0; team_size * team_size],
            next_pair_check: 0,
            collided: vec![false; team_size],
            exhausted: Vec::new(),
            target: TargetState::new(s, scenario.seed, scenario.target),
            dynamic: TargetState::dynamic(s),
        }
    }

    /// Back to the start of another test of the same team size, keeping the allocations.
    pub fn reset(&mut self, s: &ScenarioSettings, scenario: &Scenario) {
        self.target = TargetState::new(s, scenario.seed, scenario.target);
        let n = self.flying.len();
        self.step = 0;
        self.success = false;
        self.ended = false;
        self.closest = None;
        self.flying.fill(true);
        self.flying_count = n;
        self.pair_due.fill(0);
        self.next_pair_check = 0;
        self.collided.fill(false);
        self.exhausted.clear();
    }

    pub fn flying(&self, m: usize) -> bool {
        self.flying[m]
    }

    fn end<T: Team>(&mut self, team: &mut T, m: usize, cause: Cause, step: u32) {
        if self.flying[m] {
            self.flying[m] = false;
            self.flying_count -= 1;
            team.end(m, cause, step);
        }
    }

    /// Apply one step's rules to the motion pass's `events` (MAV index, event; any order, at most
    /// one per MAV). Returns whether the test ended.
    #[inline]
    pub fn resolve<T: Team>(&mut self, s: &ScenarioSettings, events: &[(usize, Event)], team: &mut T) -> bool {
        if self.ended {
            return true;
        }
        let step = self.step + 1;
        // Most steps of most tests: no event, no pair due for a collision test, not the last step.
        let ended = if events.is_empty() && self.next_pair_check > step && step < s.max_steps {
            self.step = step;
            false
        } else {
            self.resolve_step(s, events, team, step)
        };
        if !ended && self.dynamic {
            let flying = &self.flying;
            self.target.advance(s, step, (0..flying.len()).filter(|&m| flying[m]).map(|m| team.segment(m).1));
        }
        ended
    }

    fn resolve_step<T: Team>(&mut self, s: &ScenarioSettings, events: &[(usize, Event)], team: &mut T, step: u32) -> bool {
        self.exhausted.clear();
        for &(m, event) in events {
            match event {
                Event::Detonated(d) => {
                    if d.distance_gu <= s.success_radius_gu {
                        self.target.hit(&s.target, step);
                        self.success = self.target.neutralised;
                    }
                    let better = match &self.closest {
                        None => true,
                        Some(b) => d.distance_gu < b.distance_gu || (d.distance_gu == b.distance_gu && (d.step, d.mav) < (b.step, b.mav)),
                    };
                    if better {
                        self.closest = Some(d);
                    }
                    self.end(team, m, Cause::Detonated, step);
                }
                Event::Exited => self.end(team, m, Cause::Exited, step),
                Event::Crashed => self.end(team, m, Cause::Crashed, step),
                Event::Exhausted => self.exhausted.push(m),
            }
        }
        self.collisions(s, step, team);
        let exhausted = std::mem::take(&mut self.exhausted);
        for &m in &exhausted {
            self.end(team, m, Cause::OutOfEnergy, step);
        }
        self.exhausted = exhausted;
        self.step = step;
        if self.success || self.flying_count == 0 || step >= s.max_steps {
            for m in 0..self.flying.len() {
                self.end(team, m, Cause::Survived, step);
            }
            self.ended = true;
        }
        self.ended
    }

    /// MAV-MAV collisions among the movers still flying (closest approach of the two segments).
    fn collisions<T: Team>(&mut self, s: &ScenarioSettings, step: u32, team: &mut T) {
        if self.next_pair_check > step {
            return;
        }
        let n = self.flying.len();
        let limit_sq = s.collision_distance_gu * s.collision_distance_gu;
        let near = s.collision_distance_gu + 2.0 * s.speed_gu_per_step + 1.0;
        let mut next_check = u32::MAX;
        let mut any = false;
        for a in 0..n {
            if !self.flying[a] {
                continue;
            }
            for b in a + 1..n {
                if !self.flying[b] {
                    continue;
                }
                let due = &mut self.pair_due[a * n + b];
                if *due > step {
                    next_check = next_check.min(*due);
                    continue;
                }
                let (a0, a1) = team.segment(a);
                let (b0, b1) = team.segment(b);
                let gap = a0.distance(b0);
                if gap < near {
                    if kernel::closest_approach_sq::<f64>(a0.into(), a1.into(), b0.into(), b1.into()) < limit_sq {
                        self.collided[a] = true;
                        self.collided[b] = true;
                        any = true;
                    }
                    *due = step + 1;
                } else {
                    // The gap closes by at most 2 * speed per step.
                    let safe_steps = ((gap - near) / (2.0 * s.speed_gu_per_step)).floor() as u32;
                    *due = step + 1 + safe_steps;
                }
                next_check = next_check.min(*due);
            }
        }
        self.next_pair_check = next_check;
        if any {
            for m in 0..n {
                if std::mem::take(&mut self.collided[m]) {
                    self.end(team, m, Cause::Collided, step);
                }
            }
        }
    }
}
