//! The node suite over real DDS between real processes, one module per theme (tests/dds/). Each
//! test has ROS domain ids of its own (tests/dds/domains.rs) and kills its processes on drop; the
//! helpers here are the ones several modules use.

mod common;
#[path = "dds/domains.rs"]
mod domains;
#[path = "dds/faults.rs"]
mod faults;
#[path = "dds/hostile.rs"]
mod hostile;
#[path = "dds/launcher.rs"]
mod launcher;
#[path = "dds/lockstep.rs"]
mod lockstep;
#[path = "dds/recording.rs"]
mod recording;
#[path = "dds/recovery.rs"]
mod recovery;
#[path = "dds/ros.rs"]
mod ros;
#[path = "dds/scale.rs"]
mod scale;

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
