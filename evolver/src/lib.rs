//! mavteam-evolver: the offline GA over mavteam-core, plus the command-line tools around it.

pub mod ablate;
pub mod bench;
/// The evolution config, shared with the nodes and the genome loader (it lives in core).
pub use mavteam_core::evolution as config;
pub mod evaluate;
pub mod ga;
pub mod picture;
pub mod plot;
pub mod run;
pub mod sweep;
pub mod table;

pub use config::{Curriculum, EvolutionConfig, GaSettings};
