//! `mav-evolve sweep MANIFEST` and `mav-evolve merge MANIFEST`: a manifest of (config, seed,
//! replication) tasks run on a cluster's own scheduler, without cluster code of ours.
//!
//! Each task is one `evolve --replication R` run of a config with its `ga.seed` set, into a folder
//! named by the hash of what it computes (`tasks/t-<16 hex>`): two tasks never share a folder, the
//! same task always finds its own, and a finished one (its `task.json` exists) is skipped. An
//! interrupted task resumes from its checkpoint. `--task K` runs the K-th task alone, which is what a
//! Slurm job array (`--emit-slurm`) or GNU parallel (`--emit-parallel`) calls once per index.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::config::EvolutionConfig;
use crate::ga::GenerationStats;
use crate::run::{evolve, write_atomic, ReplicationFigures, RunOptions, RunSummary};
use crate::table;

/// A sweep manifest (YAML).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The sweep's folder, relative to the manifest's folder: `tasks/` holds one folder per task,
    /// `merged/` what `merge` writes.
    pub out: PathBuf,
    /// Groups of tasks: each config with each of its seeds and replications.
    pub tasks: Vec<TaskGroup>,
}

/// Tasks of one config.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskGroup {
    /// Evolution config, relative to the manifest's folder.
    pub config: PathBuf,
    /// Values of `ga.seed`, one run each [default: the config's seed].
    #[serde(default)]
    pub seeds: Option<Vec<u64>>,
    /// Replications of each run [default: all of the config's `ga.replications`].
    #[serde(default)]
    pub replications: Option<Vec<u32>>,
}

/// One task: a replication of a config with its seed.
#[derive(Debug, Clone)]
pub struct Task {
    /// Index in the manifest's order (the job-array index).
    pub index: usize,
    /// Index of its group (config) in the manifest.
    pub group: usize,
    /// The config file as the manifest names it.
    pub config_path: PathBuf,
    pub config: EvolutionConfig,
    pub replication: u32,
    /// `t-` and 16 hex digits of the hash of (settings, replication): the folder's name.
    pub id: String,
}

/// What a finished task leaves in its folder as `task.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TaskRecord {
    pub id: String,
    pub config: PathBuf,
    pub seed: u64,
    pub replication: u32,
    pub settings_hash: String,
    #[serde(flatten)]
    pub figures: ReplicationFigures,
}

/// One row of `merged/sweep.csv`: a task and its result.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    pub task: usize,
    pub id: String,
    pub config: String,
    pub seed: u64,
    pub replication: u32,
    #[serde(flatten)]
    pub figures: ReplicationFigures,
}

impl table::Row for SweepRow {
    fn header() -> Result<Vec<String>> {
        Ok(["task", "id", "config", "seed", "replication"].map(String::from).into_iter().chain(table::columns::<ReplicationFigures>()?).collect())
    }
    fn write<W: std::io::Write>(&self, w: &mut csv::Writer<W>) -> csv::Result<()> {
        w.serialize((self.task, &self.id, &self.config, self.seed, self.replication, &self.figures))
    }
}

/// A loaded manifest: its folder and its tasks, in order.
pub struct Sweep {
    pub manifest: PathBuf,
    pub root: PathBuf,
    pub tasks: Vec<Task>,
}

impl Sweep {
    pub fn load(manifest: &Path) -> Result<Self> {
        let m: Manifest = mavteam_core::load_yaml(manifest)?;
        let base = manifest.parent().unwrap_or(Path::new("."));
        if m.tasks.is_empty() {
            bail!("{}: tasks: expected at least one group", manifest.display());
        }
        let mut tasks: Vec<Task> = Vec::new();
        for (group, g) in m.tasks.iter().enumerate() {
            let path = base.join(&g.config);
            let config = EvolutionConfig::load(&path).with_context(|| format!("{}: tasks[{group}].config", manifest.display()))?;
            let seeds = g.seeds.clone().unwrap_or_else(|| vec![config.ga.seed]);
            let replications = g.replications.clone().unwrap_or_else(|| (0..config.ga.replications).collect());
            if seeds.is_empty() || replications.is_empty() {
                bail!("{}: tasks[{group}]: expected at least one seed and one replication", manifest.display());
            }
            for seed in seeds {
                let mut c = config.clone();
                c.ga.seed = seed;
                for &replication in &replications {
                    if replication >= c.ga.replications {
                        bail!("{}: tasks[{group}].replications: {replication} is not below ga.replications ({})", manifest.display(), c.ga.replications);
                    }
                    let id = task_id(&c, replication);
                    if let Some(same) = tasks.iter().find(|t| t.id == id) {
                        bail!("{}: tasks[{group}] (seed {seed}, replication {replication}) is task {} again", manifest.display(), same.index);
                    }
                    tasks.push(Task { index: tasks.len(), group, config_path: g.config.clone(), config: c.clone(), replication, id });
                }
            }
        }
        Ok(Sweep { manifest: manifest.to_path_buf(), root: base.join(&m.out), tasks })
    }

    pub fn folder(&self, task: &Task) -> PathBuf {
        self.root.join("tasks").join(&task.id)
    }

    /// The record of a finished task, if it is finished.
    pub fn record(&self, task: &Task) -> Result<Option<TaskRecord>> {
        let path = self.folder(task).join("task.json");
        match fs::read_to_string(&path) {
            Ok(text) => Ok(Some(serde_json::from_str(&text).with_context(|| format!("{}: not a task record", path.display()))?)),
            Err(_) => Ok(None),
        }
    }

    /// Runs `task` unless it is finished; whether it ran.
    pub fn run(&self, task: &Task, progress: bool) -> Result<bool> {
        if self.record(task)?.is_some() {
            return Ok(false);
        }
        let out = self.folder(task);
        fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
        let opts = RunOptions { out: out.clone(), resume: true, progress, timing: true, stop_after: None, only_replication: Some(task.replication) };
        let summary: RunSummary = evolve(&task.config, &opts).with_context(|| format!("task {} ({})", task.index, task.id))?;
        let r = summary.replications.first().context("the run has its replication")?;
        let record = TaskRecord {
            id: task.id.clone(),
            config: task.config_path.clone(),
            seed: task.config.ga.seed,
            replication: task.replication,
            settings_hash: mavteam_core::genome::settings_hash(&task.config.to_value()),
            figures: r.figures.clone(),
        };
        // Written last, atomically: its presence is what "finished" means.
        write_atomic(&out.join("task.json"), (serde_json::to_string_pretty(&record)? + "\n").as_bytes())?;
        Ok(true)
    }

    /// A Slurm batch script: one array task per sweep task, at most `concurrency` at once, each
    /// with `cpus` CPUs (the GA's threads).
    pub fn slurm_script(&self, exe: &Path, concurrency: usize, cpus: usize) -> Result<String> {
        let root = absolute(&self.root)?;
        Ok(format!(
            "#!/bin/bash\n\
             # mav-evolve sweep --emit-slurm: one array task per task of {manifest}\n\
             #SBATCH --job-name=mavteam-sweep\n\
             #SBATCH --array=0-{last}%{concurrency}\n\
             #SBATCH --cpus-per-task={cpus}\n\
             #SBATCH --output={out}/slurm-%A_%a.out\n\
             set -euo pipefail\n\
             export RAYON_NUM_THREADS=\"${{SLURM_CPUS_PER_TASK:-{cpus}}}\"\n\
             exec {command} --task \"$SLURM_ARRAY_TASK_ID\" --quiet\n",
            manifest = self.manifest_path()?.display(),
            last = self.tasks.len() - 1,
            out = root.display(),
            command = self.command(exe)?,
        ))
    }

    /// A GNU parallel command line running every task, `concurrency` at once.
    pub fn parallel_command(&self, exe: &Path, concurrency: usize) -> Result<String> {
        let indices: Vec<String> = (0..self.tasks.len()).map(|i| i.to_string()).collect();
        Ok(format!("parallel --jobs {concurrency} {} --task {{}} --quiet ::: {}", self.command(exe)?, indices.join(" ")))
    }

    /// The manifest's absolute path (a scheduler's tasks run from any folder).
    fn manifest_path(&self) -> Result<PathBuf> {
        fs::canonicalize(&self.manifest).with_context(|| format!("{}", self.manifest.display()))
    }

    /// `'EXE' sweep 'MANIFEST'` with absolute paths, quoted for sh: what the emitted lines run.
    fn command(&self, exe: &Path) -> Result<String> {
        Ok(format!("{} sweep {}", quote(&fs::canonicalize(exe)?.display().to_string()), quote(&self.manifest_path()?.display().to_string())))
    }

    /// Gathers every task into `out`: `sweep.csv` (one row per task) and, per config, the mean over
    /// its tasks of each generation (`summary.csv`, as `evolve` writes it) with its plots. Every task
    /// must be finished. Returns the files written.
    pub fn merge(&self, out: &Path) -> Result<Vec<PathBuf>> {
        let mut rows = Vec::new();
        let mut missing = Vec::new();
        for t in &self.tasks {
            match self.record(t)? {
                Some(r) => rows.push(SweepRow {
                    task: t.index,
                    id: r.id,
                    config: r.config.display().to_string(),
                    seed: r.seed,
                    replication: r.replication,
                    figures: r.figures,
                }),
                None => missing.push(t.index),
            }
        }
        if !missing.is_empty() {
            bail!("merge: tasks {missing:?} of {} are not finished (mav-evolve sweep {} --task K)", self.manifest.display(), self.manifest.display());
        }
        fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        let mut written = Vec::new();
        let path = out.join("sweep.csv");
        fs::write(&path, table::to_text(&rows)?).with_context(|| format!("writing {}", path.display()))?;
        written.push(path);
        let groups = self.tasks.iter().map(|t| t.group).max().unwrap_or(0) + 1;
        for g in 0..groups {
            let members: Vec<&Task> = self.tasks.iter().filter(|t| t.group == g).collect();
            let Some(first) = members.first() else { continue };
            let stats = members
                .iter()
                .map(|t| crate::run::read_stats(&self.folder(t).join(format!("rep_{}/stats.csv", t.replication))))
                .collect::<Result<Vec<Vec<GenerationStats>>>>()?;
            let per_task: Vec<&[GenerationStats]> = stats.iter().map(|s| s.as_slice()).collect();
            let stem = first.config_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            let dir = out.join(format!("{g}-{stem}"));
            fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            let summary = dir.join("summary.csv");
            fs::write(&summary, table::to_text(&table::summary(&per_task))?).with_context(|| format!("writing {}", summary.display()))?;
            let config = dir.join("config.json");
            fs::write(&config, serde_json::to_string_pretty(&first.config.to_value())? + "\n").with_context(|| format!("writing {}", config.display()))?;
            written.extend([summary, config]);
            written.extend(crate::plot::plot_run(&dir)?);
        }
        Ok(written)
    }
}

/// `t-` and the first 16 hex digits of SHA-256 over the settings' hash and the replication.
fn task_id(config: &EvolutionConfig, replication: u32) -> String {
    let settings = mavteam_core::genome::settings_hash(&config.to_value());
    let digest = Sha256::digest(format!("{settings} replication {replication}").as_bytes());
    let hex: String = digest.iter().take(8).map(|b| format!("{b:02x}")).collect();
    format!("t-{hex}")
}

fn absolute(p: &Path) -> Result<PathBuf> {
    Ok(if p.is_absolute() { p.to_path_buf() } else { std::env::current_dir()?.join(p) })
}

/// A word for sh: single-quoted, with `'` written as `'\''`.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_from_before_the_crash_figure_still_loads() {
        let old = r#"{"id": "t-0123456789abcdef", "config": "a.yaml", "seed": 1, "replication": 0, "settings_hash": "sha256:00",
            "final_fitness": 1.0, "final_success_pct": 50.0, "validation_success_rate": 0.5, "validation_fitness": 2.0}"#;
        let r: TaskRecord = serde_json::from_str(old).unwrap();
        assert_eq!((r.figures.validation_fitness, r.figures.validation_crashed_pct), (2.0, None));
        let now: TaskRecord = serde_json::from_str(&old.replace("2.0}", "2.0, \"validation_crashed_pct\": 3.5}")).unwrap();
        assert_eq!(now.figures.validation_crashed_pct, Some(3.5));
    }

    /// sweep.csv's rows are written from and read back into the one figures type, a figure absent
    /// from an old record as an empty cell.
    #[test]
    fn sweep_rows_round_trip_through_their_csv() {
        let figures = ReplicationFigures {
            final_fitness: 1.5,
            final_success_pct: 50.0,
            validation_success_rate: 0.25,
            validation_fitness: 2.0,
            validation_crashed_pct: Some(3.5),
        };
        let rows = vec![
            SweepRow { task: 0, id: "t-0".into(), config: "a.yaml".into(), seed: 1, replication: 0, figures: figures.clone() },
            SweepRow {
                task: 1,
                id: "t-1".into(),
                config: "b.yaml".into(),
                seed: 2,
                replication: 1,
                figures: ReplicationFigures { validation_crashed_pct: None, ..figures },
            },
        ];
        let text = String::from_utf8(table::to_text(&rows).unwrap()).unwrap();
        assert!(
            text.starts_with(
                "task,id,config,seed,replication,final_fitness,final_success_pct,validation_success_rate,validation_fitness,validation_crashed_pct\n"
            ),
            "{text}"
        );
        assert!(text.ends_with(",2.0,\n"), "an absent figure is an empty cell: {text}");
        let dir = std::env::temp_dir().join(format!("mavteam-sweep-rows-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join("sweep.csv");
        fs::write(&path, &text).unwrap();
        let back: Vec<SweepRow> = table::read(&path).unwrap();
        fs::remove_dir_all(&dir).unwrap();
        assert_eq!(back, rows);
    }

    #[test]
    fn task_ids_follow_what_the_task_computes() {
        let c = EvolutionConfig::default();
        assert_eq!(task_id(&c, 0), task_id(&c.clone(), 0));
        assert_ne!(task_id(&c, 0), task_id(&c, 1));
        let mut other = c.clone();
        other.ga.seed = 2;
        assert_ne!(task_id(&c, 0), task_id(&other, 0));
        assert!(task_id(&c, 0).starts_with("t-") && task_id(&c, 0).len() == 18);
        assert_eq!(quote("a'b c"), "'a'\\''b c'");
    }
}
