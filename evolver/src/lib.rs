//! mavteam-evolver: the offline GA over mavteam-core, plus the command-line tools around it.

pub mod ablate;
pub mod bench;
pub mod config;
pub mod evaluate;
pub mod ga;
pub mod plot;
pub mod run;

pub use config::{Curriculum, EvolutionConfig, GaSettings};
