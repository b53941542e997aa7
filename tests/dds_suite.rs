//! The node suite over real DDS between real processes (issue: node suite). Each test has its own ROS
//! domain id (110..=159) and kills its processes on drop.

mod common;
#[path = "dds/hostile.rs"]
mod hostile;
#[path = "dds/recovery.rs"]
mod recovery;

use std::process::Stdio;
use std::sync::Arc;
use std::time::{Duration, Instant};

use common::*;
use mavteam_core::{run_episode, GenomeFile, ScenarioSettings};
use mavteam_msgs::mav_team_msgs::{EpisodeResult, GenomeInfo, MavCommand, MavStatus, TeamCommand};
use mavteam_msgs::rosgraph_msgs::Clock;
use mavteam_nodes::convert::outcome_of;
use mavteam_nodes::ros::{qos_latched, ParamValue};

fn offline_json(genome: &std::path::Path, team_size: usize, seed: u64) -> String {
    offline_json_in(&ScenarioSettings::default(), genome, team_size, seed)
}

fn offline_json_in(settings: &ScenarioSettings, genome: &std::path::Path, team_size: usize, seed: u64) -> String {
    let settings = ScenarioSettings { team_size, ..settings.clone() };
    let network = GenomeFile::load(genome).unwrap().network();
    serde_json::to_string(&run_episode(&settings, &network, seed, None).outcome()).unwrap()
}

fn default_genome() -> std::path::PathBuf {
    repo().join("params/genomes/default.genome.json")
}

fn paper_genome() -> std::path::PathBuf {
    repo().join("params/genomes/paper.genome.json")
}

fn lockstep_matches_offline(domain: u16, team_size: usize, genome: &std::path::Path, first_seed: u64, episodes: u32) {
    lockstep_matches_offline_in(None, domain, team_size, genome, first_seed, episodes);
}

/// Lockstep episodes over DDS equal the offline ones, in the scenario of `settings` (a file the sim
/// and every controller read, as offline).
fn lockstep_matches_offline_in(settings: Option<&std::path::Path>, domain: u16, team_size: usize, genome: &std::path::Path, first_seed: u64, episodes: u32) {
    let offline = settings.map(|p| mavteam_core::load_settings(p).unwrap()).unwrap_or_default();
    let mut peer = Peer::new(domain);
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let mut procs = Procs::new(domain);
    let (e, s) = (format!("episodes:={episodes}"), format!("seed:={first_seed}"));
    procs.team_in(settings, team_size, genome, &["-p", &e, "-p", &s]);
    for k in 0..episodes as u64 {
        let r = results.next(Duration::from_secs(60), &format!("the EpisodeResult of episode {k}"));
        assert_eq!(r.seed, first_seed + k);
        let over_dds = serde_json::to_string(&outcome_of(&r)).unwrap();
        assert_eq!(over_dds, offline_json_in(&offline, genome, team_size, first_seed + k), "seed {} over DDS vs offline", first_seed + k);
    }
}

fn urban_genome() -> std::path::PathBuf {
    repo().join("params/genomes/urban.genome.json")
}

fn urban_settings() -> std::path::PathBuf {
    repo().join("params/evolution-urban.yaml")
}

#[test]
fn lockstep_urban_genome_team_of_four_equals_offline() {
    let (genome, settings) = (urban_genome(), urban_settings());
    let offline = mavteam_core::load_settings(&settings).unwrap();
    // Three episodes from the first seed (from 41) whose team loses a MAV to a building, so the run
    // over DDS has a crash, and whose outcome the sonar weights change (a controller ignoring its
    // sonars fails the test).
    let first = (41..200)
        .find(|&seed| {
            let episode = offline_json_in(&offline, &genome, 4, seed);
            episode.contains("\"crashed\"") && episode != offline_json_in(&offline, &default_genome(), 4, seed)
        })
        .expect("a crash within 160 seeds");
    lockstep_matches_offline_in(Some(&settings), 130, 4, &genome, first, 3);
}

#[test]
fn lockstep_urban_genome_single_mav_equals_offline() {
    lockstep_matches_offline_in(Some(&urban_settings()), 131, 1, &urban_genome(), 51, 3);
}

/// The README's city command: the launcher passes one settings file to every node.
/// `mavteam run ARGS`: it succeeds; its stdout lines.
fn launcher_lines(domain: u16, args: &[&str]) -> Vec<String> {
    assert_private_network();
    let _share = share();
    launcher_lines_alone(domain, args)
}

/// [`launcher_lines`] for a caller that holds the machine (or a share of it) itself.
fn launcher_lines_alone(domain: u16, args: &[&str]) -> Vec<String> {
    let out = command(&bin("mavteam"), domain).arg("run").args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).output().unwrap();
    assert!(out.status.success(), "mavteam run failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap().lines().map(str::to_string).collect()
}

#[test]
fn launcher_flies_the_urban_genome_as_offline() {
    let lines =
        launcher_lines(132, &["--settings", "params/evolution-urban.yaml", "--genome", "params/genomes/urban.genome.json", "--episodes", "2", "--seed", "61"]);
    let offline = mavteam_core::load_settings(&urban_settings()).unwrap();
    assert_eq!(lines, vec![offline_json_in(&offline, &urban_genome(), 4, 61), offline_json_in(&offline, &urban_genome(), 4, 62)]);
}

#[test]
fn lockstep_team_of_four_equals_offline() {
    lockstep_matches_offline(110, 4, &default_genome(), 11, 3);
}

#[test]
fn lockstep_single_mav_equals_offline() {
    lockstep_matches_offline(111, 1, &default_genome(), 21, 3);
}

#[test]
fn lockstep_paper_genome_misses_identically() {
    // The paper-exact genome detonates away from the target: long episodes, exits and misses.
    lockstep_matches_offline(112, 4, &paper_genome(), 5, 2);
}

#[test]
fn launcher_prints_the_offline_json() {
    let lines = launcher_lines(113, &["--team-size", "1", "--episodes", "2", "--seed", "31"]);
    assert_eq!(lines, vec![offline_json(&default_genome(), 1, 31), offline_json(&default_genome(), 1, 32)]);
}

#[test]
fn realtime_completes_episodes_and_clock_advances() {
    let domain = 114;
    let mut peer = Peer::new(domain);
    let clock = peer.subscribe::<Clock>("/clock");
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let mut procs = Procs::new(domain);
    procs.team(1, &default_genome(), &["-p", "mode:=realtime", "-p", "rate_hz:=200.0", "-p", "episodes:=2", "-p", "seed:=3"]);
    let first = clock.next(Duration::from_secs(30), "a /clock message").clock;
    let mut last = first;
    let mut distinct = 1;
    while distinct < 50 {
        let t = clock.next(Duration::from_secs(10), "/clock to keep advancing").clock;
        assert!(t >= last, "/clock went backwards: {last:?} -> {t:?}");
        if t > last {
            distinct += 1;
        }
        last = t;
    }
    assert!(last.to_nanos() - first.to_nanos() >= 49 * 5_000_000, "49 steps of 5 ms of sim time at least");
    for k in 0..2 {
        let r = results.next(Duration::from_secs(60), &format!("real-time episode {k}'s result"));
        assert_eq!(r.mavs.len(), 1);
        assert!(!r.mavs[0].cause.is_empty(), "a verdict for the MAV");
    }
}

#[test]
fn genome_swap_through_the_parameter_service() {
    let domain = 115;
    let dir = TempDir::new("swap");
    let yaw = dir.genome("yaw.genome.json", &[(25, 30.0)]);
    let pitch = dir.genome("pitch.genome.json", &[(26, 30.0)]);
    let bad = dir.0.join("bad.genome.json");
    std::fs::write(&bad, std::fs::read_to_string(&pitch).unwrap().replace("\"genes\": [", "\"genes\": [1.0, ")).unwrap();
    let mut peer = Peer::new(domain);
    let cmds = peer.subscribe::<MavCommand>("/mav_0/cmd");
    let genome_info = peer.subscribe_qos::<GenomeInfo>("/mav_0/genome", qos_latched(1));
    let mut procs = Procs::new(domain);
    // Endless lockstep episodes of one MAV that never detonates.
    procs.team(1, &yaw, &["-p", "episodes:=0"]);
    let info = genome_info.next(Duration::from_secs(30), "the latched genome info");
    assert!(info.genome_file.ends_with("yaw.genome.json"));
    cmds.until(Duration::from_secs(30), "a command with yaw = +1", |c| c.yaw == 1.0 && c.pitch == 0.0);

    let (ok, reason) = peer.set_parameter("/mav_0/mav_controller", "genome_file", ParamValue::String(pitch.display().to_string()));
    assert!(ok, "a good genome is accepted: {reason}");
    cmds.until(Duration::from_secs(10), "commands of the new genome (pitch = +1)", |c| c.pitch == 1.0 && c.yaw == 0.0);
    genome_info.until(Duration::from_secs(10), "genome info naming pitch.genome.json", |g| g.genome_file.ends_with("pitch.genome.json"));

    let (ok, reason) = peer.set_parameter("/mav_0/mav_controller", "genome_file", ParamValue::String(bad.display().to_string()));
    assert!(!ok, "a bad genome is refused");
    assert!(reason.contains("bad.genome.json") && reason.contains("genes: expected 29"), "the reason names file and field: {reason}");
    // The old genome keeps flying.
    for _ in 0..20 {
        let c = cmds.next(Duration::from_secs(10), "commands after the refused swap");
        assert!(c.pitch == 1.0 && c.yaw == 0.0, "still the pitch genome: {c:?}");
    }
    assert!(genome_info.try_next(Duration::from_millis(300)).is_none(), "no new genome info after a refusal");

    // A 70 kB architecture name is refused without being quoted, and the service still answers.
    let huge = dir.0.join("huge.genome.json");
    std::fs::write(&huge, std::fs::read_to_string(&pitch).unwrap().replace("paper3d-8in-4out", &"x".repeat(70_000))).unwrap();
    let (ok, reason) = peer.set_parameter("/mav_0/mav_controller", "genome_file", ParamValue::String(huge.display().to_string()));
    assert!(!ok && reason.contains("huge.genome.json") && !reason.contains("xxxx") && reason.len() <= 1100, "{} bytes: {reason}", reason.len());
    // A FIFO is refused at once (reading one would block the node).
    let fifo = dir.0.join("fifo.genome.json");
    let c_path = std::ffi::CString::new(fifo.display().to_string()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c_path.as_ptr(), 0o600) }, 0);
    let (ok, reason) = peer.set_parameter("/mav_0/mav_controller", "genome_file", ParamValue::String(fifo.display().to_string()));
    assert!(!ok && reason.contains("not a regular file"), "{reason}");
    let (ok, reason) = peer.set_parameter("/mav_0/mav_controller", "genome_file", ParamValue::String(yaw.display().to_string()));
    assert!(ok, "the service still works: {reason}");
    cmds.until(Duration::from_secs(10), "commands of the yaw genome again", |c| c.yaw == 1.0 && c.pitch == 0.0);
    assert!(procs.log("mav_0").len() < 100_000, "the log does not echo the 70 kB name");

    let (ok, reason) = peer.set_parameter("/mav_0/mav_controller", "mav_id", ParamValue::Integer(3));
    assert!(!ok && reason.contains("start-up"), "{reason}");
    let (ok, reason) = peer.set_parameter("/mav_sim", "seed", ParamValue::Integer(3));
    assert!(!ok && reason.contains("start-up"), "{reason}");
}

fn children_of(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        if let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) {
            let after = &stat[stat.rfind(')').map_or(0, |i| i + 2)..];
            let fields: Vec<&str> = after.split_whitespace().collect();
            if fields.get(1).and_then(|f| f.parse::<u32>().ok()) == Some(pid) && fields[0] != "Z" {
                out.push(p);
            }
        }
    }
    out
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).map(|s| !s[s.rfind(')').unwrap_or(0)..].trim_start_matches(") ").starts_with('Z')).unwrap_or(false)
}

/// Within 5 s every pid in `kids` is gone (or a zombie).
fn assert_all_stopped(kids: &[u32], when: &str) {
    let deadline = Instant::now() + Duration::from_secs(5);
    while kids.iter().any(|&k| alive(k)) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    let left: Vec<&u32> = kids.iter().filter(|&&k| alive(k)).collect();
    assert!(left.is_empty(), "children still running {when}: {left:?}");
}

/// A launcher of two MAVs in one process each (the tests stop or kill one MAV's controller).
fn start_launcher(domain: u16) -> std::process::Child {
    command(&bin("mavteam"), domain)
        .args(["run", "--episodes", "1000", "--team-size", "2", "--controllers", "process"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn wait_for_children(pid: u32, n: usize) -> Vec<u32> {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let c = children_of(pid);
        if c.len() >= n {
            return c;
        }
        assert!(Instant::now() < deadline, "the launcher started {} of {n} children within 20 s", c.len());
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The launcher's child that controls mav_1.
fn controller_of_mav_1(kids: &[u32]) -> u32 {
    *kids
        .iter()
        .find(|&&k| std::fs::read_to_string(format!("/proc/{k}/cmdline")).unwrap_or_default().contains("__ns:=/mav_1"))
        .expect("the controller of mav_1 among the children")
}

fn wait_exit(child: &mut std::process::Child, within: Duration) -> std::process::ExitStatus {
    let deadline = Instant::now() + within;
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(Instant::now() < deadline, "the launcher did not exit within {within:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn launcher_stops_every_child_on_sigterm() {
    let _share = share();
    assert_private_network();
    let mut launcher = start_launcher(117);
    let kids = wait_for_children(launcher.id(), 4);
    std::thread::sleep(Duration::from_millis(500));
    unsafe {
        libc::kill(launcher.id() as i32, libc::SIGTERM);
    }
    let status = wait_exit(&mut launcher, Duration::from_secs(15));
    assert!(!status.success(), "stopped by a signal: not a normal end");
    assert_all_stopped(&kids, "after SIGTERM to the launcher");
}

#[test]
fn launcher_reports_a_crashed_child() {
    let _share = share();
    assert_private_network();
    let mut launcher = start_launcher(118);
    let kids = wait_for_children(launcher.id(), 4);
    let controller = controller_of_mav_1(&kids);
    std::thread::sleep(Duration::from_millis(500));
    unsafe {
        libc::kill(controller as i32, libc::SIGKILL);
    }
    let status = wait_exit(&mut launcher, Duration::from_secs(15));
    assert_eq!(status.code(), Some(1));
    let mut stderr = String::new();
    std::io::Read::read_to_string(launcher.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(stderr.contains("mav_1") && stderr.contains("killed by a signal"), "the report names the child: {stderr}");
    assert_all_stopped(&kids, "after a child crashed");
}

#[test]
fn use_sim_time_follows_a_rosgraph_clock() {
    use mavteam_msgs::builtin_interfaces::Time;
    use mavteam_msgs::rcl_interfaces::Log;
    let domain = 119;
    let mut peer = Peer::new(domain);
    let rosout = peer.subscribe::<Log>("/rosout");
    let clock = peer.publisher::<Clock>("/clock");
    let mut procs = Procs::new(domain);
    procs.start("target_tracker", "target_tracker", &["-p", "use_sim_time:=true"]);
    let stamp = Time { sec: 4242, nanosec: 500 };
    // Publish the clock until the node has it, then make it log something.
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut n = 0;
    loop {
        clock.publish(Clock { clock: stamp }).unwrap();
        let (ok, _) = peer.set_parameter("/target_tracker", "noise_std_gu", ParamValue::Double(0.1 * (n % 5) as f64 + 0.1));
        assert!(ok);
        n += 1;
        if let Some(log) = rosout.try_next(Duration::from_millis(300)) {
            if log.name == "target_tracker" && log.msg.contains("noise_std_gu") && log.stamp == stamp {
                break;
            }
        }
        assert!(Instant::now() < deadline, "no rosout line of /target_tracker stamped with the published /clock");
    }
    let (ok, reason) = peer.set_parameter("/target_tracker", "dropout_probability", ParamValue::Double(2.0));
    assert!(!ok && reason.contains("dropout_probability"), "{reason}");
}

/// A MavCommand that is too short: the type name matches, the bytes do not.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct TruncatedCommand {
    header: mavteam_msgs::std_msgs::Header,
}

impl mavteam_msgs::RosMessage for TruncatedCommand {
    const PACKAGE: &'static str = "mav_team_msgs";
    const NAME: &'static str = "MavCommand";
}

#[test]
fn malformed_and_out_of_range_commands_are_refused_with_a_log_line() {
    use mavteam_msgs::nav_msgs::Odometry;
    use mavteam_msgs::rcl_interfaces::Log;
    let domain = 120;
    let mut peer = Peer::new(domain);
    let rosout = peer.subscribe::<Log>("/rosout");
    let odom = peer.subscribe::<Odometry>("/mav_0/odom");
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let cmd = peer.publisher::<MavCommand>("/mav_0/cmd");
    let junk = peer.publisher::<TruncatedCommand>("/mav_0/cmd");
    let mut procs = Procs::new(domain);
    // No controller: the test answers. A pitch of +1 loops the MAV into the ceiling or a wall
    // quickly; each step first gets a NaN command, an earlier step's, a truncated one and one of
    // pitch +5 (refused, not clamped: no network answers that).
    procs.start("mav_sim", "mav_sim", &["-p", "team_size:=1", "-p", "episodes:=1", "-p", "lockstep_timeout_ms:=2000", "-p", "startup_wait_s:=0.0"]);
    let mut previous: Option<mavteam_msgs::builtin_interfaces::Time> = None;
    let deadline = Instant::now() + Duration::from_secs(90);
    let result = loop {
        assert!(Instant::now() < deadline, "the episode did not end within 90 s");
        if let Some(r) = results.try_next(Duration::from_millis(1)) {
            break r;
        }
        let Some(o) = odom.try_next(Duration::from_millis(200)) else { continue };
        if previous == Some(o.header.stamp) {
            continue;
        }
        let header = o.header.clone();
        junk.publish(TruncatedCommand { header: header.clone() }).unwrap();
        cmd.publish(MavCommand { header: header.clone(), yaw: f64::NAN, pitch: 0.0, roll: 0.0, detonate: false, inputs_stale: false }).unwrap();
        if let Some(p) = previous {
            cmd.publish(MavCommand {
                header: mavteam_msgs::std_msgs::Header { stamp: p, frame_id: String::new() },
                yaw: 0.0,
                pitch: -1.0,
                roll: 0.0,
                detonate: true,
                inputs_stale: false,
            })
            .unwrap();
        }
        cmd.publish(MavCommand { header: header.clone(), yaw: 0.0, pitch: 5.0, roll: 0.0, detonate: false, inputs_stale: false }).unwrap();
        cmd.publish(MavCommand { header, yaw: 0.0, pitch: 1.0, roll: 0.0, detonate: false, inputs_stale: false }).unwrap();
        previous = Some(o.header.stamp);
    };
    assert_eq!(result.mavs[0].cause, "exited", "flew with pitch +1 and never detonated: {result:?}");
    assert_eq!(result.substituted_commands, 0, "every step got its valid command after the refused ones");
    let mut seen_nan = false;
    let mut seen_clamp = false;
    let mut seen_malformed = false;
    while let Some(l) = rosout.try_next(Duration::from_millis(500)) {
        if l.name == "mav_sim" && l.level == 30 {
            seen_nan |= l.msg.contains("yaw = NaN is not finite; dropped");
            seen_clamp |= l.msg.contains("pitch outside [-1, 1]; dropped");
            seen_malformed |= l.msg.contains("malformed message dropped");
        }
        if seen_nan && seen_clamp && seen_malformed {
            break;
        }
    }
    assert!(seen_nan && seen_clamp && seen_malformed, "rosout warnings: NaN {seen_nan}, out of range {seen_clamp}, malformed {seen_malformed}");
    // The pitch-only flight: the offline model with a constant pitch of +1 ends the same way.
    let offline = run_episode(
        &ScenarioSettings { team_size: 1, ..Default::default() },
        &mavteam_core::Network::new({
            let mut g = [0.0; mavteam_core::GENE_COUNT];
            g[26] = 30.0;
            g
        }),
        1,
        None,
    );
    assert_eq!(serde_json::to_string(&outcome_of(&result)).unwrap(), serde_json::to_string(&offline.outcome()).unwrap());
}

#[test]
fn ros_command_line_remaps_renames_and_params_files_on_real_processes() {
    use mavteam_msgs::rcl_interfaces::Log;
    let domain = 121;
    let dir = TempDir::new("cmdline");
    let params = dir.0.join("p.yaml");
    std::fs::write(&params, "/**:\n  ros__parameters:\n    noise_std_gu: 9.0\n/satellite:\n  ros__parameters:\n    latency_steps: 5\n").unwrap();
    let mut peer = Peer::new(domain);
    let rosout = peer.subscribe::<Log>("/rosout");
    let remapped = peer.subscribe::<MavCommand>("/elsewhere/cmd");
    let mut procs = Procs::new(domain);
    procs.start("mav_sim", "mav_sim", &["-p", "team_size:=1", "-p", "episodes:=0", "-p", "startup_wait_s:=0.0", "-p", "lockstep_timeout_ms:=100"]);
    let p = params.display().to_string();
    procs.start("target_tracker", "target_tracker", &["-r", "__node:=satellite", "--params-file", &p]);
    procs.start("mav_0", "mav_controller", &["-r", "__ns:=/mav_0", "-r", "cmd:=/elsewhere/cmd"]);
    // The renamed tracker read both sections of the file; the remapped controller publishes elsewhere.
    rosout.until(Duration::from_secs(30), "the renamed tracker's start-up line with the file's values", |l| {
        l.name == "satellite" && l.msg.contains("noise 9 GU") && l.msg.contains("latency 5 steps")
    });
    let c = remapped.next(Duration::from_secs(30), "the controller's commands on the remapped topic");
    assert_eq!(c.header.frame_id, "mav_0/base_link");
}

// ---- Faults (issue: faults, bad input and distribution): real processes, real signals. ----

/// Names of the RustDDS threads of process `pid` (its event loop and discovery).
fn dds_threads(pid: u32) -> Vec<String> {
    mavteam_nodes::ros::thread_names(&pid.to_string(), mavteam_nodes::ros::DDS_THREAD_PREFIX)
}

fn signal(pid: u32, sig: i32) {
    assert_eq!(unsafe { libc::kill(pid as i32, sig) }, 0, "kill({pid}, {sig})");
}

/// SIGSTOP for `pause`, then SIGCONT (Ctrl-Z and `fg`, a debugger, a frozen cgroup).
fn pause_process(pid: u32, pause: Duration) {
    pause_pids(&[pid], pause);
}

/// [`pause_process`] for several processes at once.
fn pause_pids(pids: &[u32], pause: Duration) {
    pids.iter().for_each(|&p| signal(p, libc::SIGSTOP));
    std::thread::sleep(pause);
    pids.iter().for_each(|&p| signal(p, libc::SIGCONT));
}

/// Every node kind stopped and continued, for 50 ms and for 3 s (longer than every timeout): no node
/// loses a DDS thread, and the episodes after the one in flight are the model's, equal to offline.
#[test]
fn stop_and_continue_of_any_node_leaves_the_team_whole() {
    let domain = 133;
    let genome = default_genome();
    let mut peer = Peer::new(domain);
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let mut procs = Procs::new(domain);
    procs.team(2, &genome, &["-p", "episodes:=0", "-p", "seed:=100"]);
    results.next(Duration::from_secs(60), "the first EpisodeResult");
    let tags = ["mav_sim", "target_tracker", "mav_0", "mav_1"];
    let threads: Vec<Vec<String>> = tags.iter().map(|t| dds_threads(procs.pid(t))).collect();
    assert!(threads.iter().all(|t| t.len() == 2), "each node has its two DDS threads: {threads:?}");
    for pause in [Duration::from_millis(50), Duration::from_secs(3)] {
        for tag in ["mav_sim", "target_tracker", "mav_1"] {
            let back = |procs: &Procs| ["mav_0", "mav_1"].map(|m| procs.log(m).matches("target broadcasts are back").count());
            let before = back(&procs);
            pause_process(procs.pid(tag), pause);
            if tag == "target_tracker" && pause > Duration::from_secs(1) {
                // The controllers flew on the last fix meanwhile (the sim raced on), and the tracker
                // catches up on a backlog of states: exact episodes start once both see it back.
                let deadline = Instant::now() + Duration::from_secs(30);
                while back(&procs).iter().zip(before).any(|(now, then)| *now == then) {
                    assert!(Instant::now() < deadline, "the controllers never saw the tracker back: {}", procs.logs());
                    std::thread::sleep(Duration::from_millis(20));
                }
            }
            // Skip what was delivered by now and the episode in flight; the next two must be exact.
            let mut last = results.next(Duration::from_secs(60), &format!("an episode after {tag} was paused for {pause:?}")).episode;
            while let Some(r) = results.try_next(Duration::from_millis(100)) {
                last = r.episode;
            }
            let mut checked = 0;
            while checked < 2 {
                let r = results.next(Duration::from_secs(60), &format!("episodes after {tag} was paused for {pause:?}"));
                if r.episode <= last + 1 {
                    continue;
                }
                assert_eq!(r.substituted_commands, 0, "episode {} after pausing {tag} for {pause:?}", r.episode);
                assert_eq!(
                    serde_json::to_string(&outcome_of(&r)).unwrap(),
                    offline_json(&genome, 2, r.seed),
                    "seed {} after pausing {tag} for {pause:?}",
                    r.seed
                );
                checked += 1;
            }
            for (t, before) in tags.iter().zip(&threads) {
                assert_eq!(&dds_threads(procs.pid(t)), before, "{t}'s DDS threads after pausing {tag} for {pause:?}");
            }
        }
    }
}

/// The tracker dies mid-episode: the controllers notice once (one timeout), then fly on the last
/// fix, flagged stale; the target is static, so the episode is still the offline one, but it and
/// every later one (flown on the previous episode's fix) say they are not the model's.
#[test]
fn a_killed_tracker_leaves_the_last_fix_flying() {
    let domain = 134;
    let genome = default_genome();
    let seed = (300..400)
        .find(|&s| {
            offline_json(&genome, 2, s).contains("\"success\":true")
                && run_episode(&ScenarioSettings { team_size: 2, ..Default::default() }, &GenomeFile::load(&genome).unwrap().network(), s, None).steps() > 60
        })
        .unwrap();
    let mut peer = Peer::new(domain);
    let status = peer.subscribe::<MavStatus>("/mav_0/status");
    let commands = peer.subscribe::<MavCommand>("/mav_0/cmd");
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let mut procs = Procs::new(domain);
    procs.team(2, &genome, &["-p", "episodes:=3", "-p", &format!("seed:={seed}")]);
    status.until(Duration::from_secs(30), "mav_0 flying at step 20", |s| s.step >= 20);
    procs.kill("target_tracker");
    let r = results.next(Duration::from_secs(60), "the verdict after the tracker was killed");
    assert_eq!(r.substituted_commands, 0);
    assert!(r.stale_commands > 0, "the episode flown on the last fix is flagged: {r:?}");
    assert_eq!(serde_json::to_string(&outcome_of(&r)).unwrap(), offline_json(&genome, 2, seed));
    for k in 1..3 {
        let r = results.next(Duration::from_secs(120), &format!("episode {k} without a tracker"));
        assert!(r.stale_commands > 0, "episode {k}, flown on an earlier episode's fix, is flagged: {r:?}");
    }
    commands.until(Duration::from_secs(5), "a command flagged inputs_stale", |c| c.inputs_stale);
    assert!(procs.log("mav_0").contains("flying on the last fix"), "{}", procs.log("mav_0"));
}

/// A controller killed for good costs its timeouts once: the sim does not wait for it again in
/// later episodes, and each of those episodes says it is not the model's.
#[test]
fn a_dead_controller_is_waited_for_once() {
    let domain = 135;
    let mut peer = Peer::new(domain);
    let status = peer.subscribe::<MavStatus>("/mav_1/status");
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let mut procs = Procs::new(domain);
    procs.team(2, &paper_genome(), &["-p", "episodes:=4", "-p", "seed:=5", "-p", "lockstep_timeout_ms:=300"]);
    status.until(Duration::from_secs(30), "mav_1 flying at step 20", |s| s.step >= 20 && s.state == MavStatus::STATE_FLYING);
    procs.kill("mav_1");
    let rs: Vec<EpisodeResult> = (0..4).map(|k| results.next(Duration::from_secs(120), &format!("EpisodeResult {k}"))).collect();
    assert!(rs.iter().all(|r| r.substituted_commands > 0 && r.mavs.iter().all(|m| !m.cause.is_empty())), "{rs:?}");
    let log = procs.log("mav_sim");
    assert_eq!(log.matches("mav_1: 3 steps without a command").count(), 1, "dropped once:\n{log}");
    assert_eq!(log.matches("mav_1: no command for step").count(), 3, "three timeouts in all, not three per episode:\n{log}");
}

/// A new sim run beside controllers and a tracker of the last one: its first episode is the model's.
#[test]
fn a_restarted_sim_starts_clean() {
    let domain = 136;
    let genome = default_genome();
    let mut peer = Peer::new(domain);
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let mut procs = Procs::new(domain);
    procs.team(2, &genome, &["-p", "episodes:=2", "-p", "seed:=200"]);
    for _ in 0..2 {
        results.next(Duration::from_secs(60), "the first run's episodes");
    }
    procs.kill("mav_sim");
    procs.start("mav_sim_again", "mav_sim", &["-p", "team_size:=2", "-p", "episodes:=2", "-p", "seed:=210"]);
    for seed in [210, 211] {
        let r = results.until(Duration::from_secs(60), &format!("the new run's seed {seed}"), |r| r.seed == seed);
        assert_eq!(r.substituted_commands, 0);
        assert_eq!(serde_json::to_string(&outcome_of(&r)).unwrap(), offline_json(&genome, 2, seed), "seed {seed} of the new run");
    }
    assert!(procs.log("mav_0").contains("a new run"), "{}", procs.log("mav_0"));
}

/// The launcher does not pass off an episode that is not the model's: exit code 3, with the seeds.
#[test]
fn launcher_exits_3_when_an_episode_is_not_the_models() {
    let _share = share();
    use std::io::BufRead;
    assert_private_network();
    let dir = TempDir::new("launcher-not-model");
    let params = dir.0.join("short-timeout.yaml");
    std::fs::write(&params, "mav_sim:\n  ros__parameters:\n    lockstep_timeout_ms: 100\n").unwrap();
    let mut launcher = command(&bin("mavteam"), 137)
        .args(["run", "--team-size", "2", "--controllers", "process", "--episodes", "30", "--params-file"])
        .arg(&params)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let kids = wait_for_children(launcher.id(), 4);
    let controller = controller_of_mav_1(&kids);
    let mut lines = std::io::BufReader::new(launcher.stdout.take().unwrap()).lines();
    lines.next().expect("a first episode line").unwrap();
    pause_process(controller, Duration::from_millis(1000));
    assert_eq!(lines.count(), 29, "every episode is still printed");
    let status = wait_exit(&mut launcher, Duration::from_secs(60));
    let mut stderr = String::new();
    std::io::Read::read_to_string(launcher.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert_eq!(status.code(), Some(3), "{stderr}");
    assert!(stderr.contains("not the model's"), "{stderr}");
}

/// Ctrl-C in a terminal signals the whole process group: the launcher says it was stopped (130),
/// not that a child ended early.
#[test]
fn group_ctrl_c_stops_the_launcher_with_130() {
    let _share = share();
    assert_private_network();
    let mut cmd = command(&bin("mavteam"), 138);
    unsafe {
        use std::os::unix::process::CommandExt;
        cmd.pre_exec(|| {
            libc::setpgid(0, 0);
            Ok(())
        });
    }
    let mut launcher =
        cmd.args(["run", "--episodes", "1000", "--team-size", "2", "--controllers", "process"]).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let kids = wait_for_children(launcher.id(), 4);
    std::thread::sleep(Duration::from_millis(500));
    unsafe {
        libc::kill(-(launcher.id() as i32), libc::SIGINT);
    }
    let status = wait_exit(&mut launcher, Duration::from_secs(15));
    let mut stderr = String::new();
    std::io::Read::read_to_string(launcher.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert_eq!(status.code(), Some(130), "{stderr}");
    assert!(!stderr.contains("before the run finished"), "{stderr}");
    assert_all_stopped(&kids, "after a group SIGINT");
}

/// `--help` prints the node's parameters and exits 0 without reading the ROS environment or opening
/// DDS: a ROS_DOMAIN_ID that would make the node fail does not matter.
#[test]
fn help_never_touches_the_network() {
    let _share = share();
    assert_private_network();
    for (binary, parameter, args) in [
        ("mav_sim", "lockstep_timeout_ms", &[][..]),
        ("mav_controller", "genome_file", &[]),
        ("target_tracker", "noise_std_gu", &[]),
        ("controller_container", "--mavs", &["--mavs", "0-1"]),
        ("mav_recorder", "flush_every_s", &[]),
        ("mav_bridge", "address", &[]),
    ] {
        let run = |args: &[&str]| command(&bin(binary), 139).env("ROS_DOMAIN_ID", "not-a-number").args(args).output().unwrap();
        let help = run(&["--help"]);
        let text = String::from_utf8_lossy(&help.stdout);
        assert!(help.status.success() && text.contains(parameter) && text.contains("Usage:"), "{binary} --help: {text}");
        let node = run(args);
        assert!(!node.status.success() && String::from_utf8_lossy(&node.stderr).contains("ROS_DOMAIN_ID"), "{binary} without --help reads the environment");
        // Bad ROS arguments are refused before the environment is read (so before DDS opens).
        let bad = run(&[args, &["--ros-args", "--bogus"]].concat());
        let err = String::from_utf8_lossy(&bad.stderr);
        assert!(!bad.status.success() && err.contains("--bogus") && !err.contains("ROS_DOMAIN_ID"), "{binary} --ros-args --bogus: {err}");
    }
}

/// The sim's episode results so far, from its stdout (one EpisodeResult JSON line each).
fn sim_results(procs: &Procs, tag: &str) -> Vec<EpisodeResult> {
    procs.log(tag).lines().filter_map(|l| serde_json::from_str(l).ok()).collect()
}

/// Two hosts on a bad link (5% of frames lost each way, 20 ms delay; a relay of ours, seeded):
/// sim and tracker on one, the controllers on the other. Lockstep still equals offline.
#[test]
fn lockstep_over_a_lossy_link_between_two_hosts_equals_offline() {
    let link = TwoHosts::new(0.05, Duration::from_millis(20), 7);
    let genome = default_genome();
    let mut procs = Procs::new(140);
    let g = format!("genome_file:={}", genome.display());
    procs.start_in(link.host(0), "mav_sim", "mav_sim", &["-p", "team_size:=2", "-p", "episodes:=3", "-p", "seed:=70"]);
    procs.start_in(link.host(0), "target_tracker", "target_tracker", &[]);
    for i in 0..2 {
        let ns = format!("__ns:=/mav_{i}");
        procs.start_in(link.host(1), &format!("mav_{i}"), "mav_controller", &["-r", &ns, "-p", &g]);
    }
    let deadline = Instant::now() + Duration::from_secs(240);
    let results = loop {
        let r = sim_results(&procs, "mav_sim");
        if r.len() == 3 {
            break r;
        }
        assert!(Instant::now() < deadline, "3 episodes over the lossy link within 240 s; got {}", r.len());
        std::thread::sleep(Duration::from_millis(200));
    };
    let (copied, dropped) = *link.counts.lock().unwrap();
    eprintln!("lossy link: {copied} frames copied, {dropped} dropped");
    assert!(dropped > 0 && copied > 20 * dropped / 2, "the link lost frames: {copied} copied, {dropped} dropped");
    for r in results {
        assert_eq!(r.substituted_commands, 0, "seed {}: every command crossed the link in time", r.seed);
        assert_eq!(serde_json::to_string(&outcome_of(&r)).unwrap(), offline_json(&genome, 2, r.seed), "seed {} across the lossy link", r.seed);
    }
}

/// Measurement, not a check (run with `--ignored --nocapture`; figures in docs/reliability.md): real
/// time at 50 Hz across the two-host link, clean and lossy, against offline on the same seeds.
#[test]
#[ignore]
fn realtime_over_a_lossy_link_measured() {
    let genome = default_genome();
    let episodes = 10;
    for (k, (loss, delay_ms)) in [(0.0, 0u64), (0.05, 20)].into_iter().enumerate() {
        let link = TwoHosts::new(loss, Duration::from_millis(delay_ms), 7);
        let mut procs = Procs::new(141 + k as u16);
        let g = format!("genome_file:={}", genome.display());
        let e = format!("episodes:={episodes}");
        procs.start_in(link.host(0), "mav_sim", "mav_sim", &["-p", "team_size:=2", "-p", &e, "-p", "seed:=80", "-p", "mode:=realtime"]);
        procs.start_in(link.host(0), "target_tracker", "target_tracker", &[]);
        for i in 0..2 {
            let ns = format!("__ns:=/mav_{i}");
            procs.start_in(link.host(1), &format!("mav_{i}"), "mav_controller", &["-r", &ns, "-p", &g, "-p", "wait_for_target:=false"]);
        }
        let deadline = Instant::now() + Duration::from_secs(600);
        let results = loop {
            let r = sim_results(&procs, "mav_sim");
            if r.len() == episodes {
                break r;
            }
            assert!(Instant::now() < deadline, "episodes in real time");
            std::thread::sleep(Duration::from_millis(500));
        };
        let hits = results.iter().filter(|r| r.success).count();
        let same = results.iter().filter(|r| serde_json::to_string(&outcome_of(r)).unwrap() == offline_json(&genome, 2, r.seed)).count();
        let offline_hits = results.iter().filter(|r| offline_json(&genome, 2, r.seed).contains("\"success\":true")).count();
        let (copied, dropped) = *link.counts.lock().unwrap();
        eprintln!(
            "real time, loss {loss}, delay {delay_ms} ms: {hits}/{episodes} hits (offline {offline_hits}/{episodes}), {same} episodes equal to offline, mean steps {:.1}; {copied} frames copied, {dropped} dropped",
            results.iter().map(|r| r.steps as f64).sum::<f64>() / episodes as f64
        );
    }
}

/// kill -9 of a controller and of the tracker, each followed by a fresh process in its place: the
/// team takes it back, and the episodes after the one in flight equal offline.
#[test]
fn killed_and_restarted_nodes_rejoin_the_team() {
    let domain = 143;
    let genome = default_genome();
    let mut peer = Peer::new(domain);
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let mut procs = Procs::new(domain);
    procs.team(2, &genome, &["-p", "episodes:=0", "-p", "seed:=400", "-p", "lockstep_timeout_ms:=300"]);
    results.next(Duration::from_secs(60), "the first EpisodeResult");
    let g = format!("genome_file:={}", genome.display());
    for (tag, binary, args) in [("mav_1", "mav_controller", vec!["-r", "__ns:=/mav_1", "-p", g.as_str()]), ("target_tracker", "target_tracker", vec![])] {
        signal(procs.pid(tag), libc::SIGKILL);
        std::thread::sleep(Duration::from_millis(1500));
        let again = format!("{tag}_again");
        procs.start(&again, binary, &args);
        // Wait until the new process is part of the team (an episode of the model's), then two more.
        results.until(Duration::from_secs(60), &format!("an episode of the model's after {tag} came back"), |r| {
            r.substituted_commands == 0 && serde_json::to_string(&outcome_of(r)).unwrap() == offline_json(&genome, 2, r.seed)
        });
        for _ in 0..2 {
            let r = results.next(Duration::from_secs(60), &format!("episodes after {tag} was restarted"));
            assert_eq!(r.substituted_commands, 0, "seed {} after restarting {tag}", r.seed);
            assert_eq!(serde_json::to_string(&outcome_of(&r)).unwrap(), offline_json(&genome, 2, r.seed), "seed {} after restarting {tag}", r.seed);
        }
        assert!(!dds_threads(procs.pid(&again)).is_empty(), "{again} is up");
    }
    // A reader killed for good (a second tracker, reading /sim/target) stops acknowledging until its
    // lease expires (50 s); the sim's reliable writers keep the last samples and go on (they used to
    // block after 8192 unacknowledged samples, stalling every other reader too).
    procs.start("spy", "target_tracker", &["-r", "__node:=spy"]);
    std::thread::sleep(Duration::from_millis(1500));
    signal(procs.pid("spy"), libc::SIGKILL);
    let mut steps = 0;
    while steps < 20_000 {
        let r = results.next(Duration::from_secs(60), "episodes after a reader of /sim/target was killed");
        assert_eq!(r.substituted_commands, 0, "seed {} with a dead reader of /sim/target", r.seed);
        assert_eq!(serde_json::to_string(&outcome_of(&r)).unwrap(), offline_json(&genome, 2, r.seed), "seed {} with a dead reader", r.seed);
        steps += r.steps;
    }
    assert!(!procs.log("mav_sim").contains("failed: WouldBlock"), "no publish blocked:\n{}", procs.log("mav_sim"));
}

/// A controller whose settings differ from the sim's where it computes with them (here the Gray code
/// of its inputs) says which field and does not fly; the episode then says it is not the model's.
#[test]
fn a_controller_with_other_settings_refuses_to_fly() {
    let domain = 144;
    let dir = TempDir::new("other-settings");
    let settings = dir.0.join("gray16.yaml");
    std::fs::write(&settings, "gray_code: gray16\n").unwrap();
    let mut peer = Peer::new(domain);
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let mut procs = Procs::new(domain);
    procs.start("mav_sim", "mav_sim", &["-p", "team_size:=1", "-p", "episodes:=1", "-p", "lockstep_timeout_ms:=200"]);
    procs.start("target_tracker", "target_tracker", &[]);
    let (g, s) = (format!("genome_file:={}", default_genome().display()), format!("settings_file:={}", settings.display()));
    procs.start("mav_0", "mav_controller", &["-r", "__ns:=/mav_0", "-p", &g, "-p", &s]);
    let r = results.next(Duration::from_secs(60), "the episode with a mismatched controller");
    assert!(r.substituted_commands > 0, "{r:?}");
    let log = procs.log("mav_0");
    assert!(log.contains("settings differ from the sim's in gray_code") && log.contains("gray16.yaml"), "{log}");
}

// ---- Targets (issue: robust, escaping and cooperative targets, the satellite fix). ----

/// Each target behaviour with a late, noisy, lossy satellite fix: the sim moves the target and
/// counts hits, the tracker broadcasts core's fix of the sim's settings, the controllers fly it, and
/// the episodes equal offline. The seeds are ones whose outcome the fix changes (a tracker relaying
/// the truth fails) and, for the moving targets, where the target moved.
#[test]
fn every_target_behaviour_with_a_late_noisy_fix_equals_offline_in_lockstep() {
    let dir = TempDir::new("tasks");
    let genome = default_genome();
    let network = GenomeFile::load(&genome).unwrap().network();
    for (k, behaviour) in ["static", "robust", "escaping", "cooperative"].into_iter().enumerate() {
        let path = dir.0.join(format!("{behaviour}.yaml"));
        let fix = "fix:\n  period_steps: 2\n  latency_steps: 5\n  noise_std_gu: 10.0\n  dropout_probability: 0.2\n";
        std::fs::write(&path, format!("target:\n  behaviour: {behaviour}\n{fix}")).unwrap();
        let settings = mavteam_core::load_settings(&path).unwrap();
        let exact = ScenarioSettings { fix: Default::default(), ..settings.clone() };
        let base = 100 * k as u64 + 1000;
        let first = (base..base + 200)
            .find(|&seed| {
                let with_fix = run_episode(&settings, &network, seed, None);
                let moved = with_fix.target() != settings.scenario(seed).target;
                with_fix.outcome() != run_episode(&exact, &network, seed, None).outcome() && (moved || !settings.target.behaviour.moves())
            })
            .expect("a seed whose outcome the fix changes within 200");
        lockstep_matches_offline_in(Some(&path), 145 + k as u16, 4, &genome, first, 1);
    }
}

/// `mavteam run --task cooperative` flies the shipped cooperative genome in its settings, as
/// `mav-evolve episode --settings params/evolution-cooperative.yaml` does.
#[test]
fn launcher_runs_a_task_with_its_shipped_genome_and_settings() {
    let lines = launcher_lines(149, &["--task", "cooperative", "--episodes", "2", "--seed", "71"]);
    let settings = mavteam_core::load_settings(&repo().join("params/evolution-cooperative.yaml")).unwrap();
    let genome = repo().join("params/genomes/cooperative.genome.json");
    assert_eq!(lines, vec![offline_json_in(&settings, &genome, 4, 71), offline_json_in(&settings, &genome, 4, 72)]);
    assert!(lines.iter().any(|l| l.contains("\"hits\":1") || l.contains("\"hits\":2")), "the episodes hit: {lines:?}");
}

// ---- Memory (issue: Jordan context units and teammate signals). ----

/// A Jordan genome (the urban genome with context weights) in the city, over DDS: each controller
/// feeds its own previous outputs back, found by the MAV's status of the step, and the episodes
/// equal offline. The seeds are ones the context weights change (a controller ignoring its context
/// fails the test).
#[test]
fn lockstep_jordan_genome_team_of_four_equals_offline() {
    use mavteam_core::architecture::{Architecture, GeneLayout};
    use mavteam_core::Network;
    let dir = TempDir::new("jordan");
    let urban = GenomeFile::load(&urban_genome()).unwrap().network().widened(Architecture::JordanSonar9).unwrap();
    let layout = GeneLayout::of(Architecture::JordanSonar9.inputs());
    let mut genes = urban.genes().to_vec();
    for (block, w) in [(layout.yaw, 0.8), (layout.pitch, -0.6), (layout.roll, 0.5)] {
        for k in 17..20 {
            genes[block + k] = w * (k as f64 - 17.5);
        }
    }
    let jordan = Network::with_architecture(Architecture::JordanSonar9, genes).unwrap();
    lockstep_in_the_city_where_it_differs(&dir, &jordan, &urban, 150);
}

/// `network` over DDS in lockstep, a team of four in the city, equals offline on two episodes from
/// the first seed where it flies otherwise than `plain` (what it adds must show).
fn lockstep_in_the_city_where_it_differs(dir: &TempDir, network: &mavteam_core::Network, plain: &mavteam_core::Network, domain: u16) {
    let path = dir.0.join("network.genome.json");
    GenomeFile::of_network(network, mavteam_core::Provenance::default()).save(&path).unwrap();
    let settings = mavteam_core::load_settings(&urban_settings()).unwrap();
    let first = (81..200)
        .find(|&seed| run_episode(&settings, network, seed, None).outcome() != run_episode(&settings, plain, seed, None).outcome())
        .unwrap_or_else(|| panic!("a seed where {} flies otherwise than {}", network.architecture(), plain.architecture()));
    lockstep_matches_offline_in(Some(&urban_settings()), domain, 4, &path, first, 2);
}

/// A genome with a hidden layer (`hidden4-sonar-9`: the urban genome widened, its hidden units
/// reading the sonars and steering) in the city, over DDS: the episodes equal offline. The seed is
/// one the hidden units change (a controller ignoring them fails the test).
#[test]
fn lockstep_hidden_layer_genome_team_of_four_equals_offline() {
    use mavteam_core::architecture::Architecture;
    use mavteam_core::Network;
    let dir = TempDir::new("hidden");
    let a = Architecture::Hidden4Sonar9;
    let urban = GenomeFile::load(&urban_genome()).unwrap().network().widened(a).unwrap();
    let g = a.gene_layout();
    let mut genes = urban.genes().to_vec();
    for j in 0..g.hiddens {
        let unit = g.hidden_unit(j);
        for k in 8..17 {
            genes[unit + k] = (j as f64 + 1.0) * (k as f64 - 12.0) / 4.0;
        }
        genes[unit + g.inputs] = j as f64 - 1.5;
        for (o, w) in [0.8, -0.5, 0.4].into_iter().enumerate() {
            genes[unit + g.inputs + 1 + o] = if j % 2 == 0 { w } else { -w };
        }
    }
    let hidden = Network::with_architecture(a, genes).unwrap();
    lockstep_in_the_city_where_it_differs(&dir, &hidden, &urban, 146);
}

/// The urban genome as `a`, with strong weights on what it hears (and a signal unit saying how
/// close the target is): teammates steer it.
fn steered_by_teammates(a: mavteam_core::Architecture) -> mavteam_core::Network {
    let mut genes = GenomeFile::load(&urban_genome()).unwrap().network().widened(a).unwrap().genes().to_vec();
    let (g, inputs) = (a.gene_layout(), a.input_layout());
    let heard = inputs.explicit.or(inputs.heard).unwrap();
    for (block, w) in [(g.yaw, 0.9), (g.pitch, -0.5), (g.roll, 0.4)] {
        for k in heard..inputs.count {
            genes[block + k] = w * (1.0 + (k - heard) as f64);
        }
        if let Some(c) = inputs.context {
            genes[block + c] = -w;
        }
    }
    if g.signals == 1 {
        genes[g.signal + 7] = 3.0;
        genes[g.signal + g.inputs] = -2.0;
    }
    mavteam_core::Network::with_architecture(a, genes).unwrap()
}

/// Signalling genomes in the city over DDS, in lockstep: each controller publishes its signal on
/// /mav_N/signal and hears its teammates' (the sim relays nothing), with the cooperative task's
/// settings (range 400 GU, 10% of the messages lost, seeded): the episodes equal offline, for the
/// explicit protocol and for memory with a self-organised signal. The seeds are ones the signals
/// change (a controller that heard nothing, or every message, fails the test).
#[test]
fn lockstep_signalling_genomes_team_of_four_equal_offline() {
    use mavteam_core::{Architecture, Provenance};
    let dir = TempDir::new("signals");
    let settings_path = repo().join("params/signals/evolution-cooperative-selforg.yaml");
    let settings = mavteam_core::load_settings(&settings_path).unwrap();
    let deaf =
        mavteam_core::ScenarioSettings { signals: mavteam_core::signal::SignalSettings { loss_probability: 1.0, ..settings.signals }, ..settings.clone() };
    for (a, domain) in [(Architecture::ExplicitSonar9, 157), (Architecture::JordanSelfOrgSonar9, 158)] {
        let network = steered_by_teammates(a);
        let path = dir.0.join(format!("{a}.genome.json"));
        GenomeFile::of_network(&network, Provenance::default()).save(&path).unwrap();
        let first = (300..500)
            .find(|&seed| run_episode(&settings, &network, seed, None).outcome() != run_episode(&deaf, &network, seed, None).outcome())
            .expect("a seed the signals change");
        lockstep_matches_offline_in(Some(&settings_path), domain, 4, &path, first, 2);
    }
}

// ---- The DDS layer itself. ----

/// Creating many writers and readers on one topic while other participants come and go must not
/// deadlock (it did, about once in ten suite runs, as a sim that never logged its first line: the
/// discovery thread sent a notification on a full channel while holding the discovery database's
/// read lock; the participant's event loop, which drains that channel, waited to read the database
/// behind our thread's pending write; vendor/README.md). Every endpoint here brings one
/// notification per endpoint already on the topic, so the channel (32) fills at once.
#[test]
fn endpoint_creation_beside_discovery_never_deadlocks() {
    let _share = share();
    use mavteam_msgs::std_msgs::String as Text;
    const ROUNDS: u32 = 8;
    let domain = 151;
    let (done_tx, done_rx) = std::sync::mpsc::channel();
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    // Participants joining: each one's announcements make the event loop read the database.
    let comers = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut peers = Vec::new();
            while !stop.load(std::sync::atomic::Ordering::Relaxed) && peers.len() < 12 {
                peers.push(Peer::new(domain));
                std::thread::sleep(Duration::from_millis(150));
            }
            peers
        })
    };
    std::thread::spawn(move || {
        let mut maker = Peer::new(domain);
        let mut keep = Vec::new();
        for _ in 0..40 {
            keep.push(maker.subscribe::<Text>("/stress"));
        }
        let mut writers = Vec::new();
        // Spread over the seconds in which the others join.
        for round in 0..ROUNDS {
            for _ in 0..25 {
                writers.push(maker.publisher::<Text>("/stress"));
                std::thread::sleep(Duration::from_millis(15));
            }
            let _ = done_tx.send(round);
        }
        let _ = done_tx.send(u32::MAX);
        // Dropped after the verdict.
        drop((writers, keep, maker));
    });
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut last = None;
    loop {
        match done_rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
            Ok(u32::MAX) => break,
            Ok(round) => last = Some(round),
            Err(_) => panic!("endpoint creation hung after round {last:?} of {ROUNDS} (a deadlock in the DDS layer)"),
        }
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    drop(comers.join());
}

// ---- Swarms: many controllers in one process. ----

/// 64 MAVs in lockstep, their controllers in one `controller_container` (the launcher's choice above
/// 8 MAVs): two episodes equal offline bit for bit.
#[test]
fn sixty_four_mavs_in_a_container_equal_offline() {
    let _alone = alone();
    let lines = launcher_lines_alone(152, &["--team-size", "64", "--episodes", "2", "--seed", "40"]);
    assert_eq!(lines, vec![offline_json(&default_genome(), 64, 40), offline_json(&default_genome(), 64, 41)]);
}

/// 256 MAVs in four containers: the first episode, flown while the swarm's discovery is still
/// settling, is the model's (no substituted command: `mavteam run` exits 0) and equals offline.
/// Before ros2-client's `track_ros_graph` (vendor/README.md) every node of a container decoded
/// every participant's node list, and containers missed the lockstep timeout in 3 of 3 runs.
#[test]
fn two_hundred_fifty_six_mavs_fly_their_first_episode_as_offline() {
    let _alone = alone();
    let settings = repo().join("params/evolution-swarm-256.yaml");
    let lines = launcher_lines_alone(159, &["--settings", "params/evolution-swarm-256.yaml", "--episodes", "1", "--seed", "7"]);
    let offline = mavteam_core::load_settings(&settings).unwrap();
    assert_eq!(lines, vec![offline_json_in(&offline, &default_genome(), 256, 7)]);
}

/// In a container each controller is still its own node: its own parameter service, genome and
/// GenomeInfo. A swap on one changes only that MAV (and a refused one changes nothing); a team of
/// one process per MAV and a container fly the same episode.
#[test]
fn controllers_in_a_container_are_nodes_of_their_own() {
    let domain = 153;
    let dir = TempDir::new("container");
    let yaw = dir.genome("yaw.genome.json", &[(25, 30.0)]);
    let pitch = dir.genome("pitch.genome.json", &[(26, 30.0)]);
    let mut peer = Peer::new(domain);
    // The members answer together on the team topic (docs/topics.md, "Team topics").
    let team = peer.subscribe_qos::<TeamCommand>("/sim/team_cmd", mavteam_nodes::convert::record::Qos::team());
    let infos: Vec<_> = (0..2).map(|i| peer.subscribe_qos::<GenomeInfo>(&format!("/mav_{i}/genome"), qos_latched(1))).collect();
    let of = |t: &TeamCommand, i: u32| t.mav_ids.iter().zip(&t.commands).find(|(id, _)| **id == i).map(|(_, c)| c.clone());
    let mut procs = Procs::new(domain);
    procs.start("mav_sim", "mav_sim", &["-p", "team_size:=2", "-p", "episodes:=0"]);
    procs.start("target_tracker", "target_tracker", &[]);
    let genome = format!("genome_file:={}", yaw.display());
    let mut cmd = command(&bin("controller_container"), domain);
    cmd.args(["--mavs", "0-1"]);
    procs.spawn_logged("controllers", cmd, &["-p", &genome]);
    for (i, info) in infos.iter().enumerate() {
        let g = info.next(Duration::from_secs(30), "the latched genome info of each member");
        assert!(g.genome_file.ends_with("yaw.genome.json"), "mav_{i}: {}", g.genome_file);
        team.until(Duration::from_secs(30), "a command with yaw = +1", |t| of(t, i as u32).is_some_and(|c| c.yaw == 1.0 && c.pitch == 0.0));
    }
    let (ok, reason) = peer.set_parameter("/mav_1/mav_controller", "genome_file", ParamValue::String(pitch.display().to_string()));
    assert!(ok, "{reason}");
    team.until(Duration::from_secs(10), "mav_1 flies the new genome", |t| of(t, 1).is_some_and(|c| c.pitch == 1.0 && c.yaw == 0.0));
    infos[1].until(Duration::from_secs(10), "mav_1's genome info names pitch.genome.json", |g| g.genome_file.ends_with("pitch.genome.json"));
    let mut seen = 0;
    while seen < 20 {
        let t = team.next(Duration::from_secs(10), "mav_0's commands after mav_1's swap");
        assert_eq!(t.mav_ids.len(), t.commands.len());
        if let Some(c) = of(&t, 0) {
            assert!(c.yaw == 1.0 && c.pitch == 0.0, "mav_0 keeps its genome: {c:?}");
            seen += 1;
        }
    }
    assert!(infos[0].try_next(Duration::from_millis(300)).is_none(), "no new genome info for mav_0");
    let (ok, reason) = peer.set_parameter("/mav_0/mav_controller", "mav_id", ParamValue::Integer(3));
    assert!(!ok && reason.contains("start-up"), "each member refuses as a process would: {reason}");
    // A malformed team command is dropped whole, and said so.
    let bad = peer.publisher::<TeamCommand>("/sim/team_cmd");
    let stray = MavCommand { yaw: -1.0, ..Default::default() };
    let mut logged = false;
    for _ in 0..40 {
        bad.publish(TeamCommand { mav_ids: vec![0, 7], commands: vec![stray.clone(), stray.clone()] }).unwrap();
        if procs.log("mav_sim").contains("/sim/team_cmd: mav_id 7 is not one of the team's 2 MAVs; message dropped") {
            logged = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(250));
    }
    assert!(logged, "the sim logs the refused team command");
    drop(procs);
    let lines = launcher_lines(153, &["--team-size", "4", "--episodes", "2", "--seed", "11", "--controllers", "container"]);
    assert_eq!(lines, launcher_lines(153, &["--team-size", "4", "--episodes", "2", "--seed", "11", "--controllers", "process"]));
    assert_eq!(lines[0], offline_json(&default_genome(), 4, 11));
}

/// A recording's messages by topic: (log time, payload) in file order.
type ByTopic = std::collections::BTreeMap<String, Vec<(u64, Vec<u8>)>>;

/// Every message of an MCAP file by topic, as (log time, payload), in file order; with the error that
/// ended the read, if the file is cut short.
fn mcap_messages(bytes: &[u8]) -> (ByTopic, Option<String>) {
    let mut out = ByTopic::default();
    let stream = match mcap::MessageStream::new(bytes) {
        Ok(s) => s,
        Err(e) => return (out, Some(e.to_string())),
    };
    for m in stream {
        match m {
            Ok(m) => out.entry(m.channel.topic.clone()).or_default().push((m.log_time, m.data.into_owned())),
            Err(e) => return (out, Some(e.to_string())),
        }
    }
    (out, None)
}

/// `mavteam run --record` over DDS and the offline export (`mav-evolve episode --mcap`'s
/// [`Export`](mavteam_nodes::convert::topics::Export)), same genome, settings and seeds: every topic the sim and the tracker publish carries the same payloads (bytes) at the
/// same sim times in both files, and the controllers' commands offline are all in the recording.
#[test]
fn a_lockstep_recording_equals_the_offline_export() {
    let dir = TempDir::new("record");
    let (live, offline) = (dir.0.join("live.mcap"), dir.0.join("offline.mcap"));
    let run = ["--settings", "params/evolution-urban.yaml", "--genome", "params/genomes/urban.genome.json", "--episodes", "2", "--seed", "5"];
    let live_arg = live.display().to_string();
    let lines = launcher_lines(154, &[&run[..], &["--record", &live_arg]].concat());
    assert_eq!(lines.len(), 2, "{lines:?}");
    {
        use mavteam_nodes::convert::{
            record::Recording,
            topics::{Export, RunShape},
        };
        let settings = mavteam_core::load_settings(&urban_settings()).unwrap();
        let genome = GenomeFile::load(&urban_genome()).unwrap();
        let mut export = Export::new(Recording::create(&offline).unwrap(), &settings, RunShape::of(&genome, &settings)).unwrap();
        for episode in 0..2 {
            export.begin_episode(episode, &settings).unwrap();
            let world = run_episode(&settings, &genome.network(), 5 + episode as u64, Some(&mut export));
            assert_eq!(serde_json::to_string(&world.outcome()).unwrap(), lines[episode as usize], "the recording's run is the offline run");
        }
        export.finish().unwrap();
    }
    let (live, cut) = mcap_messages(&std::fs::read(&live).unwrap());
    assert_eq!(cut, None, "the recording is complete");
    let (offline, cut) = mcap_messages(&std::fs::read(&offline).unwrap());
    assert_eq!(cut, None);
    assert!(offline.len() > 60 && offline.contains_key("/mav_3/sonar_8") && offline.contains_key("/sim/episode"), "{:?}", offline.keys());
    let set = |v: &[(u64, Vec<u8>)]| v.iter().map(|(_, p)| p.clone()).collect::<std::collections::BTreeSet<_>>();
    for (topic, messages) in &offline {
        let recorded = live.get(topic).map(|v| set(v)).unwrap_or_default();
        let (offline, only_live) = (set(messages), recorded.difference(&set(messages)).count());
        let only_offline = offline.difference(&recorded).count();
        assert_eq!(only_offline, 0, "{topic}: {only_offline} of {} offline payloads not recorded", offline.len());
        // The sim re-sends a state to late controllers: repeats, never other payloads.
        assert_eq!(only_live, 0, "{topic}: {only_live} recorded payloads not offline");
    }
    let odometry = &offline["/mav_0/odom"];
    assert_eq!(odometry.len(), 124 + 180, "one odometry per state, the end state included");
    assert!(live.contains_key("/rosout"), "topics beyond the run's are recorded too");
}

/// A recorder killed mid-run leaves a file that reads, chunk by chunk, up to its last flush, each
/// payload an odometry message that decodes.
#[test]
fn a_killed_recorder_leaves_a_readable_file() {
    let dir = TempDir::new("killed-recorder");
    let file = dir.0.join("cut.mcap");
    let mut procs = Procs::new(155);
    let output = format!("output:={}", file.display());
    procs.start("recorder", "mav_recorder", &["-p", &output, "-p", "flush_every_s:=0.2", "-p", "use_sim_time:=true"]);
    procs.team(2, &default_genome(), &["-p", "episodes:=0", "-p", "mode:=realtime", "-p", "publish_sonar:=false"]);
    let deadline = Instant::now() + Duration::from_secs(30);
    while std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0) < 200_000 {
        assert!(Instant::now() < deadline, "the recording did not grow: {}", procs.logs());
        std::thread::sleep(Duration::from_millis(100));
    }
    procs.kill("recorder");
    let (messages, cut) = mcap_messages(&std::fs::read(&file).unwrap());
    assert!(cut.is_some(), "a killed recorder writes no footer");
    let odometry = messages.get("/mav_1/odom").unwrap_or_else(|| panic!("odometry was recorded: {:?}", messages.keys()));
    assert!(odometry.len() > 20, "{} odometry messages", odometry.len());
    for (_, payload) in odometry {
        mavteam_nodes::ros::decode_sample::<mavteam_msgs::nav_msgs::Odometry>(payload).unwrap();
    }
    assert!(odometry.windows(2).all(|w| w[0].0 <= w[1].0), "log times are sim times, in order");
}

/// A `ros2 param set` on a running node takes effect: the tracker, fed the sim's settings and
/// target states by the test, restarts its fix with the new noise and broadcasts noisy fixes
/// (the node's parameter-change flag, `RosNode::take_parameter_change`, is what it reads).
#[test]
fn a_parameter_set_takes_effect_in_the_running_tracker() {
    use mavteam_msgs::geometry_msgs::{Point, PointStamped};
    use mavteam_msgs::mav_team_msgs::TargetState;
    use mavteam_msgs::rcl_interfaces::Log;
    let domain = 156;
    let mut peer = Peer::new(domain);
    let rosout = peer.subscribe::<Log>("/rosout");
    let fixes = peer.subscribe::<PointStamped>("/target/position");
    let settings = peer.node.publisher::<mavteam_msgs::std_msgs::String>("/sim/settings", qos_latched(1)).unwrap();
    let states = peer.publisher::<TargetState>("/sim/target_state");
    let mut procs = Procs::new(domain);
    procs.start("target_tracker", "target_tracker", &[]);
    settings.publish(mavteam_msgs::std_msgs::String { data: "{}".into() }).unwrap();
    let truth = Point { x: 500.0, y: 375.0, z: 15.0 };
    let mut step = 0;
    let next_fix = |step: &mut u32| {
        *step += 1;
        let mut state = TargetState { episode: 0, seed: 7, step: *step, behaviour: "static".into(), position: truth, hits_required: 1, ..Default::default() };
        state.header.stamp.sec = *step as i32;
        states.publish(state).unwrap();
        fixes.try_next(Duration::from_millis(200))
    };
    // The exact fix (the sim's settings have no `fix:`) until the parameter is set.
    let deadline = Instant::now() + Duration::from_secs(30);
    let exact = loop {
        if let Some(f) = next_fix(&mut step) {
            break f;
        }
        assert!(Instant::now() < deadline, "no broadcast from the tracker");
    };
    assert_eq!((exact.point.x, exact.point.y), (truth.x, truth.y));
    let (ok, reason) = peer.set_parameter("/target_tracker", "noise_std_gu", ParamValue::Double(5.0));
    assert!(ok, "{reason}");
    let noisy = loop {
        match next_fix(&mut step) {
            Some(f) if f.point.x != truth.x || f.point.y != truth.y => break f,
            _ => assert!(Instant::now() < deadline, "the broadcast stayed exact after noise_std_gu:=5.0"),
        }
    };
    assert_eq!(noisy.point.z, truth.z, "noise is in x and y only");
    rosout.until(Duration::from_secs(10), "the tracker says its fix restarts with the new noise", |l| {
        l.name == "target_tracker" && l.msg.contains("parameters changed; the fix restarts with") && l.msg.contains("noise 5 GU")
    });
}

/// A reader that missed the sim's latched settings gets them again while a step waits: with no
/// controller, step 0 waits `startup_wait_s` for mav_0's first command, and the sim re-publishes
/// /sim/settings every second of that wait (docs/reliability.md: a tracker that missed them
/// broadcast no target, and a team in CI never answered episode 0). Before, only the start-up and
/// each episode start published them: two copies here.
#[test]
fn the_sim_re_sends_its_settings_while_a_step_waits() {
    let domain = 161;
    let mut peer = Peer::new(domain);
    let settings = peer.subscribe_qos::<mavteam_msgs::std_msgs::String>("/sim/settings", qos_latched(1));
    let mut procs = Procs::new(domain);
    procs.start("mav_sim", "mav_sim", &["-p", "team_size:=1", "-p", "episodes:=1", "-p", "startup_wait_s:=5.0"]);
    let first = settings.next(Duration::from_secs(30), "the sim's latched settings");
    let mut copies = 1;
    let deadline = Instant::now() + Duration::from_secs(20);
    while copies < 4 && Instant::now() < deadline {
        if let Some(again) = settings.try_next(Duration::from_millis(500)) {
            assert_eq!(again.data, first.data, "a re-sent copy is the same text");
            copies += 1;
        }
    }
    assert!(copies >= 4, "only {copies} copies of /sim/settings while step 0 waited 5 s for a command");
}
