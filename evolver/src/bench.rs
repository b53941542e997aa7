//! `mav-evolve bench`: MAV-steps per second of real evolution generations, on one thread and on all.

use std::time::Instant;

use anyhow::Result;
use serde::Serialize;

use mavteam_core::batch::Isa;

use crate::config::EvolutionConfig;
use crate::ga::{evaluate_generation_with, initial_population, next_population, EvalPath};

#[derive(Debug, Clone, Serialize)]
pub struct BenchFigure {
    pub path: EvalPath,
    /// Instruction set of the batched path.
    pub isa: Isa,
    pub lanes: usize,
    pub threads: usize,
    pub generations: u32,
    pub mav_steps: u64,
    pub seconds: f64,
    pub mav_steps_per_s: f64,
    pub seconds_per_generation: f64,
    /// seconds_per_generation x the config's generations.
    pub projected_replication_s: f64,
}

/// Evolve `generations` generations of replication 0 from scratch on a pool of `threads` threads,
/// flying the episodes on `path`.
pub fn measure(config: &EvolutionConfig, generations: u32, threads: usize, path: EvalPath, isa: Isa) -> Result<BenchFigure> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let (mav_steps, seconds) = pool.install(|| {
        let mut population = initial_population(config, 0);
        let mut mav_steps = 0u64;
        let started = Instant::now();
        for g in 0..generations {
            let evaluations = evaluate_generation_with(path, isa, config, 0, g, &population);
            mav_steps += evaluations.iter().map(|e| e.mav_steps).sum::<u64>();
            population = next_population(config, 0, g, &population, &evaluations);
        }
        (mav_steps, started.elapsed().as_secs_f64())
    });
    let per_gen = seconds / generations.max(1) as f64;
    Ok(BenchFigure {
        path,
        isa,
        lanes: isa.lanes(),
        threads,
        generations,
        mav_steps,
        seconds,
        mav_steps_per_s: mav_steps as f64 / seconds.max(1e-9),
        seconds_per_generation: per_gen,
        projected_replication_s: per_gen * config.ga.generations as f64,
    })
}
