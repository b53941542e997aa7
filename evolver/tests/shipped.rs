//! Every shipped file under params/ parses, and every shipped genome is re-derived by the evolver
//! from the seed and settings recorded in its provenance, byte for byte.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use mavteam_core::GenomeFile;
use mavteam_evolver::EvolutionConfig;

fn params() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().join("params")
}

fn files_under(dir: &Path, suffix: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(files_under(&p, suffix));
        } else if p.to_string_lossy().ends_with(suffix) {
            out.push(p);
        }
    }
    out.sort();
    out
}

/// The mav-evolve binary: the release build scripts/test.sh makes first when `MAVTEAM_BIN_DIR`
/// names it (the same code; it re-derives the urban genome's replication in half the time), else
/// this test build's.
fn evolver() -> PathBuf {
    match std::env::var_os("MAVTEAM_BIN_DIR") {
        Some(dir) => Path::new(&dir).join("mav-evolve"),
        None => PathBuf::from(env!("CARGO_BIN_EXE_mav-evolve")),
    }
}

#[test]
fn every_evolution_config_parses_and_validates() {
    let configs: Vec<PathBuf> =
        files_under(&params(), ".yaml").into_iter().filter(|p| p.file_name().unwrap().to_string_lossy().starts_with("evolution")).collect();
    assert!(configs.len() >= 2, "{configs:?}");
    for p in configs {
        EvolutionConfig::load(&p).unwrap_or_else(|e| panic!("{e}"));
    }
    let paper = EvolutionConfig::load(&params().join("evolution.yaml")).unwrap();
    assert_eq!(paper, EvolutionConfig::default(), "params/evolution.yaml spells out the defaults");
}

#[test]
fn every_shipped_genome_round_trips() {
    let genomes = files_under(&params(), ".genome.json");
    assert!(!genomes.is_empty());
    for p in genomes {
        let text = fs::read_to_string(&p).unwrap();
        let g = GenomeFile::from_json(&text, &p).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(g.to_json(), text, "{} is in canonical form", p.display());
    }
}

#[test]
fn every_shipped_genome_is_rederived_from_its_provenance() {
    for p in files_under(&params(), ".genome.json") {
        let shipped = GenomeFile::load(&p).unwrap();
        let prov = &shipped.provenance;
        let settings = prov.settings.clone().unwrap_or_else(|| panic!("{}: no recorded settings", p.display()));
        let config: EvolutionConfig = serde_json::from_value(settings).unwrap();
        let replication = prov.replication.expect("replication recorded");
        let dir = std::env::temp_dir().join(format!("mavteam-rederive-{}-{}", std::process::id(), p.file_stem().unwrap().to_string_lossy()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        let config_path = dir.join("config.json");
        fs::write(&config_path, serde_json::to_string(&config).unwrap()).unwrap();
        let status = Command::new(evolver())
            .args(["evolve", "--quiet", "--no-timing", "--replication", &replication.to_string(), "--config"])
            .arg(&config_path)
            .arg("--out")
            .arg(dir.join("run"))
            .status()
            .unwrap();
        assert!(status.success());
        let derived = fs::read_to_string(dir.join(format!("run/rep_{replication}/best.genome.json"))).unwrap();
        let mut expected = shipped.clone();
        expected.provenance.note = None;
        assert_eq!(derived, expected.to_json(), "{} re-derived from its provenance", p.display());
        let _ = fs::remove_dir_all(&dir);
    }
}

/// `mav-evolve evolve --config params/evolution-NAME.yaml` is the run a shipped NAME genome came
/// from (the urban world and the four tasks): its provenance records that file's config.
#[test]
fn shipped_task_genomes_come_from_their_evolution_config() {
    for name in ["urban", "urban-worlds", "static", "robust", "escaping", "cooperative"] {
        let genome = GenomeFile::load(&params().join(format!("genomes/{name}.genome.json"))).unwrap();
        let config = EvolutionConfig::load(&params().join(format!("evolution-{name}.yaml"))).unwrap();
        let recorded: EvolutionConfig = serde_json::from_value(genome.provenance.settings.clone().unwrap()).unwrap();
        assert_eq!(recorded, config, "{name}: provenance vs params/evolution-{name}.yaml");
    }
}
