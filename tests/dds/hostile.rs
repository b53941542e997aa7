//! A hostile or faulty peer on the domain (docs/reliability.md, "A hostile network"): forged RTPS
//! datagrams in the names of real writers, sent to real node processes that run under an
//! address-space limit, so that a runaway allocation aborts the node (and fails the test) instead of
//! waking the machine's OOM killer.

use std::time::Duration;

use super::common::rtps::{Guid, Message, Sender, ANY_READER};
use super::common::*;
use super::{default_genome, offline_json};
use mavteam_msgs::mav_team_msgs::EpisodeResult;
use mavteam_nodes::convert::outcome_of;
use mavteam_nodes::ros::qos_latched;

/// `ulimit -v` of the nodes under attack: far above what a node maps (threads' stacks, malloc
/// arenas), far below the 4 GiB one forged fragment used to ask for.
const ADDRESS_SPACE: u64 = 3 << 30;

/// How much a node may grow under the forged datagrams: the reassembly bound of a node process
/// (`ros::MAX_REASSEMBLY_BYTES`) and room for allocator slack.
const GROWTH: u64 = mavteam_nodes::ros::MAX_REASSEMBLY_BYTES as u64 + (32 << 20);

/// The processes of the team and their peak resident sets so far.
fn resident(procs: &Procs, tags: &[String]) -> Vec<(String, u64)> {
    tags.iter().map(|t| (t.clone(), peak_rss_bytes(procs.pid(t)))).collect()
}

/// A team (sim, tracker, two controllers, under [`ADDRESS_SPACE`]) flies `EPISODES` lockstep
/// episodes from `seed`; after the first, `attack` sends forged datagrams in the names of every
/// writer the peer discovered and of the two command writers. Each node must stay up and within
/// [`GROWTH`] of its peak size before, and every episode, the one in flight included, must equal
/// offline with no substituted command. Returns the sim's log.
fn under_attack(domain: u16, seed: u64, attack: impl Fn(&Sender, &[Guid], &[Guid])) -> String {
    const EPISODES: u32 = 8;
    let team = 2;
    let genome = default_genome();
    let mut peer = Peer::new(domain);
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let mut procs = Procs::new(domain);
    procs.address_space_limit = Some(ADDRESS_SPACE);
    procs.team(team, &genome, &["-p", &format!("episodes:={EPISODES}"), "-p", &format!("seed:={seed}")]);
    let tags: Vec<String> = ["mav_sim", "target_tracker", "mav_0", "mav_1"].map(String::from).to_vec();

    let mut got = vec![results.next(Duration::from_secs(60), "the first episode, before the attack")];
    let writers: Vec<Guid> = peer.node.discovered_writer_guids(None).into_iter().map(Guid::of).collect();
    let commands: Vec<Guid> = (0..team).flat_map(|i| peer.node.discovered_writer_guids(Some(&format!("/mav_{i}/cmd")))).map(Guid::of).collect();
    assert!(writers.len() > 10 && commands.len() == team, "the team's writers discovered: {} writers, {} command writers", writers.len(), commands.len());
    let before = resident(&procs, &tags);
    attack(&Sender::for_domain(domain), &writers, &commands);
    let next = |k: u32| results.next(Duration::from_secs(60), &format!("episode {k}, after the forged datagrams"));
    got.extend((1..4).map(next));
    let after = resident(&procs, &tags);
    got.extend((4..EPISODES).map(next));
    for tag in &tags {
        assert!(procs.running_or_done(tag), "{tag} survived the forged datagrams:\n{}", procs.log(tag));
    }
    for ((tag, b), (_, a)) in before.iter().zip(&after) {
        assert!(a.saturating_sub(*b) <= GROWTH, "{tag} grew from {} to {} MiB under forged datagrams", b >> 20, a >> 20);
    }
    for (k, r) in got.iter().enumerate() {
        let s = seed + k as u64;
        assert_eq!((r.seed, r.substituted_commands), (s, 0), "episode {k}: {r:?}");
        assert_eq!(serde_json::to_string(&outcome_of(r)).unwrap(), offline_json(&genome, team, s), "seed {s} after the forged datagrams vs offline");
    }
    procs.log("mav_sim")
}

/// Far beyond any sequence number the team's writers reach in a test.
const FAR: i64 = 1 << 40;

/// Item 1 of the hostile-network issue: in every writer's name, one 1 KiB fragment of a sample
/// declared 4 GiB - 1, one of 256 MiB, and one each of 64 samples of 900 KiB (under the 1 MiB
/// sample bound, together over the per-writer bound). Before the fragment-bounds patch
/// (vendor/README.md) every node aborted allocating.
#[test]
fn forged_fragments_of_huge_samples_leave_memory_flat() {
    let log = under_attack(170, 600, |forger, writers, _| {
        let fragment = vec![0x5a; 1024];
        for w in writers {
            for (k, size) in [u32::MAX, 256 << 20].into_iter().enumerate() {
                forger.send(&Message::new(w.prefix).data_frag(ANY_READER, w.entity, FAR + k as i64, 1, 1, 1024, size, &fragment));
            }
            for k in 0..64 {
                forger.send(&Message::new(w.prefix).data_frag(ANY_READER, w.entity, FAR + 10 + k, 1, 1, 1024, 900 << 10, &fragment));
            }
        }
    });
    assert!(log.contains("fragmented DDS samples larger than their bounds"), "the sim says it dropped the forged samples:\n{log}");
}

/// Item 2: a HEARTBEAT in every writer's name claiming every sequence number up to 2^62. Before
/// the claimed-ranges patch readers built a vector of every "missing" number (and aborted).
#[test]
fn forged_heartbeats_claiming_huge_ranges_leave_memory_flat() {
    under_attack(174, 610, |forger, writers, _| {
        for w in writers {
            forger.send(&Message::new(w.prefix).heartbeat(ANY_READER, w.entity, 1, 1 << 62, 1_000_000, false));
        }
    });
}

/// Item 3: eight HEARTBEATs claiming that the controllers' command writers start at 2^32 (ever
/// higher counts). Before the claimed-floors patch the sim took their commands as old for good.
#[test]
fn forged_heartbeats_claiming_a_far_floor_do_not_deafen_the_sim() {
    under_attack(175, 620, |forger, _, commands| {
        for c in commands {
            for k in 0..8 {
                forger.send(&Message::new(c.prefix).heartbeat(ANY_READER, c.entity, 1 << 32, 1 << 32, 2_000_000 + k, true));
            }
        }
    });
}

/// Item 6 of the hostile-network issue: a peer that sets `genome_file` to files of the host learns
/// nothing of them. Outside `genome_dirs` a path is refused without being opened, in the same words
/// whether it exists, is a directory or not; inside, a JSON-shaped file that is no genome is refused
/// with the kind of error, its field and position, never its keys, strings or values; neither
/// reaches the peer through the reason or /rosout.
#[test]
fn genome_swaps_leak_nothing_of_other_files() {
    use mavteam_msgs::rcl_interfaces::Log;
    use mavteam_nodes::ros::ParamValue;
    let domain = 178;
    let dir = TempDir::new("secrets");
    let allowed = dir.0.join("allowed");
    let outside = dir.0.join("outside");
    std::fs::create_dir_all(&allowed).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    let genome = allowed.join("flying.genome.json");
    std::fs::copy(default_genome(), &genome).unwrap();
    let secret = r#"{"api_token_d3adb33f": "s3cr3t-v4lu3", "format": "s3cr3t-v4lu3", "genes": ["s3cr3t-v4lu3"]}"#;
    std::fs::write(outside.join("secret.json"), secret).unwrap();
    std::fs::write(allowed.join("secret.json"), secret).unwrap();
    std::os::unix::fs::symlink(outside.join("secret.json"), allowed.join("link.json")).unwrap();
    let mut peer = Peer::new(domain);
    let rosout = peer.subscribe::<Log>("/rosout");
    let mut procs = Procs::new(domain);
    procs.team(1, &genome, &["-p", "episodes:=0"]);
    let mut set = |path: &std::path::Path| peer.set_parameter("/mav_0/mav_controller", "genome_file", ParamValue::String(path.display().to_string()));
    let mut reasons = Vec::new();
    for path in [outside.join("secret.json"), outside.join("no-such.json"), outside.clone(), allowed.join("../outside/secret.json"), allowed.join("link.json")]
    {
        let (ok, reason) = set(&path);
        assert!(
            !ok && reason.ends_with("outside genome_dirs (the directories this controller reads genomes from); not opened"),
            "{}: {reason}",
            path.display()
        );
        reasons.push(reason);
    }
    let (ok, reason) = set(&allowed.join("secret.json"));
    assert!(!ok && reason.contains("a field that is not in the schema") && reason.contains("line 1 column"), "{reason}");
    reasons.push(reason);
    let leaks = ["s3cr3t", "api_token", "d3adb33f"];
    for r in &reasons {
        assert!(!leaks.iter().any(|l| r.contains(l)), "a reason quotes the file: {r}");
    }
    while let Some(l) = rosout.try_next(Duration::from_millis(500)) {
        assert!(!leaks.iter().any(|s| l.msg.contains(s)), "/rosout quotes the file: {}", l.msg);
    }
    assert!(!leaks.iter().any(|s| procs.log("mav_0").contains(s)), "the log quotes the file");
}
