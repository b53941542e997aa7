//! The evolution config (params/evolution.yaml): scenario, fitness and GA settings. Defaults are the
//! paper's section IV; every field is documented with its unit in docs/evolution.md. It lives in
//! core, beside the scenario it contains, because three readers must agree on it: `mav-evolve`, the
//! nodes (a `settings_file` may be a whole evolution config) and the genome loader (a genome's
//! `provenance.settings` is one).

use std::path::Path;
use std::sync::Arc;

use crate::rng::derive_seed;
use crate::worldmap::{random_world, WorldMap, WorldSetting};
use crate::{Architecture, FitnessSettings, ModelError, ScenarioSettings};
use serde::{Deserialize, Serialize};

/// GA settings (paper section IV).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GaSettings {
    /// Root seed of the run; replications, generations, teams and tests derive theirs from it.
    /// Default 1.
    pub seed: u64,
    /// Teams per generation. Paper: 100.
    pub population: usize,
    /// Tests (epochs) per team and generation, each with its own target and start noise. Paper: 8.
    pub tests_per_team: usize,
    /// Best teams selected to reproduce. Paper: 10.
    pub parents: usize,
    /// Offspring per parent. Paper: "9", which with 10 parents gives 90 of 100; default 10 (the
    /// paper's elite copy counted as the tenth). See `keep_parents`.
    pub offspring_per_parent: usize,
    /// Also carry every parent over unchanged (with 9 offspring each: 90 + 10 = 100). Default false.
    pub keep_parents: bool,
    /// The first offspring of the best team is an unmutated copy. Paper: true.
    pub elitism: bool,
    /// Probability that a gene of an offspring mutates. Paper: 0.2.
    pub mutation_probability: f64,
    /// A mutation adds a uniform value in +- this. Paper: 1.0.
    pub mutation_range: f64,
    /// Generation-0 genes are uniform in +- this. Paper: 5.0.
    pub init_range: f64,
    /// Generations per replication. Paper: 350 (500 for Fig. 10).
    pub generations: u32,
    /// Independent replications (different initial genotypes). Paper: 5.
    pub replications: u32,
    /// Write a checkpoint every this many generations (0 = never). Default 25.
    pub checkpoint_every: u32,
    /// Episodes on which each replication's final best genome is validated to choose the overall
    /// best (seeds derived from `seed`, disjoint from `mav-evolve evaluate`'s). Default 200.
    pub validation_episodes: u32,
    /// Beyond the paper (section VI.A): validate partly in generated worlds ([`ValidationWorlds`]).
    /// Default none (absent from the serialised config): every validation episode in
    /// `scenario.world`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub validation_worlds: Option<ValidationWorlds>,
    /// Beyond the paper: what picks the overall best replication on the validation episodes
    /// ([`ValidationRank`]). Default `success` (absent from the serialised config).
    #[serde(skip_serializing_if = "ValidationRank::is_success")]
    pub validation_rank: ValidationRank,
    /// Beyond the paper: start the MAVs closer to the central area in early generations. Default
    /// none (absent from the serialised config).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub curriculum: Option<Curriculum>,
    /// Beyond the paper (section VI.A): fly some generations in a generated world of their own
    /// instead of `scenario.world`, so that what is learnt holds among buildings never seen.
    /// Default none (absent from the serialised config).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub generated_worlds: Option<GeneratedWorlds>,
    /// Beyond the paper: choose a replication's final genome among the last generation's best
    /// teams by more tests than the GA's ranking had. Default none (absent from the serialised
    /// config): the last generation's best by its own tests.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub final_selection: Option<FinalSelection>,
    /// Beyond the paper: the controller architecture evolved (`paper3d-8in-4out`, the default, or
    /// `perceptron-sonar-9`). Absent from the serialised config when default.
    #[serde(skip_serializing_if = "Architecture::is_paper")]
    pub architecture: Architecture,
    /// Beyond the paper: start from this genome instead of random genes. A genome file's path
    /// (relative to the config file) or its genes inline; recorded inline. Generation 0 is the seed
    /// itself and mutants of it (each gene mutating as in `mutation_probability`/`mutation_range`). A
    /// paper genome seeding a sonar architecture gets zero sonar weights. Default none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed_genome: Option<SeedGenome>,
}

/// `ga.seed_genome`: a path until the config is loaded, then the genome's genes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum SeedGenome {
    File(String),
    Genes { architecture: Architecture, genes: Vec<f64> },
}

impl SeedGenome {
    /// Read a named file (relative to `base`).
    pub fn resolve(&mut self, base: &Path) -> Result<(), ModelError> {
        if let SeedGenome::File(name) = self {
            let path = base.join(&*name);
            let g = crate::GenomeFile::load(&path).map_err(|e| ModelError::setting("ga.seed_genome", e.to_string()))?;
            *self = SeedGenome::Genes { architecture: g.architecture(), genes: g.genes };
        }
        Ok(())
    }

    /// The seed's genes in `architecture`'s layout ([`crate::Network::widened`]: a paper seed
    /// of a sonar network gets zero sonar weights).
    pub fn genes_for(&self, architecture: Architecture) -> Result<Vec<f64>, String> {
        let SeedGenome::Genes { architecture: from, genes } = self else { return Err("not read".into()) };
        if let Some(i) = genes.iter().position(|v| !v.is_finite()) {
            return Err(format!("genes[{i}]: expected a finite number"));
        }
        let seed = crate::Network::with_architecture(*from, genes.clone())?;
        Ok(seed.widened(architecture)?.genes().to_vec())
    }
}

/// A curriculum on the start positions: in generation g < `generations`, the corners' inset from the
/// side walls is `start_inset_gu` moved linearly towards the scenario's own `start_inset_gu`; from
/// generation `generations` on, the scenario as configured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Curriculum {
    /// Generations over which the start positions move out to the corners.
    pub generations: u32,
    /// Inset from the side walls at generation 0, GU (e.g. 300: about 100-200 GU from the area).
    pub start_inset_gu: f64,
}

/// `ga.generated_worlds`: every `every`-th generation (g with g % every == every - 1: with 2 the odd
/// ones, with 1 all) of a replication is evaluated in `per_generation` worlds `random:S:density` of
/// its own, S derived from (`ga.seed`, replication, generation, which world); the others in
/// `scenario.world`. Validation (unless `ga.validation_worlds`) and `mav-evolve evaluate` use
/// `scenario.world`. A drawn world the scenario refuses (a start area or the target's open ground
/// built over) is drawn again with the next attempt number.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeneratedWorlds {
    /// Every this many generations, one in a generated world (>= 1).
    pub every: u32,
    /// Share of the ground covered with buildings, as in `random:SEED:DENSITY` (0..=0.4). Default 0.15.
    #[serde(default = "default_density")]
    pub density: f64,
    /// Worlds such a generation flies, its tests dealt out in turn (test t in world t %
    /// per_generation; 1..=`tests_per_team`). Default 1 (absent from the serialised config).
    /// Final selection draws one world per group of tests whatever this is.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub per_generation: u32,
}

/// `ga.validation_worlds`: the validation episodes come in groups of [`SELECTION_GROUP`] sharing a
/// world, and group k flies a generated world `random:S:density` of its own when
/// k % every == every - 1 (S derived from `ga.seed` and k alone, so that every replication is
/// validated on the same episodes; apart from training's, final selection's and the held-out
/// `random:` worlds of docs/reproduction.md), the other groups `scenario.world`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValidationWorlds {
    /// Every this many groups of ten episodes, one in a generated world (>= 1).
    pub every: u32,
    /// Share of the ground covered with buildings (0..=0.4). Default 0.15.
    #[serde(default = "default_density")]
    pub density: f64,
    /// Runway kept clear ahead of every start in these worlds, GU (as
    /// `scenario.generated_start_runway_gu`, which shapes only the training worlds). Default: the
    /// turn radius at full yaw, as in every `random:` world flown with default settings (the
    /// held-out worlds among them), so that validation meets the worlds a genome is judged in
    /// (absent from the serialised config).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_runway_gu: Option<f64>,
}

fn one() -> u32 {
    1
}

fn is_one(v: &u32) -> bool {
    *v == 1
}

fn default_density() -> f64 {
    crate::worldmap::RANDOM_DEFAULT_DENSITY
}

/// `ga.final_selection`: the `candidates` best teams of a replication's last generation (its own
/// ranking) fly the same `tests` tests each, and the one with the highest fitness over them
/// (equation (1) with the run's fitness settings; ties: the better ranked) is the replication's
/// genome. The tests come in groups of [`SELECTION_GROUP`] sharing a world, chosen as
/// `ga.generated_worlds` chooses a generation's: with it, group k flies a generated world of its
/// own when k % every == every - 1 (seeds derived from `ga.seed`, the replication and k, apart
/// from training's and from the held-out `random:` worlds of docs/reproduction.md), the other
/// groups `scenario.world`; without it, every group flies `scenario.world`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FinalSelection {
    /// Teams re-tested, best first (1..=population).
    pub candidates: u32,
    /// Tests per candidate (1..=100 000; candidates x tests <= the per-generation bound).
    pub tests: u32,
}

/// Tests of a final selection (and validation episodes, with `ga.validation_worlds`) that share one
/// world.
pub const SELECTION_GROUP: u32 = 10;

/// `ga.validation_rank`: how the overall best replication is chosen on its validation episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ValidationRank {
    /// The highest success rate, then the highest validation fitness, then the lower replication
    /// (the default).
    #[default]
    Success,
    /// The highest validation fitness (equation (1) with the run's fitness settings, so a
    /// `crash_penalty` counts crashes as well as success), then the lower replication.
    Fitness,
    /// The fewest MAVs crashed into buildings over the validation episodes, then the highest
    /// validation fitness, then the lower replication: for runs whose success is already where
    /// it should be and whose crashes are not.
    Crashes,
}

impl ValidationRank {
    fn is_success(&self) -> bool {
        *self == ValidationRank::Success
    }
}

/// Attempts at a valid generated world before a generation falls back to `scenario.world`.
const WORLD_ATTEMPTS: u64 = 100;

impl Default for GaSettings {
    fn default() -> Self {
        GaSettings {
            seed: 1,
            population: 100,
            tests_per_team: 8,
            parents: 10,
            offspring_per_parent: 10,
            keep_parents: false,
            elitism: true,
            mutation_probability: 0.2,
            mutation_range: 1.0,
            init_range: 5.0,
            generations: 350,
            replications: 5,
            checkpoint_every: 25,
            validation_episodes: 200,
            validation_worlds: None,
            validation_rank: ValidationRank::Success,
            curriculum: None,
            generated_worlds: None,
            final_selection: None,
            architecture: Architecture::Paper,
            seed_genome: None,
        }
    }
}

/// The whole evolution config file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct EvolutionConfig {
    pub scenario: ScenarioSettings,
    pub fitness: FitnessSettings,
    pub ga: GaSettings,
}

impl EvolutionConfig {
    /// Read and validate a config file; its world is read relative to the file's folder.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        Self::from_text(&crate::read_text(path)?, path)
    }

    /// [`EvolutionConfig::load`] of a file's text; `path` names it in errors and locates the files
    /// it refers to.
    pub fn from_text(text: &str, path: &Path) -> Result<Self, ModelError> {
        let mut config: EvolutionConfig = crate::parse_yaml(text, path)?;
        let in_file = |e: ModelError| ModelError::Parse { path: path.to_owned(), field: "(settings)".into(), message: e.to_string() };
        let base = path.parent().unwrap_or(Path::new("."));
        config.scenario.resolve_world(base).map_err(in_file)?;
        if let Some(seed) = &mut config.ga.seed_genome {
            seed.resolve(base).map_err(in_file)?;
        }
        config.validate().map_err(in_file)?;
        Ok(config)
    }

    pub fn validate(&self) -> Result<(), ModelError> {
        self.scenario.validate()?;
        let g = &self.ga;
        // Sizes are bounded so that a typo (1e8) is an error naming the field, not an allocation
        // failure: each bound is far above any run this tool is for.
        for (field, v, max) in [
            ("ga.population", g.population as u64, MAX_POPULATION),
            ("ga.tests_per_team", g.tests_per_team as u64, MAX_TESTS_PER_TEAM),
            ("ga.validation_episodes", g.validation_episodes as u64, MAX_VALIDATION_EPISODES),
            ("ga.generations", g.generations as u64, MAX_GENERATIONS),
            ("ga.replications", g.replications as u64, MAX_REPLICATIONS),
        ] {
            if !(1..=max).contains(&v) {
                return Err(ModelError::setting(field, format!("expected 1..={max}, got {v}")));
            }
        }
        let episodes = g.population as u64 * g.tests_per_team as u64;
        if episodes > MAX_EPISODES_PER_GENERATION {
            return Err(ModelError::setting(
                "ga.tests_per_team",
                format!("population x tests_per_team = {episodes} episodes per generation; expected at most {MAX_EPISODES_PER_GENERATION}"),
            ));
        }
        let produced =
            g.parents.checked_mul(g.offspring_per_parent).and_then(|p| p.checked_add(if g.keep_parents { g.parents } else { 0 })).ok_or_else(|| {
                ModelError::setting("ga.offspring_per_parent", format!("parents x offspring_per_parent overflows ({} x {})", g.parents, g.offspring_per_parent))
            })?;
        if g.parents == 0 || g.parents > g.population {
            return Err(ModelError::setting("ga.parents", format!("expected 1..=population ({}), got {}", g.population, g.parents)));
        }
        if produced != g.population {
            return Err(ModelError::setting(
                "ga.offspring_per_parent",
                format!("parents x offspring_per_parent (+ parents if keep_parents) must equal population {}, got {produced}", g.population),
            ));
        }
        if !(0.0..=1.0).contains(&g.mutation_probability) {
            return Err(ModelError::setting("ga.mutation_probability", format!("expected 0..=1, got {}", g.mutation_probability)));
        }
        for (field, v) in [("ga.mutation_range", g.mutation_range), ("ga.init_range", g.init_range)] {
            if !(v.is_finite() && (0.0..=MAX_GENE_RANGE).contains(&v)) {
                return Err(ModelError::setting(field, format!("expected 0..={MAX_GENE_RANGE}, got {v}")));
            }
        }
        if let Some(seed) = &g.seed_genome {
            seed.genes_for(g.architecture).map_err(|e| ModelError::setting("ga.seed_genome", e))?;
        }
        if let Some(c) = &g.curriculum {
            let start = ScenarioSettings { start_inset_gu: c.start_inset_gu, ..self.scenario.clone() };
            start.validate().map_err(|e| ModelError::setting("ga.curriculum.start_inset_gu", e.to_string()))?;
            if c.generations == 0 {
                return Err(ModelError::setting("ga.curriculum.generations", "expected > 0 (or no curriculum)".into()));
            }
        }
        for (field, worlds) in [("generated_worlds", self.generated()), ("validation_worlds", self.validation_worlds())] {
            if let Some((every, density)) = worlds {
                if every == 0 {
                    return Err(ModelError::setting(&format!("ga.{field}.every"), format!("expected >= 1 (or no {field})")));
                }
                let max = crate::worldmap::RANDOM_MAX_DENSITY;
                if !(density > 0.0 && density <= max) {
                    return Err(ModelError::setting(&format!("ga.{field}.density"), format!("expected 0 < density <= {max}, got {density}")));
                }
            }
        }
        if g.validation_worlds.is_some() {
            self.validation_base().validate().map_err(|e| ModelError::setting("ga.validation_worlds.start_runway_gu", e.to_string()))?;
        }
        if let Some(w) = &g.generated_worlds {
            if !(1..=g.tests_per_team as u64).contains(&(w.per_generation as u64)) {
                return Err(ModelError::setting(
                    "ga.generated_worlds.per_generation",
                    format!("expected 1..={} (ga.tests_per_team), got {}", g.tests_per_team, w.per_generation),
                ));
            }
        }
        if let Some(f) = &g.final_selection {
            if !(1..=g.population as u64).contains(&(f.candidates as u64)) {
                return Err(ModelError::setting(
                    "ga.final_selection.candidates",
                    format!("expected 1..={} (the population), got {}", g.population, f.candidates),
                ));
            }
            if !(1..=MAX_TESTS_PER_TEAM).contains(&(f.tests as u64)) || f.candidates as u64 * f.tests as u64 > MAX_EPISODES_PER_GENERATION {
                return Err(ModelError::setting(
                    "ga.final_selection.tests",
                    format!("expected 1..={MAX_TESTS_PER_TEAM} with candidates x tests <= {MAX_EPISODES_PER_GENERATION}, got {}", f.tests),
                ));
            }
        }
        for (field, v) in [
            ("fitness.success_bonus", self.fitness.success_bonus),
            ("fitness.exit_penalty", self.fitness.exit_penalty),
            ("fitness.crash_penalty", self.fitness.crash_penalty),
            ("fitness.no_detonation_distance_gu", self.fitness.no_detonation_distance_gu),
        ] {
            if !(v.is_finite() && v.abs() <= MAX_FITNESS_TERM) {
                return Err(ModelError::setting(field, format!("expected a number within +-{MAX_FITNESS_TERM:e}, got {v}")));
            }
        }
        Ok(())
    }

    /// The scenario the GA evaluates generation `generation` of replication `replication` in (the
    /// curriculum's, early on; a generated world's, if `ga.generated_worlds` says so).
    pub fn scenario_for(&self, replication: u32, generation: u32) -> ScenarioSettings {
        let mut s = self.scenario.clone();
        if let Some(c) = &self.ga.curriculum {
            if generation < c.generations {
                let progress = generation as f64 / c.generations as f64;
                s.start_inset_gu = c.start_inset_gu + (self.scenario.start_inset_gu - c.start_inset_gu) * progress;
            }
        }
        self.with_generated_world(s, self.generated(), "training-world", replication, generation)
    }

    /// The scenarios of generation `generation` of replication `replication`: test t flies
    /// `scenarios[t % scenarios.len()]`. The first is [`EvolutionConfig::scenario_for`]'s; a
    /// generation in generated worlds has `ga.generated_worlds.per_generation` of them, the others
    /// drawn from a stream of their own (so one world per generation keeps its worlds).
    pub fn scenarios_for(&self, replication: u32, generation: u32) -> Vec<ScenarioSettings> {
        let first = self.scenario_for(replication, generation);
        let mut all = vec![first.clone()];
        if let Some(w) = &self.ga.generated_worlds {
            if generation % w.every == w.every - 1 && first.world != self.scenario.world {
                all.extend((1..w.per_generation).map(|k| {
                    let key = [replication as u64, generation as u64, k as u64];
                    let world = self.generated_world(&first, w.density, "more-training-worlds", &key);
                    ScenarioSettings { world: world.unwrap_or_else(|| self.scenario.world.clone()), ..first.clone() }
                }));
            }
        }
        all
    }

    /// The scenario of final-selection test group `group` of `replication` ([`FinalSelection`]).
    pub fn selection_scenario(&self, replication: u32, group: u32) -> ScenarioSettings {
        self.with_generated_world(self.scenario.clone(), self.generated(), "selection-world", replication, group)
    }

    /// The scenario of validation group `group` (episodes `group * SELECTION_GROUP ..`;
    /// [`ValidationWorlds`]): the same for every replication.
    pub fn validation_scenario(&self, group: u32) -> ScenarioSettings {
        self.with_generated_world(self.validation_base(), self.validation_worlds(), "validation-world", 0, group)
    }

    /// `scenario`, with generated worlds laid out as `ga.validation_worlds` says (its runway).
    fn validation_base(&self) -> ScenarioSettings {
        let mut s = self.scenario.clone();
        if let Some(w) = &self.ga.validation_worlds {
            s.generated_start_runway_gu = w.start_runway_gu;
        }
        s
    }

    /// `ga.generated_worlds`' (every, density).
    fn generated(&self) -> Option<(u32, f64)> {
        self.ga.generated_worlds.as_ref().map(|w| (w.every, w.density))
    }

    /// `ga.validation_worlds`' (every, density).
    fn validation_worlds(&self) -> Option<(u32, f64)> {
        self.ga.validation_worlds.as_ref().map(|w| (w.every, w.density))
    }

    /// `s`, in a generated world of its own where `worlds` (every, density) picks `index` (index %
    /// every == every - 1), drawn from `stream`.
    fn with_generated_world(&self, mut s: ScenarioSettings, worlds: Option<(u32, f64)>, stream: &str, replication: u32, index: u32) -> ScenarioSettings {
        if let Some((every, density)) = worlds {
            if index % every == every - 1 {
                if let Some(world) = self.generated_world(&s, density, stream, &[replication as u64, index as u64]) {
                    s.world = world;
                }
            }
        }
        s
    }

    /// The first valid generated world of (`stream`, `key`), if any of its attempts is.
    fn generated_world(&self, s: &ScenarioSettings, density: f64, stream: &str, key: &[u64]) -> Option<WorldSetting> {
        (0..WORLD_ATTEMPTS).find_map(|attempt| {
            let seed = derive_seed(self.ga.seed, stream, &[key, &[attempt]].concat());
            // Named as `random:SEED:DENSITY` names it (random_world's own name).
            let file = random_world(seed, density, s.world_layout());
            let origin = file.name.clone();
            let world = WorldSetting::Resolved(Arc::new(WorldMap::build(file, origin)));
            let candidate = ScenarioSettings { world, ..s.clone() };
            candidate.validate().is_ok().then_some(candidate.world)
        })
    }

    /// The config as a JSON value (recorded in genome provenance and hashed).
    pub fn to_value(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("config serialises")
    }
}

/// Bounds of the GA's sizes (docs/evolution.md).
pub const MAX_POPULATION: u64 = 100_000;
pub const MAX_TESTS_PER_TEAM: u64 = 100_000;
pub const MAX_EPISODES_PER_GENERATION: u64 = 10_000_000;
pub const MAX_VALIDATION_EPISODES: u64 = 1_000_000;
pub const MAX_GENERATIONS: u64 = 1_000_000;
pub const MAX_REPLICATIONS: u64 = 10_000;
/// `init_range` and `mutation_range`: genes stay finite over any number of generations.
pub const MAX_GENE_RANGE: f64 = 1e6;
/// Fitness bonuses, penalties and distances, |value|.
pub const MAX_FITNESS_TERM: f64 = 1e9;

#[cfg(test)]
mod tests {
    use super::*;

    /// Every binary reads a `settings_file` through [`crate::load_settings`]: an evolution config
    /// whose `ga` or `fitness` section `mav-evolve evolve` refuses is refused there too, naming the
    /// field; every shipped config loads.
    #[test]
    fn settings_loaders_refuse_what_the_evolver_refuses() {
        let dir = std::env::temp_dir().join(format!("mavteam-evocfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (text, field) in [
            ("scenario: {team_size: 2}\nga: {populaton: 10}\n", "ga: a field that is not in the schema"),
            ("ga: {population: 100000000}\n", "ga.population"),
            ("ga: {parents: 10, offspring_per_parent: 9}\n", "ga.offspring_per_parent"),
            ("fitness: {success_bonus: 1.0e300}\n", "fitness.success_bonus"),
            ("ga: {seed_genome: missing.genome.json}\n", "ga.seed_genome"),
        ] {
            let path = dir.join("config.yaml");
            std::fs::write(&path, text).unwrap();
            let from_loader = crate::load_settings(&path).unwrap_err().to_string();
            let from_evolver = EvolutionConfig::load(&path).unwrap_err().to_string();
            assert_eq!(from_loader, from_evolver);
            assert!(from_loader.contains(field) && from_loader.contains("config.yaml"), "{text}: {from_loader}");
        }
        let _ = std::fs::remove_dir_all(&dir);
        let params = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../params");
        let mut configs = 0;
        for folder in [params.clone(), params.join("tasks")] {
            for entry in std::fs::read_dir(folder).unwrap() {
                let path = entry.unwrap().path();
                let name = path.file_name().unwrap().to_string_lossy().to_string();
                if name.starts_with("evolution") && name.ends_with(".yaml") {
                    let scenario = crate::load_settings(&path).unwrap_or_else(|e| panic!("{e}"));
                    assert_eq!(scenario, EvolutionConfig::load(&path).unwrap().scenario, "{name}");
                    configs += 1;
                }
            }
        }
        assert!(configs >= 10, "{configs} shipped evolution configs");
    }

    /// `ga.generated_worlds`: the chosen generations fly a valid generated world of their own
    /// (different per generation and replication, the same on every call), the others the
    /// scenario's; bad settings are refused by field.
    #[test]
    fn generated_worlds_replace_the_world_in_every_nth_generation() {
        let urban = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../params/evolution-urban.yaml");
        let mut config = EvolutionConfig::load(&urban).unwrap();
        config.ga.generated_worlds = Some(GeneratedWorlds { every: 3, density: 0.2, per_generation: 1 });
        config.validate().unwrap();
        let own = config.scenario.world.map().origin().to_string();
        let mut seen = std::collections::HashSet::new();
        // Training generations, then final-selection test groups (worlds of their own again).
        let scenarios: [&dyn Fn(u32, u32) -> ScenarioSettings; 2] = [&|r, g| config.scenario_for(r, g), &|r, k| config.selection_scenario(r, k)];
        for scenario in scenarios {
            let origin = |r: u32, g: u32| scenario(r, g).world.map().origin().to_string();
            for r in 0..2 {
                for g in 0..12 {
                    let s = scenario(r, g);
                    if g % 3 == 2 {
                        assert!(origin(r, g).starts_with("random:") && origin(r, g).ends_with(":0.2"), "{}", origin(r, g));
                        assert_eq!(origin(r, g), origin(r, g));
                        assert!(seen.insert(origin(r, g)), "a world used twice");
                        s.validate().unwrap();
                        assert!(!s.world.map().buildings().is_empty());
                    } else {
                        assert_eq!(origin(r, g), own);
                    }
                }
            }
        }
        for (every, density, field) in
            [(0, 0.15, "ga.generated_worlds.every"), (2, 0.0, "ga.generated_worlds.density"), (2, 0.5, "ga.generated_worlds.density")]
        {
            config.ga.generated_worlds = Some(GeneratedWorlds { every, density, per_generation: 1 });
            assert!(config.validate().unwrap_err().to_string().contains(field), "{every} {density}");
        }
        for per_generation in [0, config.ga.tests_per_team as u32 + 1] {
            config.ga.generated_worlds = Some(GeneratedWorlds { every: 2, density: 0.15, per_generation });
            assert!(config.validate().unwrap_err().to_string().contains("ga.generated_worlds.per_generation"), "{per_generation}");
        }
        config.ga.generated_worlds = Some(GeneratedWorlds { every: 2, density: 0.15, per_generation: 1 });
        assert!(config.to_value()["ga"]["generated_worlds"].get("per_generation").is_none(), "1 stays out of the recorded config");
        // Absent, it stays out of the recorded config (old provenance hashes hold).
        config.ga.generated_worlds = None;
        assert!(config.to_value()["ga"].get("generated_worlds").is_none());
        config.validate().unwrap();
        assert_eq!(config.selection_scenario(0, 2).world.map().origin(), own, "no generated worlds: the scenario's own");
    }

    /// `ga.final_selection`'s bounds are checked by field; absent, it stays out of the recorded config.
    #[test]
    fn final_selection_settings_are_checked() {
        let mut config = EvolutionConfig::default();
        assert!(config.to_value()["ga"].get("final_selection").is_none());
        for (candidates, tests, field) in [
            (0, 10, "ga.final_selection.candidates"),
            (101, 10, "ga.final_selection.candidates"),
            (10, 0, "ga.final_selection.tests"),
            (100, 200_000, "ga.final_selection.tests"),
        ] {
            config.ga.final_selection = Some(FinalSelection { candidates, tests });
            let e = config.validate().unwrap_err().to_string();
            assert!(e.contains(field), "{candidates} {tests}: {e}");
        }
        config.ga.final_selection = Some(FinalSelection { candidates: 100, tests: 100_000 });
        config.validate().unwrap();
        assert_eq!(config.to_value()["ga"]["final_selection"], serde_json::json!({"candidates": 100, "tests": 100_000}));
    }

    /// `ga.validation_worlds`: validation groups of ten episodes fly generated worlds of their own
    /// where `every` picks them, the same for every replication and none of training's or
    /// selection's; `ga.validation_rank` parses by name; both stay out of the recorded config at
    /// their defaults, and bad settings are refused by field.
    #[test]
    fn validation_worlds_and_rank() {
        let urban = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../params/evolution-urban.yaml");
        let mut config = EvolutionConfig::load(&urban).unwrap();
        let own = config.scenario.world.map().origin().to_string();
        let origin = |c: &EvolutionConfig, k: u32| c.validation_scenario(k).world.map().origin().to_string();
        assert!((0..6).all(|k| origin(&config, k) == own), "absent: every group in the scenario's world");
        assert!(config.to_value()["ga"].get("validation_worlds").is_none() && config.to_value()["ga"].get("validation_rank").is_none());
        config.ga.validation_worlds = Some(ValidationWorlds { every: 2, density: 0.15, start_runway_gu: None });
        config.ga.generated_worlds = Some(GeneratedWorlds { every: 1, density: 0.15, per_generation: 1 });
        config.validate().unwrap();
        let others: std::collections::HashSet<String> = (0..2)
            .flat_map(|r| (0..8).flat_map(move |g| [(r, g, true), (r, g, false)]))
            .map(|(r, g, training)| if training { config.scenario_for(r, g) } else { config.selection_scenario(r, g) }.world.map().origin().to_string())
            .collect();
        let mut seen = std::collections::HashSet::new();
        for k in 0..8 {
            if k % 2 == 1 {
                let s = config.validation_scenario(k);
                s.validate().unwrap();
                assert!(origin(&config, k).starts_with("random:") && !s.world.map().buildings().is_empty());
                assert!(seen.insert(origin(&config, k)) && !others.contains(&origin(&config, k)), "{}: a world used twice", origin(&config, k));
            } else {
                assert_eq!(origin(&config, k), own);
            }
        }
        let text = "ga:\n  validation_worlds: {every: 1}\n  validation_rank: fitness\n";
        let parsed: EvolutionConfig = crate::parse_yaml(text, std::path::Path::new("v.yaml")).unwrap();
        assert_eq!(
            (parsed.ga.validation_worlds.unwrap().density, parsed.ga.validation_rank),
            (crate::worldmap::RANDOM_DEFAULT_DENSITY, ValidationRank::Fitness)
        );
        let crashes: EvolutionConfig = crate::parse_yaml("ga:\n  validation_rank: crashes\n", std::path::Path::new("v.yaml")).unwrap();
        assert_eq!(crashes.ga.validation_rank, ValidationRank::Crashes);
        let bad = crate::parse_yaml::<EvolutionConfig>("ga:\n  validation_rank: safest\n", std::path::Path::new("v.yaml")).unwrap_err().to_string();
        assert!(bad.contains("validation_rank") && bad.contains("fitness") && bad.contains("crashes"), "{bad}");
        for (every, density, field) in
            [(0, 0.15, "ga.validation_worlds.every"), (1, 0.0, "ga.validation_worlds.density"), (1, 0.45, "ga.validation_worlds.density")]
        {
            config.ga.validation_worlds = Some(ValidationWorlds { every, density, start_runway_gu: None });
            assert!(config.validate().unwrap_err().to_string().contains(field), "{every} {density}");
        }

        // The validation worlds keep the default runway whatever the training worlds keep, unless
        // told otherwise.
        let buildings = |c: &EvolutionConfig, k: u32| c.validation_scenario(k).world.map().buildings().to_vec();
        let worlds = |runway: Option<f64>, own: Option<f64>| {
            let mut c = config.clone();
            c.scenario.generated_start_runway_gu = own;
            c.ga.validation_worlds = Some(ValidationWorlds { every: 1, density: 0.15, start_runway_gu: runway });
            c.validate().unwrap();
            (0..8).map(|k| buildings(&c, k)).collect::<Vec<_>>()
        };
        assert_eq!(worlds(None, Some(0.0)), worlds(None, None), "the default runway, not the training worlds' 0");
        assert_eq!(worlds(Some(0.0), None), worlds(Some(0.0), Some(0.0)));
        assert_ne!(worlds(None, Some(0.0)), worlds(Some(0.0), Some(0.0)), "the runway lays the worlds out");
        config.ga.validation_worlds = Some(ValidationWorlds { every: 1, density: 0.15, start_runway_gu: Some(50.0) });
        assert_eq!(config.to_value()["ga"]["validation_worlds"], serde_json::json!({"every": 1, "density": 0.15, "start_runway_gu": 50.0}));
        config.ga.validation_worlds = Some(ValidationWorlds { every: 1, density: 0.15, start_runway_gu: Some(-1.0) });
        let e = config.validate().unwrap_err().to_string();
        assert!(e.contains("ga.validation_worlds.start_runway_gu"), "{e}");
    }
}
