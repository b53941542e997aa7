//! Lockstep over DDS equals the offline model: every architecture, task, world and target behaviour.

use super::common::*;
use super::*;

#[test]
fn lockstep_urban_genome_team_of_four_equals_offline() {
    let (genome, settings) = (urban_genome(), urban_settings());
    let offline = mavteam_core::load_settings(&settings).unwrap();
    // Three episodes from the first seed (from 41) whose team loses a MAV to a building, so the run
    // over DDS has a crash, and whose outcome the sonar weights change (a controller ignoring its
    // sonars fails the test).
    let first = (41..200)
        .find(|&seed| {
            let episode = offline_json_in(&offline, &genome, 4, seed);
            episode.contains("\"crashed\"") && episode != offline_json_in(&offline, &default_genome(), 4, seed)
        })
        .expect("a crash within 160 seeds");
    lockstep_matches_offline_in(Some(&settings), domains::LOCKSTEP_URBAN_TEAM_OF_FOUR, 4, &genome, first, 3);
}

#[test]
fn lockstep_urban_genome_single_mav_equals_offline() {
    lockstep_matches_offline_in(Some(&urban_settings()), domains::LOCKSTEP_URBAN_SINGLE_MAV, 1, &urban_genome(), 51, 3);
}

#[test]
fn lockstep_team_of_four_equals_offline() {
    lockstep_matches_offline(domains::LOCKSTEP_TEAM_OF_FOUR, 4, &default_genome(), 11, 3);
}

#[test]
fn lockstep_single_mav_equals_offline() {
    lockstep_matches_offline(domains::LOCKSTEP_SINGLE_MAV, 1, &default_genome(), 21, 3);
}

#[test]
fn lockstep_paper_genome_misses_identically() {
    // The paper-exact genome detonates away from the target: long episodes, exits and misses.
    lockstep_matches_offline(domains::LOCKSTEP_PAPER_GENOME, 4, &paper_genome(), 5, 2);
}

#[test]
fn realtime_completes_episodes_and_clock_advances() {
    let domain = domains::REALTIME_CLOCK;
    let mut peer = Peer::new(domain);
    let clock = peer.subscribe::<Clock>("/clock");
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let mut procs = Procs::new(domain);
    procs.team(1, &default_genome(), &["-p", "mode:=realtime", "-p", "rate_hz:=200.0", "-p", "episodes:=2", "-p", "seed:=3"]);
    let first = clock.next(Duration::from_secs(30), "a /clock message").clock;
    let mut last = first;
    let mut distinct = 1;
    while distinct < 50 {
        let t = clock.next(Duration::from_secs(10), "/clock to keep advancing").clock;
        assert!(t >= last, "/clock went backwards: {last:?} -> {t:?}");
        if t > last {
            distinct += 1;
        }
        last = t;
    }
    assert!(last.to_nanos() - first.to_nanos() >= 49 * 5_000_000, "49 steps of 5 ms of sim time at least");
    for k in 0..2 {
        let r = results.next(Duration::from_secs(60), &format!("real-time episode {k}'s result"));
        assert_eq!(r.mavs.len(), 1);
        assert!(!r.mavs[0].cause.is_empty(), "a verdict for the MAV");
    }
}

/// A controller whose settings differ from the sim's where it computes with them (here the Gray code
/// of its inputs) says which field and does not fly; the episode then says it is not the model's.
#[test]
fn a_controller_with_other_settings_refuses_to_fly() {
    let domain = domains::OTHER_SETTINGS_REFUSED;
    let dir = TempDir::new("other-settings");
    let settings = dir.0.join("gray16.yaml");
    std::fs::write(&settings, "gray_code: gray16\n").unwrap();
    let mut peer = Peer::new(domain);
    let results = peer.subscribe_qos::<EpisodeResult>("/sim/episode", qos_latched(100));
    let mut procs = Procs::new(domain);
    procs.start("mav_sim", "mav_sim", &["-p", "team_size:=1", "-p", "episodes:=1", "-p", "lockstep_timeout_ms:=200"]);
    procs.start("target_tracker", "target_tracker", &[]);
    let (g, s) = (format!("genome_file:={}", default_genome().display()), format!("settings_file:={}", settings.display()));
    procs.start("mav_0", "mav_controller", &["-r", "__ns:=/mav_0", "-p", &g, "-p", &s]);
    let r = results.next(Duration::from_secs(60), "the episode with a mismatched controller");
    assert!(r.substituted_commands > 0, "{r:?}");
    let log = procs.log("mav_0");
    assert!(log.contains("settings differ from the sim's in gray_code") && log.contains("gray16.yaml"), "{log}");
}

/// Each target behaviour with a late, noisy, lossy satellite fix: the sim moves the target and
/// counts hits, the tracker broadcasts core's fix of the sim's settings, the controllers fly it, and
/// the episodes equal offline. The seeds are ones whose outcome the fix changes (a tracker relaying
/// the truth fails) and, for the moving targets, where the target moved.
#[test]
fn every_target_behaviour_with_a_late_noisy_fix_equals_offline_in_lockstep() {
    let dir = TempDir::new("tasks");
    let genome = default_genome();
    let network = GenomeFile::load(&genome).unwrap().network();
    for (k, behaviour) in ["static", "robust", "escaping", "cooperative"].into_iter().enumerate() {
        let path = dir.0.join(format!("{behaviour}.yaml"));
        let fix = "fix:\n  period_steps: 2\n  latency_steps: 5\n  noise_std_gu: 10.0\n  dropout_probability: 0.2\n";
        std::fs::write(&path, format!("target:\n  behaviour: {behaviour}\n{fix}")).unwrap();
        let settings = mavteam_core::load_settings(&path).unwrap();
        let exact = ScenarioSettings { fix: Default::default(), ..settings.clone() };
        let base = 100 * k as u64 + 1000;
        let first = (base..base + 200)
            .find(|&seed| {
                let with_fix = run_episode(&settings, &network, seed, None);
                let moved = with_fix.target() != settings.scenario(seed).target;
                with_fix.outcome() != run_episode(&exact, &network, seed, None).outcome() && (moved || !settings.target.behaviour.moves())
            })
            .expect("a seed whose outcome the fix changes within 200");
        lockstep_matches_offline_in(Some(&path), domains::TARGET_BEHAVIOURS.start() + k as u16, 4, &genome, first, 1);
    }
}

/// A Jordan genome (the urban genome with context weights) in the city, over DDS: each controller
/// feeds its own previous outputs back, found by the MAV's status of the step, and the episodes
/// equal offline. The seeds are ones the context weights change (a controller ignoring its context
/// fails the test).
#[test]
fn lockstep_jordan_genome_team_of_four_equals_offline() {
    use mavteam_core::architecture::{Architecture, GeneLayout};
    use mavteam_core::Network;
    let dir = TempDir::new("jordan");
    let urban = GenomeFile::load(&urban_genome()).unwrap().network().widened(Architecture::JordanSonar9).unwrap();
    let layout = GeneLayout::of(Architecture::JordanSonar9.inputs());
    let mut genes = urban.genes().to_vec();
    for (block, w) in [(layout.yaw, 0.8), (layout.pitch, -0.6), (layout.roll, 0.5)] {
        for k in 17..20 {
            genes[block + k] = w * (k as f64 - 17.5);
        }
    }
    let jordan = Network::with_architecture(Architecture::JordanSonar9, genes).unwrap();
    lockstep_in_the_city_where_it_differs(&dir, &jordan, &urban, domains::LOCKSTEP_JORDAN);
}

/// `network` over DDS in lockstep, a team of four in the city, equals offline on two episodes from
/// the first seed where it flies otherwise than `plain` (what it adds must show).
fn lockstep_in_the_city_where_it_differs(dir: &TempDir, network: &mavteam_core::Network, plain: &mavteam_core::Network, domain: u16) {
    let path = dir.0.join("network.genome.json");
    GenomeFile::of_network(network, mavteam_core::Provenance::default()).save(&path).unwrap();
    let settings = mavteam_core::load_settings(&urban_settings()).unwrap();
    let first = (81..200)
        .find(|&seed| run_episode(&settings, network, seed, None).outcome() != run_episode(&settings, plain, seed, None).outcome())
        .unwrap_or_else(|| panic!("a seed where {} flies otherwise than {}", network.architecture(), plain.architecture()));
    lockstep_matches_offline_in(Some(&urban_settings()), domain, 4, &path, first, 2);
}

/// A genome with a hidden layer (`hidden4-sonar-9`: the urban genome widened, its hidden units
/// reading the sonars and steering) in the city, over DDS: the episodes equal offline. The seed is
/// one the hidden units change (a controller ignoring them fails the test).
#[test]
fn lockstep_hidden_layer_genome_team_of_four_equals_offline() {
    use mavteam_core::architecture::Architecture;
    use mavteam_core::Network;
    let dir = TempDir::new("hidden");
    let a = Architecture::Hidden4Sonar9;
    let urban = GenomeFile::load(&urban_genome()).unwrap().network().widened(a).unwrap();
    let g = a.gene_layout();
    let mut genes = urban.genes().to_vec();
    for j in 0..g.hiddens {
        let unit = g.hidden_unit(j);
        for k in 8..17 {
            genes[unit + k] = (j as f64 + 1.0) * (k as f64 - 12.0) / 4.0;
        }
        genes[unit + g.inputs] = j as f64 - 1.5;
        for (o, w) in [0.8, -0.5, 0.4].into_iter().enumerate() {
            genes[unit + g.inputs + 1 + o] = if j % 2 == 0 { w } else { -w };
        }
    }
    let hidden = Network::with_architecture(a, genes).unwrap();
    lockstep_in_the_city_where_it_differs(&dir, &hidden, &urban, domains::LOCKSTEP_HIDDEN_LAYER);
}

/// The urban genome as `a`, with strong weights on what it hears (and a signal unit saying how
/// close the target is): teammates steer it.
fn steered_by_teammates(a: mavteam_core::Architecture) -> mavteam_core::Network {
    let mut genes = GenomeFile::load(&urban_genome()).unwrap().network().widened(a).unwrap().genes().to_vec();
    let (g, inputs) = (a.gene_layout(), a.input_layout());
    let heard = inputs.explicit.or(inputs.heard).unwrap();
    for (block, w) in [(g.yaw, 0.9), (g.pitch, -0.5), (g.roll, 0.4)] {
        for k in heard..inputs.count {
            genes[block + k] = w * (1.0 + (k - heard) as f64);
        }
        if let Some(c) = inputs.context {
            genes[block + c] = -w;
        }
    }
    if g.signals == 1 {
        genes[g.signal + 7] = 3.0;
        genes[g.signal + g.inputs] = -2.0;
    }
    mavteam_core::Network::with_architecture(a, genes).unwrap()
}

/// Signalling genomes in the city over DDS, in lockstep: each controller publishes its signal on
/// /mav_N/signal and hears its teammates' (the sim relays nothing), with the cooperative task's
/// settings (range 400 GU, 10% of the messages lost, seeded): the episodes equal offline, for the
/// explicit protocol and for memory with a self-organised signal. The seeds are ones the signals
/// change (a controller that heard nothing, or every message, fails the test).
#[test]
fn lockstep_signalling_genomes_team_of_four_equal_offline() {
    use mavteam_core::{Architecture, Provenance};
    let dir = TempDir::new("signals");
    let settings_path = repo().join("params/signals/evolution-cooperative-selforg.yaml");
    let settings = mavteam_core::load_settings(&settings_path).unwrap();
    let deaf =
        mavteam_core::ScenarioSettings { signals: mavteam_core::signal::SignalSettings { loss_probability: 1.0, ..settings.signals }, ..settings.clone() };
    for (a, domain) in [Architecture::ExplicitSonar9, Architecture::JordanSelfOrgSonar9].into_iter().zip(domains::LOCKSTEP_SIGNALLING) {
        let network = steered_by_teammates(a);
        let path = dir.0.join(format!("{a}.genome.json"));
        GenomeFile::of_network(&network, Provenance::default()).save(&path).unwrap();
        let first = (300..500)
            .find(|&seed| run_episode(&settings, &network, seed, None).outcome() != run_episode(&deaf, &network, seed, None).outcome())
            .expect("a seed the signals change");
        lockstep_matches_offline_in(Some(&settings_path), domain, 4, &path, first, 2);
    }
}

/// A reader that missed the sim's latched settings gets them again while a step waits: with no
/// controller, step 0 waits `startup_wait_s` for mav_0's first command, and the sim re-publishes
/// /sim/settings every second of that wait (docs/reliability.md: a tracker that missed them
/// broadcast no target, and a team in CI never answered episode 0). Before, only the start-up and
/// each episode start published them: two copies here.
#[test]
fn the_sim_re_sends_its_settings_while_a_step_waits() {
    let domain = domains::SETTINGS_RE_SENT;
    let mut peer = Peer::new(domain);
    let settings = peer.subscribe_qos::<mavteam_msgs::std_msgs::String>("/sim/settings", qos_latched(1));
    let mut procs = Procs::new(domain);
    procs.start("mav_sim", "mav_sim", &["-p", "team_size:=1", "-p", "episodes:=1", "-p", "startup_wait_s:=5.0"]);
    let first = settings.next(Duration::from_secs(30), "the sim's latched settings");
    let mut copies = 1;
    let deadline = Instant::now() + Duration::from_secs(20);
    while copies < 4 && Instant::now() < deadline {
        if let Some(again) = settings.try_next(Duration::from_millis(500)) {
            assert_eq!(again.data, first.data, "a re-sent copy is the same text");
            copies += 1;
        }
    }
    assert!(copies >= 4, "only {copies} copies of /sim/settings while step 0 waited 5 s for a command");
}
