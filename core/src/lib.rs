//! mavteam-core: the paper's 3D model as a pure library (no DDS, no I/O but file loading).
//!
//! - [`sensors`]: Tables I-IV, the 8 inputs.
//! - [`flight`]: body rotations, REP 103 <-> paper angle conventions.
//! - [`controller`]: the 29-gene network.
//! - [`scenario`]: settings, target placement, start poses.
//! - [`worldmap`]: worlds as data: buildings from world files or generated, and their grid.
//! - [`rules`]: the end-of-step rules, written once for every path.
//! - [`sonar`]: the nine range sensors (paper VI.A, Fig. 9), ray-cast.
//! - [`episode`]: world state and the scalar step (the evolver's reference path and the sim node).
//! - [`fitness`]: equation (1).
//! - [`genome`]: genome files.
//! - [`rng`]: seeded ChaCha8 and seed derivation.
//! - [`kernel`]: the model's arithmetic, written once over [`lanes::Real`] (one `f64` or N lanes).
//! - [`batch`]: many episodes at once, vectorised, the same bits as [`episode`].

pub mod architecture;
pub mod batch;
pub mod controller;
pub mod episode;
pub mod fitness;
pub mod flight;
pub mod genome;
pub mod kernel;
pub mod lanes;
pub mod rng;
pub mod rules;
pub mod scenario;
pub mod sensors;
pub mod sonar;
pub mod worldmap;

use std::path::Path;

pub use architecture::Architecture;
pub use controller::{Command, Network, ARCHITECTURE, GENE_COUNT, SONAR_GENE_COUNT};
pub use episode::{run_episode, Cause, EpisodeOutcome, World};
pub use fitness::{evaluate_team, FitnessSettings, NoDetonation, TeamEvaluation};
pub use genome::{GenomeError, GenomeFile, Provenance};
pub use scenario::{load_settings, ScenarioSettings};

/// Errors of settings and files, naming the file or field and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("setting {field}: {message}")]
    Setting { field: String, message: String },
    #[error("{path}: cannot read: {source}")]
    Io { path: std::path::PathBuf, source: std::io::Error },
    #[error("{path}: {field}: {message}")]
    Parse { path: std::path::PathBuf, field: String, message: String },
}

impl ModelError {
    pub fn setting(field: &str, message: String) -> Self {
        ModelError::Setting { field: field.into(), message }
    }
}

/// Read a YAML (or JSON, a subset) settings file into `T`, rejecting unknown fields; errors name the
/// file and the field path.
pub fn load_yaml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, ModelError> {
    parse_yaml(&read_text(path)?, path)
}

/// A text file's content; the error names the file.
pub fn read_text(path: &Path) -> Result<String, ModelError> {
    std::fs::read_to_string(path).map_err(|source| ModelError::Io { path: path.to_owned(), source })
}

/// Parse YAML text into `T`; `path` is only used in messages.
pub fn parse_yaml<T: serde::de::DeserializeOwned>(text: &str, path: &Path) -> Result<T, ModelError> {
    let de = serde_yaml::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        let field = if field == "." { "(document)".to_string() } else { field };
        ModelError::Parse { path: path.to_owned(), field, message: e.into_inner().to_string() }
    })
}
