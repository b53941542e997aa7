//! The paper's GA (section IV): evaluate every team on its own tests, select the best, mutate.
//!
//! Every random draw comes from a seed derived from (run seed, replication, generation, team, test),
//! never from shared state, so a generation's result is the same for any thread count or order.

use mavteam_core::batch::{test_summaries, Isa};
use mavteam_core::fitness::{evaluate_tests, TestSummary};
use mavteam_core::rng::{derive_seed, ModelRng};
use mavteam_core::{run_episode, Cause, Network, TeamEvaluation};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::EvolutionConfig;

/// One genome's genes, in the layout of the config's `ga.architecture`.
pub type Genes = Vec<f64>;

/// Seed of test `test` of team `team` in generation `generation` of replication `replication`.
pub fn test_seed(run_seed: u64, replication: u32, generation: u32, team: usize, test: usize) -> u64 {
    derive_seed(run_seed, "test", &[replication as u64, generation as u64, team as u64, test as u64])
}

/// Generation-0 population of a replication: genes uniform in +- init_range, or (with a seed genome)
/// the seed and its mutants.
pub fn initial_population(config: &EvolutionConfig, replication: u32) -> Vec<Genes> {
    let ga = &config.ga;
    let mut rng = ModelRng::from_seed(derive_seed(ga.seed, "init", &[replication as u64]));
    if let Some(seed) = &ga.seed_genome {
        let seed = seed.genes_for(ga.architecture).expect("validated with the config");
        return (0..ga.population)
            .map(|k| {
                let mut genes = seed.clone();
                if k > 0 {
                    mutate(&mut genes, ga.mutation_probability, ga.mutation_range, &mut rng);
                }
                genes
            })
            .collect();
    }
    (0..ga.population).map(|_| (0..ga.architecture.genes()).map(|_| rng.symmetric(ga.init_range)).collect()).collect()
}

/// Each gene mutates with probability `p` by a uniform +- `range`.
fn mutate(genes: &mut [f64], p: f64, range: f64, rng: &mut ModelRng) {
    for g in genes.iter_mut() {
        if rng.chance(p) {
            *g += rng.symmetric(range);
        }
    }
}

/// Which implementation flies a generation's episodes. Both give the same bits (tested); `batched`
/// is the fast one and the default, `scalar` the reference one episode at a time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EvalPath {
    Scalar,
    #[default]
    Batched,
}

/// Evaluate every team of a generation (in parallel; order of the result = team order).
pub fn evaluate_generation(config: &EvolutionConfig, replication: u32, generation: u32, population: &[Genes]) -> Vec<TeamEvaluation> {
    evaluate_generation_with(EvalPath::Batched, Isa::detect(), config, replication, generation, population)
}

/// [`evaluate_generation`] on a chosen path (and instruction set, for the batched one).
pub fn evaluate_generation_with(
    path: EvalPath,
    isa: Isa,
    config: &EvolutionConfig,
    replication: u32,
    generation: u32,
    population: &[Genes],
) -> Vec<TeamEvaluation> {
    let scenarios = config.scenarios_for(replication, generation);
    let tests = config.ga.tests_per_team;
    let seed = |team: usize, test: usize| test_seed(config.ga.seed, replication, generation, team, test);
    let networks: Vec<Network> =
        population.iter().map(|genes| Network::with_architecture(config.ga.architecture, genes.clone()).expect("the GA keeps the gene count")).collect();
    // Test t flies world t % worlds (one world: all of them); each world's tests fly together,
    // then every team's tests are scored in test order.
    let worlds = scenarios.len();
    let per_world: Vec<Vec<TestSummary>> = scenarios
        .iter()
        .enumerate()
        .map(|(w, scenario)| {
            let these: Vec<usize> = (w..tests).step_by(worlds).collect();
            match path {
                EvalPath::Scalar => networks
                    .par_iter()
                    .enumerate()
                    .flat_map_iter(|(team, network)| these.iter().map(move |&test| TestSummary::of(&run_episode(scenario, network, seed(team, test), None))))
                    .collect(),
                EvalPath::Batched => test_summaries(isa, scenario, &networks, these.len(), &|team, j| seed(team, these[j])),
            }
        })
        .collect();
    (0..networks.len())
        .map(|team| {
            let team_tests: Vec<TestSummary> = (0..tests)
                .map(|test| {
                    let world = &per_world[test % worlds];
                    world[team * (world.len() / networks.len()) + test / worlds]
                })
                .collect();
            evaluate_tests(&team_tests, &config.fitness)
        })
        .collect()
}

/// `ga.final_selection` ([`mavteam_core::evolution::FinalSelection`]) of a replication's last
/// generation: the chosen team's index and its score over the selection tests. Without it, the
/// ranking's best and its own evaluation.
pub fn final_choice(config: &EvolutionConfig, replication: u32, population: &[Genes], evaluations: &[TeamEvaluation]) -> (usize, Option<TeamEvaluation>) {
    let order = ranking(evaluations);
    let Some(selection) = config.ga.final_selection else { return (order[0], None) };
    let candidates: Vec<usize> = order.into_iter().take(selection.candidates as usize).collect();
    let networks: Vec<Network> =
        candidates.iter().map(|&i| Network::with_architecture(config.ga.architecture, population[i].clone()).expect("the GA keeps the gene count")).collect();
    let group = mavteam_core::evolution::SELECTION_GROUP;
    let mut per_candidate: Vec<Vec<TestSummary>> = vec![Vec::with_capacity(selection.tests as usize); candidates.len()];
    for k in 0..selection.tests.div_ceil(group) {
        let scenario = config.selection_scenario(replication, k);
        let first = k * group;
        let tests = group.min(selection.tests - first) as usize;
        let seed = |_: usize, test: usize| derive_seed(config.ga.seed, "selection", &[replication as u64, (first as usize + test) as u64]);
        let summaries = test_summaries(Isa::detect(), &scenario, &networks, tests, &seed);
        for (all, these) in per_candidate.iter_mut().zip(summaries.chunks(tests)) {
            all.extend_from_slice(these);
        }
    }
    let scores: Vec<TeamEvaluation> = per_candidate.iter().map(|tests| evaluate_tests(tests, &config.fitness)).collect();
    let best = ranking(&scores)[0];
    (candidates[best], Some(scores[best].clone()))
}

/// Team indices from best to worst fitness (ties: lower index first).
pub fn ranking(evaluations: &[TeamEvaluation]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..evaluations.len()).collect();
    order.sort_by(|&a, &b| evaluations[b].fitness.total_cmp(&evaluations[a].fitness).then(a.cmp(&b)));
    order
}

/// The next population: the `parents` best reproduce, `offspring_per_parent` each, every gene mutating
/// with `mutation_probability` by a uniform +- `mutation_range`; with elitism the first offspring of
/// the best is an exact copy; with `keep_parents` the parents follow unchanged.
pub fn next_population(config: &EvolutionConfig, replication: u32, generation: u32, population: &[Genes], evaluations: &[TeamEvaluation]) -> Vec<Genes> {
    let ga = &config.ga;
    let parents: Vec<&Genes> = ranking(evaluations).into_iter().take(ga.parents).map(|i| &population[i]).collect();
    let mut rng = ModelRng::from_seed(derive_seed(ga.seed, "mutation", &[replication as u64, generation as u64]));
    let mut next = Vec::with_capacity(ga.population);
    for (rank, parent) in parents.iter().enumerate() {
        for child in 0..ga.offspring_per_parent {
            let mut genes = (*parent).clone();
            if !(ga.elitism && rank == 0 && child == 0) {
                mutate(&mut genes, ga.mutation_probability, ga.mutation_range, &mut rng);
            }
            next.push(genes);
        }
    }
    if ga.keep_parents {
        next.extend(parents.iter().map(|p| (*p).clone()));
    }
    next
}

/// One row of stats.csv: a generation of one replication and its figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GenerationStats {
    pub replication: u32,
    pub generation: u32,
    #[serde(flatten)]
    pub figures: Figures,
}

/// What stats.csv (per replication) and summary.csv (the mean over replications) say of a
/// generation: the paper's Figs. 4-8. The field names are the CSV columns.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Figures {
    pub fitness_max: f64,
    pub fitness_mean: f64,
    pub fitness_min: f64,
    /// Mean over teams of alpha (GU), Fig. 5.
    pub distance_mean: f64,
    /// Smallest alpha of any team (GU), Fig. 5.
    pub distance_min: f64,
    /// Mean over teams of beta (FU), Fig. 6.
    pub energy_mean: f64,
    /// Mean over teams of the share of their tests that succeeded, %, Fig. 7.
    pub success_pct_mean: f64,
    /// Share of the tests of the best-fitness team that succeeded, %.
    pub success_pct_best: f64,
    /// Hits on the target per test of the average team (a robust or cooperative target needs
    /// several before it is neutralised). Tables written before the four tasks lack it: 0.
    #[serde(default)]
    pub hits: f64,
    /// Fig. 8: MAVs per test of the average team ending each way.
    pub detonated: f64,
    pub exited: f64,
    pub out_of_energy: f64,
    pub collided: f64,
    /// Into a building. Tables written before the urban world lack it: 0.
    #[serde(default)]
    pub crashed: f64,
    pub survived: f64,
    /// MAV-steps simulated in this generation (a count; a mean in summary.csv).
    pub mav_steps: f64,
    /// Wall-clock seconds of the generation, to the millisecond (0 with --no-timing; the only
    /// non-deterministic column).
    pub wall_s: f64,
}

impl Figures {
    /// Every figure, in field order (for arithmetic over all of them: summary.csv's means).
    pub fn each_mut(&mut self) -> [&mut f64; 17] {
        [
            &mut self.fitness_max,
            &mut self.fitness_mean,
            &mut self.fitness_min,
            &mut self.distance_mean,
            &mut self.distance_min,
            &mut self.energy_mean,
            &mut self.success_pct_mean,
            &mut self.success_pct_best,
            &mut self.hits,
            &mut self.detonated,
            &mut self.exited,
            &mut self.out_of_energy,
            &mut self.collided,
            &mut self.crashed,
            &mut self.survived,
            &mut self.mav_steps,
            &mut self.wall_s,
        ]
    }
}

impl GenerationStats {
    pub fn of(replication: u32, generation: u32, evaluations: &[TeamEvaluation], wall_s: f64) -> Self {
        let n = evaluations.len() as f64;
        let mean = |f: &dyn Fn(&TeamEvaluation) -> f64| evaluations.iter().map(f).sum::<f64>() / n;
        let best = &evaluations[ranking(evaluations)[0]];
        let tests: f64 = evaluations.iter().map(|e| e.tests as f64).sum();
        let per_test = |c: Cause| evaluations.iter().map(|e| e.cause_count(c) as f64).sum::<f64>() / tests;
        let figures = Figures {
            fitness_max: evaluations.iter().map(|e| e.fitness).fold(f64::NEG_INFINITY, f64::max),
            fitness_mean: mean(&|e| e.fitness),
            fitness_min: evaluations.iter().map(|e| e.fitness).fold(f64::INFINITY, f64::min),
            distance_mean: mean(&|e| e.alpha),
            distance_min: evaluations.iter().map(|e| e.alpha).fold(f64::INFINITY, f64::min),
            energy_mean: mean(&|e| e.beta),
            success_pct_mean: 100.0 * mean(&|e| e.success_rate()),
            success_pct_best: 100.0 * best.success_rate(),
            hits: evaluations.iter().map(|e| e.hits as f64).sum::<f64>() / tests,
            detonated: per_test(Cause::Detonated),
            exited: per_test(Cause::Exited),
            out_of_energy: per_test(Cause::OutOfEnergy),
            collided: per_test(Cause::Collided),
            crashed: per_test(Cause::Crashed),
            survived: per_test(Cause::Survived),
            mav_steps: evaluations.iter().map(|e| e.mav_steps).sum::<u64>() as f64,
            wall_s: (wall_s * 1000.0).round() / 1000.0,
        };
        GenerationStats { replication, generation, figures }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Generations of a real run (selection and mutation in between) evaluated on both paths, and on
    /// 1 and 2 threads: the same evaluations, bit for bit.
    #[test]
    fn scalar_and_batched_paths_evaluate_alike() {
        let mut config = EvolutionConfig::default();
        config.ga.population = 30;
        config.ga.parents = 3;
        config.ga.offspring_per_parent = 10;
        paths_alike(&config, 6);
    }

    /// The same with three generated worlds in every second generation
    /// (`ga.generated_worlds.per_generation`), and those worlds matter: one world per generation
    /// scores the same generation otherwise.
    #[test]
    fn several_worlds_per_generation_evaluate_alike_on_both_paths() {
        let urban = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../params/evolution-urban.yaml");
        let mut config = EvolutionConfig::load(&urban).unwrap();
        (config.ga.population, config.ga.parents, config.ga.offspring_per_parent) = (20, 2, 10);
        config.ga.generated_worlds = Some(mavteam_core::evolution::GeneratedWorlds { every: 2, density: 0.15, per_generation: 3 });
        config.validate().unwrap();
        let scenarios = config.scenarios_for(0, 1);
        let origins: Vec<&str> = scenarios.iter().map(|s| s.world.map().origin()).collect();
        assert_eq!(origins.len(), 3);
        assert!(origins.iter().all(|o| o.starts_with("random:")) && origins[0] != origins[1] && origins[1] != origins[2], "{origins:?}");
        assert_eq!(config.scenarios_for(0, 0).len(), 1, "an even generation flies scenario.world alone");
        let population = initial_population(&config, 0);
        let many = evaluate_generation(&config, 0, 1, &population);
        let mut one = config.clone();
        one.ga.generated_worlds.as_mut().unwrap().per_generation = 1;
        assert_eq!(one.scenarios_for(0, 1)[0].world, scenarios[0].world, "the first world is the one-world generation's");
        assert_ne!(many, evaluate_generation(&one, 0, 1, &population));
        paths_alike(&config, 2);
    }

    fn paths_alike(config: &EvolutionConfig, generations: u32) {
        let config = config.clone();
        let mut population = initial_population(&config, 0);
        let pools: Vec<rayon::ThreadPool> = [1, 2].iter().map(|&n| rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap()).collect();
        for generation in 0..generations {
            let reference = pools[0].install(|| evaluate_generation_with(EvalPath::Scalar, Isa::Baseline, &config, 0, generation, &population));
            let isas = [Isa::Baseline, Isa::Avx2, Isa::Avx512].into_iter().filter(|isa| isa.available());
            for (pool, isa) in pools.iter().flat_map(|p| isas.clone().map(move |i| (p, i))) {
                let batched = pool.install(|| evaluate_generation_with(EvalPath::Batched, isa, &config, 0, generation, &population));
                let bits = |e: &[TeamEvaluation]| {
                    e.iter().map(|t| (t.fitness.to_bits(), t.alpha.to_bits(), t.beta.to_bits(), t.successes, t.causes, t.mav_steps)).collect::<Vec<_>>()
                };
                assert_eq!(bits(&reference), bits(&batched), "generation {generation} on {} threads, {isa:?}", pool.current_num_threads());
            }
            population = next_population(&config, 0, generation, &population, &reference);
        }
    }

    /// The final selection re-tests the best ranked teams and takes the one that flies best: a team
    /// that never detonates, ranked first by a (made-up) lucky evaluation, loses to the shipped
    /// default genome ranked second; without a final selection the ranking's first is taken.
    #[test]
    fn the_final_selection_takes_the_candidate_that_flies_best() {
        let mut config = EvolutionConfig::default();
        config.ga.population = 3;
        config.ga.parents = 1;
        let default = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../params/genomes/default.genome.json");
        let good = mavteam_core::GenomeFile::load(&default).unwrap().genes;
        let population = vec![vec![0.0; good.len()], good.clone(), vec![0.0; good.len()]];
        let score = |fitness: f64| TeamEvaluation { fitness, ..evaluate_tests(&[], &config.fitness) };
        let evaluations = [score(10.0), score(5.0), score(1.0)];
        assert_eq!(final_choice(&config, 0, &population, &evaluations), (0, None));
        config.ga.final_selection = Some(mavteam_core::evolution::FinalSelection { candidates: 2, tests: 25 });
        let (chosen, selection) = final_choice(&config, 0, &population, &evaluations);
        assert_eq!(chosen, 1);
        let selection = selection.unwrap();
        assert_eq!(selection.tests, 25);
        assert!(selection.successes >= 20, "{selection:?}");
        // The same tests for every candidate: the chosen team's score is its own over them.
        config.ga.final_selection = Some(mavteam_core::evolution::FinalSelection { candidates: 1, tests: 25 });
        let alone = final_choice(&config, 0, &[good], &[score(0.0)]).1.unwrap();
        assert_eq!(alone.fitness.to_bits(), selection.fitness.to_bits());
    }
}
