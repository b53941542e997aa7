//! Controller architectures named in genome files, and their gene layout. One layout serves all of
//! them: for I inputs (the paper's 8 first, then any extra ones), three blocks of I weights (yaw,
//! pitch, roll), the detonation weight (from the distance input, input 7, as in the paper), then the
//! four biases (yaw, pitch, roll, detonation). For I = 8 that is the paper's 29-gene layout (section
//! III.A, Fig. 3). An architecture with a self-organised signal output (a fourth tanh unit) has its
//! I weights and its bias after those. An architecture with hidden units has, per unit, its I
//! weights, its bias and its weights to yaw, pitch and roll last.
//!
//! | architecture         | inputs                                   | genes |
//! |----------------------|------------------------------------------|-------|
//! | `paper3d-8in-4out`   | the paper's 8 (Tables I-IV)              | 29    |
//! | `perceptron-sonar-9` | the paper's 8, then the nine sonar levels | 56    |
//! | `hidden4-sonar-9`    | those 17; 4 hidden tanh units (17 weights, a bias and 3 output weights each, after the 56) | 140 |
//! | `jordan-sonar-9`     | those 17, then 3 context units: the previous step's yaw, pitch, roll outputs | 65 |
//! | `explicit-sonar-9`   | those 17, then the nearest heard teammate's bearing, distance level, attacking ([`crate::signal`]) | 65 |
//! | `selforg-sonar-9`    | those 17, then the mean heard signal; one signal output | 78 |
//! | `jordan-selforg-sonar-9` | `jordan-sonar-9`'s 20, then the mean heard signal; one signal output | 90 |
//!
//! The context units (paper section VI.B: "a Jordan network ... context units ... reintroducing at
//! time t+1 the values produced by the output units at time t") start each test at 0. The detonation
//! output is not fed back: a MAV that detonated has ended, so it would always be 0.

use serde::{Deserialize, Serialize};

use crate::signal::{EXPLICIT_SIGNAL_INPUTS, SELF_ORGANISED_OUTPUTS, SELF_ORGANISED_SIGNAL_INPUTS};
use crate::sonar::SONAR_COUNT;

/// The paper's input count (Tables I-IV).
pub const PAPER_INPUTS: usize = 8;
/// Index of the distance input (Table I), the only input of the detonation unit.
pub const DISTANCE_INPUT: usize = 7;
/// Hidden units of `hidden4-sonar-9`.
pub const HIDDEN_UNITS: usize = 4;
/// Context units of a Jordan network: the previous yaw, pitch and roll outputs.
pub const CONTEXT_INPUTS: usize = 3;
/// More inputs than any architecture has (every kind once).
pub const MAX_INPUTS: usize = PAPER_INPUTS + SONAR_COUNT + CONTEXT_INPUTS + EXPLICIT_SIGNAL_INPUTS + SELF_ORGANISED_SIGNAL_INPUTS;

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
    /// Beyond the paper: `perceptron-sonar-9` with a hidden layer of [`HIDDEN_UNITS`] tanh units
    /// between the 17 inputs and the yaw, pitch and roll units (which also keep their direct
    /// weights from the inputs).
    #[serde(rename = "hidden4-sonar-9")]
    Hidden4Sonar9,
    /// Beyond the paper (section VI.B): `perceptron-sonar-9` with three context units, inputs 17..=19.
    #[serde(rename = "jordan-sonar-9")]
    JordanSonar9,
    /// Beyond the paper (section VI.C, explicit protocol): `perceptron-sonar-9` with what the nearest
    /// heard teammate announced ([`crate::signal`]) as inputs 17..=19.
    #[serde(rename = "explicit-sonar-9")]
    ExplicitSonar9,
    /// Beyond the paper (section VI.C, self-organised signals): `perceptron-sonar-9` with one signal
    /// output, whose heard mean is input 17.
    #[serde(rename = "selforg-sonar-9")]
    SelfOrgSonar9,
    /// `jordan-sonar-9` with the self-organised signal: context units 17..=19, heard signal 20.
    #[serde(rename = "jordan-selforg-sonar-9")]
    JordanSelfOrgSonar9,
}

/// What an architecture's inputs are, in order after the paper's 8.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Block {
    Sonar,
    Context,
    Explicit,
    Heard,
}

impl Block {
    const fn len(self) -> usize {
        match self {
            Block::Sonar => SONAR_COUNT,
            Block::Context => CONTEXT_INPUTS,
            Block::Explicit => EXPLICIT_SIGNAL_INPUTS,
            Block::Heard => SELF_ORGANISED_SIGNAL_INPUTS,
        }
    }
}

/// Where each kind of input starts in an architecture's input vector (`None`: not read).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InputLayout {
    pub sonar: Option<usize>,
    pub context: Option<usize>,
    pub explicit: Option<usize>,
    pub heard: Option<usize>,
    pub count: usize,
}

impl Architecture {
    pub const ALL: [Architecture; 7] = [
        Architecture::Paper,
        Architecture::Sonar9,
        Architecture::Hidden4Sonar9,
        Architecture::JordanSonar9,
        Architecture::ExplicitSonar9,
        Architecture::SelfOrgSonar9,
        Architecture::JordanSelfOrgSonar9,
    ];

    /// The name genome files carry.
    pub fn name(self) -> &'static str {
        match self {
            Architecture::Paper => "paper3d-8in-4out",
            Architecture::Sonar9 => "perceptron-sonar-9",
            Architecture::Hidden4Sonar9 => "hidden4-sonar-9",
            Architecture::JordanSonar9 => "jordan-sonar-9",
            Architecture::ExplicitSonar9 => "explicit-sonar-9",
            Architecture::SelfOrgSonar9 => "selforg-sonar-9",
            Architecture::JordanSelfOrgSonar9 => "jordan-selforg-sonar-9",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Architecture::ALL.into_iter().find(|a| a.name() == name)
    }

    fn blocks(self) -> &'static [Block] {
        match self {
            Architecture::Paper => &[],
            Architecture::Sonar9 | Architecture::Hidden4Sonar9 => &[Block::Sonar],
            Architecture::JordanSonar9 => &[Block::Sonar, Block::Context],
            Architecture::ExplicitSonar9 => &[Block::Sonar, Block::Explicit],
            Architecture::SelfOrgSonar9 => &[Block::Sonar, Block::Heard],
            Architecture::JordanSelfOrgSonar9 => &[Block::Sonar, Block::Context, Block::Heard],
        }
    }

    /// Where its inputs are.
    pub fn input_layout(self) -> InputLayout {
        let mut layout = InputLayout { count: PAPER_INPUTS, ..Default::default() };
        for b in self.blocks() {
            let at = Some(layout.count);
            match b {
                Block::Sonar => layout.sonar = at,
                Block::Context => layout.context = at,
                Block::Explicit => layout.explicit = at,
                Block::Heard => layout.heard = at,
            }
            layout.count += b.len();
        }
        layout
    }

    pub fn inputs(self) -> usize {
        self.input_layout().count
    }

    /// Self-organised signal outputs (beside yaw, pitch, roll and detonation).
    pub fn signal_outputs(self) -> usize {
        if self.input_layout().heard.is_some() {
            SELF_ORGANISED_OUTPUTS
        } else {
            0
        }
    }

    /// Hidden tanh units between the inputs and the yaw, pitch and roll units.
    pub fn hidden_units(self) -> usize {
        match self {
            Architecture::Hidden4Sonar9 => HIDDEN_UNITS,
            _ => 0,
        }
    }

    pub fn gene_layout(self) -> GeneLayout {
        GeneLayout::with_units(self.inputs(), self.signal_outputs(), self.hidden_units())
    }

    pub fn genes(self) -> usize {
        self.gene_layout().count
    }

    /// Does the network read the sonars?
    pub fn uses_sonar(self) -> bool {
        self.input_layout().sonar.is_some()
    }

    /// Does the network read its previous outputs (context units)?
    pub fn uses_context(self) -> bool {
        self.input_layout().context.is_some()
    }

    /// Does the network read its teammates' signals (either kind)?
    pub fn uses_signals(self) -> bool {
        let l = self.input_layout();
        l.explicit.is_some() || l.heard.is_some()
    }

    /// Are `self`'s inputs the first inputs of `to`, and its outputs and hidden units some of `to`'s
    /// (so a `self` genome seeds `to` with zero weights for the rest)?
    pub fn is_prefix_of(self, to: Architecture) -> bool {
        to.blocks().starts_with(self.blocks()) && self.signal_outputs() <= to.signal_outputs() && self.hidden_units() <= to.hidden_units()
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
    pub inputs: usize,
    pub yaw: usize,
    pub pitch: usize,
    pub roll: usize,
    pub detonation: usize,
    /// Biases of yaw, pitch, roll, detonation, in that order.
    pub biases: usize,
    /// The self-organised signal outputs, after all of the above: for each, `inputs` weights and
    /// then its bias.
    pub signal: usize,
    pub signals: usize,
    /// The hidden units, after the signal outputs: for each, `inputs` weights, its bias, then its
    /// weights to yaw, pitch and roll.
    pub hidden: usize,
    pub hiddens: usize,
    pub count: usize,
}

impl GeneLayout {
    /// The layout with no signal output.
    pub const fn of(inputs: usize) -> GeneLayout {
        GeneLayout::with_signals(inputs, 0)
    }

    pub const fn with_signals(inputs: usize, signals: usize) -> GeneLayout {
        GeneLayout::with_units(inputs, signals, 0)
    }

    /// Genes of one hidden unit on `inputs` inputs: its input weights, its bias, its weights to
    /// yaw, pitch and roll.
    pub const fn hidden_unit_genes(inputs: usize) -> usize {
        inputs + 4
    }

    pub const fn with_units(inputs: usize, signals: usize, hiddens: usize) -> GeneLayout {
        let signal = 3 * inputs + 5;
        let hidden = signal + signals * (inputs + 1);
        GeneLayout {
            inputs,
            yaw: 0,
            pitch: inputs,
            roll: 2 * inputs,
            detonation: 3 * inputs,
            biases: 3 * inputs + 1,
            signal,
            signals,
            hidden,
            hiddens,
            count: hidden + hiddens * GeneLayout::hidden_unit_genes(inputs),
        }
    }

    /// First gene of hidden unit `j`.
    pub const fn hidden_unit(&self, j: usize) -> usize {
        self.hidden + j * GeneLayout::hidden_unit_genes(self.inputs)
    }

    /// The layout of `genes` genes on `inputs` inputs and `hiddens` hidden units (the signal outputs
    /// are what the genes beyond the plain and hidden layout make).
    pub const fn of_units(inputs: usize, genes: usize, hiddens: usize) -> GeneLayout {
        GeneLayout::with_units(inputs, (genes - GeneLayout::of(inputs).count - hiddens * GeneLayout::hidden_unit_genes(inputs)) / (inputs + 1), hiddens)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_of_every_architecture() {
        let table: Vec<(&str, usize, usize)> = Architecture::ALL.iter().map(|a| (a.name(), a.inputs(), a.genes())).collect();
        assert_eq!(
            table,
            [
                ("paper3d-8in-4out", 8, 29),
                ("perceptron-sonar-9", 17, 56),
                ("hidden4-sonar-9", 17, 140),
                ("jordan-sonar-9", 20, 65),
                ("explicit-sonar-9", 20, 65),
                ("selforg-sonar-9", 18, 78),
                ("jordan-selforg-sonar-9", 21, 90),
            ]
        );
        let l = Architecture::JordanSelfOrgSonar9.input_layout();
        assert_eq!((l.sonar, l.context, l.explicit, l.heard), (Some(8), Some(17), None, Some(20)));
        assert_eq!(Architecture::ExplicitSonar9.input_layout().explicit, Some(17));
        let g = Architecture::SelfOrgSonar9.gene_layout();
        assert_eq!((g.signal, g.signals, g.count), (59, 1, 78), "18 weights and a bias after the plain 59");
        assert_eq!(GeneLayout::of_units(18, 78, 0), g);
        let h = Architecture::Hidden4Sonar9.gene_layout();
        assert_eq!((h.hidden, h.hidden_unit(1), h.hiddens, h.count), (56, 77, 4, 140), "17 weights, a bias, 3 output weights per unit");
        assert_eq!(GeneLayout::of_units(17, 140, 4), h);
        assert!(Architecture::ALL.iter().all(|a| a.inputs() <= MAX_INPUTS));
    }

    #[test]
    fn which_genome_seeds_which() {
        use Architecture::*;
        for a in Architecture::ALL {
            assert!(Paper.is_prefix_of(a) && a.is_prefix_of(a));
        }
        assert!(Sonar9.is_prefix_of(SelfOrgSonar9) && Sonar9.is_prefix_of(ExplicitSonar9) && JordanSonar9.is_prefix_of(JordanSelfOrgSonar9));
        assert!(Sonar9.is_prefix_of(Hidden4Sonar9) && !Hidden4Sonar9.is_prefix_of(Sonar9) && !Hidden4Sonar9.is_prefix_of(JordanSonar9));
        assert!(!SelfOrgSonar9.is_prefix_of(JordanSelfOrgSonar9), "its heard input is where the context units go");
        assert!(!JordanSelfOrgSonar9.is_prefix_of(JordanSonar9) && !ExplicitSonar9.is_prefix_of(SelfOrgSonar9));
    }
}
