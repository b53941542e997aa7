//! The batched path gives the scalar path's episodes byte for byte, for every lane width and batch
//! size: the same (genes, seed) jobs run through `run_episode` and through `batch::run_lanes::<N>`
//! and `batch::run`, and the end states are compared as bytes (Debug text: every f64 printed
//! round-trip exact, so -0.0 and 0.0 differ too).

use std::path::{Path, PathBuf};

use std::sync::atomic::AtomicUsize;

use mavteam_core::batch::{self, EpisodeEnd, Isa, Job};
use mavteam_core::episode::run_episode;
use mavteam_core::rng::ModelRng;
use mavteam_core::sensors::GrayCode;
use mavteam_core::target::{Behaviour, FixSettings, TargetSettings};
use mavteam_core::worldmap::{Building, WorldFile, WorldMap, WorldSetting};
use mavteam_core::{Architecture, GenomeFile, Network, ScenarioSettings};

/// `relative` in the repository's params/.
fn params(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../params").join(relative)
}

/// The shipped genome params/genomes/`name`.genome.json.
fn shipped_genome(name: &str) -> Network {
    GenomeFile::load(&params(&format!("genomes/{name}.genome.json"))).expect("shipped genome loads").network()
}

/// The shipped urban genome.
fn urban_genome() -> Network {
    shipped_genome("urban")
}

fn shipped_genomes() -> Vec<Network> {
    ["default", "paper", "single-mav"].map(shipped_genome).to_vec()
}

/// Random networks as in generation 0 and after mutation (early exits, collisions, spins).
fn random_networks(architecture: Architecture, seed: u64) -> Vec<Network> {
    let mut rng = ModelRng::from_seed(seed);
    [5.0, 5.0, 5.0, 1.0, 0.2, 20.0]
        .iter()
        .map(|range| Network::with_architecture(architecture, (0..architecture.genes()).map(|_| rng.symmetric(*range)).collect()).unwrap())
        .collect()
}

/// Shipped genomes (long flights, hits, far detonations) and random ones.
fn genomes() -> Vec<Network> {
    let mut all = shipped_genomes();
    all.extend(random_networks(Architecture::Paper, 99));
    all
}

/// Sonar networks: the shipped paper genomes with zero sonar weights (they fly as before) and random
/// ones.
fn sonar_genomes() -> Vec<Network> {
    let mut all: Vec<Network> = shipped_genomes().iter().map(|n| n.widened(Architecture::Sonar9).unwrap()).collect();
    all.extend(random_networks(Architecture::Sonar9, 98));
    all
}

fn bytes(ends: &[EpisodeEnd]) -> Vec<String> {
    ends.iter().map(|e| format!("{e:?}")).collect()
}

fn scalar(settings: &ScenarioSettings, jobs: &[Job]) -> Vec<String> {
    let ends: Vec<EpisodeEnd> = jobs.iter().map(|j| EpisodeEnd::of(&run_episode(settings, j.network, j.seed, None))).collect();
    bytes(&ends)
}

fn check(settings: &ScenarioSettings, jobs: &[Job]) {
    let expected = scalar(settings, jobs);
    let compare = |name: &str, got: Vec<EpisodeEnd>| {
        let got = bytes(&got);
        for (i, (e, g)) in expected.iter().zip(&got).enumerate() {
            assert_eq!(e, g, "{name}: job {i} differs from the scalar path");
        }
        assert_eq!(expected.len(), got.len());
    };
    // Widths 1, 3 (odd: lanes free up and refill out of step with any instruction set's), 8 and
    // 16 here, unoptimised (Cargo.toml); 4, the baseline's and AVX2's, and 8, AVX-512's,
    // optimised, with the instruction sets below.
    compare("1 lane", batch::run_lanes::<1>(settings, jobs));
    compare("3 lanes", batch::run_lanes::<3>(settings, jobs));
    compare("8 lanes", batch::run_lanes::<8>(settings, jobs));
    compare("16 lanes", batch::run_lanes::<16>(settings, jobs));
    compare(&format!("dispatched ({:?})", Isa::detect()), batch::run(settings, jobs));
    for isa in [Isa::Baseline, Isa::Avx2, Isa::Avx512].into_iter().filter(|isa| isa.available()) {
        let ends = batch::run_claiming(isa, settings, jobs, &AtomicUsize::new(0));
        compare(&format!("{isa:?}"), batch::in_job_order(jobs.len(), ends));
    }
    // Batch sizes: the jobs one at a time and in uneven chunks.
    let one_by_one: Vec<EpisodeEnd> = jobs.iter().flat_map(|j| batch::run(settings, std::slice::from_ref(j))).collect();
    compare("batches of 1", one_by_one);
    let chunked: Vec<EpisodeEnd> = jobs.chunks(7).flat_map(|c| batch::run(settings, c)).collect();
    compare("batches of 7", chunked);
}

fn jobs(genomes: &[Network], seeds_per_genome: u64) -> Vec<Job<'_>> {
    genomes.iter().enumerate().flat_map(|(g, network)| (0..seeds_per_genome).map(move |s| Job { network, seed: 1000 * g as u64 + s })).collect()
}

/// A small arena with close starts, little energy and a wide collision distance: every end cause.
fn crowded() -> ScenarioSettings {
    ScenarioSettings {
        arena_x_gu: 300.0,
        arena_y_gu: 300.0,
        arena_z_gu: 300.0,
        start_inset_gu: 110.0,
        energy_fu: 120,
        move_cost_fu: 3,
        collision_distance_gu: 30.0,
        max_steps: 90,
        ..Default::default()
    }
}

/// The paper's arena with a generated district (dense: many crashes).
fn built_up(seed: u64) -> ScenarioSettings {
    let mut s = ScenarioSettings { world: WorldSetting::Unresolved(format!("random:{seed}:0.35")), ..Default::default() };
    s.resolve_world(Path::new(".")).unwrap();
    s.validate().unwrap();
    s
}

/// [`crowded`] with four towers around the target area: crashes beside every other cause.
fn crowded_city() -> ScenarioSettings {
    let tower = |x: f64, y: f64| Building { centre: [x, y], size: [24.0, 24.0, 250.0] };
    let file = WorldFile { name: "crowded city".into(), buildings: vec![tower(150.0, 95.0), tower(150.0, 205.0), tower(95.0, 150.0), tower(205.0, 150.0)] };
    let s = ScenarioSettings { world: WorldSetting::Resolved(WorldMap::build(file, "test".into()).into()), ..crowded() };
    s.validate().unwrap();
    s
}

/// Every shipped world file loads and fits the paper's arena and placements.
#[test]
fn every_shipped_world_loads_and_validates() {
    let dir = params("worlds");
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let mut s = ScenarioSettings { world: WorldSetting::Unresolved(path.display().to_string()), ..Default::default() };
        s.resolve_world(Path::new(".")).unwrap_or_else(|e| panic!("{e}"));
        s.validate().unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        seen += 1;
    }
    assert!(seen >= 2);
    let mut empty = ScenarioSettings { world: WorldSetting::Unresolved(dir.join("empty.yaml").display().to_string()), ..Default::default() };
    empty.resolve_world(Path::new(".")).unwrap();
    assert_eq!(empty.scenario(5), ScenarioSettings::default().scenario(5), "empty.yaml is the paper's arena");
}

#[test]
fn worlds_with_buildings_every_lane_width_and_batch_size() {
    let genomes = genomes();
    check(&built_up(1), &jobs(&genomes, 8));
    check(&built_up(2), &jobs(&genomes, 4));
    check(&crowded_city(), &jobs(&genomes, 6));
}

#[test]
fn sonar_networks_every_lane_width_and_batch_size() {
    let genomes = sonar_genomes();
    check(&built_up(1), &jobs(&genomes, 8));
    check(&crowded_city(), &jobs(&genomes, 6));
    check(&ScenarioSettings { team_size: 16, ..built_up(3) }, &jobs(&genomes, 2));
    // The batched path skips the crash test of a lane its sonars found clear of every building: the
    // comparison above covers it only where sonar teams do crash.
    let crashed: u32 = batch::run(&built_up(1), &jobs(&genomes, 8)).iter().map(|e| e.summary().causes[mavteam_core::Cause::Crashed.index()]).sum();
    assert!(crashed > 20, "sonar teams crash in the built-up world: {crashed}");
}

/// A sonar network whose sonar weights are zero flies as the paper network with the same genes.
#[test]
fn zero_sonar_weights_fly_the_paper_network() {
    let settings = built_up(1);
    for (paper, sonar) in shipped_genomes().iter().zip(sonar_genomes()) {
        for seed in 0..5 {
            let a = EpisodeEnd::of(&run_episode(&settings, paper, seed, None));
            let b = EpisodeEnd::of(&run_episode(&settings, &sonar, seed, None));
            assert_eq!(format!("{a:?}"), format!("{b:?}"));
        }
    }
}

#[test]
fn paper_settings_every_lane_width_and_batch_size() {
    let genomes = genomes();
    check(&ScenarioSettings::default(), &jobs(&genomes, 12));
}

#[test]
fn one_mav_sixteen_mavs_and_the_other_table_reading() {
    let genomes = genomes();
    check(&ScenarioSettings { team_size: 1, ..Default::default() }, &jobs(&genomes, 6));
    check(&ScenarioSettings { team_size: 16, ..Default::default() }, &jobs(&genomes, 3));
    check(&ScenarioSettings { gray_code: GrayCode::Gray16, max_turn_deg: 7.5, ..Default::default() }, &jobs(&genomes, 6));
    check(&crowded(), &jobs(&genomes, 6));
}

#[test]
fn every_end_cause_is_covered_by_the_comparison() {
    let genomes = genomes();
    let mut seen = [0u32; mavteam_core::Cause::COUNT];
    for settings in [ScenarioSettings::default(), crowded(), built_up(1), crowded_city()] {
        for end in batch::run(&settings, &jobs(&genomes, 12)) {
            for (total, n) in seen.iter_mut().zip(end.summary().causes) {
                *total += n;
            }
        }
    }
    assert!(seen.iter().all(|&n| n > 0), "causes seen (detonated, exited, out_of_energy, collided, crashed, survived): {seen:?}");
}

/// Every target behaviour, with the exact fix and with a late, noisy, lossy one.
fn task_settings(base: &ScenarioSettings) -> Vec<ScenarioSettings> {
    let mut all = Vec::new();
    for behaviour in Behaviour::ALL {
        for fix in [FixSettings::default(), FixSettings { period_steps: 3, latency_steps: 5, noise_std_gu: 10.0, dropout_probability: 0.2 }] {
            let target = TargetSettings { behaviour, window_steps: 150, reaction_range_gu: 200.0, ..Default::default() };
            let s = ScenarioSettings { target, fix, ..base.clone() };
            s.validate().unwrap();
            all.push(s);
        }
    }
    all
}

#[test]
fn every_target_behaviour_and_fix_every_lane_width_and_batch_size() {
    let genomes = genomes();
    for settings in task_settings(&ScenarioSettings::default()).iter().chain(&task_settings(&built_up(2))) {
        check(settings, &jobs(&genomes, 3));
    }
    let sonar = sonar_genomes();
    for settings in task_settings(&built_up(4)).iter().step_by(3) {
        check(settings, &jobs(&sonar, 2));
    }
}

/// The comparison above sees what each behaviour is for: a robust target hit once and standing, one
/// neutralised by two hits, an escaping target that moved and was hit anyway.
#[test]
fn the_behaviours_show_their_outcomes() {
    let genomes = shipped_genomes();
    let jobs = jobs(&genomes, 60);
    let run_with = |behaviour, window_steps| {
        let s = ScenarioSettings { target: TargetSettings { behaviour, window_steps, ..Default::default() }, ..Default::default() };
        batch::run(&s, &jobs)
    };
    let run = |behaviour| run_with(behaviour, 200);
    let robust = run(Behaviour::Robust);
    assert!(robust.iter().any(|e| e.hits >= 2 && e.success), "two hits neutralise it");
    assert!(robust.iter().all(|e| !e.success || e.hits >= 2), "never one hit");
    let tight = run_with(Behaviour::Robust, 3);
    assert!(
        tight.iter().any(|e| e.hits >= 1 && !e.success),
        "hits more than 3 steps apart do not neutralise it: {:?}",
        tight.iter().map(|e| e.hits).collect::<Vec<_>>()
    );
    let escaping = run(Behaviour::Escaping);
    let start = |seed| ScenarioSettings::default().scenario(seed).target;
    assert!(escaping.iter().any(|e| e.target != start(e.seed)), "an escaping target moves");
    assert!(escaping.iter().all(|e| e.target.z == 15.0), "on the ground");
    assert!(escaping.iter().any(|e| e.success && e.target != start(e.seed)), "and can still be hit");
    let statics = run(Behaviour::Static);
    assert!(statics.iter().all(|e| e.target == start(e.seed) && e.success == (e.hits >= 1)));
}

/// Any valid target and fix settings: the batched path equals the scalar one (short tests in a
/// crowded arena, so that every rule meets every behaviour), and nothing panics.
#[test]
fn arbitrary_target_and_fix_settings_agree_on_both_paths() {
    use proptest::prelude::*;
    let genomes = genomes();
    let cases = std::env::var("FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(64u32);
    let mut runner = proptest::test_runner::TestRunner::new(proptest::test_runner::Config { cases, ..Default::default() });
    let behaviour = prop_oneof![Just(Behaviour::Static), Just(Behaviour::Robust), Just(Behaviour::Escaping), Just(Behaviour::Cooperative)];
    let target = (behaviour, 1u32..4, 1u32..300, 0.0f64..2.99, 0.0f64..400.0);
    let fix = (1u32..20, 0u32..30, 0.0f64..40.0, 0.0f64..=1.0);
    runner
        .run(&(target, fix, 0u64..1000), |((behaviour, k, window_steps, speed, range), (period, latency, noise, dropout), seed)| {
            let hits_required = behaviour.needs_several_hits().then_some(k.max(2));
            let target = TargetSettings { behaviour, hits_required, window_steps, speed_gu_per_step: speed, reaction_range_gu: range };
            let fix = FixSettings { period_steps: period, latency_steps: latency, noise_std_gu: noise, dropout_probability: dropout };
            let s = ScenarioSettings { target, fix, max_steps: 150, ..crowded_city() };
            prop_assert!(s.validate().is_ok());
            let jobs: Vec<Job> = genomes.iter().map(|network| Job { network, seed }).collect();
            prop_assert_eq!(bytes(&batch::run(&s, &jobs)), scalar(&s, &jobs));
            Ok(())
        })
        .unwrap();
}

/// Jordan networks: the shipped genomes widened (zero context weights) and random ones, whose
/// context units feed the previous outputs back.
fn jordan_genomes() -> Vec<Network> {
    let mut all: Vec<Network> = shipped_genomes().iter().map(|n| n.widened(Architecture::JordanSonar9).unwrap()).collect();
    all.extend(random_networks(Architecture::JordanSonar9, 97));
    // The shipped urban genome with strong context weights: long flights that the memory steers.
    let urban = urban_genome();
    let mut genes = urban.widened(Architecture::JordanSonar9).unwrap().genes().to_vec();
    let layout = mavteam_core::architecture::GeneLayout::of(Architecture::JordanSonar9.inputs());
    for (block, w) in [(layout.yaw, 0.8), (layout.pitch, -0.6), (layout.roll, 0.5)] {
        for k in 17..20 {
            genes[block + k] = w * (k as f64 - 17.5);
        }
    }
    all.push(Network::with_architecture(Architecture::JordanSonar9, genes).unwrap());
    all
}

#[test]
fn jordan_networks_every_lane_width_and_batch_size() {
    let genomes = jordan_genomes();
    check(&built_up(5), &jobs(&genomes, 3));
    check(&ScenarioSettings { target: TargetSettings { behaviour: Behaviour::Cooperative, ..Default::default() }, ..built_up(6) }, &jobs(&genomes, 2));
    check(&crowded_city(), &jobs(&genomes, 4));
}

/// A widened genome (zero context weights) flies exactly as before; context weights change flights.
#[test]
fn context_units_feed_the_previous_outputs_back() {
    let s = built_up(5);
    let sonar = sonar_genomes();
    for (plain, jordan) in sonar.iter().zip(sonar.iter().map(|n| n.widened(Architecture::JordanSonar9).unwrap())) {
        for seed in 0..3 {
            let a = format!("{:?}", EpisodeEnd::of(&run_episode(&s, plain, seed, None)));
            assert_eq!(a, format!("{:?}", EpisodeEnd::of(&run_episode(&s, &jordan, seed, None))));
        }
    }
    let all = jordan_genomes();
    let steered = all.last().unwrap();
    let zeroed = {
        let mut g = steered.genes().to_vec();
        let layout = mavteam_core::architecture::GeneLayout::of(Architecture::JordanSonar9.inputs());
        for block in [layout.yaw, layout.pitch, layout.roll] {
            for k in 17..20 {
                g[block + k] = 0.0;
            }
        }
        Network::with_architecture(Architecture::JordanSonar9, g).unwrap()
    };
    let differs = (0..5).any(|seed| run_episode(&s, steered, seed, None).outcome() != run_episode(&s, &zeroed, seed, None).outcome());
    assert!(differs, "context weights change the flights");
}

/// `hidden4-sonar-9`: the shipped genomes widened (silent hidden units, which fly exactly as
/// before) and random ones, on both paths, every lane width and batch size.
#[test]
fn hidden_layer_networks_every_lane_width_and_batch_size() {
    let a = Architecture::Hidden4Sonar9;
    let sonar = sonar_genomes();
    let s = built_up(5);
    for (plain, hidden) in sonar.iter().zip(sonar.iter().map(|n| n.widened(a).unwrap())) {
        for seed in 0..2 {
            assert_eq!(
                format!("{:?}", EpisodeEnd::of(&run_episode(&s, plain, seed, None))),
                format!("{:?}", EpisodeEnd::of(&run_episode(&s, &hidden, seed, None)))
            );
        }
    }
    let urban = urban_genome();
    let mut genomes: Vec<Network> = sonar.iter().chain([&urban]).map(|n| n.widened(a).unwrap()).collect();
    let widened = genomes.len();
    genomes.extend(random_networks(a, 95));
    check(&s, &jobs(&genomes, 3));
    check(&crowded_city(), &jobs(&genomes, 2));
    let random = &genomes[widened..];
    let silenced = |n: &Network| {
        let mut g = n.genes().to_vec();
        g[a.gene_layout().hidden..].fill(0.0);
        Network::with_architecture(a, g).unwrap()
    };
    let differs =
        random.iter().take(8).any(|n| (0..3).any(|seed| run_episode(&s, n, seed, None).outcome() != run_episode(&s, &silenced(n), seed, None).outcome()));
    assert!(differs, "hidden units change the flights");
}

/// Signalling networks of `a`: the shipped urban genome widened (zero signal weights), random ones,
/// and the urban genome with strong weights on what it hears (and, for a self-organised signal, a
/// signal unit that says how close the target is), whose teammates steer it.
fn signal_genomes(a: Architecture) -> Vec<Network> {
    let urban = urban_genome();
    let mut all = vec![urban.widened(a).unwrap()];
    all.extend(random_networks(a, 96));
    all.push(steered_by_teammates(&urban, a));
    all
}

/// [`signal_genomes`]'s last one.
fn steered_by_teammates(urban: &Network, a: Architecture) -> Network {
    let mut genes = urban.widened(a).unwrap().genes().to_vec();
    let (g, inputs) = (a.gene_layout(), a.input_layout());
    let heard = inputs.explicit.or(inputs.heard).unwrap();
    for (block, w) in [(g.yaw, 0.9), (g.pitch, -0.5), (g.roll, 0.4)] {
        for k in heard..inputs.count {
            genes[block + k] = w * (1.0 + (k - heard) as f64);
        }
    }
    if g.signals == 1 {
        genes[g.signal + 7] = 3.0;
        genes[g.signal + g.inputs] = -2.0;
    }
    Network::with_architecture(a, genes).unwrap()
}

const SIGNALLING: [Architecture; 3] = [Architecture::ExplicitSonar9, Architecture::SelfOrgSonar9, Architecture::JordanSelfOrgSonar9];

fn lossy(s: ScenarioSettings) -> ScenarioSettings {
    ScenarioSettings { signals: mavteam_core::signal::SignalSettings { range_gu: 300.0, loss_probability: 0.3, attack_radius_gu: 150.0 }, ..s }
}

#[test]
fn signalling_networks_every_lane_width_and_batch_size() {
    for a in SIGNALLING {
        let genomes = signal_genomes(a);
        check(&lossy(built_up(5)), &jobs(&genomes, 3));
        let cooperative = ScenarioSettings { target: TargetSettings { behaviour: Behaviour::Cooperative, ..Default::default() }, ..built_up(6) };
        check(&cooperative, &jobs(&genomes, 2));
        check(&lossy(crowded_city()), &jobs(&genomes, 3));
    }
}

/// A widened genome (zero weights on what it hears) flies exactly as before; weights on what it
/// hears change flights, unless nothing is heard: every message lost, or no teammate in range.
#[test]
fn what_a_mav_hears_steers_it_unless_the_signals_are_lost() {
    let s = lossy(built_up(5));
    let urban = urban_genome();
    let end = |s: &ScenarioSettings, n: &Network, seed| format!("{:?}", EpisodeEnd::of(&run_episode(s, n, seed, None)));
    for a in SIGNALLING {
        let steered = steered_by_teammates(&urban, a);
        for seed in 0..3 {
            assert_eq!(end(&s, &urban, seed), end(&s, &urban.widened(a).unwrap(), seed), "{a}: zero weights fly as before");
        }
        assert!((0..5).any(|seed| end(&s, &urban, seed) != end(&s, &steered, seed)), "{a}: what it hears changes the flights");
        let deaf = |signals| ScenarioSettings { signals, ..s.clone() };
        for silent in [
            deaf(mavteam_core::signal::SignalSettings { loss_probability: 1.0, ..s.signals }),
            deaf(mavteam_core::signal::SignalSettings { range_gu: 0.0, ..s.signals }),
        ] {
            for seed in 0..3 {
                assert_eq!(end(&silent, &urban, seed), end(&silent, &steered, seed), "{a}: nothing heard, nothing changed");
            }
        }
    }
}
