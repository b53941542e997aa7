//! `mav-evolve`: the offline tools. `main()` parses arguments and sets up I/O; each subcommand's
//! logic lives in the library.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use glam::DVec3;
use mavteam_convert::export::Export;
use mavteam_convert::record::Recording;
use mavteam_convert::topics::RunShape;
use mavteam_core::batch::Isa;
use mavteam_core::episode::{raw_inputs, run_episode, CsvTrace, StepObserver};
use mavteam_core::flight::{deg_to_rad, level_attitude, paper_to_flu, rotate_body, PaperRotation};
use mavteam_core::sensors::Inputs;
use mavteam_core::World;
use mavteam_core::{GenomeFile, ScenarioSettings};
use mavteam_evolver::config::EvolutionConfig;
use mavteam_evolver::ga::EvalPath;
use mavteam_evolver::picture::{plot_episode, Tracks};
use mavteam_evolver::run::{evolve, RunOptions};
use mavteam_evolver::sweep::Sweep;
use mavteam_evolver::{bench, evaluate, plot};

#[derive(Parser)]
#[command(name = "mav-evolve", version, about = "Evolve, evaluate and inspect MAV team controllers (offline, no DDS)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the discretised controller inputs of one MAV pose as JSON.
    Inputs {
        /// MAV centre, GU, world ENU: X,Y,Z.
        #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
        position: DVec3,
        /// Nose heading, degrees counter-clockwise from +X.
        #[arg(long, allow_hyphen_values = true)]
        heading: f64,
        /// Pitch, degrees, + nose up.
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        pitch: f64,
        /// Roll, degrees, + right wing down.
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        roll: f64,
        /// Target centre, GU: X,Y,Z.
        #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
        target: DVec3,
        /// Scenario settings or evolution config (for the Table II reading).
        #[arg(long)]
        settings: Option<PathBuf>,
    },
    /// Fly one test of a team of clones and print the outcome as JSON.
    Episode {
        #[arg(long)]
        genome: PathBuf,
        #[arg(long)]
        seed: u64,
        /// Scenario settings or evolution config; default: the paper's scenario.
        #[arg(long)]
        settings: Option<PathBuf>,
        /// Override the settings' team size.
        #[arg(long)]
        team_size: Option<usize>,
        /// Write every MAV's state per step to this CSV file.
        #[arg(long)]
        trace: Option<PathBuf>,
        /// Draw the episode (top and side views, to scale) to this .png or .svg file.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Write the run as a lockstep run over DDS publishes it (the same topics, types, payloads
        /// and sim-time stamps, at the sim's default rate) to this MCAP file (rosbag2's layout).
        #[arg(long)]
        mcap: Option<PathBuf>,
        /// Fly this many episodes, seeds SEED, SEED+1, ... (one JSON line each), as `mavteam run
        /// --episodes N --seed SEED` does.
        #[arg(long, default_value_t = 1)]
        episodes: u32,
    },
    /// Run the GA and write stats, genomes and checkpoints under --out.
    Evolve {
        #[arg(long)]
        config: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        generations: Option<u32>,
        #[arg(long)]
        replications: Option<u32>,
        #[arg(long)]
        seed: Option<u64>,
        #[arg(long)]
        team_size: Option<usize>,
        /// Continue from the checkpoints in --out.
        #[arg(long)]
        resume: bool,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Write 0 in the wall_s column so that every output file is byte-identical between runs.
        #[arg(long)]
        no_timing: bool,
        /// Run only replication R (0-based), with the seeds it has in the full run.
        #[arg(long)]
        replication: Option<u32>,
        /// Stop after this many generations, as if interrupted (for testing --resume).
        #[arg(long, hide = true)]
        stop_after: Option<u32>,
    },
    /// Run the tasks of a sweep manifest (configs x seeds x replications), each in its own
    /// content-addressed folder; finished tasks are skipped (docs/evolution.md "Sweeps").
    Sweep {
        manifest: PathBuf,
        /// Run only task K (0-based, as --list numbers them): what a job array runs per index.
        #[arg(long)]
        task: Option<usize>,
        /// List the tasks (index, folder, config, seed, replication, finished) and run nothing.
        #[arg(long)]
        list: bool,
        /// Write a Slurm batch script (a job array, one task per index) to this file and run nothing.
        #[arg(long, value_name = "FILE")]
        emit_slurm: Option<PathBuf>,
        /// Print a GNU parallel command line running every task and run nothing.
        #[arg(long)]
        emit_parallel: bool,
        /// Tasks at once, in the emitted script or command line.
        #[arg(long, default_value_t = 8)]
        concurrency: usize,
        /// CPUs per task in the Slurm script (the GA's threads).
        #[arg(long, default_value_t = 2)]
        cpus_per_task: usize,
        /// No progress bars.
        #[arg(long)]
        quiet: bool,
    },
    /// Gather a sweep's finished tasks: OUT/sweep.csv and, per config, summary.csv and plots.
    Merge {
        manifest: PathBuf,
        /// [default: the sweep's folder/merged]
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Held-out evaluation of a genome on episodes seed, seed+1, ...
    Evaluate {
        #[arg(long)]
        genome: PathBuf,
        #[arg(long)]
        episodes: u64,
        #[arg(long)]
        seed: u64,
        #[arg(long)]
        team_size: Option<usize>,
        /// Scenario settings or evolution config; default: the paper's scenario.
        #[arg(long)]
        settings: Option<PathBuf>,
        /// Also write the JSON to this file; as RUN/evaluation.json, `mav-evolve plot RUN` draws it
        /// on Fig. 7 (held-out success with its 95% interval).
        #[arg(long)]
        save: Option<PathBuf>,
    },
    /// Evolve each config, fly every replication's best on held-out episodes, print a Markdown table.
    Ablate {
        /// Evolution configs (one row each).
        configs: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 1000)]
        episodes: u64,
        /// First held-out seed.
        #[arg(long, default_value_t = 1_000_000)]
        seed: u64,
        /// Team size flown in the held-out episodes.
        #[arg(long, default_value_t = 4)]
        team_size: usize,
        #[arg(long)]
        quiet: bool,
    },
    /// Draw Figs. 4-8 (and 10 for one-MAV runs) from an evolve folder into DIR/plots/.
    Plot { dir: PathBuf },
    /// Measure MAV-steps per second of real evolution generations.
    Bench {
        #[arg(long, default_value = "params/evolution.yaml")]
        config: PathBuf,
        /// Generations to run per measurement.
        #[arg(long, default_value_t = 30)]
        generations: u32,
        /// Override the config's team size.
        #[arg(long)]
        team_size: Option<usize>,
        /// Override the population (parents = population / 10, 10 offspring each).
        #[arg(long)]
        population: Option<usize>,
        /// Measure only this path (default: both, and their ratio).
        #[arg(long)]
        path: Option<EvalPath>,
        /// Instruction set of the batched path (default: the widest this CPU runs).
        #[arg(long, value_enum, default_value_t = IsaArg::Auto)]
        isa: IsaArg,
    },
}

fn parse_vec3(s: &str) -> Result<DVec3, String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 3 {
        return Err(format!("expected X,Y,Z (three numbers), got {s:?}"));
    }
    let mut v = [0.0; 3];
    for (slot, p) in v.iter_mut().zip(&parts) {
        *slot = p.trim().parse::<f64>().map_err(|_| format!("{p:?} is not a number"))?;
        if !slot.is_finite() {
            return Err(format!("{p:?} is not finite"));
        }
    }
    Ok(DVec3::from_array(v))
}

/// The run of `--settings` (a scenario settings file or an evolution config; none: the paper's)
/// with `--team-size` applied.
fn run_config(settings: Option<&Path>, team_size: Option<usize>) -> Result<EvolutionConfig> {
    let mut c = match settings {
        Some(p) => mavteam_core::load_config(p)?,
        None => EvolutionConfig::default(),
    };
    if let Some(k) = team_size {
        c.scenario.team_size = k;
    }
    c.scenario.validate().context("--team-size")?;
    Ok(c)
}

fn scenario(settings: Option<&Path>, team_size: Option<usize>) -> Result<ScenarioSettings> {
    Ok(run_config(settings, team_size)?.scenario)
}

/// One line on stdout; a closed pipe is an error to report, not a panic (println! would panic).
fn emit(line: &str) -> Result<()> {
    use std::io::Write;
    writeln!(std::io::stdout().lock(), "{line}").context("writing to stdout")
}

fn print_json<T: serde::Serialize>(value: &T) -> Result<()> {
    emit(&serde_json::to_string(value)?)
}

/// `--isa` of `mav-evolve bench`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum IsaArg {
    Auto,
    Baseline,
    Avx2,
    Avx512,
}

impl IsaArg {
    fn resolve(self) -> Result<Isa> {
        let isa = match self {
            IsaArg::Auto => return Ok(Isa::detect()),
            IsaArg::Baseline => Isa::Baseline,
            IsaArg::Avx2 => Isa::Avx2,
            IsaArg::Avx512 => Isa::Avx512,
        };
        if !isa.available() {
            bail!("--isa {self:?}: this CPU does not run {isa:?} (it runs {:?})", Isa::detect());
        }
        Ok(isa)
    }
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("mav-evolve: error: {}", mavteam_core::clip(&format!("{e:#}"), 4000));
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Inputs { position, heading, pitch, roll, target, settings } => {
            for (name, v) in [("--heading", heading), ("--pitch", pitch), ("--roll", roll)] {
                if !v.is_finite() {
                    bail!("{name}: expected a finite number of degrees, got {v}");
                }
            }
            let code = scenario(settings.as_deref(), None)?.gray_code;
            let attitude = rotate_body(level_attitude(deg_to_rad(heading)), paper_to_flu(PaperRotation { yaw_deg: 0.0, pitch_deg: pitch, roll_deg: roll }));
            let raw = raw_inputs(position, attitude, target);
            let inputs = Inputs::from_raw(&raw, code);
            print_json(&serde_json::json!({
                "angle_deg": raw.psi_deg,
                "gray": inputs.gray,
                "pitch": inputs.pitch,
                "roll": inputs.roll,
                "delta_h": inputs.delta_h,
                "distance": inputs.distance,
            }))
        }
        Command::Episode { genome, seed, settings, team_size, trace, plot, mcap, episodes } => {
            let settings = scenario(settings.as_deref(), team_size)?;
            let file = GenomeFile::load(&genome)?;
            let network = file.network();
            mavteam_core::check_episodes(seed, episodes.into(), "--episodes")?;
            if episodes > 1 && (trace.is_some() || plot.is_some()) {
                bail!("--trace and --plot draw one episode: use them with --episodes 1");
            }
            let mut csv = match &trace {
                Some(path) => Some(CsvTrace::new(BufWriter::new(File::create(path).with_context(|| format!("--trace {}", path.display()))?))),
                None => None,
            };
            if let Some(p) = &plot {
                mavteam_evolver::picture::check_path(p)?;
            }
            let mut tracks = plot.as_ref().map(|_| Tracks::default());
            let mut export = match &mcap {
                Some(path) => Some(
                    Export::new(Recording::create(path)?, &settings, RunShape::of(&file, &settings)).with_context(|| format!("--mcap {}", path.display()))?,
                ),
                None => None,
            };
            for episode in 0..episodes {
                if let Some(x) = export.as_mut() {
                    x.begin_episode(episode, &settings)?;
                }
                let world = run_episode(
                    &settings,
                    &network,
                    seed.wrapping_add(episode as u64),
                    Some(&mut |w: &World, c: Option<&[mavteam_core::Command]>| {
                        if let Some(t) = csv.as_mut() {
                            t.observe(w, c);
                        }
                        if let Some(t) = tracks.as_mut() {
                            t.observe(w, c);
                        }
                        if let Some(x) = export.as_mut() {
                            x.observe(w, c);
                        }
                    }),
                );
                if let (Some(path), Some(tracks)) = (&plot, tracks.as_ref()) {
                    let name = genome.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                    plot_episode(&world, tracks, &name, path)?;
                }
                print_json(&world.outcome())?;
            }
            if let (Some(path), Some(tracer)) = (&trace, csv) {
                let mut out = tracer.into_inner().with_context(|| format!("writing {}", path.display()))?;
                std::io::Write::flush(&mut out).with_context(|| format!("writing {}", path.display()))?;
            }
            if let (Some(path), Some(x)) = (&mcap, export) {
                let mut out = x.finish().with_context(|| format!("writing {}", path.display()))?;
                std::io::Write::flush(&mut out).with_context(|| format!("writing {}", path.display()))?;
            }
            Ok(())
        }
        Command::Evolve { config, out, generations, replications, seed, team_size, resume, quiet, no_timing, replication, stop_after } => {
            let mut cfg = EvolutionConfig::load(&config)?;
            if let Some(g) = generations {
                cfg.ga.generations = g;
            }
            if let Some(r) = replications {
                cfg.ga.replications = r;
            }
            if let Some(s) = seed {
                cfg.ga.seed = s;
            }
            if let Some(k) = team_size {
                cfg.scenario.team_size = k;
            }
            cfg.validate().context("settings after command-line overrides")?;
            let opts = RunOptions { out, resume, progress: !quiet, timing: !no_timing, stop_after, only_replication: replication };
            print_json(&evolve(&cfg, &opts)?)
        }
        Command::Sweep { manifest, task, list, emit_slurm, emit_parallel, concurrency, cpus_per_task, quiet } => {
            let sweep = Sweep::load(&manifest)?;
            if concurrency == 0 || cpus_per_task == 0 {
                bail!("--concurrency and --cpus-per-task: expected at least 1");
            }
            let exe = std::env::current_exe().context("locating mav-evolve")?;
            if let Some(path) = emit_slurm {
                std::fs::write(&path, sweep.slurm_script(&exe, concurrency, cpus_per_task)?).with_context(|| format!("--emit-slurm {}", path.display()))?;
                return emit(&format!("{} tasks: sbatch {}", sweep.tasks.len(), path.display()));
            }
            if emit_parallel {
                return emit(&sweep.parallel_command(&exe, concurrency)?);
            }
            if list {
                for t in &sweep.tasks {
                    let done = sweep.record(t)?.is_some();
                    emit(&format!(
                        "{}\t{}\t{}\tseed {}\treplication {}\t{}",
                        t.index,
                        t.id,
                        t.config_path.display(),
                        t.config.ga.seed,
                        t.replication,
                        if done { "finished" } else { "to run" }
                    ))?;
                }
                return Ok(());
            }
            let chosen: Vec<&mavteam_evolver::sweep::Task> = match task {
                Some(k) => vec![sweep.tasks.get(k).with_context(|| format!("--task {k}: the sweep has tasks 0..={}", sweep.tasks.len() - 1))?],
                None => sweep.tasks.iter().collect(),
            };
            for t in chosen {
                let ran = sweep.run(t, !quiet)?;
                emit(&format!("task {} {} {}", t.index, t.id, if ran { "finished" } else { "already finished: skipped" }))?;
            }
            Ok(())
        }
        Command::Merge { manifest, out } => {
            let sweep = Sweep::load(&manifest)?;
            let out = out.unwrap_or_else(|| sweep.root.join("merged"));
            for f in sweep.merge(&out)? {
                emit(&f.display().to_string())?;
            }
            Ok(())
        }
        Command::Evaluate { genome, episodes, seed, team_size, settings, save } => {
            mavteam_core::check_episodes(seed, episodes, "--episodes")?;
            let config = run_config(settings.as_deref(), team_size)?;
            let network = GenomeFile::load(&genome)?.network();
            let held_out = evaluate::evaluate(&config.scenario, &config.fitness, &network, seed, episodes);
            if let Some(path) = save {
                std::fs::write(&path, serde_json::to_string_pretty(&held_out)? + "\n").with_context(|| format!("--save {}", path.display()))?;
            }
            print_json(&held_out)
        }
        Command::Ablate { configs, out, episodes, seed, team_size, quiet } => {
            if configs.is_empty() {
                bail!("ablate: give at least one config");
            }
            mavteam_core::check_episodes(seed, episodes, "--episodes")?;
            let o = mavteam_evolver::ablate::AblationOptions { out, episodes, first_seed: seed, team_size, progress: !quiet };
            let rows = mavteam_evolver::ablate::ablate(&configs, &o)?;
            let table = mavteam_evolver::ablate::markdown(&rows, &o);
            std::fs::write(o.out.join("ablation.md"), &table).with_context(|| format!("writing {}", o.out.join("ablation.md").display()))?;
            std::fs::write(o.out.join("ablation.json"), serde_json::to_string_pretty(&rows)?)?;
            emit(table.trim_end())?;
            Ok(())
        }
        Command::Plot { dir } => {
            for f in plot::plot_run(&dir)? {
                emit(&f.display().to_string())?;
            }
            Ok(())
        }
        Command::Bench { config, generations, team_size, population, path, isa } => {
            let mut cfg = EvolutionConfig::load(&config)?;
            if let Some(k) = team_size {
                cfg.scenario.team_size = k;
            }
            if let Some(p) = population {
                cfg.ga.population = p;
                cfg.ga.parents = (p / 10).max(1);
                cfg.ga.offspring_per_parent = p / cfg.ga.parents;
            }
            cfg.validate().context("bench settings")?;
            let most = mavteam_core::evolution::MAX_GENERATIONS;
            if !(1..=most).contains(&u64::from(generations)) {
                anyhow::bail!("--generations: expected 1 to {most}, got {generations}");
            }
            emit(&format!("team size {}, population {}, {generations} generations from scratch", cfg.scenario.team_size, cfg.ga.population))?;
            let all = rayon::current_num_threads();
            let isa = isa.resolve()?;
            let mut figures = Vec::new();
            let paths = match path {
                Some(p) => vec![p],
                None => vec![EvalPath::Scalar, EvalPath::Batched],
            };
            for path in paths {
                for threads in [1, all] {
                    let f = bench::measure(&cfg, generations, threads, path, isa)?;
                    emit(&format!(
                        "{:?} path{}, {} thread(s): {:.2} M MAV-steps/s ({} MAV-steps in {:.2} s), {:.4} s/generation, projected {:.1} s per {}-generation replication",
                        f.path,
                        if f.path == EvalPath::Batched { format!(" ({:?}, {} lanes)", f.isa, f.lanes) } else { String::new() },
                        f.threads,
                        f.mav_steps_per_s / 1e6,
                        f.mav_steps,
                        f.seconds,
                        f.seconds_per_generation,
                        f.projected_replication_s,
                        cfg.ga.generations
                    ))?;
                    figures.push(f);
                }
            }
            let rate = |i: usize| figures[i].mav_steps_per_s;
            if figures.len() == 4 {
                emit(&format!(
                    "batched / scalar: {:.1}x on 1 thread, {:.1}x on {all}; thread scaling: scalar {:.2}x, batched {:.2}x",
                    rate(2) / rate(0),
                    rate(3) / rate(1),
                    rate(1) / rate(0),
                    rate(3) / rate(2),
                ))?;
            }
            print_json(&serde_json::json!({ "figures": figures }))
        }
    }
}
