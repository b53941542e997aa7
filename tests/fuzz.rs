//! Fuzz tests on stable Rust (proptest): everything a node or binary reads from outside, fed
//! arbitrary and mutated input, must come back as a value or an error, never a panic, a hang or an
//! abort. CI runs a bounded count per target (`FUZZ_CASES`, default 2000); a long run is
//!
//! ```sh
//! FUZZ_CASES=1000000 cargo test --release -p mavteam-nodes --test fuzz
//! ```
//!
//! (figures in docs/reliability.md). Each case is also checked for what it must mean: a decoded
//! message encodes and decodes back to itself, a genome or settings file that loads passes its own
//! validation and saves to a file that loads.

use std::path::{Path, PathBuf};

use mavteam_core::GenomeFile;
use mavteam_msgs::geometry_msgs::PointStamped;
use mavteam_msgs::mav_team_msgs::{EpisodeResult, GenomeInfo, MavCommand};
use mavteam_msgs::nav_msgs::Odometry;
use mavteam_msgs::rosgraph_msgs::Clock;
use mavteam_msgs::sensor_msgs::Range;
use mavteam_msgs::RosMessage;
use mavteam_nodes::ros::decode_sample;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn config() -> Config {
    let cases = std::env::var("FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(2000);
    // Seeded, so a CI failure repeats; shrinking on, so it reports a small input.
    Config { cases, failure_persistence: None, rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha, ..Config::default() }
}

fn runner() -> TestRunner {
    TestRunner::new_with_rng(config(), proptest::test_runner::TestRng::deterministic_rng(proptest::test_runner::RngAlgorithm::ChaCha))
}

/// The serialized payload a writer sends: CDR little-endian encapsulation header, then the data.
fn encode<M: RosMessage>(m: &M) -> Vec<u8> {
    let mut out = vec![0, 1, 0, 0];
    out.extend(cdr_encoding::to_vec::<M, byteorder::LittleEndian>(m).unwrap());
    out
}

/// Bytes: fully arbitrary, or a valid message's bytes with some overwritten, cut or extended.
fn payloads(valid: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    let n = valid.len();
    prop_oneof![
        proptest::collection::vec(any::<u8>(), 0..600),
        (proptest::collection::vec((0..n, any::<u8>()), 1..8), 0..=n + 40, any::<u8>()).prop_map(move |(edits, len, fill)| {
            let mut b = valid.clone();
            for (i, v) in edits {
                b[i] = v;
            }
            b.resize(len, fill);
            b
        }),
    ]
}

fn fuzz_message<M: RosMessage + PartialEq + std::fmt::Debug>(valid: M) {
    let bytes = encode(&valid);
    assert_eq!(decode_sample::<M>(&bytes).unwrap(), valid, "{}: the valid sample decodes", M::ros_type());
    runner()
        .run(&payloads(bytes), |b| {
            if let Ok(m) = decode_sample::<M>(&b) {
                // What decodes is a message: it encodes, and decodes back to the same bytes.
                let once = encode(&m);
                let again = decode_sample::<M>(&once).map(|m| encode(&m));
                prop_assert_eq!(again.as_ref(), Ok(&once), "{}: from {:?}", M::ros_type(), b);
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{}: {e}", M::ros_type()));
}

fn header() -> mavteam_msgs::std_msgs::Header {
    mavteam_msgs::std_msgs::Header { stamp: mavteam_msgs::builtin_interfaces::Time { sec: 3, nanosec: 20_000_000 }, frame_id: "mav_1/base_link".into() }
}

#[test]
fn odometry_from_arbitrary_bytes() {
    let mut o = Odometry { header: header(), child_frame_id: "mav_1/base_link".into(), ..Default::default() };
    o.pose.pose.position.x = 12.5;
    o.pose.pose.orientation.w = 1.0;
    fuzz_message(o);
}

#[test]
fn target_from_arbitrary_bytes() {
    fuzz_message(PointStamped { header: header(), ..Default::default() });
}

#[test]
fn range_from_arbitrary_bytes() {
    fuzz_message(Range { header: header(), range: 42.0, max_range: 150.0, ..Default::default() });
}

#[test]
fn command_from_arbitrary_bytes() {
    fuzz_message(MavCommand { header: header(), yaw: 0.5, pitch: -1.0, roll: 0.25, detonate: true, inputs_stale: false });
}

#[test]
fn clock_from_arbitrary_bytes() {
    fuzz_message(Clock { clock: header().stamp });
}

/// `/sim/settings`, and what the controller makes of it.
#[test]
fn sim_settings_from_arbitrary_bytes() {
    let ours = mavteam_core::ScenarioSettings::default();
    let valid = mavteam_msgs::std_msgs::String { data: serde_json::to_string(&ours).unwrap() };
    fuzz_message(valid.clone());
    runner()
        .run(&texts(valid.data), |text| {
            let _ = mavteam_nodes::controller::settings_difference(&text, &ours);
            // The tracker reads the same message for its fix.
            if let Ok(fix) = mavteam_nodes::tracker::fix_of_settings(&text) {
                prop_assert!(fix.validate().is_ok());
            }
            Ok(())
        })
        .unwrap();
}

/// What test peers and tools subscribe to.
#[test]
fn episode_result_and_genome_info_from_arbitrary_bytes() {
    fuzz_message(EpisodeResult { header: header(), seed: 3, steps: 140, mavs: vec![Default::default(); 2], ..Default::default() });
    fuzz_message(GenomeInfo { header: header(), genome_file: "g.json".into(), genes: vec![1.0; 29], ..Default::default() });
}

/// `/sim/target_state`, the tracker's input, and what the tracker makes of any that decodes.
#[test]
fn target_state_from_arbitrary_bytes() {
    use mavteam_msgs::mav_team_msgs::TargetState;
    let valid = TargetState { header: header(), seed: 9, step: 12, behaviour: "escaping".into(), hits_required: 1, ..Default::default() };
    fuzz_message(valid.clone());
    let fix = mavteam_core::target::FixSettings { period_steps: 3, latency_steps: 4, noise_std_gu: 5.0, dropout_probability: 0.3 };
    // One tracker across cases: any order of episodes, seeds and steps.
    let tracker = std::cell::RefCell::new(mavteam_nodes::tracker::Tracker::new(Default::default()));
    tracker.borrow_mut().on_settings(fix);
    runner()
        .run(&payloads(encode(&valid)), |b| {
            if let Ok(state) = decode_sample::<TargetState>(&b) {
                let _ = tracker.borrow_mut().on_state(&state);
            }
            Ok(())
        })
        .unwrap();
}

/// The team topics (`/sim/team_state`, `/sim/team_cmd`) and what a container and the sim make of
/// any that decodes: entries and commands, or a reason.
#[test]
fn team_state_and_team_command_from_arbitrary_bytes() {
    use mavteam_msgs::mav_team_msgs::{MavState, TeamCommand, TeamState};
    let mut entry = MavState { mav_id: 1, forward_speed: 150.0, energy_fu: 900, ranges: vec![f32::INFINITY; 9], ..Default::default() };
    entry.pose.orientation.w = 1.0;
    let state =
        TeamState { header: header(), seed: 4, step: 7, mavs: vec![entry.clone(), MavState { mav_id: 0, ranges: vec![], ..entry }], ..Default::default() };
    fuzz_message(state.clone());
    runner()
        .run(&payloads(encode(&state)), |b| {
            if let Ok(team) = decode_sample::<TeamState>(&b) {
                for entry in &team.mavs {
                    if let Ok((odom, status, ranges)) = mavteam_nodes::convert::per_mav_of(&team, entry) {
                        prop_assert!(ranges.is_empty() || ranges.len() == 9);
                        prop_assert_eq!(status.mav_id, entry.mav_id);
                        prop_assert!(odom.pose.pose.position.x.is_finite());
                    }
                }
            }
            Ok(())
        })
        .unwrap();
    let command = MavCommand { header: header(), yaw: 0.5, ..Default::default() };
    let team = TeamCommand { mav_ids: vec![1, 0], commands: vec![command.clone(), command] };
    fuzz_message(team.clone());
    runner()
        .run(&payloads(encode(&team)), |b| {
            if let Ok(team) = decode_sample::<TeamCommand>(&b) {
                if let Ok(commands) = mavteam_nodes::convert::commands_of(team, 4) {
                    prop_assert!(commands.iter().all(|(i, _)| *i < 4));
                }
            }
            Ok(())
        })
        .unwrap();
}

/// Text: a valid file with a piece replaced by something arbitrary (JSON/YAML punctuation,
/// numbers, long runs), or fully arbitrary text.
fn texts(valid: String) -> impl Strategy<Value = String> {
    let n = valid.len();
    let pieces = prop_oneof![
        "[\\[\\]{}:,\"\\-0-9eE.\\n a-z_]{0,12}",
        Just("1e308".to_string()),
        Just("-0".to_string()),
        Just("null".to_string()),
        Just("NaN".to_string()),
        Just("4294967296".to_string()),
        Just("[".repeat(200)),
        Just("\"\\u0000\"".to_string()),
        any::<String>(),
    ];
    prop_oneof![
        1 => any::<String>(),
        6 => (0..=n, 0..=16usize, pieces).prop_map(move |(at, cut, piece)| {
            let at = (0..=at).rev().find(|&i| valid.is_char_boundary(i)).unwrap_or(0);
            let end = (at + cut).min(valid.len());
            let end = (end..=valid.len()).find(|&i| valid.is_char_boundary(i)).unwrap_or(valid.len());
            format!("{}{}{}", &valid[..at], piece, &valid[end..])
        }),
    ]
}

#[test]
fn genome_files_from_arbitrary_text() {
    for shipped in ["default", "urban"] {
        let path = repo().join(format!("params/genomes/{shipped}.genome.json"));
        let valid = std::fs::read_to_string(&path).unwrap();
        runner()
            .run(&texts(valid), |text| {
                if let Ok(g) = GenomeFile::from_json(&text, &path) {
                    prop_assert!(g.genes.iter().all(|x| x.is_finite()));
                    prop_assert!(GenomeFile::from_json(&g.to_json(), &path).is_ok(), "what loads, saves and loads again");
                }
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{shipped}: {e}"));
    }
}

#[test]
fn settings_files_from_arbitrary_text() {
    // The urban world inline in a settings file: its buildings are fuzzed too.
    let world: String = std::fs::read_to_string(repo().join("params/worlds/urban.yaml")).unwrap().lines().map(|l| format!("    {l}\n")).collect();
    let inline = format!("scenario:\n  world:\n{world}");
    let tasks = [("params/tasks/evolution-escaping-noisy-fix.yaml", None), ("params/evolution-cooperative.yaml", None)];
    for (file, text) in
        [("params/evolution-urban.yaml", None), ("params/evolution.yaml", None), ("params/inline-urban.yaml", Some(inline))].into_iter().chain(tasks)
    {
        let path = repo().join(file);
        let valid = text.unwrap_or_else(|| std::fs::read_to_string(&path).unwrap());
        assert!(mavteam_core::scenario::settings_from_text(&valid, &path).is_ok(), "{file} is valid to start with");
        runner()
            .run(&texts(valid), |text| {
                if let Ok(s) = mavteam_core::scenario::settings_from_text(&text, &path) {
                    prop_assert!(s.validate().is_ok());
                }
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{file}: {e}"));
    }
}
