//! Many endpoints and many MAVs: discovery under load, containers of 64 and 256 MAVs.

use super::common::*;
use super::*;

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
    let domain = domains::ENDPOINT_CREATION;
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

/// 64 MAVs in lockstep, their controllers in one `controller_container` (the launcher's choice above
/// 8 MAVs): two episodes equal offline bit for bit.
#[test]
fn sixty_four_mavs_in_a_container_equal_offline() {
    let _alone = alone();
    let lines = launcher_lines_alone(domains::SIXTY_FOUR_MAVS, &["--team-size", "64", "--episodes", "2", "--seed", "40"]);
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
    let lines = launcher_lines_alone(domains::TWO_HUNDRED_FIFTY_SIX_MAVS, &["--settings", "params/evolution-swarm-256.yaml", "--episodes", "1", "--seed", "7"]);
    let offline = mavteam_core::load_settings(&settings).unwrap();
    assert_eq!(lines, vec![offline_json_in(&offline, &default_genome(), 256, 7)]);
}

/// In a container each controller is still its own node: its own parameter service, genome and
/// GenomeInfo. A swap on one changes only that MAV (and a refused one changes nothing); a team of
/// one process per MAV and a container fly the same episode.
#[test]
fn controllers_in_a_container_are_nodes_of_their_own() {
    let domain = domains::CONTAINER_NODES;
    let dir = TempDir::new("container");
    let yaw = dir.genome("yaw.genome.json", &[(25, 30.0)]);
    let pitch = dir.genome("pitch.genome.json", &[(26, 30.0)]);
    let mut peer = Peer::new(domain);
    // The members answer together on the team topic (docs/topics.md, "Team topics").
    let team = peer.subscribe_qos::<TeamCommand>("/sim/team_cmd", mavteam_nodes::convert::wire::Qos::team());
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
    let lines = launcher_lines(domains::CONTAINER_NODES, &["--team-size", "4", "--episodes", "2", "--seed", "11", "--controllers", "container"]);
    assert_eq!(lines, launcher_lines(domains::CONTAINER_NODES, &["--team-size", "4", "--episodes", "2", "--seed", "11", "--controllers", "process"]));
    assert_eq!(lines[0], offline_json(&default_genome(), 4, 11));
}
