//! Genome files (docs/genome-format.md): JSON with a format marker and version, the architecture
//! name, the genes in the order of [`crate::controller`], and provenance.
//!
//! Floats are written by serde_json's shortest round-trip formatting and read back exactly
//! (`float_roundtrip`), so a genome survives any number of load/save cycles bit for bit.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::architecture::Architecture;
use crate::controller::{Network, ARCHITECTURE, GENE_COUNT};

/// Value of the `format` field.
pub const FORMAT: &str = "mavteam-genome";
/// Current `format_version`.
pub const FORMAT_VERSION: u32 = 1;

/// Where a genome came from. Every field but `tool` may be null for hand-written genomes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// Program and version that wrote the file, e.g. `mav-evolve 0.1.0`.
    pub tool: String,
    /// Root seed of the evolution run.
    #[serde(default)]
    pub seed: Option<u64>,
    /// Replication index (0-based) the genome comes from.
    #[serde(default)]
    pub replication: Option<u32>,
    /// Generation (0-based) in which it was evaluated.
    #[serde(default)]
    pub generation: Option<u32>,
    /// Fitness (equation 1) at that generation.
    #[serde(default)]
    pub fitness: Option<f64>,
    /// Share of its evolution tests that succeeded at that generation, 0..=1.
    #[serde(default)]
    pub success_rate: Option<f64>,
    /// `sha256:` of the canonical JSON of `settings`.
    #[serde(default)]
    pub settings_hash: Option<String>,
    /// The complete settings of the run (the evolution config), enough to re-derive the genome.
    #[serde(default)]
    pub settings: Option<serde_json::Value>,
    /// Free text.
    #[serde(default)]
    pub note: Option<String>,
}

/// A genome file's content.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenomeFile {
    pub format: String,
    pub format_version: u32,
    pub architecture: String,
    pub genes: Vec<f64>,
    pub provenance: Provenance,
}

/// A genome file that could not be used; the message names the file and the field.
#[derive(Debug, thiserror::Error)]
pub enum GenomeError {
    // The I/O error is part of the message, not a `source`: error chains would print it twice.
    #[error("{path}: cannot read: {error}")]
    Io { path: PathBuf, error: std::io::Error },
    #[error("{path}: {field}: {message}")]
    Invalid { path: PathBuf, field: String, message: String },
}

impl GenomeFile {
    /// A file of the paper's architecture.
    pub fn new(genes: [f64; GENE_COUNT], provenance: Provenance) -> Self {
        GenomeFile { format: FORMAT.into(), format_version: FORMAT_VERSION, architecture: ARCHITECTURE.into(), genes: genes.to_vec(), provenance }
    }

    /// A file of any network.
    pub fn of_network(network: &Network, provenance: Provenance) -> Self {
        GenomeFile {
            format: FORMAT.into(),
            format_version: FORMAT_VERSION,
            architecture: network.architecture().name().into(),
            genes: network.genes().to_vec(),
            provenance,
        }
    }

    /// [`GenomeFile::from_json`] of a file's bytes, which must be UTF-8.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, GenomeError> {
        let text = std::str::from_utf8(bytes).map_err(|_| GenomeError::Invalid {
            path: path.to_owned(),
            field: "(document)".into(),
            message: "not UTF-8 text".into(),
        })?;
        Self::from_json(text, path)
    }

    /// Parse and validate; `path` is only used in error messages, which name the field, the kind
    /// of error and its line and column, never the input ([`crate::content_free`]).
    pub fn from_json(text: &str, path: &Path) -> Result<Self, GenomeError> {
        let invalid = |field: &str, message: String| GenomeError::Invalid {
            path: path.to_owned(),
            field: field.to_owned(),
            message: crate::clip(&crate::content_free(&message), 500).into_owned(),
        };
        let mut de = serde_json::Deserializer::from_str(text);
        let file: GenomeFile = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let message = e.inner().to_string();
            invalid(&crate::error_field(e.path(), &message), message)
        })?;
        de.end().map_err(|e| invalid("(document)", e.to_string()))?;
        if file.format != FORMAT {
            return Err(invalid("format", format!("expected {FORMAT}")));
        }
        if file.format_version != FORMAT_VERSION {
            return Err(invalid("format_version", format!("expected {FORMAT_VERSION}, found {}", file.format_version)));
        }
        let Some(architecture) = Architecture::from_name(&file.architecture) else {
            let known: Vec<&str> = Architecture::ALL.iter().map(|a| a.name()).collect();
            return Err(invalid("architecture", format!("an unknown architecture, expected one of {}", known.join(", "))));
        };
        if file.genes.len() != architecture.genes() {
            return Err(invalid("genes", format!("expected {} values for {architecture}, found {}", architecture.genes(), file.genes.len())));
        }
        if let Some(i) = file.genes.iter().position(|g| !g.is_finite()) {
            return Err(invalid(&format!("genes[{i}]"), format!("expected a finite number, found {}", file.genes[i])));
        }
        if let Some(settings) = &file.provenance.settings {
            // The run's evolution config, as `mav-evolve evolve --config` would read it: unknown
            // fields refused at any depth, every value in range.
            let config: crate::EvolutionConfig = serde_path_to_error::deserialize(settings.clone()).map_err(|e| {
                let message = e.inner().to_string();
                let field = crate::error_field(e.path(), &message);
                invalid(&if field == "(document)" { "provenance.settings".into() } else { format!("provenance.settings.{field}") }, message)
            })?;
            config.validate().map_err(|e| invalid("provenance.settings", e.to_string()))?;
        }
        Ok(file)
    }

    pub fn load(path: &Path) -> Result<Self, GenomeError> {
        let bytes = crate::read_input(path).map_err(|error| GenomeError::Io { path: path.to_owned(), error })?;
        Self::from_bytes(&bytes, path)
    }

    /// Pretty JSON with a trailing newline.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("genome serialises");
        s.push('\n');
        s
    }

    /// Write the file, after checking it as the loader will: a file this tool writes always loads.
    pub fn save(&self, path: &Path) -> Result<(), GenomeError> {
        let json = self.to_json();
        Self::from_json(&json, path)?;
        std::fs::write(path, json).map_err(|error| GenomeError::Io { path: path.to_owned(), error })
    }

    pub fn architecture(&self) -> Architecture {
        Architecture::from_name(&self.architecture).expect("checked when the file was read")
    }

    /// The network (architecture and gene count were checked when the file was read).
    pub fn network(&self) -> Network {
        Network::with_architecture(self.architecture(), self.genes.clone()).expect("checked when the file was read")
    }
}

/// `sha256:<hex>` of a JSON value's compact serialisation (serde_json keeps struct field order, so a
/// value produced from the same settings type always hashes the same).
pub fn settings_hash(value: &serde_json::Value) -> String {
    use sha2::{Digest, Sha256};
    let bytes = serde_json::to_vec(value).expect("json value serialises");
    let digest = Sha256::digest(&bytes);
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    format!("sha256:{hex}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn valid() -> GenomeFile {
        let mut genes = [0.0; GENE_COUNT];
        for (i, g) in genes.iter_mut().enumerate() {
            *g = (i as f64 - 14.0) / 3.0;
        }
        GenomeFile::new(genes, Provenance { tool: "test".into(), seed: Some(3), ..Default::default() })
    }

    fn reject(text: &str) -> String {
        GenomeFile::from_json(text, Path::new("bad.genome.json")).unwrap_err().to_string()
    }

    #[test]
    fn round_trip_is_exact() {
        let g = valid();
        let back = GenomeFile::from_json(&g.to_json(), Path::new("x")).unwrap();
        assert_eq!(back, g);
        assert_eq!(back.to_json(), g.to_json());
    }

    #[test]
    fn rejections_name_file_and_field() {
        let good = valid().to_json();
        let cases: Vec<(String, &str)> = vec![
            (good.replacen("-4.666666666666667,", "", 1), "genes: expected 29 values"),
            (good.replacen("-4.666666666666667", "1e999", 1), "genes"),
            (good.replacen("paper3d-8in-4out", "mlp-2-hidden", 1), "architecture: an unknown architecture, expected one of paper3d-8in-4out"),
            (good.replacen("paper3d-8in-4out", "perceptron-sonar-9", 1), "genes: expected 56 values for perceptron-sonar-9, found 29"),
            (good.replacen("\"format_version\": 1", "\"format_version\": 2", 1), "format_version: expected 1"),
            (good.replacen("\"genes\"", "\"colour\": 1, \"genes\"", 1), "a field that is not in the schema at line"),
            (good.replacen("\"tool\"", "\"toool\"", 1), "provenance"),
            (good.replacen("-4.666666666666667", "\"x\"", 1), "genes[0]"),
            (good.replacen("-4.666666666666667", "NaN", 1), "bad.genome.json"),
            (good[..good.len() / 2].to_string(), "bad.genome.json"),
            (format!("{good} {{}}"), "trailing"),
        ];
        for (text, expected) in cases {
            let msg = reject(&text);
            assert!(msg.starts_with("bad.genome.json: "), "{msg}");
            assert!(msg.contains(expected), "expected {expected:?} in {msg:?}");
        }
    }

    /// A JSON-shaped file that is not a genome (a secret, say) is refused with the kind of error,
    /// the field and the position: none of its keys, strings or values (the hostile-network issue:
    /// any peer may name any file in a genome swap).
    #[test]
    fn refusals_quote_nothing_of_the_file() {
        let secrets = [
            r#"{"api_token_d3adb33f": "s3cr3t-v4lu3"}"#,
            r#"{"format": "s3cr3t-v4lu3", "format_version": 1, "architecture": "x", "genes": [], "provenance": {}}"#,
            r#"{"format": "mavteam-genome", "format_version": 1, "architecture": "s3cr3t-v4lu3", "genes": [], "provenance": {}}"#,
            r#"["s3cr3t-v4lu3", "api_token_d3adb33f"]"#,
            r#"{"format": "mavteam-genome", "format_version": 1, "architecture": "paper3d-8in-4out", "genes": ["s3cr3t-v4lu3"], "provenance": {}}"#,
            r#"{"format": "mavteam-genome", "format_version": 1, "architecture": "paper3d-8in-4out", "genes": [], "provenance": {"tool": "x", "api_token_d3adb33f": 1}}"#,
        ];
        for text in secrets {
            let msg = reject(text);
            for leak in ["s3cr3t", "api_token", "d3adb33f"] {
                assert!(!msg.contains(leak), "{msg:?} quotes the file");
            }
            assert!(msg.starts_with("bad.genome.json: "), "{msg}");
        }
    }

    /// `provenance.settings` is read as the evolution config it is: a shipped genome's loads, a
    /// misspelt field at any depth or an invalid value is refused with its path.
    #[test]
    fn provenance_settings_are_an_evolution_config() {
        let with = |settings: serde_json::Value| {
            let mut g = valid();
            g.provenance.settings = Some(settings);
            g.to_json()
        };
        let config = crate::EvolutionConfig::default().to_value();
        assert!(GenomeFile::from_json(&with(config.clone()), Path::new("x")).is_ok());
        let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../params/genomes/urban.genome.json");
        assert!(GenomeFile::load(&shipped).unwrap().provenance.settings.is_some());
        let mut typo = config.clone();
        typo["ga"]["populaton"] = serde_json::json!(100);
        let msg = reject(&with(typo));
        assert!(msg.contains("provenance.settings.ga: a field that is not in the schema, expected one of `seed`"), "{msg}");
        let mut deep = config.clone();
        deep["scenario"]["target"] = serde_json::json!({ "behaviour": "static", "colour": 1 });
        let msg = reject(&with(deep));
        assert!(msg.contains("provenance.settings.scenario.target: a field that is not in the schema"), "{msg}");
        let mut bad = config.clone();
        bad["ga"]["population"] = serde_json::json!(100_000_000);
        let msg = reject(&with(bad));
        assert!(msg.contains("provenance.settings") && msg.contains("ga.population"), "{msg}");
        let mut not_a_config = config;
        not_a_config["ga"] = serde_json::json!("fast");
        assert!(reject(&with(not_a_config)).contains("provenance.settings.ga"));
    }

    #[test]
    fn non_finite_genes_rejected_even_if_parsed() {
        let mut g = valid();
        g.genes[5] = f64::INFINITY;
        // serde_json writes inf as null, which is not a number.
        assert!(reject(&g.to_json()).contains("genes[5]"));
        // ... and never written.
        let path = std::env::temp_dir().join(format!("mavteam-inf-{}.genome.json", std::process::id()));
        assert!(g.save(&path).unwrap_err().to_string().contains("genes[5]"));
        assert!(!path.exists());
    }
}
