//! Criterion benchmark of the model's step function: one step of a 4-MAV world (inputs, network,
//! World::step), a whole episode, and 64 episodes on the scalar and on the batched path (throughput
//! in MAV-steps). `cargo bench -p mavteam-core`.

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use mavteam_core::batch::{self, Job};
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

fn episodes(c: &mut Criterion) {
    let settings = ScenarioSettings::default();
    let network = genome();
    let jobs: Vec<Job> = (0..64).map(|seed| Job { network: &network, seed }).collect();
    let mav_steps: u64 = batch::run(&settings, &jobs).iter().map(|e| e.summary().mav_steps).sum();
    let mut group = c.benchmark_group("64 episodes (4 MAVs, default genome)");
    group.throughput(Throughput::Elements(mav_steps));
    group.bench_function("scalar run_episode", |b| {
        b.iter(|| jobs.iter().map(|j| run_episode(&settings, &network, black_box(j.seed), None).steps()).sum::<u32>())
    });
    group.bench_function(format!("batched, {:?}", batch::Isa::detect()), |b| b.iter(|| batch::run(&settings, black_box(&jobs)).len()));
    group.finish();
}

criterion_group!(benches, step, episodes);
criterion_main!(benches);
