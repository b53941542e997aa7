//! `mav-evolve evolve`: replications, output files, checkpoints and resume.
//!
//! Layout of DIR (docs/evolution.md):
//! - `config.json`: the effective config (a resumed run must match it);
//! - `rep_R/stats.csv`, `rep_R/checkpoint.json`, `rep_R/best.genome.json`;
//! - `stats.csv` (all replications), `summary.csv` (averaged), `best.genome.json` (overall).

use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use mavteam_core::evolution::{ValidationRank, SELECTION_GROUP};
use mavteam_core::fitness::{evaluate_tests, TestSummary};
use mavteam_core::genome::settings_hash;
use mavteam_core::rng::derive_seed;
use mavteam_core::{run_episode, Cause, GenomeFile, Network, Provenance, ScenarioSettings, TeamEvaluation};
use serde::{Deserialize, Serialize};

use crate::config::EvolutionConfig;
use crate::ga::{evaluate_generation, final_choice, initial_population, next_population, GenerationStats, Genes};
use crate::table;

/// Options of one `evolve` invocation that do not change its results.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub out: PathBuf,
    pub resume: bool,
    /// Draw a progress bar (only on a terminal).
    pub progress: bool,
    /// Record wall-clock seconds in stats.csv (off: the column is 0 and outputs are byte-identical).
    pub timing: bool,
    /// Stop (as if killed) once this many generations have been run by this invocation; for tests.
    pub stop_after: Option<u32>,
    /// Run only this replication (seeds as in the full run, so its genome is the full run's).
    pub only_replication: Option<u32>,
}

/// The name and version written into provenance.
pub fn tool_name() -> String {
    format!("mav-evolve {}", env!("CARGO_PKG_VERSION"))
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Checkpoint {
    format: String,
    settings_hash: String,
    replication: u32,
    next_generation: u32,
    population: Vec<Vec<f64>>,
}

const CHECKPOINT_FORMAT: &str = "mavteam-checkpoint-1";

/// What one finished replication produced.
#[derive(Debug, Clone)]
pub struct ReplicationResult {
    pub replication: u32,
    pub stats: Vec<GenerationStats>,
    pub best: GenomeFile,
}

/// Result of a whole run.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    pub out: PathBuf,
    pub replications: Vec<ReplicationSummary>,
    pub best_replication: u32,
    pub stopped_early: bool,
}

/// One replication of a run: its number and figures.
#[derive(Debug, Clone, Serialize)]
pub struct ReplicationSummary {
    pub replication: u32,
    #[serde(flatten)]
    pub figures: ReplicationFigures,
}

/// A replication's figures, defined once: what `evolve` prints per replication, a sweep task's
/// record keeps and `sweep.csv` lists (docs/evolution.md).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReplicationFigures {
    /// The best genome's fitness in the last generation.
    pub final_fitness: f64,
    /// Episodes the last generation's best team succeeded in, %.
    pub final_success_pct: f64,
    /// Validation episodes the replication's best genome succeeds in, a share (0..=1).
    pub validation_success_rate: f64,
    /// The best genome's mean fitness over the validation episodes.
    pub validation_fitness: f64,
    /// Share of the validation episodes' MAVs that crashed into a building, % (absent from sweep
    /// records written before it existed).
    #[serde(default, deserialize_with = "number_or_empty")]
    pub validation_crashed_pct: Option<f64>,
}

/// A figure that may be absent: a number, nothing, or an empty CSV cell (which the csv crate hands
/// a flattened field as the text "", where a plain field would see nothing).
fn number_or_empty<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Option<f64>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Cell {
        Number(f64),
        Text(String),
    }
    Ok(match Option::<Cell>::deserialize(d)? {
        Some(Cell::Number(x)) => Some(x),
        Some(Cell::Text(t)) if t.is_empty() => None,
        Some(Cell::Text(t)) => Some(t.parse().map_err(|_| serde::de::Error::custom("expected a number or nothing"))?),
        None => None,
    })
}

/// Write `path` through a temporary file and a rename: a reader sees the old file or the new one, never a part.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    fs::rename(&tmp, path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
}

/// Read a stats.csv written by this tool.
pub fn read_stats(path: &Path) -> Result<Vec<GenerationStats>> {
    table::read(path)
}

/// Run (or resume) one replication. Returns `None` if stopped early by `stop_after`.
fn run_replication(
    config: &EvolutionConfig,
    replication: u32,
    opts: &RunOptions,
    budget: &mut Option<u32>,
    bar: &ProgressBar,
) -> Result<Option<ReplicationResult>> {
    let dir = opts.out.join(format!("rep_{replication}"));
    fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let stats_path = dir.join("stats.csv");
    let checkpoint_path = dir.join("checkpoint.json");
    let best_path = dir.join("best.genome.json");
    let hash = settings_hash(&config.to_value());
    let generations = config.ga.generations;

    if opts.resume && best_path.exists() {
        let stats = read_stats(&stats_path)?;
        if stats.len() == generations as usize {
            bar.inc(generations as u64);
            return Ok(Some(ReplicationResult { replication, stats, best: GenomeFile::load(&best_path)? }));
        }
    }
    let (mut population, mut stats, first) = match (opts.resume, fs::read_to_string(&checkpoint_path)) {
        (true, Ok(text)) => {
            let cp: Checkpoint = serde_json::from_str(&text).with_context(|| format!("{}: not a checkpoint", checkpoint_path.display()))?;
            if cp.format != CHECKPOINT_FORMAT || cp.settings_hash != hash || cp.replication != replication {
                bail!("{}: written by another config or replication (settings_hash {}), cannot resume", checkpoint_path.display(), cp.settings_hash);
            }
            let mut stats = read_stats(&stats_path)?;
            if stats.len() < cp.next_generation as usize {
                bail!("{}: has {} rows, the checkpoint needs {}", stats_path.display(), stats.len(), cp.next_generation);
            }
            stats.truncate(cp.next_generation as usize);
            let population = cp
                .population
                .iter()
                .map(|g| {
                    let expected = config.ga.architecture.genes();
                    if g.len() != expected {
                        bail!("{}: a genome with {} genes, expected {expected} for {}", checkpoint_path.display(), g.len(), config.ga.architecture);
                    }
                    Ok(g.clone())
                })
                .collect::<Result<Vec<Genes>>>()?;
            (population, stats, cp.next_generation)
        }
        _ => (initial_population(config, replication), Vec::new(), 0),
    };
    bar.inc(first as u64);
    write_atomic(&stats_path, &table::to_text(&stats)?)?;
    let mut stats_file = table::Appender::open(&stats_path)?;

    for generation in first..generations {
        if let Some(left) = budget {
            if *left == 0 {
                return Ok(None);
            }
            *left -= 1;
        }
        let started = Instant::now();
        let evaluations = evaluate_generation(config, replication, generation, &population);
        let wall_s = if opts.timing { started.elapsed().as_secs_f64() } else { 0.0 };
        let row = GenerationStats::of(replication, generation, &evaluations, wall_s);
        stats_file.push(&row)?;
        bar.set_message(format!(
            "rep {replication} gen {generation}: best {:.1} mean {:.1} success {:.1}%",
            row.figures.fitness_max, row.figures.fitness_mean, row.figures.success_pct_mean
        ));
        bar.inc(1);
        stats.push(row);
        if generation + 1 == generations {
            let (best_index, selection) = final_choice(config, replication, &population, &evaluations);
            let mut best = genome_file(config, replication, generation, &population[best_index], &evaluations[best_index], &hash);
            if let (Some(s), Some(f)) = (selection, config.ga.final_selection) {
                best.provenance.note = Some(format!(
                    "chosen among the last generation's {} best by {} selection tests: fitness {:.2}, success {:.1}%",
                    f.candidates,
                    f.tests,
                    s.fitness,
                    100.0 * s.success_rate()
                ));
            }
            best.save(&best_path)?;
            let _ = fs::remove_file(&checkpoint_path);
            return Ok(Some(ReplicationResult { replication, stats, best }));
        }
        population = next_population(config, replication, generation, &population, &evaluations);
        let every = config.ga.checkpoint_every;
        if every > 0 && (generation + 1) % every == 0 {
            let cp = Checkpoint {
                format: CHECKPOINT_FORMAT.into(),
                settings_hash: hash.clone(),
                replication,
                next_generation: generation + 1,
                population: population.iter().map(|g| g.to_vec()).collect(),
            };
            write_atomic(&checkpoint_path, serde_json::to_string(&cp)?.as_bytes())?;
        }
    }
    unreachable!("the last generation returns")
}

fn genome_file(config: &EvolutionConfig, replication: u32, generation: u32, genes: &Genes, eval: &TeamEvaluation, hash: &str) -> GenomeFile {
    GenomeFile::of_network(
        &Network::with_architecture(config.ga.architecture, genes.clone()).expect("the GA keeps the gene count"),
        Provenance {
            tool: tool_name(),
            seed: Some(config.ga.seed),
            replication: Some(replication),
            generation: Some(generation),
            fitness: Some(eval.fitness),
            success_rate: Some(eval.success_rate()),
            settings_hash: Some(hash.to_string()),
            settings: Some(config.to_value()),
            note: None,
        },
    )
}

/// The scenario of each group of validation episodes ([`EvolutionConfig::validation_scenario`];
/// `ga.validation_worlds`), drawn once for every replication's validation.
pub fn validation_scenarios(config: &EvolutionConfig) -> Vec<ScenarioSettings> {
    (0..config.ga.validation_episodes.div_ceil(SELECTION_GROUP)).map(|k| config.validation_scenario(k)).collect()
}

/// Validation of a genome on the run's validation seeds (disjoint from evolution's and evaluate's),
/// episode i in `scenarios[i / SELECTION_GROUP]` ([`validation_scenarios`]).
pub fn validate_genome(config: &EvolutionConfig, scenarios: &[ScenarioSettings], network: &Network) -> TeamEvaluation {
    use rayon::prelude::*;
    let tests: Vec<TestSummary> = (0..config.ga.validation_episodes)
        .into_par_iter()
        .map(|i| {
            TestSummary::of(&run_episode(&scenarios[(i / SELECTION_GROUP) as usize], network, derive_seed(config.ga.seed, "validation", &[i as u64]), None))
        })
        .collect();
    evaluate_tests(&tests, &config.fitness)
}

/// Share of an evaluation's MAVs that crashed into a building, %.
fn crashed_pct(v: &TeamEvaluation) -> f64 {
    100.0 * v.cause_count(Cause::Crashed) as f64 / v.causes.iter().sum::<u32>().max(1) as f64
}

/// Run every replication, then write the combined files and the overall best genome.
pub fn evolve(config: &EvolutionConfig, opts: &RunOptions) -> Result<RunSummary> {
    config.validate()?;
    fs::create_dir_all(&opts.out).with_context(|| format!("creating {}", opts.out.display()))?;
    let config_path = opts.out.join("config.json");
    let config_json = serde_json::to_string_pretty(&config.to_value())? + "\n";
    if opts.resume {
        if let Ok(existing) = fs::read_to_string(&config_path) {
            if existing != config_json {
                bail!("{}: the run in this folder used other settings; resume needs the same config and flags", config_path.display());
            }
        }
    }
    write_atomic(&config_path, config_json.as_bytes())?;

    let replications: Vec<u32> = match opts.only_replication {
        Some(r) if r >= config.ga.replications => bail!("--replication {r}: the config has replications 0..{}", config.ga.replications),
        Some(r) => vec![r],
        None => (0..config.ga.replications).collect(),
    };
    let total = config.ga.generations as u64 * replications.len() as u64;
    let bar = ProgressBar::with_draw_target(Some(total), if opts.progress { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() });
    bar.set_style(ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} gen, ETA {eta} {msg}").expect("valid template").progress_chars("=> "));
    let mut budget = opts.stop_after;
    let mut results = Vec::new();
    for replication in replications {
        match run_replication(config, replication, opts, &mut budget, &bar)? {
            Some(r) => results.push(r),
            None => {
                bar.abandon_with_message("stopped early");
                return Ok(RunSummary { out: opts.out.clone(), replications: Vec::new(), best_replication: 0, stopped_early: true });
            }
        }
    }
    bar.finish_and_clear();

    let all_rows: Vec<GenerationStats> = results.iter().flat_map(|r| r.stats.iter().cloned()).collect();
    write_atomic(&opts.out.join("stats.csv"), &table::to_text(&all_rows)?)?;
    let per_replication: Vec<&[GenerationStats]> = results.iter().map(|r| r.stats.as_slice()).collect();
    write_atomic(&opts.out.join("summary.csv"), &table::to_text(&table::summary(&per_replication))?)?;

    let mut summaries = Vec::new();
    let mut best: Option<(usize, TeamEvaluation)> = None;
    let scenarios = validation_scenarios(config);
    for (i, r) in results.iter().enumerate() {
        let v = validate_genome(config, &scenarios, &r.best.network());
        let last = r.stats.last().expect("a finished replication has stats");
        summaries.push(ReplicationSummary {
            replication: r.replication,
            figures: ReplicationFigures {
                final_fitness: r.best.provenance.fitness.unwrap_or(f64::NAN),
                final_success_pct: last.figures.success_pct_best,
                validation_success_rate: v.success_rate(),
                validation_fitness: v.fitness,
                validation_crashed_pct: Some(crashed_pct(&v)),
            },
        });
        let better = match &best {
            None => true,
            Some((_, b)) => match config.ga.validation_rank {
                ValidationRank::Success => v.success_rate() > b.success_rate() || (v.success_rate() == b.success_rate() && v.fitness > b.fitness),
                ValidationRank::Fitness => v.fitness > b.fitness,
                ValidationRank::Crashes => {
                    let (crashed, was) = (v.cause_count(Cause::Crashed), b.cause_count(Cause::Crashed));
                    crashed < was || (crashed == was && v.fitness > b.fitness)
                }
            },
        };
        if better {
            best = Some((i, v));
        }
    }
    let (best_index, v) = best.expect("at least one replication");
    let (rate, fitness) = (v.success_rate(), v.fitness);
    let mut overall = results[best_index].best.clone();
    let episodes = match &config.ga.validation_worlds {
        Some(w) if w.every == 1 => format!("{} validation episodes in generated worlds ({SELECTION_GROUP} per world)", config.ga.validation_episodes),
        Some(w) => format!(
            "{} validation episodes (groups of {SELECTION_GROUP} sharing a world, one group in {} in a generated world)",
            config.ga.validation_episodes, w.every
        ),
        None => format!("{} validation episodes", config.ga.validation_episodes),
    };
    let validation = match config.ga.validation_rank {
        ValidationRank::Success => {
            format!("best of {} replications by success on {episodes}: {:.1}% (validation fitness {:.2})", results.len(), 100.0 * rate, fitness)
        }
        ValidationRank::Fitness => {
            format!("best of {} replications by fitness on {episodes}: {:.2} (success {:.1}%)", results.len(), fitness, 100.0 * rate)
        }
        ValidationRank::Crashes => format!(
            "best of {} replications by the fewest crashes on {episodes}: {:.1}% of MAVs crashed (success {:.1}%, validation fitness {:.2})",
            results.len(),
            crashed_pct(&v),
            100.0 * rate,
            fitness
        ),
    };
    // A final selection's note (the replication's own) comes first.
    overall.provenance.note = Some(match overall.provenance.note.take() {
        Some(selection) => format!("{selection}; {validation}"),
        None => validation,
    });
    overall.save(&opts.out.join("best.genome.json"))?;
    Ok(RunSummary { out: opts.out.clone(), replications: summaries, best_replication: results[best_index].replication, stopped_early: false })
}
