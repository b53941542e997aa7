//! Faults of processes and links: nodes stopped, killed and restarted, lossy links between hosts.

use super::common::*;
use super::*;

/// Names of the RustDDS threads of process `pid` (its event loop and discovery).
fn dds_threads(pid: u32) -> Vec<String> {
    mavteam_nodes::ros::thread_names(&pid.to_string(), mavteam_nodes::ros::DDS_THREAD_PREFIX)
}

/// Every node kind stopped and continued, for 50 ms and for 3 s (longer than every timeout): no node
/// loses a DDS thread, and the episodes after the one in flight are the model's, equal to offline.
#[test]
fn stop_and_continue_of_any_node_leaves_the_team_whole() {
    let domain = domains::STOP_AND_CONTINUE;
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
    let domain = domains::KILLED_TRACKER;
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
    let domain = domains::DEAD_CONTROLLER;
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
    let domain = domains::RESTARTED_SIM;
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
    let mut procs = Procs::new(domains::LOSSY_LOCKSTEP);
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
        let mut procs = Procs::new(domains::LOSSY_REALTIME.start() + k as u16);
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
    let domain = domains::KILLED_AND_RESTARTED;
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
