//! Behaviour of the whole model: sign conventions in flight, every end cause, determinism.

use glam::DVec3;
use mavteam_core::episode::{run_episode, CsvTrace, World};
use mavteam_core::flight::{body_axes, heading_deg, pitch_deg};
use mavteam_core::scenario::{Scenario, StartPose};
use mavteam_core::{Cause, Command, Network, ScenarioSettings, GENE_COUNT};

fn net_with(gene_values: &[(usize, f64)]) -> Network {
    let mut genes = [0.0; GENE_COUNT];
    for &(i, v) in gene_values {
        genes[i] = v;
    }
    Network::new(genes)
}

/// A network that keeps one output at exactly +1 (tanh(30) rounds to 1.0).
fn constant(bias_gene: usize) -> Network {
    net_with(&[(bias_gene, 30.0)])
}

fn solo() -> ScenarioSettings {
    ScenarioSettings { team_size: 1, ..Default::default() }
}

fn fly(settings: &ScenarioSettings, network: &Network, seed: u64, steps: u32) -> World {
    let mut world = World::from_seed(settings, seed);
    let mut commands = Vec::new();
    for _ in 0..steps {
        mavteam_core::episode::team_commands(&world, network, &mut commands);
        world.step(&commands);
    }
    world
}

#[test]
fn yaw_plus_one_turns_the_nose_right() {
    let settings = solo();
    let start = World::from_seed(&settings, 3);
    let h0 = heading_deg(body_axes(start.mavs[0].attitude).0);
    let after = fly(&settings, &constant(25), 3, 10);
    let h10 = heading_deg(body_axes(after.mavs[0].attitude).0);
    // Nose right = clockwise seen from above = ENU heading decreases, 1 degree per step.
    assert!((h0 - h10 - 10.0).abs() < 1e-9, "heading {h0} -> {h10}");
    assert_eq!(after.mavs[0].position.z, start.mavs[0].position.z, "pure yaw stays level");
}

#[test]
fn pitch_plus_one_climbs() {
    let settings = solo();
    let start = World::from_seed(&settings, 3);
    let after = fly(&settings, &constant(26), 3, 10);
    let m = &after.mavs[0];
    assert!((pitch_deg(body_axes(m.attitude).0) - 10.0).abs() < 1e-9);
    assert!(m.position.z > start.mavs[0].position.z + 1.0, "climbed: {}", m.position.z);
    // The inputs see it: Table IV pitch level 0.1 (2 < 10 <= 18).
    assert_eq!(after.inputs(0).pitch, 0.1);
}

#[test]
fn roll_plus_one_reports_right_wing_down() {
    let after = fly(&solo(), &constant(27), 3, 20);
    assert_eq!(after.inputs(0).roll, 0.2, "20 degrees right wing down");
}

#[test]
fn straight_flight_covers_three_gu_per_step_and_one_fu() {
    let settings = solo();
    let start = World::from_seed(&settings, 11);
    let after = fly(&settings, &net_with(&[]), 11, 100);
    let d = after.mavs[0].position.distance(start.mavs[0].position);
    assert!((d - 300.0).abs() < 1e-9, "flew {d}");
    assert_eq!(after.mavs[0].energy, 900);
}

#[test]
fn cause_detonated_and_the_penalty_free_far_detonation() {
    // Detonation bias > 0: everyone detonates at once, far from the target: no success.
    let world = run_episode(&ScenarioSettings::default(), &constant(28), 5, None);
    assert!(!world.progress.success);
    assert_eq!(world.steps(), 1);
    assert!(world.mavs.iter().all(|m| m.cause == Some(Cause::Detonated) && m.energy == 1000));
    let o = world.outcome();
    assert!(o.closest_detonation_gu.unwrap() > 300.0);
    assert_eq!(o.energy_retained, Some(1000));
}

#[test]
fn cause_exited_through_the_ceiling_and_the_ground() {
    for (height, bias) in [(580.0, 30.0), (20.0, -30.0)] {
        let settings = ScenarioSettings { start_height_gu: height, start_noise_z_gu: 5.0, ..solo() };
        let world = run_episode(&settings, &net_with(&[(26, bias)]), 2, None);
        let m = &world.mavs[0];
        assert_eq!(m.cause, Some(Cause::Exited), "pitch bias {bias}");
        assert!(if bias > 0.0 { m.position.z > 600.0 } else { m.position.z < 0.0 });
    }
}

#[test]
fn cause_out_of_energy() {
    let settings = ScenarioSettings { team_size: 1, energy_fu: 50, ..Default::default() };
    let world = run_episode(&settings, &net_with(&[]), 2, None);
    assert_eq!(world.mavs[0].cause, Some(Cause::OutOfEnergy));
    assert_eq!((world.mavs[0].steps, world.mavs[0].energy, world.steps()), (50, 0, 50));
}

fn two_mav_world(starts: [(DVec3, f64); 2], target: DVec3) -> World {
    let settings = ScenarioSettings { team_size: 2, ..Default::default() };
    let starts = starts.iter().map(|&(position, heading)| StartPose { position, attitude: mavteam_core::flight::level_attitude(heading) }).collect();
    World::new(&settings, &Scenario { seed: 0, target, starts })
}

#[test]
fn cause_collided_head_on_between_samples() {
    // 4 GU apart head-on: after one step each has flown 3 GU, so they passed through each other; the
    // end positions are 2 GU apart the other way, but the closest approach (0) is what counts.
    let mut w =
        two_mav_world([(DVec3::new(400.0, 300.0, 100.0), 0.0), (DVec3::new(404.0, 300.0, 100.0), std::f64::consts::PI)], DVec3::new(500.0, 375.0, 15.0));
    w.step(&[Command::default(), Command::default()]);
    assert_eq!(w.mavs[0].cause, Some(Cause::Collided));
    assert_eq!(w.mavs[1].cause, Some(Cause::Collided));
    assert!(w.ended() && !w.progress.success);
}

#[test]
fn parallel_flight_6_gu_apart_does_not_collide() {
    let mut w = two_mav_world([(DVec3::new(400.0, 300.0, 100.0), 0.0), (DVec3::new(400.0, 306.0, 100.0), 0.0)], DVec3::new(500.0, 375.0, 15.0));
    for _ in 0..10 {
        w.step(&[Command::default(), Command::default()]);
    }
    assert!(w.mavs.iter().all(|m| m.flying()));
}

#[test]
fn cause_survived_after_a_teammate_hits() {
    let target = DVec3::new(500.0, 375.0, 15.0);
    let mut w = two_mav_world([(DVec3::new(505.0, 375.0, 20.0), 0.0), (DVec3::new(100.0, 100.0, 100.0), 0.0)], target);
    let detonate = Command { detonate: true, ..Default::default() };
    w.step(&[detonate, Command::default()]);
    assert!(w.progress.success && w.ended());
    assert_eq!(w.mavs[0].cause, Some(Cause::Detonated));
    assert_eq!(w.mavs[1].cause, Some(Cause::Survived));
    let o = w.outcome();
    assert_eq!(o.closest_detonation_gu, Some((50.0f64).sqrt()));
    assert_eq!(o.steps, 1);
}

#[test]
fn success_edge_is_inclusive_at_15_gu() {
    let target = DVec3::new(500.0, 375.0, 15.0);
    let detonate = Command { detonate: true, ..Default::default() };
    for (dx, hit) in [(15.0, true), (15.000001, false)] {
        let mut w = two_mav_world([(target + DVec3::new(dx, 0.0, 0.0), 0.0), (DVec3::new(100.0, 100.0, 100.0), 0.0)], target);
        w.step(&[detonate, Command::default()]);
        assert_eq!(w.progress.success, hit, "detonation {dx} GU away");
    }
}

#[test]
fn a_miss_does_not_end_the_test() {
    let target = DVec3::new(500.0, 375.0, 15.0);
    let mut w = two_mav_world([(DVec3::new(600.0, 375.0, 20.0), 0.0), (DVec3::new(100.0, 100.0, 100.0), 0.0)], target);
    w.step(&[Command { detonate: true, ..Default::default() }, Command::default()]);
    assert!(!w.ended());
    assert!(w.mavs[1].flying());
}

fn sample_network() -> Network {
    let mut genes = [0.0; GENE_COUNT];
    for (i, g) in genes.iter_mut().enumerate() {
        *g = ((i * 7919) % 23) as f64 / 23.0 * 4.0 - 2.0;
    }
    Network::new(genes)
}

fn traced(seed: u64) -> (String, Vec<u8>) {
    let mut trace = CsvTrace::new(Vec::new());
    let world = run_episode(&ScenarioSettings::default(), &sample_network(), seed, Some(&mut trace));
    (serde_json::to_string(&world.outcome()).unwrap(), trace.into_inner().unwrap())
}

#[test]
fn same_seed_same_bytes() {
    for seed in [0, 1, 99] {
        assert_eq!(traced(seed), traced(seed));
    }
    assert_ne!(traced(0).0, traced(1).0);
}

#[test]
fn stored_hash_of_a_traced_episode() {
    use sha2::{Digest, Sha256};
    let (json, csv) = traced(1);
    let digest: String = Sha256::digest(&csv).iter().map(|b| format!("{b:02x}")).collect();
    // Changing this hash means every shipped result changes: re-derive genomes and say so in docs/.
    assert_eq!(digest, "926a37eedf5525b6f695b5f30ee9fbaf2e9ab94c7f7e3049fabfc999c1d6b13f", "outcome {json}");
}
