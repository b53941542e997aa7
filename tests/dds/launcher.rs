//! `mavteam run`, the launcher: what it prints, how it stops its children and what it exits with.

use super::common::*;
use super::*;

/// The README's city command: the launcher passes one settings file to every node.
#[test]
fn launcher_flies_the_urban_genome_as_offline() {
    let lines = launcher_lines(
        domains::LAUNCHER_URBAN,
        &["--settings", "params/evolution-urban.yaml", "--genome", "params/genomes/urban.genome.json", "--episodes", "2", "--seed", "61"],
    );
    let offline = mavteam_core::load_settings(&urban_settings()).unwrap();
    assert_eq!(lines, vec![offline_json_in(&offline, &urban_genome(), 4, 61), offline_json_in(&offline, &urban_genome(), 4, 62)]);
}

#[test]
fn launcher_prints_the_offline_json() {
    let lines = launcher_lines(domains::LAUNCHER_OFFLINE_JSON, &["--team-size", "1", "--episodes", "2", "--seed", "31"]);
    assert_eq!(lines, vec![offline_json(&default_genome(), 1, 31), offline_json(&default_genome(), 1, 32)]);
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
    let mut launcher = start_launcher(domains::LAUNCHER_SIGTERM);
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
    let mut launcher = start_launcher(domains::LAUNCHER_CRASHED_CHILD);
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

/// The launcher does not pass off an episode that is not the model's: exit code 3, with the seeds.
#[test]
fn launcher_exits_3_when_an_episode_is_not_the_models() {
    let _share = share();
    use std::io::BufRead;
    assert_private_network();
    let dir = TempDir::new("launcher-not-model");
    let params = dir.0.join("short-timeout.yaml");
    std::fs::write(&params, "mav_sim:\n  ros__parameters:\n    lockstep_timeout_ms: 100\n").unwrap();
    let mut launcher = command(&bin("mavteam"), domains::LAUNCHER_EXIT_3)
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
    let mut cmd = command(&bin("mavteam"), domains::LAUNCHER_CTRL_C);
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
        let run = |args: &[&str]| command(&bin(binary), domains::HELP_OPENS_NO_SOCKET).env("ROS_DOMAIN_ID", "not-a-number").args(args).output().unwrap();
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

/// `mavteam run --task cooperative` flies the shipped cooperative genome in its settings, as
/// `mav-evolve episode --settings params/evolution-cooperative.yaml` does.
#[test]
fn launcher_runs_a_task_with_its_shipped_genome_and_settings() {
    let lines = launcher_lines(domains::LAUNCHER_TASK, &["--task", "cooperative", "--episodes", "2", "--seed", "71"]);
    let settings = mavteam_core::load_settings(&repo().join("params/evolution-cooperative.yaml")).unwrap();
    let genome = repo().join("params/genomes/cooperative.genome.json");
    assert_eq!(lines, vec![offline_json_in(&settings, &genome, 4, 71), offline_json_in(&settings, &genome, 4, 72)]);
    assert!(lines.iter().any(|l| l.contains("\"hits\":1") || l.contains("\"hits\":2")), "the episodes hit: {lines:?}");
}
