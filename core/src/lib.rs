//! mavteam-core: the paper's 3D model as a pure library (no DDS, no I/O but file loading).
//!
//! - [`sensors`]: Tables I-IV, the 8 inputs.
//! - [`flight`]: body rotations, REP 103 <-> paper angle conventions.
//! - [`controller`]: the 29-gene network.
//! - [`scenario`]: settings, target placement, start poses.
//! - [`worldmap`]: worlds as data: buildings from world files or generated, and their grid.
//! - [`rules`]: the end-of-step rules, written once for every path.
//! - [`signal`]: what teammates say to each other and hear (paper VI.C).
//! - [`sonar`]: the nine range sensors (paper VI.A, Fig. 9), ray-cast.
//! - [`target`]: the 2D study's target behaviours and the satellite fix.
//! - [`episode`]: world state and the scalar step (the evolver's reference path and the sim node).
//! - [`fitness`]: equation (1).
//! - [`evolution`]: the evolution config file (scenario, fitness, GA), for every reader.
//! - [`genome`]: genome files.
//! - [`rng`]: seeded ChaCha8 and seed derivation.
//! - [`kernel`]: the model's arithmetic, written once over [`lanes::Real`] (one `f64` or N lanes).
//! - [`batch`]: many episodes at once, vectorised, the same bits as [`episode`].

pub mod architecture;
pub mod batch;
pub mod controller;
pub mod episode;
pub mod evolution;
pub mod fitness;
pub mod flight;
pub mod genome;
pub mod kernel;
pub mod lanes;
pub mod rng;
pub mod rules;
pub mod scenario;
pub mod sensors;
pub mod signal;
pub mod sonar;
pub mod target;
pub mod worldmap;

use std::path::Path;

pub use architecture::Architecture;
pub use controller::{Command, Network, ARCHITECTURE, GENE_COUNT, SONAR_GENE_COUNT};
pub use episode::{run_episode, Cause, EpisodeOutcome, World};
pub use evolution::{Curriculum, EvolutionConfig, GaSettings};
pub use fitness::{evaluate_team, FitnessSettings, NoDetonation, TeamEvaluation};
pub use genome::{GenomeError, GenomeFile, Provenance};
pub use scenario::{load_config, load_settings, ScenarioSettings};

/// Errors of settings and files, naming the file or field and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("setting {field}: {message}")]
    Setting { field: String, message: String },
    // The I/O error is part of the message, not a `source`: error chains would print it twice.
    #[error("{path}: cannot read: {error}")]
    Io { path: std::path::PathBuf, error: std::io::Error },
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

/// The largest input file any binary reads (settings, worlds, genomes, parameter files), bytes.
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// An input file's bytes: only a regular file (a FIFO would block the reader, `/dev/zero` never
/// ends), at most [`MAX_INPUT_BYTES`].
pub fn read_input(path: &Path) -> std::io::Result<Vec<u8>> {
    use std::io::{Error, ErrorKind, Read};
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        let kind = if meta.is_dir() { "a directory" } else { "not a regular file (a FIFO, socket or device?)" };
        return Err(Error::new(ErrorKind::InvalidInput, kind));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)?.take(MAX_INPUT_BYTES + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(Error::new(ErrorKind::InvalidData, format!("larger than {} MiB", MAX_INPUT_BYTES >> 20)));
    }
    Ok(bytes)
}

/// An input file's text ([`read_input`], UTF-8); the error names the file.
pub fn read_text(path: &Path) -> Result<String, ModelError> {
    let io = |error| ModelError::Io { path: path.to_owned(), error };
    let bytes = read_input(path).map_err(io)?;
    String::from_utf8(bytes).map_err(|_| io(std::io::Error::new(std::io::ErrorKind::InvalidData, "not UTF-8 text")))
}

/// At most `max` bytes of `text` (cut at a character boundary), saying how much was left out:
/// error messages quote their input, and an input can be megabytes.
pub fn clip(text: &str, max: usize) -> std::borrow::Cow<'_, str> {
    if text.len() <= max {
        return text.into();
    }
    let cut = (0..=max).rev().find(|&i| text.is_char_boundary(i)).unwrap_or(0);
    format!("{}... ({} more bytes)", &text[..cut], text.len() - cut).into()
}

/// What a parse error of serde (JSON or YAML) says of an input, in words that carry none of the
/// input: the kind of error, what the schema expected, and where (line and column, when the
/// parser gave them). A refusal goes to whoever sent the file's name (a peer on the domain that
/// asked for a genome swap, say), so it must not quote the file: serde's own messages quote
/// unknown keys, string values and variant names.
pub fn content_free(message: &str) -> String {
    // serde_json and serde_yaml end with the position.
    let (body, at) = match message.rfind(" at line ") {
        Some(i) => (&message[..i], &message[i..]),
        None => (message, ""),
    };
    // The position goes before the list of expected names, which a clip may cut.
    let expected = |body: &str| body.split_once(", expected ").map(|(_, e)| format!(", expected {e}")).unwrap_or_default();
    let kinds = [
        ("unknown field", "a field that is not in the schema"),
        ("unknown variant", "an unknown name"),
        ("invalid type", "a value of the wrong type"),
        ("invalid value", "an invalid value"),
        ("invalid length", "a wrong number of elements"),
    ];
    // A nested error (an inline world's) comes as "path: message": the path is the schema's.
    let described = match kinds.iter().find_map(|(prefix, kind)| body.find(prefix).map(|i| (i, kind))) {
        Some((i, kind)) => format!("{}{kind}{at}{}", &body[..i], expected(&body[i..])),
        // serde's other messages ("missing field `x`", "duplicate field `x`", syntax errors) name
        // the schema's fields or nothing; anything double-quoted is input, and goes.
        None => format!("{}{at}", strip_quoted(body)),
    };
    described
}

/// The field of a serde error, as a path from the document (`(document)` at its root): for an
/// unknown field, its parent's, since the last segment is the unknown key, the input's words.
pub fn error_field(path: &serde_path_to_error::Path, message: &str) -> String {
    let segments: Vec<String> = path.iter().map(|s| s.to_string()).collect();
    let keep = if message.contains("unknown field") { segments.len().saturating_sub(1) } else { segments.len() };
    let mut field = String::new();
    for s in &segments[..keep] {
        if !field.is_empty() && !s.starts_with('[') {
            field.push('.');
        }
        field.push_str(s);
    }
    if field.is_empty() {
        "(document)".into()
    } else {
        field
    }
}

/// `text` with every double-quoted run replaced by `"..."`.
fn strip_quoted(text: &str) -> String {
    let mut out = String::new();
    let mut parts = text.split('"');
    if let Some(first) = parts.next() {
        out.push_str(first);
    }
    for (k, part) in parts.enumerate() {
        out.push_str(if k % 2 == 0 { "\"...\"" } else { part });
    }
    out
}

/// The most episodes one command or run flies (`mav-evolve episode`, `evaluate`, `ablate`, a sim's
/// `episodes`): each keeps a summary in memory (about 100 bytes), and a million takes minutes.
pub const MAX_EPISODES: u64 = 1_000_000;

/// `count` episodes from seed `first` (seeds `first`, `first + 1`, ...): at least one, at most
/// [`MAX_EPISODES`], and no seed past `u64::MAX` (they would wrap to 0 and repeat episodes).
/// `what` names the option or parameter in the error.
pub fn check_episodes(first: u64, count: u64, what: &str) -> Result<(), ModelError> {
    if !(1..=MAX_EPISODES).contains(&count) {
        return Err(ModelError::setting(what, format!("expected 1 to {MAX_EPISODES} episodes, got {count}")));
    }
    if first.checked_add(count - 1).is_none() {
        return Err(ModelError::setting(what, format!("seeds from {first} for {count} episodes pass {} (they would wrap to 0)", u64::MAX)));
    }
    Ok(())
}

/// Deepest `[`/`{` nesting a YAML input may have: the parser's time grows with the square of it
/// (100 000 levels took 30 s), and no file of ours nests beyond a few.
pub const MAX_YAML_FLOW_DEPTH: usize = 64;

/// Refuse YAML nested deeper than [`MAX_YAML_FLOW_DEPTH`], before any parser sees it. Counted
/// naively (brackets in strings too): over-counting only refuses absurd files sooner.
pub fn check_yaml_depth(text: &str) -> Result<(), String> {
    let mut depth = 0usize;
    for (line, l) in text.lines().enumerate() {
        for c in l.chars() {
            match c {
                '[' | '{' => depth += 1,
                ']' | '}' => depth = depth.saturating_sub(1),
                _ => {}
            }
            if depth > MAX_YAML_FLOW_DEPTH {
                return Err(format!("[ and {{ nested deeper than {MAX_YAML_FLOW_DEPTH} levels at line {}", line + 1));
            }
        }
    }
    Ok(())
}

/// Parse YAML text into `T`; `path` is only used in messages.
pub fn parse_yaml<T: serde::de::DeserializeOwned>(text: &str, path: &Path) -> Result<T, ModelError> {
    check_yaml_depth(text).map_err(|message| ModelError::Parse { path: path.to_owned(), field: "(document)".into(), message })?;
    let de = serde_yaml::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        // serde_yaml's messages may start with the path too.
        let message = e.inner().to_string();
        let field = error_field(e.path(), &message);
        let message = [e.path().to_string(), field.clone()].iter().find_map(|p| message.strip_prefix(&format!("{p}: "))).map(str::to_string).unwrap_or(message);
        ModelError::Parse { path: path.to_owned(), field, message: clip(&content_free(&message), 500).into_owned() }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Inputs that would block, never end or exhaust memory are refused with what they are; every
    /// message says its cause once.
    #[test]
    fn episode_counts_and_seeds_are_bounded() {
        assert!(check_episodes(0, 1, "--episodes").is_ok());
        assert!(check_episodes(u64::MAX - 1, 2, "--episodes").is_ok(), "the last seed is u64::MAX");
        let e = check_episodes(u64::MAX, 2, "--episodes").unwrap_err().to_string();
        assert!(e.contains("--episodes") && e.contains("wrap"), "{e}");
        assert!(check_episodes(0, 0, "--episodes").is_err());
        assert!(check_episodes(0, MAX_EPISODES + 1, "--episodes").unwrap_err().to_string().contains("expected 1 to 1000000"));
        assert!(check_episodes(0, u64::MAX, "--episodes").is_err());
    }

    /// serde's messages quote the input; what we say of them does not.
    #[test]
    fn parse_errors_say_what_was_wrong_but_quote_nothing() {
        let cases = [
            (
                "unknown field `api_token_123`, expected one of `format`, `genes` at line 3 column 17",
                "a field that is not in the schema at line 3 column 17, expected one of `format`, `genes`",
            ),
            ("invalid type: string \"secret value\", expected f64 at line 1 column 9", "a value of the wrong type at line 1 column 9, expected f64"),
            ("unknown variant `hunter2`, expected `paper-table` or `gray16`", "an unknown name, expected `paper-table` or `gray16`"),
            ("invalid value: integer `-7`, expected u32", "an invalid value, expected u32"),
            ("invalid length 3, expected 29 values", "a wrong number of elements, expected 29 values"),
            ("missing field `genes` at line 1 column 2", "missing field `genes` at line 1 column 2"),
            ("expected `,` or `}` at line 4 column 1", "expected `,` or `}` at line 4 column 1"),
            ("something \"quoted\" here", "something \"...\" here"),
            ("buildings[0]: unknown field `x`, expected `centre`", "buildings[0]: a field that is not in the schema, expected `centre`"),
        ];
        for (serde, ours) in cases {
            assert_eq!(content_free(serde), ours);
        }
    }

    #[test]
    fn only_regular_files_of_bounded_size_are_read() {
        let dir = std::env::temp_dir().join(format!("mavteam-read-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let e = read_text(&dir).unwrap_err().to_string();
        assert!(e.ends_with("cannot read: a directory"), "{e}");
        let e = read_text(Path::new("/dev/zero")).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        let fifo = dir.join("fifo");
        let status = std::process::Command::new("mkfifo").arg(&fifo).status().unwrap();
        assert!(status.success());
        assert!(read_text(&fifo).unwrap_err().to_string().contains("not a regular file"), "a FIFO is not opened (that would block)");
        let big = dir.join("big.yaml");
        std::fs::File::create(&big).unwrap().set_len(MAX_INPUT_BYTES + 1).unwrap();
        assert!(read_text(&big).unwrap_err().to_string().contains("larger than 16 MiB"));
        let missing = read_text(&dir.join("none")).unwrap_err().to_string();
        assert_eq!(missing.matches("No such file").count(), 1, "{missing}");
        std::fs::write(dir.join("ok.yaml"), "a: 1\n").unwrap();
        assert_eq!(read_text(&dir.join("ok.yaml")).unwrap(), "a: 1\n");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn clip_cuts_at_a_character_boundary_and_says_how_much() {
        assert_eq!(clip("short", 10), "short");
        assert_eq!(clip("ééé", 3), "é... (4 more bytes)");
        assert_eq!(clip(&"x".repeat(70_000), 5), "xxxxx... (69995 more bytes)");
    }

    #[test]
    fn deep_nesting_is_refused_at_once() {
        let deep = format!("a: {}{}\n", "[".repeat(100_000), "]".repeat(100_000));
        let e = parse_yaml::<serde_yaml::Value>(&deep, Path::new("d.yaml")).unwrap_err().to_string();
        assert!(e.contains("nested deeper than 64 levels at line 1"), "{e}");
        assert!(parse_yaml::<serde_yaml::Value>("a: [[1, 2], {b: [3]}]\n", Path::new("ok.yaml")).is_ok());
    }

    #[test]
    fn a_parse_error_names_its_field_once() {
        #[derive(Debug, serde::Deserialize)]
        #[allow(dead_code)]
        struct S {
            scenario: Inner,
        }
        #[derive(Debug, serde::Deserialize)]
        #[allow(dead_code)]
        struct Inner {
            gray_code: crate::sensors::GrayCode,
        }
        let e = parse_yaml::<S>("scenario:\n  gray_code: bogus\n", Path::new("s.yaml")).unwrap_err().to_string();
        assert_eq!(e.matches("scenario.gray_code").count(), 1, "{e}");
        assert!(e.starts_with("s.yaml: scenario.gray_code: an unknown name at line 2 column 14, expected `paper_table` or `gray16`"), "{e}");
        assert!(!e.contains("bogus"), "{e}");
    }
}
