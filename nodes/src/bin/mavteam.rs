//! `mavteam run`: the team launcher. Starts mav_sim, target_tracker and one mav_controller per MAV
//! with proper `--ros-args`, prefixes their logs, prints one JSON line per episode (the schema of
//! `mav-evolve episode`) and exits 0 after the sim's last episode. Ctrl-C or SIGTERM stops every
//! child; a child that dies early is reported, the rest are stopped, and the exit code is non-zero.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};

#[derive(Parser)]
#[command(name = "mavteam", version, about = "Launch a MAV team (sim, target tracker, controllers) over ROS 2 DDS")]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
}

#[derive(Clone, Copy, ValueEnum, PartialEq)]
enum Mode {
    Lockstep,
    Realtime,
}

#[derive(Subcommand)]
enum Cmd {
    /// Fly a team (the default command).
    Run(RunArgs),
}

#[derive(clap::Args, Clone)]
struct RunArgs {
    /// Genome every controller flies.
    #[arg(long, default_value = "params/genomes/default.genome.json")]
    genome: PathBuf,
    #[arg(long, default_value_t = 4)]
    team_size: usize,
    #[arg(long, default_value_t = 1)]
    episodes: u32,
    /// First episode seed; episode i uses seed + i.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, value_enum, default_value_t = Mode::Lockstep)]
    mode: Mode,
    /// ROS parameter file passed to every node (after the shipped ones in params/).
    #[arg(long)]
    params_file: Option<PathBuf>,
    /// Print the children's log lines too (stderr, prefixed).
    #[arg(long)]
    verbose: bool,
}

impl Default for RunArgs {
    fn default() -> Self {
        RunArgs {
            genome: "params/genomes/default.genome.json".into(),
            team_size: 4,
            episodes: 1,
            seed: 1,
            mode: Mode::Lockstep,
            params_file: None,
            verbose: false,
        }
    }
}

fn sibling(name: &str) -> Result<PathBuf> {
    let me = std::env::current_exe().context("locating the mavteam executable")?;
    let p = me.with_file_name(name);
    if !p.exists() {
        bail!("{} not found next to {} (build the workspace: cargo build --release)", name, me.display());
    }
    Ok(p)
}

/// A started child; killed when dropped.
struct Proc {
    name: String,
    child: Child,
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            unsafe {
                libc::kill(self.child.id() as i32, libc::SIGTERM);
            }
            for _ in 0..40 {
                // Err: the watcher thread has already reaped it.
                if !matches!(self.child.try_wait(), Ok(None)) {
                    return;
                }
                std::thread::sleep(Duration::from_millis(25));
            }
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

enum Event {
    Episode(String),
    Exited(String, Option<i32>),
}

fn spawn(name: &str, program: &Path, args: &[String], verbose: bool, events: mpsc::Sender<Event>) -> Result<Proc> {
    let mut cmd = Command::new(program);
    cmd.args(args).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
    // Children die with the launcher even if it is killed with SIGKILL.
    unsafe {
        use std::os::unix::process::CommandExt;
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            Ok(())
        });
    }
    let mut child = cmd.spawn().with_context(|| format!("starting {}", program.display()))?;
    let stdout = child.stdout.take().context("child stdout")?;
    let stderr = child.stderr.take().context("child stderr")?;
    let tag = name.to_string();
    let tx = events.clone();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if line.starts_with('{') {
                let _ = tx.send(Event::Episode(line));
            } else {
                eprintln!("[{tag}] {line}");
            }
        }
    });
    let tag = name.to_string();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if verbose || line.contains("[WARN]") || line.contains("[ERROR]") || line.contains("error:") {
                eprintln!("[{tag}] {line}");
            }
        }
    });
    Ok(Proc { name: name.to_string(), child })
}

fn run(a: RunArgs) -> Result<ExitCode> {
    if a.team_size == 0 || a.team_size > 256 {
        bail!("--team-size: expected 1..=256, got {}", a.team_size);
    }
    if a.episodes == 0 {
        bail!("--episodes: expected at least 1");
    }
    // Fail early, with the file and field, rather than in every controller.
    mavteam_nodes::controller::load_genome(&a.genome.to_string_lossy()).map_err(|e| anyhow::anyhow!("--genome: {e}"))?;
    if let Some(p) = &a.params_file {
        if !p.exists() {
            bail!("--params-file {}: no such file", p.display());
        }
    }
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst)).context("installing the SIGINT/SIGTERM handler")?;

    let (tx, rx) = mpsc::channel();
    let mode = if a.mode == Mode::Lockstep { "lockstep" } else { "realtime" };
    let extra: Vec<String> = a.params_file.iter().flat_map(|p| ["--params-file".to_string(), p.display().to_string()]).collect();
    let with_args = |mut v: Vec<String>| {
        v.extend(extra.iter().cloned());
        v
    };
    let mut procs = Vec::new();
    procs.push(spawn(
        "mav_sim",
        &sibling("mav_sim")?,
        &with_args(vec![
            "--ros-args".into(),
            "-p".into(),
            format!("team_size:={}", a.team_size),
            "-p".into(),
            format!("episodes:={}", a.episodes),
            "-p".into(),
            format!("seed:={}", a.seed),
            "-p".into(),
            format!("mode:={mode}"),
        ]),
        a.verbose,
        tx.clone(),
    )?);
    procs.push(spawn("target_tracker", &sibling("target_tracker")?, &with_args(vec!["--ros-args".into()]), a.verbose, tx.clone())?);
    let controller = sibling("mav_controller")?;
    for i in 0..a.team_size {
        let args = with_args(vec![
            "--ros-args".into(),
            "-r".into(),
            format!("__ns:=/mav_{i}"),
            "-p".into(),
            format!("genome_file:={}", a.genome.display()),
            "-p".into(),
            format!("wait_for_target:={}", a.mode == Mode::Lockstep),
        ]);
        procs.push(spawn(&format!("mav_{i}"), &controller, &args, a.verbose, tx.clone())?);
    }
    // One watcher per child reports its exit.
    let mut waiters = Vec::new();
    for p in procs.iter_mut() {
        let id = p.child.id();
        let name = p.name.clone();
        let tx = tx.clone();
        waiters.push(std::thread::spawn(move || {
            let mut status = 0;
            let code = unsafe {
                if libc::waitpid(id as i32, &mut status, 0) == id as i32 {
                    if libc::WIFEXITED(status) {
                        Some(libc::WEXITSTATUS(status))
                    } else {
                        None
                    }
                } else {
                    None
                }
            };
            let _ = tx.send(Event::Exited(name, code));
        }));
    }
    drop(tx);
    let mut episodes_seen = 0;
    loop {
        if stop.load(Ordering::SeqCst) {
            eprintln!("mavteam: stopping on signal");
            return Ok(ExitCode::from(130));
        }
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(Event::Episode(line)) => {
                println!("{line}");
                episodes_seen += 1;
            }
            Ok(Event::Exited(name, code)) => {
                if name == "mav_sim" && code == Some(0) && episodes_seen >= a.episodes {
                    return Ok(ExitCode::SUCCESS);
                }
                let how = code.map_or("was killed by a signal".to_string(), |c| format!("exited with code {c}"));
                eprintln!("mavteam: {name} {how} before the run finished; stopping the others");
                return Ok(ExitCode::from(1));
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => return Ok(ExitCode::from(1)),
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let args = match cli.command {
        Some(Cmd::Run(a)) => a,
        None => RunArgs::default(),
    };
    match run(args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("mavteam: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
