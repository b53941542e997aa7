//! `mav-evolve ablate`: evolve each config (all its replications), fly every replication's best
//! genome on held-out episodes with the users' team size, and tabulate success rates with 95%
//! confidence intervals (docs/reproduction.md, "Teams that hit").

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use mavteam_core::GenomeFile;
use serde::Serialize;

use crate::config::EvolutionConfig;
use crate::evaluate::{evaluate, wilson95, HeldOut};
use crate::run::{evolve, RunOptions};

#[derive(Debug, Clone, Serialize)]
pub struct AblationRow {
    pub config: String,
    pub replications: Vec<HeldOut>,
    /// All replications' held-out episodes pooled.
    pub pooled_successes: u64,
    pub pooled_episodes: u64,
    pub pooled_ci95: [f64; 2],
    /// The run's overall best (chosen on validation episodes, before the held-out ones).
    pub best: HeldOut,
    pub best_genome: PathBuf,
}

pub struct AblationOptions {
    pub out: PathBuf,
    pub episodes: u64,
    pub first_seed: u64,
    pub team_size: usize,
    pub progress: bool,
}

fn held_out(genome: &Path, config: &EvolutionConfig, o: &AblationOptions) -> Result<HeldOut> {
    let network = GenomeFile::load(genome)?.network();
    let mut settings = config.scenario.clone();
    settings.team_size = o.team_size;
    Ok(evaluate(&settings, &config.fitness, &network, o.first_seed, o.episodes))
}

/// Run the ablation; resumes runs already (partly) in `out`.
pub fn ablate(configs: &[PathBuf], o: &AblationOptions) -> Result<Vec<AblationRow>> {
    let mut rows = Vec::new();
    for path in configs {
        let name = path.file_stem().context("config file name")?.to_string_lossy().into_owned();
        let config = EvolutionConfig::load(path)?;
        let dir = o.out.join(&name);
        let opts = RunOptions { out: dir.clone(), resume: true, progress: o.progress, timing: true, stop_after: None, only_replication: None };
        evolve(&config, &opts).with_context(|| format!("evolving {}", path.display()))?;
        let replications =
            (0..config.ga.replications).map(|r| held_out(&dir.join(format!("rep_{r}/best.genome.json")), &config, o)).collect::<Result<Vec<_>>>()?;
        let pooled_successes = replications.iter().map(|h| h.successes).sum();
        let pooled_episodes = replications.iter().map(|h| h.episodes).sum();
        let best_genome = dir.join("best.genome.json");
        rows.push(AblationRow {
            config: name,
            pooled_ci95: wilson95(pooled_successes, pooled_episodes),
            pooled_successes,
            pooled_episodes,
            replications,
            best: held_out(&best_genome, &config, o)?,
            best_genome,
        });
    }
    Ok(rows)
}

fn pct(x: f64) -> String {
    format!("{:.1}%", 100.0 * x)
}

/// The table as Markdown.
pub fn markdown(rows: &[AblationRow], o: &AblationOptions) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Held-out success of {}-MAV teams on {} episodes (seeds {}..{}) per genome; 95% Wilson intervals.\n",
        o.team_size,
        o.episodes,
        o.first_seed,
        o.first_seed + o.episodes - 1
    );
    let _ = writeln!(s, "| config | success of each replication's best | pooled | 95% CI (pooled) | overall best | 95% CI (best) |");
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for r in rows {
        let each: Vec<String> = r.replications.iter().map(|h| pct(h.success_rate)).collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} | [{}, {}] | {} | [{}, {}] |",
            r.config,
            each.join(", "),
            pct(r.pooled_successes as f64 / r.pooled_episodes.max(1) as f64),
            pct(r.pooled_ci95[0]),
            pct(r.pooled_ci95[1]),
            pct(r.best.success_rate),
            pct(r.best.ci95[0]),
            pct(r.best.ci95[1])
        );
    }
    s
}
