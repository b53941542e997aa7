//! `mavteam run`: the team launcher. Starts mav_sim, target_tracker and one mav_controller per MAV
//! with proper `--ros-args`, prefixes their logs, prints one JSON line per episode (the schema of
//! `mav-evolve episode`) and exits 0 after the sim's last episode, or 3 if a lockstep episode is not
//! the model's (a controller did not answer in time, so the sim flew a default command for it).
//! Ctrl-C or SIGTERM stops every child (exit 130); a child that dies early is reported, the rest are
//! stopped, and the exit code is 1.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use mavteam_msgs::mav_team_msgs::EpisodeResult;
use mavteam_nodes::convert::outcome_of;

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

/// How the controllers run: one process per MAV, or `controller_container`s of up to
/// [`CONTAINER_MAX`] MAVs.
#[derive(Clone, Copy, ValueEnum, PartialEq, Debug)]
enum Controllers {
    /// Containers at every team size: on the team topics, 4 MAVs step 2.4 times as fast as in four
    /// processes (docs/performance.md), and 64 processes would spend the two cores on discovery.
    Auto,
    Process,
    Container,
}

/// MAVs per `controller_container` at most; larger teams get several. A member node holds ~200
/// file descriptors (RustDDS's endpoints and their wakers): 256 in one process met a limit of
/// 20 000 open files, and one participant's event loop is one core's work.
const CONTAINER_MAX: usize = 64;

#[derive(Subcommand)]
enum Cmd {
    /// Fly a team (the default command).
    Run(RunArgs),
    /// Measure lockstep steps per second over DDS for team sizes 1, 4, 16 and 64 (or --sizes), and
    /// the real-time tick jitter at 50 Hz as seen by a /clock subscriber.
    Bench {
        /// Episodes per team size (the first one, with discovery, is not timed).
        #[arg(long, default_value_t = 6)]
        episodes: u32,
        #[arg(long, default_value = "params/genomes/default.genome.json")]
        genome: PathBuf,
        /// Instead: a real-time soak of this many seconds (lost ticks, tick p99, RSS and CPU per process).
        #[arg(long)]
        soak_s: Option<f64>,
        /// Team size of the soak.
        #[arg(long, default_value_t = 16)]
        team_size: usize,
        /// Lockstep team sizes measured, comma-separated.
        #[arg(long, value_delimiter = ',', default_values_t = [1usize, 4, 16, 64])]
        sizes: Vec<usize>,
        /// How the controllers run (see `run --controllers`).
        #[arg(long, value_enum, default_value_t = Controllers::Auto)]
        controllers: Controllers,
        /// Scenario settings or evolution config of the lockstep runs and of the soak (see `run --settings`), e.g.
        /// params/evolution-swarm-256.yaml for 256 MAVs.
        #[arg(long)]
        settings: Option<PathBuf>,
    },
}

#[derive(clap::Args, Clone)]
struct RunArgs {
    /// One of the 2D study's four tasks in the urban world (static, robust, escaping,
    /// cooperative): the shipped `params/genomes/TASK.genome.json` in `params/evolution-TASK.yaml`,
    /// unless --genome or --settings say otherwise.
    #[arg(long, value_parser = ["static", "robust", "escaping", "cooperative"])]
    task: Option<String>,
    /// Genome every controller flies [default: the task's, else params/genomes/default.genome.json].
    #[arg(long)]
    genome: Option<PathBuf>,
    /// MAVs (default: the settings' team size, 4 in the paper's scenario).
    #[arg(long)]
    team_size: Option<usize>,
    /// Scenario settings or evolution config (world, sonars, ...), passed to the sim and every
    /// controller as `settings_file`, exactly as `mav-evolve episode --settings` reads it.
    #[arg(long)]
    settings: Option<PathBuf>,
    #[arg(long, default_value_t = 1)]
    episodes: u32,
    /// First episode seed; episode i uses seed + i.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, value_enum, default_value_t = Mode::Lockstep)]
    mode: Mode,
    /// ROS parameter file passed to every node (`--params-file`; the nodes' defaults are the values
    /// in params/*.yaml, which document them).
    #[arg(long)]
    params_file: Option<PathBuf>,
    /// Print the children's log lines too (stderr, prefixed).
    #[arg(long)]
    verbose: bool,
    /// Record every topic of the run (sim time) to this MCAP file, as `ros2 bag record` would
    /// (`mav_recorder`; rosbag2, Foxglove and the `mcap`/`rosbags` readers open it).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Serve the run live to the Foxglove app at HOST:PORT (`mav_bridge`: the Foxglove WebSocket
    /// protocol, sim time; open ws://HOST:PORT in the app, layout in params/foxglove/).
    #[arg(long, value_name = "HOST:PORT")]
    foxglove: Option<String>,
    /// One `mav_controller` process per MAV, or the controllers in `controller_container`s of up
    /// to 64 MAVs each (the same nodes and results; on the team topics, or on their own with
    /// --record or --foxglove); auto: containers.
    #[arg(long, value_enum, default_value_t = Controllers::Auto)]
    controllers: Controllers,
}

impl Default for RunArgs {
    fn default() -> Self {
        RunArgs {
            task: None,
            genome: None,
            team_size: None,
            settings: None,
            episodes: 1,
            seed: 1,
            mode: Mode::Lockstep,
            params_file: None,
            verbose: false,
            record: None,
            foxglove: None,
            controllers: Controllers::Auto,
        }
    }
}

impl RunArgs {
    /// The genome flown: --genome, else the task's, else the default genome.
    fn genome(&self) -> PathBuf {
        match (&self.genome, &self.task) {
            (Some(g), _) => g.clone(),
            (None, Some(task)) => format!("params/genomes/{task}.genome.json").into(),
            (None, None) => "params/genomes/default.genome.json".into(),
        }
    }

    /// The settings file: --settings, else the task's evolution config.
    fn settings(&self) -> Option<PathBuf> {
        self.settings.clone().or_else(|| self.task.as_ref().map(|task| format!("params/evolution-{task}.yaml").into()))
    }
}

/// One line on stdout; a closed pipe is an error to report, not a panic.
fn out(line: &str) -> Result<()> {
    use std::io::Write;
    writeln!(std::io::stdout().lock(), "{line}").context("writing to stdout")
}

fn sibling(name: &str) -> Result<PathBuf> {
    let me = std::env::current_exe().context("locating the mavteam executable")?;
    let p = me.with_file_name(name);
    if !p.exists() {
        bail!("{} not found next to {} (build the workspace: cargo build --release)", name, me.display());
    }
    Ok(p)
}

/// A started child, stopped when dropped. Its watcher thread is the one place it is reaped: it
/// waits for the exit without reaping (WNOWAIT), marks the child ended under the lock, then reaps
/// and reports [`Event::Exited`]. A signal is sent only under that lock to a child not yet marked,
/// so it can never reach a process that reused the pid.
struct Proc {
    name: String,
    pid: i32,
    /// Set once the child has exited (its exit code, `None` if killed by a signal).
    ended: Arc<Mutex<Option<Option<i32>>>>,
}

impl Proc {
    /// Sends `signal` if the child is still there; whether it was.
    fn signal(&self, signal: i32) -> bool {
        let ended = self.ended.lock().unwrap_or_else(|e| e.into_inner());
        if ended.is_some() {
            return false;
        }
        unsafe { libc::kill(self.pid, signal) == 0 }
    }

    /// Waits up to `within` for the child to end; whether it did.
    fn ended_within(&self, within: Duration) -> bool {
        let deadline = std::time::Instant::now() + within;
        loop {
            if self.ended.lock().unwrap_or_else(|e| e.into_inner()).is_some() {
                return true;
            }
            if std::time::Instant::now() >= deadline {
                return false;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if self.signal(libc::SIGTERM) && !self.ended_within(Duration::from_secs(1)) && self.signal(libc::SIGKILL) {
            self.ended_within(Duration::from_secs(1));
        }
    }
}

/// The watcher of `child`: see [`Proc`]. The exit is reported after everything the child wrote to
/// stdout (`stdout_reader`), so the sim's last episode always comes before its exit.
fn watch(mut child: Child, name: String, ended: Arc<Mutex<Option<Option<i32>>>>, stdout_reader: std::thread::JoinHandle<()>, events: mpsc::Sender<Event>) {
    std::thread::spawn(move || {
        let pid = child.id();
        let mut info: libc::siginfo_t = unsafe { std::mem::zeroed() };
        // Wait for the exit without reaping (a signal may interrupt the wait: wait again).
        let waited = loop {
            if unsafe { libc::waitid(libc::P_PID, pid, &mut info, libc::WEXITED | libc::WNOWAIT) } == 0 {
                break true;
            }
            if std::io::Error::last_os_error().raw_os_error() != Some(libc::EINTR) {
                break false;
            }
        };
        let code = if waited {
            // The child is a zombie: reaping it under the lock cannot block.
            let mut slot = ended.lock().unwrap_or_else(|e| e.into_inner());
            let code = child.wait().ok().and_then(|s| s.code());
            *slot = Some(code);
            code
        } else {
            // No WNOWAIT wait (none expected): reap outside the lock, never holding it while blocked.
            let code = child.wait().ok().and_then(|s| s.code());
            *ended.lock().unwrap_or_else(|e| e.into_inner()) = Some(code);
            code
        };
        let _ = stdout_reader.join();
        let _ = events.send(Event::Exited(name, code));
    });
}

/// The recorder's and the live view's names among the children.
const RECORDER: &str = "mav_recorder";
const BRIDGE: &str = "mav_bridge";

enum Event {
    /// The recorder has its readers.
    Ready,
    Episode(Box<EpisodeResult>),
    Exited(String, Option<i32>),
}

/// The level of a node's log line (`[LEVEL] [stamp] [name]: ...`, crate::ros::Logger's format), or
/// `Error` for a node's fatal `BINARY: error: ...` line.
fn is_warning_or_worse(line: &str) -> bool {
    matches!(line.split(']').next(), Some("[WARN" | "[ERROR")) || line.contains(": error: ")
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
    let events_for_exit = events.clone();
    // The sim's stdout is a typed channel: one EpisodeResult (JSON) per line. No other node writes
    // to stdout; what one does is shown as it is.
    let is_sim = name == "mav_sim";
    let stdout_reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            match serde_json::from_str::<EpisodeResult>(&line) {
                Ok(r) if is_sim => {
                    let _ = tx.send(Event::Episode(Box::new(r)));
                }
                Err(e) if is_sim => eprintln!("[{tag}] stdout line is not an EpisodeResult ({e}): {line}"),
                _ => eprintln!("[{tag}] {line}"),
            }
        }
    });
    let tag = name.to_string();
    // The recorder and the bridge say when their readers exist; the run starts after that.
    let ready = match name {
        RECORDER => Some(mavteam_nodes::recorder::READY),
        BRIDGE => Some(mavteam_nodes::bridge::READY),
        _ => None,
    };
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if ready.is_some_and(|r| line.contains(r)) {
                let _ = events.send(Event::Ready);
            }
            if verbose || is_warning_or_worse(&line) {
                eprintln!("[{tag}] {line}");
            }
        }
    });
    let ended = Arc::new(Mutex::new(None));
    let pid = child.id() as i32;
    watch(child, name.to_string(), ended.clone(), stdout_reader, events_for_exit);
    Ok(Proc { name: name.to_string(), pid, ended })
}

/// Starts the recorder or the live view and waits (up to 20 s) until it says its readers exist.
fn start_observer(name: &str, args: &[String], verbose: bool, tx: &mpsc::Sender<Event>, rx: &mpsc::Receiver<Event>) -> Result<Proc> {
    let p = spawn(name, &sibling(name)?, args, verbose, tx.clone())?;
    let started = std::time::Instant::now();
    loop {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(Event::Ready) => return Ok(p),
            Ok(Event::Exited(_, code)) => bail!("{name} ended (exit code {code:?}) before it was ready"),
            _ => {}
        }
        if started.elapsed() > Duration::from_secs(20) {
            bail!("{name} was not ready within 20 s");
        }
    }
}

/// A started team: its processes and the channel of their events.
struct Suite {
    /// Stopped when the suite is dropped.
    _procs: Vec<Proc>,
    events: mpsc::Receiver<Event>,
}

impl Drop for Suite {
    /// All children are asked to stop at once; each [`Proc`]'s drop then waits for its own.
    fn drop(&mut self) {
        for p in &self._procs {
            p.signal(libc::SIGTERM);
        }
    }
}

fn launch(a: &RunArgs) -> Result<Suite> {
    // Fail early, with the file and field, rather than in every node.
    let settings_path = a.settings();
    let settings = match &settings_path {
        Some(p) => mavteam_core::load_settings(p).map_err(|e| anyhow::anyhow!("--settings: {e}"))?,
        None => mavteam_core::ScenarioSettings::default(),
    };
    let team_size = a.team_size.unwrap_or(settings.team_size);
    if team_size == 0 || team_size > 256 {
        bail!("--team-size: expected 1..=256, got {team_size}");
    }
    if a.episodes == 0 {
        bail!("--episodes: expected at least 1");
    }
    let genome = mavteam_nodes::controller::load_genome(&a.genome().to_string_lossy()).map_err(|e| anyhow::anyhow!("--genome: {e}"))?;
    // Sonar ranges cost 9 messages per MAV and step: published where a genome reads them or a
    // world has buildings to see.
    let publish_sonar = mavteam_nodes::convert::topics::RunShape::of(&genome.file, &settings).sonar;
    let settings_file = settings_path.as_ref().map(|p| p.display().to_string()).unwrap_or_default();
    if let Some(p) = &a.params_file {
        if !p.exists() {
            bail!("--params-file {}: no such file", p.display());
        }
    }
    let (tx, rx) = mpsc::channel();
    let mode = if a.mode == Mode::Lockstep { "lockstep" } else { "realtime" };
    let extra: Vec<String> = a.params_file.iter().flat_map(|p| ["--params-file".to_string(), p.display().to_string()]).collect();
    let with_args = |mut v: Vec<String>| {
        v.extend(extra.iter().cloned());
        v
    };
    let mut procs = Vec::new();
    // The recorder and the live view first, each with a reader on every topic of the run, so that
    // they miss nothing; the sim waits for their readers.
    let observed: Vec<String> =
        mavteam_nodes::convert::topics::run_topics(team_size, publish_sonar).into_iter().map(|t| t.name).chain(["/rosout".to_string()]).collect();
    let observed = format!("topics:={}", observed.join(","));
    let mut observers = 0;
    if let Some(file) = &a.record {
        let args = vec![
            "--ros-args".into(),
            "-p".into(),
            format!("output:={}", file.display()),
            "-p".into(),
            observed.clone(),
            "-p".into(),
            "use_sim_time:=true".into(),
        ];
        procs.push(start_observer(RECORDER, &with_args(args), a.verbose, &tx, &rx).with_context(|| format!("--record {}", file.display()))?);
        observers += 1;
    }
    if let Some(address) = &a.foxglove {
        let args =
            vec!["--ros-args".into(), "-p".into(), format!("address:={address}"), "-p".into(), observed.clone(), "-p".into(), "use_sim_time:=true".into()];
        procs.push(start_observer(BRIDGE, &with_args(args), a.verbose, &tx, &rx).with_context(|| format!("--foxglove {address}"))?);
        observers += 1;
    }
    procs.push(spawn(
        "mav_sim",
        &sibling("mav_sim")?,
        &with_args(vec![
            "--ros-args".into(),
            "-p".into(),
            format!("team_size:={team_size}"),
            "-p".into(),
            format!("settings_file:={settings_file}"),
            "-p".into(),
            format!("publish_sonar:={publish_sonar}"),
            "-p".into(),
            format!("episodes:={}", a.episodes),
            "-p".into(),
            format!("seed:={}", a.seed),
            "-p".into(),
            format!("mode:={mode}"),
            "-p".into(),
            format!("wait_for_readers:={observers}"),
        ]),
        a.verbose,
        tx.clone(),
    )?);
    procs.push(spawn("target_tracker", &sibling("target_tracker")?, &with_args(vec!["--ros-args".into()]), a.verbose, tx.clone())?);
    let controller_params: [String; 6] = [
        "-p".into(),
        format!("settings_file:={settings_file}"),
        "-p".into(),
        format!("genome_file:={}", a.genome().display()),
        "-p".into(),
        format!("wait_for_target:={}", a.mode == Mode::Lockstep),
    ];
    let container = match a.controllers {
        Controllers::Auto => true,
        Controllers::Process => false,
        Controllers::Container => true,
    };
    if container {
        let binary = sibling("controller_container")?;
        for first in (0..team_size).step_by(CONTAINER_MAX) {
            let last = (first + CONTAINER_MAX).min(team_size) - 1;
            let mut args = vec!["--mavs".to_string(), format!("{first}-{last}")];
            // A recording and the live view show each MAV's commands on its /mav_N/cmd: an observer
            // costs the team topics' speed (docs/topics.md, "Team topics").
            if observers > 0 {
                args.push("--per-mav-topics".into());
            }
            args.push("--ros-args".into());
            args.extend(controller_params.iter().cloned());
            let tag = if team_size <= CONTAINER_MAX { "controllers".to_string() } else { format!("controllers_{first}-{last}") };
            procs.push(spawn(&tag, &binary, &with_args(args), a.verbose, tx.clone())?);
        }
    } else {
        let controller = sibling("mav_controller")?;
        for i in 0..team_size {
            let mut args = vec!["--ros-args".into(), "-r".into(), format!("__ns:=/mav_{i}")];
            args.extend(controller_params.iter().cloned());
            procs.push(spawn(&format!("mav_{i}"), &controller, &with_args(args), a.verbose, tx.clone())?);
        }
    }
    drop(tx);
    Ok(Suite { _procs: procs, events: rx })
}

fn install_stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst)).context("installing the SIGINT/SIGTERM handler")?;
    Ok(stop)
}

fn run(a: RunArgs) -> Result<ExitCode> {
    let stop = install_stop_flag()?;
    let suite = launch(&a)?;
    let rx = &suite.events;
    let mut episodes_seen = 0;
    let mut not_the_model = Vec::new();
    let stopping = || {
        eprintln!("mavteam: stopping on signal");
        ExitCode::from(130)
    };
    loop {
        if stop.load(Ordering::SeqCst) {
            return Ok(stopping());
        }
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(Event::Episode(r)) => {
                out(&serde_json::to_string(&outcome_of(&r))?)?;
                if r.substituted_commands > 0 || r.stale_commands > 0 {
                    eprintln!(
                        "mavteam: episode {} (seed {}) is not the model's: {} commands were substituted for controllers that did not answer in time, {} computed on stale inputs",
                        r.episode, r.seed, r.substituted_commands, r.stale_commands
                    );
                    not_the_model.push(r.seed);
                }
                episodes_seen += 1;
            }
            Ok(Event::Ready) => {}
            Ok(Event::Exited(name, code)) => {
                if name == "mav_sim" && code == Some(0) && episodes_seen >= a.episodes {
                    if a.record.is_some() {
                        finish_recording(&suite)?;
                    }
                    if !not_the_model.is_empty() {
                        eprintln!("mavteam: {} of {episodes_seen} episodes are not the model's (seeds {not_the_model:?}); exit code 3", not_the_model.len());
                        return Ok(ExitCode::from(3));
                    }
                    return Ok(ExitCode::SUCCESS);
                }
                // A group Ctrl-C reaches the children too: one may exit before our handler runs.
                std::thread::sleep(Duration::from_millis(200));
                if stop.load(Ordering::SeqCst) {
                    return Ok(stopping());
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

/// Stops the recorder once the run is over: a moment for the last samples to arrive, then SIGTERM,
/// and its exit (the file finished) is waited for.
fn finish_recording(suite: &Suite) -> Result<()> {
    std::thread::sleep(Duration::from_millis(300));
    let Some(recorder) = suite._procs.iter().find(|p| p.name == RECORDER) else { return Ok(()) };
    recorder.signal(libc::SIGTERM);
    let deadline = std::time::Instant::now() + Duration::from_secs(30);
    while std::time::Instant::now() < deadline {
        match suite.events.recv_timeout(Duration::from_millis(100)) {
            Ok(Event::Exited(name, code)) if name == RECORDER => {
                return match code {
                    Some(0) => Ok(()),
                    _ => bail!("{RECORDER} exited with {code:?}: the recording may be incomplete"),
                };
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
            _ => {}
        }
    }
    bail!("{RECORDER} did not finish its file within 30 s")
}

/// Episode lines of a suite with their arrival times, until `n` arrived or a child exited.
fn collect_episodes(suite: &Suite, n: u32, stop: &AtomicBool) -> Result<Vec<(std::time::Instant, EpisodeResult)>> {
    let mut out = Vec::new();
    while out.len() < n as usize {
        if stop.load(Ordering::SeqCst) {
            bail!("stopped on signal");
        }
        match suite.events.recv_timeout(Duration::from_secs(120)) {
            Ok(Event::Episode(r)) => out.push((std::time::Instant::now(), *r)),
            Ok(Event::Ready) => {}
            Ok(Event::Exited(name, code)) if name != "mav_sim" || out.len() < n as usize => bail!("{name} exited ({code:?}) during the benchmark"),
            Ok(Event::Exited(..)) => break,
            Err(_) => bail!("no episode within 120 s"),
        }
    }
    Ok(out)
}

fn bench(episodes: u32, genome: PathBuf, sizes: &[usize], controllers: Controllers, settings: Option<PathBuf>) -> Result<ExitCode> {
    let stop = install_stop_flag()?;
    if episodes < 2 {
        bail!("--episodes: expected at least 2 (the first is not timed)");
    }
    let scenario = settings.as_ref().map_or_else(|| "the paper's scenario".to_string(), |p| p.display().to_string());
    out(&format!(
        "lockstep over DDS, genome {}, {scenario}, {episodes} episodes per team size (first untimed), controllers {controllers:?}:",
        genome.display()
    ))?;
    for &team_size in sizes {
        let a = RunArgs { genome: Some(genome.clone()), team_size: Some(team_size), episodes, controllers, settings: settings.clone(), ..RunArgs::default() };
        let suite = launch(&a)?;
        let lines = collect_episodes(&suite, episodes, &stop)?;
        drop(suite);
        let steps: u64 = lines[1..].iter().map(|(_, r)| r.steps as u64).sum();
        let seconds = lines.last().map(|l| l.0).unwrap_or_else(std::time::Instant::now).duration_since(lines[0].0).as_secs_f64();
        // Substituted commands make a figure an upper bound: those steps did not wait for the model.
        let substituted: u64 = lines[1..].iter().map(|(_, r)| r.substituted_commands as u64).sum();
        let first = lines[0].1.substituted_commands;
        out(&format!(
            "  team size {team_size:>2}: {steps} steps in {seconds:.3} s = {:.0} steps/s ({:.0} MAV-steps/s); substituted commands: {substituted} (timed), {first} (first episode)",
            steps as f64 / seconds,
            (steps * team_size as u64) as f64 / seconds
        ))?;
    }
    // Real time at 50 Hz: arrival times of /clock at a subscriber in this process.
    let probe = ClockProbe::start()?;
    let a = RunArgs { genome: Some(genome), team_size: Some(4), episodes: 2, mode: Mode::Realtime, ..RunArgs::default() };
    let suite = launch(&a)?;
    collect_episodes(&suite, 2, &stop)?;
    drop(suite);
    let t = TickStats::of(&probe.ticks_since(None), 20.0)?;
    out(&format!("real time, 4 MAVs at 50 Hz (target 20 ms), {}", t.line()))?;
    Ok(ExitCode::SUCCESS)
}

/// Arrival times of `/clock` at a subscriber in this process, one per distinct stamp (the sim
/// publishes /clock once per tick).
struct ClockProbe {
    arrivals: Arc<std::sync::Mutex<Vec<(std::time::Instant, mavteam_msgs::builtin_interfaces::Time)>>>,
    _node: mavteam_nodes::ros::RosNode,
}

impl ClockProbe {
    fn start() -> Result<Self> {
        let spec = mavteam_nodes::ros::NodeSpec { name: "mavteam_bench", namespace: "/", parameters: vec![] };
        let mut node = mavteam_nodes::ros::RosNode::with_args(
            spec,
            vec!["mavteam".into()],
            mavteam_nodes::ros::args::domain_id_from_env()?,
            mavteam_nodes::ros::args::localhost_only_from_env(),
            None,
            None,
        )?;
        let executor = Arc::new(smol::Executor::new());
        node.spawn_background(&executor)?;
        let clock = node.subscribe::<mavteam_msgs::rosgraph_msgs::Clock>("/clock", mavteam_nodes::ros::qos_state())?;
        let arrivals = Arc::new(std::sync::Mutex::new(Vec::new()));
        let sink = arrivals.clone();
        let logger = node.logger.clone();
        mavteam_nodes::ros::spawn_forward(
            &executor,
            clock,
            move |c: mavteam_msgs::rosgraph_msgs::Clock| {
                if let Ok(mut v) = sink.lock() {
                    if v.last().is_none_or(|(_, last)| *last != c.clock) {
                        v.push((std::time::Instant::now(), c.clock));
                    }
                }
                true
            },
            move |e| logger.malformed("/clock", e),
        );
        std::thread::spawn(move || smol::block_on(executor.run(futures::future::pending::<()>())));
        Ok(ClockProbe { arrivals, _node: node })
    }

    /// Tick arrival times (after `since`, if given).
    fn ticks_since(&self, since: Option<std::time::Instant>) -> Vec<std::time::Instant> {
        let v = self.arrivals.lock().map(|v| v.clone()).unwrap_or_default();
        v.into_iter().map(|(t, _)| t).filter(|t| since.is_none_or(|s| *t >= s)).collect()
    }
}

/// Tick intervals at a subscriber: their distribution, and ticks lost (an interval of k periods
/// stands for k - 1 lost ticks, k rounded).
struct TickStats {
    sorted_ms: Vec<f64>,
    lost: u64,
}

impl TickStats {
    fn of(ticks: &[std::time::Instant], period_ms: f64) -> Result<Self> {
        let mut sorted_ms: Vec<f64> = ticks.windows(2).map(|w| w[1].duration_since(w[0]).as_secs_f64() * 1e3).collect();
        if sorted_ms.len() < 10 {
            bail!("only {} /clock ticks seen in real time", ticks.len());
        }
        let lost = sorted_ms.iter().map(|d| ((d / period_ms).round() as u64).saturating_sub(1)).sum();
        sorted_ms.sort_by(f64::total_cmp);
        Ok(TickStats { sorted_ms, lost })
    }

    fn quantile(&self, q: f64) -> f64 {
        self.sorted_ms[((self.sorted_ms.len() - 1) as f64 * q).round() as usize]
    }

    fn line(&self) -> String {
        let v = &self.sorted_ms;
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let sd = (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64).sqrt();
        format!(
            "{n} tick intervals at a /clock subscriber: mean {mean:.3} ms, sd {sd:.3} ms, p1 {:.3} ms, median {:.3} ms, p99 {:.3} ms, max {:.3} ms, lost ticks {}",
            self.quantile(0.01),
            self.quantile(0.5),
            self.quantile(0.99),
            v[n - 1],
            self.lost
        )
    }
}

/// Resident memory of a process, kB (VmRSS).
fn rss_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status.lines().find_map(|l| l.strip_prefix("VmRSS:")).and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// CPU time a process (all its threads) has used, s: utime + stime of /proc/PID/stat, which counts
/// in USER_HZ, 100 per second on Linux whatever the kernel's tick.
fn cpu_s(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (in parentheses, which may hold spaces): state is field 3.
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i)?.parse::<u64>().ok();
    Some((ticks(11)? + ticks(12)?) as f64 / 100.0)
}

/// Real time at 50 Hz for `seconds` (after 5 s of warm-up) with `team_size` MAVs: tick intervals and
/// lost ticks at a /clock subscriber, and every process's RSS at the start and the end and CPU
/// over the soak.
fn soak(seconds: f64, team_size: usize, genome: PathBuf, settings: Option<PathBuf>) -> Result<ExitCode> {
    let stop = install_stop_flag()?;
    let probe = ClockProbe::start()?;
    let a = RunArgs { genome: Some(genome), team_size: Some(team_size), episodes: 1_000_000_000, mode: Mode::Realtime, settings, ..RunArgs::default() };
    let suite = launch(&a)?;
    let wait = |d: Duration| -> Result<()> {
        let end = std::time::Instant::now() + d;
        while std::time::Instant::now() < end {
            if stop.load(Ordering::SeqCst) {
                bail!("stopped on signal");
            }
            if let Ok(Event::Exited(name, code)) = suite.events.recv_timeout(Duration::from_millis(200)) {
                bail!("{name} exited ({code:?}) during the soak");
            }
        }
        Ok(())
    };
    wait(Duration::from_secs(5))?;
    let start = std::time::Instant::now();
    let before: Vec<(String, Option<u64>, Option<f64>)> = suite._procs.iter().map(|p| (p.name.clone(), rss_kb(p.pid as u32), cpu_s(p.pid as u32))).collect();
    wait(Duration::from_secs_f64(seconds))?;
    let after: Vec<(Option<u64>, Option<f64>)> = suite._procs.iter().map(|p| (rss_kb(p.pid as u32), cpu_s(p.pid as u32))).collect();
    let elapsed = start.elapsed().as_secs_f64();
    let t = TickStats::of(&probe.ticks_since(Some(start)), 20.0)?;
    drop(suite);
    out(&format!("soak, real time, {team_size} MAVs at 50 Hz for {seconds} s (after 5 s warm-up): {}", t.line()))?;
    out("per process: RSS at the start -> the end (kB), CPU over the soak (% of one core):")?;
    for ((name, rss_before, cpu_before), (rss_after, cpu_after)) in before.iter().zip(after) {
        let show = |v: Option<u64>| v.map_or("-".to_string(), |v| v.to_string());
        let cpu = match (cpu_before, cpu_after) {
            (Some(b), Some(a)) => format!("{:.1}%", 100.0 * (a - b) / elapsed),
            _ => "-".into(),
        };
        out(&format!("  {name:<16} {:>8} -> {:>8}   {cpu:>6}", show(*rss_before), show(rss_after)))?;
    }
    Ok(ExitCode::SUCCESS)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Cmd::Run(a)) => run(a),
        None => run(RunArgs::default()),
        Some(Cmd::Bench { soak_s: Some(seconds), team_size, genome, settings, .. }) => soak(seconds, team_size, genome, settings),
        Some(Cmd::Bench { episodes, genome, sizes, controllers, settings, .. }) => bench(episodes, genome, &sizes, controllers, settings),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("mavteam: error: {}", mavteam_core::clip(&format!("{e:#}"), mavteam_nodes::ros::MAX_LOG_BYTES));
            ExitCode::from(2)
        }
    }
}
