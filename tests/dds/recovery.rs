//! Every lost MAV comes back (docs/reliability.md, "Faults"): a whole team whose controllers all
//! stop answering for longer than the gate waits, then answer again.

use std::time::Duration;

use super::common::*;
use super::domains;
use super::{default_genome, offline_json, pause_pids};
use mavteam_msgs::mav_team_msgs::EpisodeResult;
use mavteam_nodes::convert::outcome_of;
use mavteam_nodes::ros::qos_latched;

/// After the whole team was stopped, the episodes the test checks: the one in flight and the next
/// may have substituted commands (flagged); these after them must be the model's.
const EXACT_AFTER: usize = 2;

/// Skip the results delivered by now and the episode in flight; the next `EXACT_AFTER` episodes are
/// the model's, equal to offline.
fn later_episodes_equal_offline(results: &Inbox<EpisodeResult>, team: usize, what: &str) {
    let genome = default_genome();
    let mut last = results.next(Duration::from_secs(60), &format!("an episode after {what}")).episode;
    while let Some(r) = results.try_next(Duration::from_millis(100)) {
        last = r.episode;
    }
    let mut checked = 0;
    while checked < EXACT_AFTER {
        let r = results.next(Duration::from_secs(60), &format!("the episodes after {what}"));
        if r.episode <= last + 1 {
            continue;
        }
        assert_eq!(r.substituted_commands, 0, "episode {} after {what}", r.episode);
        assert_eq!(serde_json::to_string(&outcome_of(&r)).unwrap(), offline_json(&genome, team, r.seed), "seed {} after {what}", r.seed);
        checked += 1;
    }
}

/// Every controller of a team (one process each) stopped for 3.5 s at once, then continued: the gate
/// drops them all, and takes each back at its first command that answers the current step.
#[test]
fn a_whole_team_stopped_for_seconds_comes_back() {
    let domain = domains::WHOLE_TEAM_STOPPED;
    let mut peer = Peer::new(domain);
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let mut procs = Procs::new(domain);
    procs.team(2, &default_genome(), &["-p", "episodes:=0", "-p", "seed:=700"]);
    results.next(Duration::from_secs(60), "the first EpisodeResult");
    pause_pids(&[procs.pid("mav_0"), procs.pid("mav_1")], Duration::from_millis(3500));
    later_episodes_equal_offline(&results, 2, "both controllers were stopped for 3.5 s");
}

/// The same with the team's controllers in one `controller_container` process.
#[test]
fn a_stopped_container_comes_back() {
    let domain = domains::STOPPED_CONTAINER;
    let mut peer = Peer::new(domain);
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let mut procs = Procs::new(domain);
    procs.start("mav_sim", "mav_sim", &["-p", "team_size:=4", "-p", "episodes:=0", "-p", "seed:=710"]);
    procs.start("target_tracker", "target_tracker", &[]);
    let genome = format!("genome_file:={}", default_genome().display());
    let mut cmd = command(&bin("controller_container"), domain);
    cmd.args(["--mavs", "0-3"]);
    procs.spawn_logged("controllers", cmd, &["-p", &genome]);
    results.next(Duration::from_secs(60), "the first EpisodeResult");
    pause_pids(&[procs.pid("controllers")], Duration::from_millis(3500));
    later_episodes_equal_offline(&results, 4, "the container was stopped for 3.5 s");
}

/// One spoofed `/sim/settings` sample (another Gray code) makes every controller stop flying; the
/// genuine settings, which the sim re-sends while its team is silent, undo it.
#[test]
fn a_spoofed_settings_sample_is_undone_by_the_sims_own() {
    use mavteam_msgs::std_msgs::String as RosString;
    let domain = domains::SPOOFED_SETTINGS;
    let mut peer = Peer::new(domain);
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let settings = peer.subscribe_qos::<RosString>("/sim/settings", qos_latched(1));
    let spoofer = peer.node.publisher::<RosString>("/sim/settings", qos_latched(1)).unwrap();
    let mut procs = Procs::new(domain);
    procs.team(2, &default_genome(), &["-p", "episodes:=0", "-p", "seed:=720"]);
    let genuine = settings.next(Duration::from_secs(30), "the sim's settings").data;
    results.next(Duration::from_secs(60), "the first EpisodeResult");
    let mut forged: serde_json::Value = serde_json::from_str(&genuine).unwrap();
    forged["gray_code"] = serde_json::json!("gray16");
    spoofer.publish(RosString { data: forged.to_string() }).unwrap();
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    while !procs.log("mav_0").contains("settings differ from the sim's in gray_code") {
        assert!(std::time::Instant::now() < deadline, "the controllers took the spoofed settings:\n{}", procs.log("mav_0"));
        std::thread::sleep(Duration::from_millis(20));
    }
    later_episodes_equal_offline(&results, 2, "a spoofed /sim/settings sample");
    assert!(procs.log("mav_0").contains("settings agree with the sim's"), "{}", procs.log("mav_0"));
}

/// A sim restarted while it waits at step 0 stamps its own step 0 as the last run's was: the
/// controller that answered the old step 0 must not fly the old run's answer or fix in the new
/// run's step 0. The new run's episodes equal offline, with nothing substituted or stale.
#[test]
fn a_sim_restarted_during_step_0_is_answered_afresh() {
    use mavteam_msgs::mav_team_msgs::MavCommand;
    let domain = domains::SIM_RESTARTED_IN_STEP_0;
    let genome = default_genome();
    let mut peer = Peer::new(domain);
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let commands = peer.subscribe::<MavCommand>("/mav_0/cmd");
    let mut procs = Procs::new(domain);
    let g = format!("genome_file:={}", genome.display());
    // Only mav_0's controller: the first sim waits at step 0 for mav_1's.
    procs.start("mav_sim", "mav_sim", &["-p", "team_size:=2", "-p", "episodes:=1", "-p", "seed:=730"]);
    procs.start("target_tracker", "target_tracker", &[]);
    procs.start("mav_0", "mav_controller", &["-r", "__ns:=/mav_0", "-p", &g]);
    commands.until(Duration::from_secs(30), "mav_0's answer to the first run's step 0", |c| c.header.stamp.sec == 0 && c.header.stamp.nanosec == 0);
    procs.kill("mav_sim");
    procs.start("mav_1", "mav_controller", &["-r", "__ns:=/mav_1", "-p", &g]);
    procs.start("mav_sim_again", "mav_sim", &["-p", "team_size:=2", "-p", "episodes:=2", "-p", "seed:=740"]);
    for seed in [740, 741] {
        let r = results.until(Duration::from_secs(60), &format!("the new run's seed {seed}"), |r| r.seed == seed);
        assert_eq!((r.substituted_commands, r.stale_commands), (0, 0), "seed {seed}: {r:?}");
        assert_eq!(serde_json::to_string(&outcome_of(&r)).unwrap(), offline_json(&genome, 2, seed), "seed {seed} of the new run");
    }
}

/// A forged `/sim/team_state` stamped 0 in the middle of a run does not restart the run of the
/// controllers in a container: they drop it (and say so), and the episodes stay the model's.
#[test]
fn a_forged_team_state_does_not_restart_the_run() {
    use mavteam_msgs::mav_team_msgs::TeamState;
    use mavteam_nodes::convert::wire::Qos;
    let domain = domains::FORGED_TEAM_STATE;
    let mut peer = Peer::new(domain);
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let states = peer.subscribe_qos::<TeamState>("/sim/team_state", Qos::team());
    let forger = peer.node.publisher::<TeamState>("/sim/team_state", Qos::team()).unwrap();
    let mut procs = Procs::new(domain);
    procs.start("mav_sim", "mav_sim", &["-p", "team_size:=2", "-p", "episodes:=0", "-p", "seed:=750"]);
    procs.start("target_tracker", "target_tracker", &[]);
    let genome = format!("genome_file:={}", default_genome().display());
    let mut cmd = command(&bin("controller_container"), domain);
    cmd.args(["--mavs", "0-1"]);
    procs.spawn_logged("controllers", cmd, &["-p", &genome]);
    results.next(Duration::from_secs(60), "the first EpisodeResult");
    let mut forged = states.until(Duration::from_secs(10), "a team state of a later step", |s| s.step > 5);
    forged.header.stamp = Default::default();
    forged.step = 0;
    for _ in 0..5 {
        forger.publish(forged.clone()).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    later_episodes_equal_offline(&results, 2, "a forged team state stamped 0");
    let log = procs.log("controllers");
    assert!(log.contains("not a new run"), "the members say they dropped it:\n{log}");
    assert!(!log.contains("a new run:"), "and took no new run:\n{log}");
}
