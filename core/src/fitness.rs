//! Team evaluation and the paper's fitness, equation (1): f = -alpha + beta (section IV).
//!
//! alpha: mean over the tests of the distance (GU) between the target and the team member detonated
//! closest to it; beta: mean energy (FU) that member retained. Where nothing detonated the paper sets
//! 1386.54 GU and 0 FU; whether that applies per test or only when no test of the whole set had a
//! detonation is unclear, so it is [`NoDetonation`] (docs/model.md, "Equation (1)").

use serde::{Deserialize, Serialize};

use crate::controller::Network;
use crate::episode::{run_episode, Cause, Detonation, Mav, World};
use crate::scenario::ScenarioSettings;
use crate::sensors::ARENA_DIAGONAL_GU;

/// How a test without any detonation enters alpha and beta.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum NoDetonation {
    /// Every test without a detonation counts 1386.54 GU and 0 FU; alpha and beta average all tests.
    #[default]
    PerTest,
    /// alpha and beta average only the tests that had a detonation; 1386.54 and 0 only when no test
    /// of the set had one (the sentence read literally).
    WholeSet,
}

/// Equation (1)'s settings, plus two terms beyond the paper (off by default). Terms at their
/// default are left out of the serialised settings, so a paper-exact config hashes as before.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FitnessSettings {
    /// Reading of the no-detonation rule. Default `per_test`.
    pub no_detonation: NoDetonation,
    /// alpha of a test (or set) without detonation, GU. Paper: 1386.54.
    pub no_detonation_distance_gu: f64,
    /// Beyond the paper: added to f times the share of the tests that hit (fitness points). Default 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub success_bonus: f64,
    /// Beyond the paper: subtracted from f per MAV that exited, averaged over the tests (fitness points
    /// per MAV). Default 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub exit_penalty: f64,
    /// Beyond the paper: subtracted from f per MAV that crashed into a building, averaged over the
    /// tests (fitness points per MAV). Default 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub crash_penalty: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl Default for FitnessSettings {
    fn default() -> Self {
        FitnessSettings {
            no_detonation: NoDetonation::PerTest,
            no_detonation_distance_gu: ARENA_DIAGONAL_GU,
            success_bonus: 0.0,
            exit_penalty: 0.0,
            crash_penalty: 0.0,
        }
    }
}

/// Summary of one test as the GA needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestSummary {
    pub success: bool,
    /// (distance GU, energy FU) of the closest detonation.
    pub closest: Option<(f64, u32)>,
    /// MAVs per end cause, indexed by [`Cause::index`].
    pub causes: [u32; Cause::COUNT],
    /// MAV-steps simulated.
    pub mav_steps: u64,
    /// Hits on the target (a detonation within the success radius).
    pub hits: u32,
}

impl TestSummary {
    pub fn of(world: &World) -> Self {
        TestSummary::from_parts(world.progress.success, world.closest_detonation(), world.progress.target.hits, &world.mavs)
    }

    /// From an episode's end: success, closest detonation, hits and the MAVs' end states.
    pub fn from_parts(success: bool, closest: Option<&Detonation>, hits: u32, mavs: &[Mav]) -> Self {
        let mut causes = [0u32; Cause::COUNT];
        let mut mav_steps = 0u64;
        for m in mavs {
            if let Some(c) = m.cause {
                causes[c.index()] += 1;
            }
            mav_steps += m.steps as u64;
        }
        TestSummary { success, closest: closest.map(|d| (d.distance_gu, d.energy_fu)), causes, mav_steps, hits }
    }
}

/// A team's evaluation over its tests.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TeamEvaluation {
    pub fitness: f64,
    /// GU.
    pub alpha: f64,
    /// FU.
    pub beta: f64,
    pub tests: u32,
    pub successes: u32,
    /// MAVs per end cause summed over the tests, indexed by [`Cause::index`].
    pub causes: [u32; Cause::COUNT],
    pub mav_steps: u64,
    /// Hits on the target summed over the tests.
    pub hits: u32,
}

impl TeamEvaluation {
    pub fn success_rate(&self) -> f64 {
        self.successes as f64 / self.tests.max(1) as f64
    }

    pub fn cause_count(&self, c: Cause) -> u32 {
        self.causes[c.index()]
    }
}

/// Equation (1) over a set of test summaries.
pub fn evaluate_tests(tests: &[TestSummary], settings: &FitnessSettings) -> TeamEvaluation {
    let mut causes = [0u32; Cause::COUNT];
    let mut mav_steps = 0;
    let mut successes = 0;
    let mut hits = 0;
    let (mut sum_d, mut sum_e, mut detonating_tests) = (0.0, 0.0, 0u32);
    for t in tests {
        for (total, c) in causes.iter_mut().zip(t.causes) {
            *total += c;
        }
        mav_steps += t.mav_steps;
        successes += t.success as u32;
        hits += t.hits;
        if let Some((d, e)) = t.closest {
            sum_d += d;
            sum_e += e as f64;
            detonating_tests += 1;
        }
    }
    let n = tests.len() as f64;
    let (alpha, beta) = match settings.no_detonation {
        NoDetonation::PerTest => {
            let missing = (tests.len() as u32 - detonating_tests) as f64;
            ((sum_d + missing * settings.no_detonation_distance_gu) / n, sum_e / n)
        }
        NoDetonation::WholeSet if detonating_tests == 0 => (settings.no_detonation_distance_gu, 0.0),
        NoDetonation::WholeSet => (sum_d / detonating_tests as f64, sum_e / detonating_tests as f64),
    };
    let mut fitness = -alpha + beta;
    if settings.success_bonus != 0.0 {
        fitness += settings.success_bonus * successes as f64 / n;
    }
    if settings.exit_penalty != 0.0 {
        fitness -= settings.exit_penalty * causes[Cause::Exited.index()] as f64 / n;
    }
    if settings.crash_penalty != 0.0 {
        fitness -= settings.crash_penalty * causes[Cause::Crashed.index()] as f64 / n;
    }
    TeamEvaluation { fitness, alpha, beta, tests: tests.len() as u32, successes, causes, mav_steps, hits }
}

/// Fly a team (clones of `network`) through one test per seed and score it.
pub fn evaluate_team(scenario: &ScenarioSettings, network: &Network, seeds: &[u64], fitness: &FitnessSettings) -> TeamEvaluation {
    let tests: Vec<TestSummary> = seeds.iter().map(|&seed| TestSummary::of(&run_episode(scenario, network, seed, None))).collect();
    evaluate_tests(&tests, fitness)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn test(closest: Option<(f64, u32)>) -> TestSummary {
        let success = matches!(closest, Some((d, _)) if d <= 15.0);
        TestSummary { success, closest, causes: [0; Cause::COUNT], mav_steps: 10, hits: success as u32 }
    }

    #[test]
    fn per_test_penalises_each_test_without_detonation() {
        let tests = [test(Some((10.0, 800))), test(None)];
        let e = evaluate_tests(&tests, &FitnessSettings::default());
        assert_eq!(e.alpha, (10.0 + 1386.54) / 2.0);
        assert_eq!(e.beta, 400.0);
        assert_eq!(e.fitness, -e.alpha + e.beta);
        assert_eq!(e.successes, 1);
        assert_eq!(e.mav_steps, 20);
    }

    #[test]
    fn success_bonus_and_exit_penalty() {
        let mut hit = test(Some((10.0, 800)));
        hit.causes[Cause::Exited.index()] = 2;
        let settings = FitnessSettings { success_bonus: 2000.0, exit_penalty: 100.0, ..Default::default() };
        let e = evaluate_tests(&[hit, test(None)], &settings);
        let paper = evaluate_tests(&[hit, test(None)], &FitnessSettings::default());
        assert_eq!(e.fitness, paper.fitness + 2000.0 * 0.5 - 100.0 * 2.0 / 2.0);
        // At their defaults the new terms leave the serialised settings as the paper's.
        let json = serde_json::to_string(&FitnessSettings::default()).unwrap();
        assert!(!json.contains("success_bonus") && !json.contains("exit_penalty"), "{json}");
    }

    #[test]
    fn whole_set_penalises_only_a_set_without_detonation() {
        let settings = FitnessSettings { no_detonation: NoDetonation::WholeSet, ..Default::default() };
        let e = evaluate_tests(&[test(Some((10.0, 800))), test(None)], &settings);
        assert_eq!((e.alpha, e.beta), (10.0, 800.0));
        let none = evaluate_tests(&[test(None), test(None)], &settings);
        assert_eq!((none.alpha, none.beta, none.fitness), (1386.54, 0.0, -1386.54));
    }
}
