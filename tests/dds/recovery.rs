//! Every lost MAV comes back (docs/reliability.md, "Faults"): a whole team whose controllers all
//! stop answering for longer than the gate waits, then answer again.

use std::time::Duration;

use super::common::*;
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
    let domain = 171;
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
    let domain = 172;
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
    let domain = 173;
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
