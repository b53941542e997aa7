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

use crate::flight::PaperRotation;
use crate::kernel;
use crate::sensors::Inputs;

/// Architecture name recorded in genome files.
pub const ARCHITECTURE: &str = "paper3d-8in-4out";
/// Number of genes of [`ARCHITECTURE`].
pub const GENE_COUNT: usize = 29;

/// First gene of each block of the layout above ([`kernel::act`] reads them).
pub const YAW_WEIGHTS: usize = 0;
pub const PITCH_WEIGHTS: usize = 8;
pub const ROLL_WEIGHTS: usize = 16;
pub const DETONATION_WEIGHT: usize = 24;
pub const BIASES: usize = 25;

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
}

impl Command {
    /// The body rotation this command asks for, `max_turn_deg` degrees per unit output.
    pub fn rotation(&self, max_turn_deg: f64) -> PaperRotation {
        PaperRotation { yaw_deg: self.yaw * max_turn_deg, pitch_deg: self.pitch * max_turn_deg, roll_deg: self.roll * max_turn_deg }
    }
}

/// The network with its 29 parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
    genes: [f64; GENE_COUNT],
}

impl Network {
    pub fn new(genes: [f64; GENE_COUNT]) -> Self {
        Network { genes }
    }

    pub fn genes(&self) -> &[f64; GENE_COUNT] {
        &self.genes
    }

    /// Forward pass: inputs of this step to this step's command ([`kernel::act`]).
    pub fn act(&self, inputs: &Inputs) -> Command {
        let out = kernel::act(&self.genes, &inputs.as_array());
        Command { yaw: out.yaw, pitch: out.pitch, roll: out.roll, detonate: out.detonate }
    }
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
