//! `mav-evolve evaluate`: held-out success rate of a genome. Episode seeds are `seed, seed+1, ...`
//! used directly; evolution and validation seeds are 64-bit hashes (`derive_seed`), so the two sets
//! do not meet in practice.

use std::collections::BTreeMap;

use mavteam_core::fitness::{evaluate_tests, TestSummary};
use mavteam_core::{run_episode, Cause, FitnessSettings, Network, ScenarioSettings};
use rayon::prelude::*;
use serde::Serialize;

/// The JSON `evaluate` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeldOut {
    pub episodes: u64,
    pub first_seed: u64,
    pub team_size: usize,
    pub successes: u64,
    pub success_rate: f64,
    /// Wilson score interval, 95%.
    pub ci95: [f64; 2],
    /// MAVs that ended each way, summed over all episodes.
    pub causes: BTreeMap<&'static str, u64>,
    /// Mean over episodes with a detonation of the closest detonation's distance, GU; null if none.
    pub mean_closest_detonation_gu: Option<f64>,
    /// Mean episode length, steps.
    pub mean_steps: f64,
    /// Mean hits on the target per episode (a robust or cooperative target needs several).
    pub mean_hits: f64,
    /// Equation (1) over these episodes as one set of tests, with the settings' fitness section
    /// (the paper's without one): the GA's score of this team on these seeds.
    pub fitness: f64,
    /// Its alpha (GU) and beta (FU).
    pub alpha_gu: f64,
    pub beta_fu: f64,
}

/// Wilson score interval for `k` successes in `n` trials at z = 1.96 (95%).
pub fn wilson95(k: u64, n: u64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let z = 1.959_963_984_540_054_f64;
    let (n, p) = (n as f64, k as f64 / n as f64);
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * ((p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt()) / denom;
    // The exact interval touches 0 (or 1) when k is 0 (or n); rounding must not move it off.
    let lo = if k == 0 { 0.0 } else { (centre - half).max(0.0) };
    let hi = if k as f64 == n { 1.0 } else { (centre + half).min(1.0) };
    [lo, hi]
}

/// Fly `episodes` tests from `first_seed` (in parallel, deterministic) and summarise; `fitness`
/// scores them as one set of tests.
pub fn evaluate(settings: &ScenarioSettings, fitness: &FitnessSettings, network: &Network, first_seed: u64, episodes: u64) -> HeldOut {
    let results: Vec<(TestSummary, u32)> = (0..episodes)
        .into_par_iter()
        .map(|i| {
            let world = run_episode(settings, network, first_seed.wrapping_add(i), None);
            (TestSummary::of(&world), world.steps())
        })
        .collect();
    let successes = results.iter().filter(|(t, _)| t.success).count() as u64;
    let mut causes = BTreeMap::new();
    for c in Cause::ALL {
        causes.insert(c.as_str(), results.iter().map(|(t, _)| t.causes[c.index()] as u64).sum());
    }
    let closest: Vec<f64> = results.iter().filter_map(|(t, _)| t.closest.map(|(d, _)| d)).collect();
    let tests: Vec<TestSummary> = results.iter().map(|(t, _)| *t).collect();
    let score = evaluate_tests(&tests, fitness);
    HeldOut {
        episodes,
        first_seed,
        team_size: settings.team_size,
        successes,
        success_rate: successes as f64 / episodes.max(1) as f64,
        ci95: wilson95(successes, episodes),
        causes,
        mean_closest_detonation_gu: if closest.is_empty() { None } else { Some(closest.iter().sum::<f64>() / closest.len() as f64) },
        mean_steps: results.iter().map(|(_, s)| *s as f64).sum::<f64>() / episodes.max(1) as f64,
        mean_hits: results.iter().map(|(t, _)| t.hits as f64).sum::<f64>() / episodes.max(1) as f64,
        fitness: score.fitness,
        alpha_gu: score.alpha,
        beta_fu: score.beta,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_known_values() {
        // 8 of 10: the textbook interval is about [0.490, 0.943].
        let [lo, hi] = wilson95(8, 10);
        assert!((lo - 0.4902).abs() < 1e-3 && (hi - 0.9433).abs() < 1e-3, "{lo} {hi}");
        assert_eq!(wilson95(0, 100)[0], 0.0);
        assert!(wilson95(100, 100)[1] >= 0.9999999);
    }
}
