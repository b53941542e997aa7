//! A hostile or faulty peer on the domain (docs/reliability.md, "A hostile network"): forged RTPS
//! datagrams in the names of real writers, sent to real node processes that run under an
//! address-space limit, so that a runaway allocation aborts the node (and fails the test) instead of
//! waking the machine's OOM killer.

use std::time::Duration;

use super::common::rtps::{Guid, Message, Sender, ANY_READER};
use super::common::*;
use super::domains;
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
/// offline with no substituted command. `attack` gets the sender, the writers, the command
/// writers and the readers. Returns the sim's log.
fn under_attack(domain: u16, seed: u64, attack: impl Fn(&Sender, &[Guid], &[Guid], &[Guid])) -> String {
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
    let readers: Vec<Guid> = peer.node.discovered_reader_guids().into_iter().map(Guid::of).collect();
    let before = resident(&procs, &tags);
    attack(&Sender::for_domain(domain), &writers, &commands, &readers);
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
    let log = under_attack(domains::FORGED_FRAGMENTS, 600, |forger, writers, _, _| {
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
    under_attack(domains::HUGE_RANGES, 610, |forger, writers, _, _| {
        for w in writers {
            forger.send(&Message::new(w.prefix).heartbeat(ANY_READER, w.entity, 1, 1 << 62, 1_000_000, false));
        }
    });
}

/// Item 3: eight HEARTBEATs claiming that the controllers' command writers start at 2^32 (ever
/// higher counts). Before the claimed-floors patch the sim took their commands as old for good.
#[test]
fn forged_heartbeats_claiming_a_far_floor_do_not_deafen_the_sim() {
    under_attack(domains::FAR_FLOOR, 620, |forger, _, commands, _| {
        for c in commands {
            for k in 0..8 {
                forger.send(&Message::new(c.prefix).heartbeat(ANY_READER, c.entity, 1 << 32, 1 << 32, 2_000_000 + k, true));
            }
        }
    });
}

/// Found by the fuzz harness: a forged DATA far ahead in a command writer's name, then a GAP
/// declaring everything up to it irrelevant. The floor moved past the real samples, and the DATA
/// made 2^40 the newest sample "received", so no real one looked fresh enough to refute the floor:
/// the sim ignored the team's commands for good (every episode flagged, 785 substituted
/// commands each): the writer proxy found no real sample fresh (the forged one was the newest
/// "received"), the sim's DataReader had read the forged sample (its read pointer at 2^40), and
/// the topic cache's reliable marker never moved back. Now freshness is measured against the
/// newest sample received in order, and a refuted floor restarts the writer in the topic cache
/// and the read pointers too (vendor/README.md, claimed floors).
#[test]
fn a_forged_sample_far_ahead_and_a_gap_do_not_deafen_the_sim() {
    under_attack(domains::FAR_AHEAD_AND_GAP, 660, |forger, _, commands, _| {
        for c in commands {
            forger.send(&Message::new(c.prefix).data(ANY_READER, c.entity, FAR, &[0, 1, 0, 0, 7, 7, 7, 7]));
            forger.send(&Message::new(c.prefix).gap(ANY_READER, c.entity, 1, FAR + 1, 0, &[]));
        }
    });
}

/// Found by the fuzz harness: a forged floor (a HEARTBEAT, first = last = X) and then a forged
/// DATA numbered X, in each command writer's name. The forged DATA looked "received in order",
/// so the sim's reader took X as the newest of the writer's own samples and no real command looked
/// fresh again: the team was deaf for good. At the top of the range (2^63 - 1) the floor wrapped
/// to -2^63 as well. Now only a sample right after the writer's chain, or a run of them, extends
/// the chain, and numbers beyond `SequenceNumber::MAX_ON_WIRE` are refused (vendor/README.md,
/// claimed floors).
#[test]
fn a_forged_floor_with_a_forged_sample_at_it_does_not_deafen_the_sim() {
    under_attack(domains::FLOOR_AND_SAMPLE, 670, |forger, _, commands, _| {
        for (k, floor) in [FAR, 1 << 62, i64::MAX].into_iter().enumerate() {
            for c in commands {
                forger.send(&Message::new(c.prefix).heartbeat(ANY_READER, c.entity, floor, floor, 1 << 30 | k as i32, true));
                forger.send(&Message::new(c.prefix).data(ANY_READER, c.entity, floor, &[0, 1, 0, 0, 7, 7, 7, 7]));
            }
        }
    });
}

/// Found by the fuzz harness: below a forged floor, forged samples with rising numbers (not one
/// after another) refuted the floor as a writer's own samples would, and made the last of them
/// the newest of the writer's chain, above every real command: the team was deaf for good. Now
/// only samples numbered one after another refute a floor (vendor/README.md, claimed floors).
#[test]
fn forged_rising_samples_below_a_forged_floor_do_not_deafen_the_sim() {
    under_attack(domains::RISING_BELOW_FLOOR, 680, |forger, _, commands, _| {
        for c in commands {
            forger.send(&Message::new(c.prefix).heartbeat(ANY_READER, c.entity, FAR, FAR, 1 << 30, true));
            for seq in [50_000, 50_100, 50_200, 50_300, 50_400] {
                forger.send(&Message::new(c.prefix).data(ANY_READER, c.entity, seq, &[0, 1, 0, 0, 7, 7, 7, 7]));
            }
        }
    });
}

/// Found by the fuzz harness: a NACK_FRAG asking for fragment 0 (numbers start at 1) made a
/// writer index -1 and panic its participant's event loop, and the node exit ("DDS thread(s)
/// ended"); one asking for fragment 2^32-2 made it grow a 512 MiB bit vector. Before the
/// claimed-fragments patch (vendor/README.md) the sim died here. In every discovered reader's name
/// to every writer, for the first samples: fragments 0, 2^32-2 and 1 (which exists).
#[test]
fn forged_nack_frags_for_fragments_that_do_not_exist_leave_writers_up() {
    let domain = domains::FORGED_NACK_FRAGS;
    under_attack(domain, 650, |_, writers, _, readers| {
        let forger = Sender::to(super::common::rtps::node_ports(domain));
        let mut count = 1_000;
        for r in readers {
            for w in writers {
                for seq in 1..=2 {
                    for base in [0, u32::MAX - 1, 1] {
                        count += 1;
                        forger.send(&Message::new(r.prefix).nack_frag(r.entity, w.entity, seq, base, 1, &[1 << 31], count));
                    }
                }
            }
        }
    });
}

/// How many datagrams the RTPS fuzz harness delivers (`RTPS_FUZZ_INPUTS`, default 1 000 000) and
/// from which seed (`RTPS_FUZZ_SEED`, default 1).
fn fuzz_budget() -> (u64, u64) {
    let var = |name: &str, default: u64| std::env::var(name).ok().map_or(default, |v| v.parse().unwrap_or_else(|_| panic!("{name}: expected a whole number")));
    (var("RTPS_FUZZ_INPUTS", 1_000_000), var("RTPS_FUZZ_SEED", 1))
}

/// Item 2: the structure-aware RTPS fuzz harness ([`super::common::rtps::Fuzz`]). A flying team
/// (sim, tracker, two controllers, each under [`ADDRESS_SPACE`]) gets seeded datagrams in the names
/// of its real participants, writers and readers, on every port it listens on, until the receive
/// paths have taken `RTPS_FUZZ_INPUTS` of them (a datagram the kernel dropped for a full buffer is
/// not counted). Every node must stay up, within [`GROWTH`] of its peak size before (the memory
/// ceiling), and panic nowhere; no episode that met the fuzz, nor the next, may differ from
/// offline unflagged; and the episode after the fuzz is the model's again, unflagged (every lost
/// MAV came back). The figures (inputs, rate, drops, episodes flagged) go to stdout.
#[test]
fn rtps_fuzz_leaves_every_node_up_bounded_and_no_wrong_episode_unflagged() {
    use super::common::rtps::{node_ports, udp_receive_buffer_drops, Fuzz};
    let (inputs, fuzz_seed) = fuzz_budget();
    let domain = domains::RTPS_FUZZ;
    let (team, seed) = (2, 640);
    let genome = default_genome();
    let mut peer = Peer::new(domain);
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let mut procs = Procs::alone(domain);
    procs.address_space_limit = Some(ADDRESS_SPACE);
    procs.team(team, &genome, &["-p", "episodes:=0", "-p", &format!("seed:={seed}")]);
    let tags: Vec<String> = ["mav_sim", "target_tracker", "mav_0", "mav_1"].map(String::from).to_vec();
    let mut got = vec![results.next(Duration::from_secs(60), "the first episode, before the fuzz")];
    let writers: Vec<Guid> = peer.node.discovered_writer_guids(None).into_iter().map(Guid::of).collect();
    let readers: Vec<Guid> = peer.node.discovered_reader_guids().into_iter().map(Guid::of).collect();
    let ports = node_ports(domain);
    // Each node listens on two unicast ports (metatraffic, user traffic); the multicast ones are
    // shared with the test's own participant and left out.
    assert!(ports.len() >= 2 * tags.len(), "the nodes' ports: {ports:?}");
    let before = resident(&procs, &tags);

    let sender = Sender::to(ports);
    let mut fuzz = Fuzz::new(fuzz_seed, writers, readers);
    let (drops_before, start) = (udp_receive_buffer_drops(), std::time::Instant::now());
    let (mut sent, mut delivered, mut pause) = (0u64, 0u64, Duration::ZERO);
    while delivered < inputs {
        for _ in 0..500 {
            sender.send_one(&fuzz.next_message(), sent as usize);
            sent += 1;
        }
        let dropped = udp_receive_buffer_drops() - drops_before;
        // Back off while buffers overflow: a dropped datagram tests nothing.
        pause =
            if sent.saturating_sub(dropped) < delivered + 500 { (pause * 2).max(Duration::from_micros(200)).min(Duration::from_millis(50)) } else { pause / 2 };
        delivered = sent.saturating_sub(dropped);
        std::thread::sleep(pause);
        assert!(start.elapsed() < Duration::from_secs(900), "the fuzz delivered {delivered} of {inputs} datagrams in 900 s");
        if sent % 50_000 == 0 {
            for tag in &tags {
                assert!(procs.running_or_done(tag), "{tag} died under fuzz input {sent} (seed {fuzz_seed}):\n{}", procs.log(tag));
            }
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    let after = resident(&procs, &tags);
    while let Some(r) = results.try_next(Duration::ZERO) {
        got.push(r);
    }
    // Besides the first, the episodes that ended during the fuzz.
    let during = got.len() - 1;
    got.push(results.next(Duration::from_secs(60), "the episode in flight at the end of the fuzz"));
    got.push(results.next(Duration::from_secs(60), "the episode after the fuzz"));
    println!(
        "rtps fuzz: {delivered} datagrams delivered ({} dropped by full buffers) in {seconds:.1} s, {:.0}/s, seed {fuzz_seed}; {} episodes flown meanwhile",
        sent - delivered,
        delivered as f64 / seconds,
        during
    );
    for tag in &tags {
        assert!(procs.running_or_done(tag), "{tag} survived the fuzz:\n{}", procs.log(tag));
        assert!(!procs.log(tag).contains("panicked"), "{tag} panicked under the fuzz (seed {fuzz_seed}):\n{}", procs.log(tag));
    }
    for ((tag, b), (_, a)) in before.iter().zip(&after) {
        println!("rtps fuzz: {tag} peak RSS {} -> {} MiB", b >> 20, a >> 20);
        assert!(a.saturating_sub(*b) <= GROWTH, "{tag} grew from {} to {} MiB under the fuzz", b >> 20, a >> 20);
    }
    let mut flagged = 0;
    for (k, r) in got.iter().enumerate() {
        let s = seed + k as u64;
        assert_eq!(r.seed, s, "episode {k}: {r:?}");
        let equal = serde_json::to_string(&outcome_of(r)).unwrap() == offline_json(&genome, team, s);
        let flag = r.substituted_commands > 0 || r.stale_commands > 0;
        flagged += flag as usize;
        assert!(equal || flag, "seed {s} differs from offline unflagged: {r:?}");
    }
    println!("rtps fuzz: {flagged} of {} episodes flagged", got.len());
    let after = got.last().unwrap();
    assert!(
        after.substituted_commands == 0 && after.stale_commands == 0,
        "the team came back after the fuzz (seed {fuzz_seed}): {after:?}\n{}",
        procs.log("mav_sim")
    );
}

/// The harness's datagrams depend on the seed only (a failing seed repeats), cover every
/// submessage kind, and stay within a UDP datagram.
#[test]
fn the_rtps_fuzz_generator_is_seeded_and_covers_every_submessage() {
    use super::common::rtps::{self, Fuzz};
    let guid = |k: u8| Guid { prefix: [k; 12], entity: [0, 0, k, 0x03] };
    let make = |seed| Fuzz::new(seed, vec![guid(1), guid(2)], vec![guid(3)]);
    let (mut a, mut b, mut c) = (make(7), make(7), make(8));
    let mut kinds = std::collections::BTreeSet::new();
    let mut differ = 0;
    for _ in 0..20_000 {
        let (x, y, z) = (a.next_message(), b.next_message(), c.next_message());
        assert_eq!(x.bytes, y.bytes);
        differ += (x.bytes != z.bytes) as usize;
        assert!(x.bytes.len() < 65_000);
        kinds.insert(x.bytes.get(20).copied());
    }
    assert!(differ > 19_000, "another seed, other datagrams: {differ} of 20000 differ");
    for kind in [rtps::DATA, rtps::DATA_FRAG, rtps::HEARTBEAT, rtps::HEARTBEAT_FRAG, rtps::GAP, rtps::ACKNACK, rtps::NACK_FRAG, rtps::INFO_TS, rtps::INFO_DST] {
        assert!(kinds.contains(&Some(kind)), "submessage {kind:#x} generated first");
    }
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
    let domain = domains::GENOME_SWAP_LEAKS;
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
    // The team flies on and logs every episode, so /rosout is read for a while, not until silent.
    let deadline = std::time::Instant::now() + Duration::from_secs(3);
    while let Some(l) = rosout.try_next(deadline.saturating_duration_since(std::time::Instant::now())) {
        assert!(!leaks.iter().any(|s| l.msg.contains(s)), "/rosout quotes the file: {}", l.msg);
    }
    assert!(!leaks.iter().any(|s| procs.log("mav_0").contains(s)), "the log quotes the file");
}
