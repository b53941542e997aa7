//! Criterion benchmark of the model's step function: one step of a 4-MAV world (inputs, network,
//! World::step), and a whole episode. `cargo bench -p mavteam-core`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use mavteam_core::episode::team_commands;
use mavteam_core::{run_episode, GenomeFile, ScenarioSettings, World};

fn genome() -> mavteam_core::Network {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../params/genomes/default.genome.json");
    GenomeFile::load(&path).expect("shipped default genome").network()
}

fn step(c: &mut Criterion) {
    let settings = ScenarioSettings::default();
    let network = genome();
    let start = World::from_seed(&settings, 1);
    let mut commands = Vec::new();
    c.bench_function("team step (4 MAVs: inputs, network, World::step)", |b| {
        b.iter_batched_ref(
            || start.clone(),
            |world| {
                team_commands(world, &network, &mut commands);
                world.step(black_box(&commands));
            },
            criterion::BatchSize::SmallInput,
        )
    });
    c.bench_function("episode (4 MAVs, seed 1, default genome)", |b| b.iter(|| run_episode(&settings, &network, black_box(1), None)));
}

criterion_group!(benches, step);
criterion_main!(benches);
