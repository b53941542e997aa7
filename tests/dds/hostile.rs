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

/// Items 1-3 of the hostile-network issue, against a flying team (sim, tracker, two controllers):
/// DATA_FRAGs declaring samples of 4 GiB - 1 and 256 MiB and many of 900 KiB in every writer's
/// name; HEARTBEATs claiming sequence numbers up to 2^62; eight HEARTBEATs claiming that the
/// controllers' command writers start at 2^32. Each node stays up and within [`GROWTH`] of its
/// size before, and every episode, the one in flight included, equals offline with no
/// substituted command. Before the RustDDS patches (vendor/README.md: fragment bounds, claimed
/// ranges, claimed floors) the nodes aborted on the first two, and the sim never took a command
/// again after the third.
#[test]
fn forged_fragments_and_heartbeats_leave_memory_flat_and_episodes_as_offline() {
    let domain = 170;
    let (team, episodes, seed) = (2, 8, 600);
    let genome = default_genome();
    let mut peer = Peer::new(domain);
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let mut procs = Procs::new(domain);
    procs.address_space_limit = Some(ADDRESS_SPACE);
    procs.team(team, &genome, &["-p", &format!("episodes:={episodes}"), "-p", &format!("seed:={seed}")]);
    let tags: Vec<String> = ["mav_sim", "target_tracker", "mav_0", "mav_1"].map(String::from).to_vec();

    let mut got = vec![results.next(Duration::from_secs(60), "the first episode, before the attack")];
    let writers: Vec<Guid> = peer.node.discovered_writer_guids(None).into_iter().map(Guid::of).collect();
    let commands: Vec<Guid> = (0..team).flat_map(|i| peer.node.discovered_writer_guids(Some(&format!("/mav_{i}/cmd")))).map(Guid::of).collect();
    assert!(writers.len() > 10 && commands.len() == team, "the team's writers discovered: {} writers, {} command writers", writers.len(), commands.len());
    let before = resident(&procs, &tags);

    let forger = Sender::for_domain(domain);
    let fragment = vec![0x5a; 1024];
    let far = 1_i64 << 40;
    for w in &writers {
        // Item 1: one fragment of a sample declared 4 GiB - 1, of one declared 256 MiB, and of 64
        // samples just under the 1 MiB sample bound (their total over the per-writer bound).
        for (k, size) in [u32::MAX, 256 << 20].into_iter().enumerate() {
            forger.send(&Message::new(w.prefix).data_frag(ANY_READER, w.entity, far + k as i64, 1, 1, 1024, size, &fragment));
        }
        for k in 0..64 {
            forger.send(&Message::new(w.prefix).data_frag(ANY_READER, w.entity, far + 10 + k, 1, 1, 1024, 900 << 10, &fragment));
        }
        // Item 2: every sequence number up to 2^62 claimed available.
        forger.send(&Message::new(w.prefix).heartbeat(ANY_READER, w.entity, 1, 1 << 62, 1_000_000, false));
    }
    // Item 3: the command writers' samples claimed to start at 2^32, with ever higher counts.
    for c in &commands {
        for k in 0..8 {
            forger.send(&Message::new(c.prefix).heartbeat(ANY_READER, c.entity, 1 << 32, 1 << 32, 2_000_000 + k, true));
        }
    }

    let next = |k: u32| results.next(Duration::from_secs(60), &format!("episode {k}, after the forged datagrams"));
    got.extend((1..4).map(next));
    let after = resident(&procs, &tags);
    got.extend((4..episodes).map(next));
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
    let sim_log = procs.log("mav_sim");
    assert!(sim_log.contains("fragmented DDS samples larger than their bounds"), "the sim says it dropped the forged samples:\n{sim_log}");
}
