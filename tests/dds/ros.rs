//! The ROS interfaces of the nodes: parameters, genome swaps, sim time, the ROS command line, refused input.

use super::common::*;
use super::*;

#[test]
fn genome_swap_through_the_parameter_service() {
    let domain = domains::GENOME_SWAP;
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

#[test]
fn use_sim_time_follows_a_rosgraph_clock() {
    use mavteam_msgs::builtin_interfaces::Time;
    use mavteam_msgs::rcl_interfaces::Log;
    let domain = domains::USE_SIM_TIME;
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
    let domain = domains::MALFORMED_COMMANDS;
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
    let domain = domains::ROS_COMMAND_LINE;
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

/// A `ros2 param set` on a running node takes effect: the tracker, fed the sim's settings and
/// target states by the test, restarts its fix with the new noise and broadcasts noisy fixes
/// (the node's parameter-change flag, `RosNode::take_parameter_change`, is what it reads).
#[test]
fn a_parameter_set_takes_effect_in_the_running_tracker() {
    use mavteam_msgs::geometry_msgs::{Point, PointStamped};
    use mavteam_msgs::mav_team_msgs::TargetState;
    use mavteam_msgs::rcl_interfaces::Log;
    let domain = domains::PARAMETER_SET_TRACKER;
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
