//! The recorder: MCAP files equal to the offline export, and readable after a kill.

use super::common::*;
use super::*;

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
/// [`Export`](mavteam_nodes::convert::export::Export)), same genome, settings and seeds: every topic the sim and the tracker publish carries the same payloads (bytes) at the
/// same sim times in both files, and the controllers' commands offline are all in the recording.
#[test]
fn a_lockstep_recording_equals_the_offline_export() {
    let dir = TempDir::new("record");
    let (live, offline) = (dir.0.join("live.mcap"), dir.0.join("offline.mcap"));
    let run = ["--settings", "params/evolution-urban.yaml", "--genome", "params/genomes/urban.genome.json", "--episodes", "2", "--seed", "5"];
    let live_arg = live.display().to_string();
    let lines = launcher_lines(domains::RECORDING_EQUALS_EXPORT, &[&run[..], &["--record", &live_arg]].concat());
    assert_eq!(lines.len(), 2, "{lines:?}");
    {
        use mavteam_nodes::convert::{export::Export, record::Recording, topics::RunShape};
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
    let mut procs = Procs::new(domains::KILLED_RECORDER);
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
