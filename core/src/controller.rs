//! The paper's controller network (section III.A, Fig. 3): 8 identity input units, no hidden layer.
//! Yaw, pitch and roll = tanh(sum over all 8 inputs of weight * input + bias) in [-1, 1]; detonation =
//! step(weight * distance input + bias), 1 when the sum is > 0.
//!
//! Gene layout (29 genes, the 25 weights first, then the 4 biases):
//!
//! | genes   | meaning                                                  |
//! |---------|----------------------------------------------------------|
//! | 0..=7   | yaw weights from inputs 0..=7 (gray0..3, pitch, roll, delta_h, distance) |
//! | 8..=15  | pitch weights, same input order                          |
//! | 16..=23 | roll weights, same input order                           |
//! | 24      | detonation weight from the distance input                |
//! | 25..=28 | biases of yaw, pitch, roll, detonation                   |
//!
//! `perceptron-sonar-9` has the same units on 17 inputs (the 8 above, then the nine sonar levels of
//! [`crate::sonar`]): 56 genes, yaw weights 0..=16, pitch 17..=33, roll 34..=50, detonation weight 51
//! (from the distance input), biases 52..=55 ([`crate::architecture`]). `jordan-sonar-9` adds the
//! three context units (the previous yaw, pitch, roll outputs) as inputs 17..=19: 65 genes, yaw
//! weights 0..=19, pitch 20..=39, roll 40..=59, detonation weight 60, biases 61..=64.
//! `hidden4-sonar-9` is `perceptron-sonar-9` (genes 0..=55) with four hidden tanh units after it:
//! unit j's genes start at 56 + 21 j: 17 input weights, its bias, its weights to yaw, pitch, roll.

use crate::architecture::{Architecture, GeneLayout, CONTEXT_INPUTS, HIDDEN_UNITS, MAX_INPUTS, PAPER_INPUTS};
use crate::flight::PaperRotation;
use crate::kernel;
use crate::sensors::Inputs;
use crate::signal::{SELF_ORGANISED_OUTPUTS, SELF_ORGANISED_SIGNAL_INPUTS};
use crate::sonar::SONAR_COUNT;

/// Architecture name recorded in genome files for the paper's network.
pub const ARCHITECTURE: &str = "paper3d-8in-4out";
/// Number of genes of [`ARCHITECTURE`].
pub const GENE_COUNT: usize = GeneLayout::of(PAPER_INPUTS).count;
/// Genes and inputs of `perceptron-sonar-9`.
pub const SONAR_GENE_COUNT: usize = GeneLayout::of(SONAR_INPUTS).count;
pub const SONAR_INPUTS: usize = PAPER_INPUTS + SONAR_COUNT;
/// Genes of `hidden4-sonar-9` (on `perceptron-sonar-9`'s inputs).
pub const HIDDEN_GENE_COUNT: usize = GeneLayout::with_units(SONAR_INPUTS, 0, HIDDEN_UNITS).count;
/// Inputs and genes of `jordan-sonar-9`.
pub const JORDAN_INPUTS: usize = SONAR_INPUTS + CONTEXT_INPUTS;
pub const JORDAN_GENE_COUNT: usize = GeneLayout::of(JORDAN_INPUTS).count;
/// Inputs and genes of `explicit-sonar-9`.
pub const EXPLICIT_INPUTS: usize = SONAR_INPUTS + crate::signal::EXPLICIT_SIGNAL_INPUTS;
pub const EXPLICIT_GENE_COUNT: usize = GeneLayout::of(EXPLICIT_INPUTS).count;
/// Inputs and genes of `selforg-sonar-9`.
pub const SELFORG_INPUTS: usize = SONAR_INPUTS + SELF_ORGANISED_SIGNAL_INPUTS;
pub const SELFORG_GENE_COUNT: usize = GeneLayout::with_signals(SELFORG_INPUTS, SELF_ORGANISED_OUTPUTS).count;
/// Inputs and genes of `jordan-selforg-sonar-9`.
pub const JORDAN_SELFORG_INPUTS: usize = JORDAN_INPUTS + SELF_ORGANISED_SIGNAL_INPUTS;
pub const JORDAN_SELFORG_GENE_COUNT: usize = GeneLayout::with_signals(JORDAN_SELFORG_INPUTS, SELF_ORGANISED_OUTPUTS).count;

/// One step's motor output: rotations in [-1, 1] (paper signs, degrees at the default scale) and the
/// detonation decision.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// + nose right.
    pub yaw: f64,
    /// + nose up.
    pub pitch: f64,
    /// + right wing down.
    pub roll: f64,
    pub detonate: bool,
    /// The self-organised signal output in [-1, 1] (section VI.C; 0 for an architecture without it).
    pub signal: f64,
}

impl Command {
    /// The body rotation this command asks for, `max_turn_deg` degrees per unit output.
    pub fn rotation(&self, max_turn_deg: f64) -> PaperRotation {
        PaperRotation { yaw_deg: self.yaw * max_turn_deg, pitch_deg: self.pitch * max_turn_deg, roll_deg: self.roll * max_turn_deg }
    }
}

/// A network: its architecture and genes (layout in [`crate::architecture`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
    architecture: Architecture,
    genes: Vec<f64>,
}

impl Network {
    /// The paper's network with these 29 genes.
    pub fn new(genes: [f64; GENE_COUNT]) -> Self {
        Network { architecture: Architecture::Paper, genes: genes.to_vec() }
    }

    /// A network of `architecture`; the gene count must be the architecture's.
    pub fn with_architecture(architecture: Architecture, genes: Vec<f64>) -> Result<Self, String> {
        if genes.len() != architecture.genes() {
            return Err(format!("expected {} genes for {architecture}, found {}", architecture.genes(), genes.len()));
        }
        Ok(Network { architecture, genes })
    }

    pub fn architecture(&self) -> Architecture {
        self.architecture
    }

    /// This network as `to`: the same, or a network whose inputs are `to`'s first ones with zero
    /// weights for `to`'s extra inputs (so it flies as before until evolution uses them). Other
    /// conversions are refused.
    pub fn widened(&self, to: Architecture) -> Result<Network, String> {
        if self.architecture == to {
            return Ok(self.clone());
        }
        if !self.architecture.is_prefix_of(to) {
            return Err(format!("a {} genome cannot seed {to}", self.architecture));
        }
        let (old, new) = (self.architecture.gene_layout(), to.gene_layout());
        let widen = |genes: &mut Vec<f64>, first: usize| {
            genes.extend_from_slice(&self.genes[first..first + old.inputs]);
            genes.extend(std::iter::repeat_n(0.0, new.inputs - old.inputs));
        };
        let mut genes = Vec::with_capacity(new.count);
        for block in [old.yaw, old.pitch, old.roll] {
            widen(&mut genes, block);
        }
        genes.extend_from_slice(&self.genes[old.detonation..old.signal]);
        for k in 0..new.signals {
            if k < old.signals {
                let first = old.signal + k * (old.inputs + 1);
                widen(&mut genes, first);
                genes.push(self.genes[first + old.inputs]);
            } else {
                genes.extend(std::iter::repeat_n(0.0, new.inputs + 1));
            }
        }
        // A new hidden unit starts silent: tanh(0) = 0, and its weights to the outputs are 0.
        for j in 0..new.hiddens {
            if j < old.hiddens {
                let first = old.hidden_unit(j);
                widen(&mut genes, first);
                genes.extend_from_slice(&self.genes[first + old.inputs..old.hidden_unit(j + 1)]);
            } else {
                genes.extend(std::iter::repeat_n(0.0, GeneLayout::hidden_unit_genes(new.inputs)));
            }
        }
        Network::with_architecture(to, genes)
    }

    pub fn genes(&self) -> &[f64] {
        &self.genes
    }

    /// Forward pass of the paper's network (or of any architecture whose extra inputs are all 0).
    pub fn act(&self, inputs: &Inputs) -> Command {
        let x = inputs.as_array();
        let mut all = [0.0; MAX_INPUTS];
        all[..PAPER_INPUTS].copy_from_slice(&x);
        self.act_on(&all[..self.architecture.inputs()])
    }

    /// Forward pass on the architecture's whole input vector (the paper's 8, then its extra inputs);
    /// [`kernel::act`] on the architecture's array sizes.
    pub fn act_on(&self, x: &[f64]) -> Command {
        let out = match self.architecture {
            Architecture::Paper => kernel::act::<f64, GENE_COUNT, PAPER_INPUTS, 0>(fixed(&self.genes), fixed(x)),
            Architecture::Sonar9 => kernel::act::<f64, SONAR_GENE_COUNT, SONAR_INPUTS, 0>(fixed(&self.genes), fixed(x)),
            Architecture::Hidden4Sonar9 => kernel::act::<f64, HIDDEN_GENE_COUNT, SONAR_INPUTS, HIDDEN_UNITS>(fixed(&self.genes), fixed(x)),
            Architecture::JordanSonar9 => kernel::act::<f64, JORDAN_GENE_COUNT, JORDAN_INPUTS, 0>(fixed(&self.genes), fixed(x)),
            Architecture::ExplicitSonar9 => kernel::act::<f64, EXPLICIT_GENE_COUNT, EXPLICIT_INPUTS, 0>(fixed(&self.genes), fixed(x)),
            Architecture::SelfOrgSonar9 => kernel::act::<f64, SELFORG_GENE_COUNT, SELFORG_INPUTS, 0>(fixed(&self.genes), fixed(x)),
            Architecture::JordanSelfOrgSonar9 => kernel::act::<f64, JORDAN_SELFORG_GENE_COUNT, JORDAN_SELFORG_INPUTS, 0>(fixed(&self.genes), fixed(x)),
        };
        Command { yaw: out.yaw, pitch: out.pitch, roll: out.roll, detonate: out.detonate, signal: out.signal }
    }
}

/// A slice as the array it is (lengths are checked where networks are built).
fn fixed<const N: usize>(v: &[f64]) -> &[f64; N] {
    v.try_into().expect("length checked when the network was built")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs(v: [f64; 8]) -> Inputs {
        Inputs { gray: [v[0] as u8, v[1] as u8, v[2] as u8, v[3] as u8], pitch: v[4], roll: v[5], delta_h: v[6], distance: v[7] }
    }

    #[test]
    fn each_gene_drives_the_documented_output() {
        // One-hot input vectors against one-hot genes: gene g must move exactly its output.
        for input in 0..8 {
            let mut x = [0.0; 8];
            x[input] = 1.0;
            for (block, out) in [(0usize, 0usize), (8, 1), (16, 2)] {
                let mut genes = [0.0; GENE_COUNT];
                genes[block + input] = 0.5;
                let c = Network::new(genes).act(&inputs(x));
                let got = [c.yaw, c.pitch, c.roll];
                for (o, value) in got.iter().enumerate() {
                    let expected = if o == out { libm::tanh(0.5) } else { 0.0 };
                    assert_eq!(*value, expected, "gene {} output {o}", block + input);
                }
                assert!(!c.detonate);
            }
        }
    }

    #[test]
    fn biases_and_detonation_genes() {
        let zero = inputs([0.0; 8]);
        for (bias, out) in [(25usize, 0usize), (26, 1), (27, 2)] {
            let mut genes = [0.0; GENE_COUNT];
            genes[bias] = -2.0;
            let c = Network::new(genes).act(&zero);
            assert_eq!([c.yaw, c.pitch, c.roll][out], libm::tanh(-2.0));
        }
        // Detonation only sees the distance input: weight 24 times input 7, plus bias 28, > 0.
        let mut genes = [0.0; GENE_COUNT];
        genes[24] = 1.0;
        genes[28] = -0.97;
        let net = Network::new(genes);
        let mut x = [1.0; 8];
        x[7] = 0.95;
        assert!(!net.act(&inputs(x)).detonate);
        x[7] = 1.0;
        assert!(net.act(&inputs(x)).detonate);
        // Threshold 0 is exclusive.
        genes[28] = -1.0;
        assert!(!Network::new(genes).act(&inputs(x)).detonate);
    }
}
