//! Controller architectures named in genome files, and their gene layout. One layout serves all of
//! them: for I inputs (the paper's 8 first, then any extra ones), three blocks of I weights (yaw,
//! pitch, roll), the detonation weight (from the distance input, input 7, as in the paper), then the
//! four biases (yaw, pitch, roll, detonation). For I = 8 that is the paper's 29-gene layout (section
//! III.A, Fig. 3).
//!
//! | architecture         | inputs                                   | genes |
//! |----------------------|------------------------------------------|-------|
//! | `paper3d-8in-4out`   | the paper's 8 (Tables I-IV)              | 29    |
//! | `perceptron-sonar-9` | the paper's 8, then the nine sonar levels | 56    |
//! | `jordan-sonar-9`     | those 17, then 3 context units: the previous step's yaw, pitch, roll outputs | 65 |
//!
//! The context units (paper section VI.B: "a Jordan network ... context units ... reintroducing at
//! time t+1 the values produced by the output units at time t") start each test at 0. The detonation
//! output is not fed back: a MAV that detonated has ended, so it would always be 0.

use serde::{Deserialize, Serialize};

/// The paper's input count (Tables I-IV).
pub const PAPER_INPUTS: usize = 8;
/// Index of the distance input (Table I), the only input of the detonation unit.
pub const DISTANCE_INPUT: usize = 7;
/// Context units of a Jordan network: the previous yaw, pitch and roll outputs.
pub const CONTEXT_INPUTS: usize = 3;

/// A controller architecture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
pub enum Architecture {
    /// The paper's network: 8 inputs, yaw/pitch/roll tanh units and a threshold detonation unit.
    #[default]
    #[serde(rename = "paper3d-8in-4out")]
    Paper,
    /// Beyond the paper (section VI.A): the same units with the nine sonar levels as inputs 8..=16.
    #[serde(rename = "perceptron-sonar-9")]
    Sonar9,
    /// Beyond the paper (section VI.B): `perceptron-sonar-9` with three context units, inputs 17..=19.
    #[serde(rename = "jordan-sonar-9")]
    JordanSonar9,
}

impl Architecture {
    pub const ALL: [Architecture; 3] = [Architecture::Paper, Architecture::Sonar9, Architecture::JordanSonar9];

    /// The name genome files carry.
    pub fn name(self) -> &'static str {
        match self {
            Architecture::Paper => "paper3d-8in-4out",
            Architecture::Sonar9 => "perceptron-sonar-9",
            Architecture::JordanSonar9 => "jordan-sonar-9",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Architecture::ALL.into_iter().find(|a| a.name() == name)
    }

    pub fn inputs(self) -> usize {
        match self {
            Architecture::Paper => PAPER_INPUTS,
            Architecture::Sonar9 => PAPER_INPUTS + crate::sonar::SONAR_COUNT,
            Architecture::JordanSonar9 => PAPER_INPUTS + crate::sonar::SONAR_COUNT + CONTEXT_INPUTS,
        }
    }

    pub fn genes(self) -> usize {
        GeneLayout::of(self.inputs()).count
    }

    /// Does the network read the sonars?
    pub fn uses_sonar(self) -> bool {
        matches!(self, Architecture::Sonar9 | Architecture::JordanSonar9)
    }

    /// Does the network read its previous outputs (context units)?
    pub fn uses_context(self) -> bool {
        self == Architecture::JordanSonar9
    }

    /// Are `self`'s inputs the first inputs of `to` (so a `self` genome seeds `to` with zero weights
    /// for the rest)?
    pub fn is_prefix_of(self, to: Architecture) -> bool {
        matches!(
            (self, to),
            (Architecture::Paper, _)
                | (Architecture::Sonar9, Architecture::Sonar9 | Architecture::JordanSonar9)
                | (Architecture::JordanSonar9, Architecture::JordanSonar9)
        )
    }

    pub fn is_paper(&self) -> bool {
        *self == Architecture::Paper
    }
}

impl std::fmt::Display for Architecture {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// First gene of each block for `inputs` inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GeneLayout {
    pub yaw: usize,
    pub pitch: usize,
    pub roll: usize,
    pub detonation: usize,
    /// Biases of yaw, pitch, roll, detonation, in that order.
    pub biases: usize,
    pub count: usize,
}

impl GeneLayout {
    pub const fn of(inputs: usize) -> GeneLayout {
        GeneLayout { yaw: 0, pitch: inputs, roll: 2 * inputs, detonation: 3 * inputs, biases: 3 * inputs + 1, count: 3 * inputs + 5 }
    }
}
