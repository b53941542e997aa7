//! The controller's 8 inputs and their discretisation, one function per paper table (Tables I-IV).
//!
//! Input order (fixed, documented in docs/model.md): `[gray0, gray1, gray2, gray3, pitch, roll,
//! delta_h, distance]`, gray bits in the order the paper's Table II prints them (leftmost first).
//!
//! Bin edges: the paper writes some bins open at both ends (Tables III, IV), leaving the edge values
//! themselves unassigned. We close every bin at the end away from zero (`lo < |x| <= hi`), the
//! convention Table I and the last rows of Tables III/IV use, so every real value has exactly one bin
//! and the tables are symmetric (`f(-x) = -f(x)`).

use serde::{Deserialize, Serialize};

/// Number of controller inputs.
pub const INPUT_COUNT: usize = 8;

/// Arena diagonal in GU: Table I's largest distance and equation (1)'s penalty distance.
pub const ARENA_DIAGONAL_GU: f64 = 1386.54;

/// Which reading of Table II (the Gray code of psi) is used. See docs/model.md, "Table II".
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum GrayCode {
    /// Table II row by row, as printed: the sector around 0 split into `0000` (0..=11.25) and
    /// `0001` (348.75..360), and `1000` repeated for 303.75..348.75.
    #[default]
    PaperTable,
    /// A proper cyclic 4-bit reflected Gray code over 16 sectors of 22.5 degrees centred on
    /// multiples of 22.5: sector k (centred on 22.5*k) gets `gray(k)`.
    Gray16,
}

/// Table II: horizontal angle psi (degrees, [0, 360), counter-clockwise from the nose to the target)
/// to four Boolean inputs.
pub fn discretise_psi(psi_deg: f64, code: GrayCode) -> [u8; 4] {
    match code {
        GrayCode::PaperTable => paper_table_gray(psi_deg),
        GrayCode::Gray16 => {
            let sector = (((psi_deg + 11.25) / 22.5).floor() as i64).rem_euclid(16) as u8;
            gray16_code(sector)
        }
    }
}

/// `gray16`'s code of sector 0..16: the reflected Gray code of the sector number.
fn gray16_code(sector: u8) -> [u8; 4] {
    bits4(sector ^ (sector >> 1))
}

/// Upper edges (closed) of Table II's rows after the first, with their codes, in table order.
const PAPER_ROWS: [(f64, u8); 15] = [
    (33.75, 0b0011),
    (56.25, 0b0010),
    (78.75, 0b0110),
    (101.25, 0b0111),
    (123.75, 0b0101),
    (146.25, 0b0100),
    (168.75, 0b1100),
    (191.25, 0b1101),
    (213.75, 0b1111),
    (236.25, 0b1110),
    (258.75, 0b1010),
    (281.25, 0b1011),
    (303.75, 0b1001),
    (326.25, 0b1000),
    (348.75, 0b1000), // the row `326.25 < psi < 348.75`, open at 348.75
];

/// Table II exactly as printed (see [`GrayCode::PaperTable`]).
fn paper_table_gray(psi: f64) -> [u8; 4] {
    if psi <= 11.25 {
        return bits4(0b0000);
    }
    if psi >= 348.75 {
        return bits4(0b0001);
    }
    for (upper, code) in PAPER_ROWS {
        if psi <= upper {
            return bits4(code);
        }
    }
    bits4(0b0001)
}

fn bits4(code: u8) -> [u8; 4] {
    [(code >> 3) & 1, (code >> 2) & 1, (code >> 1) & 1, code & 1]
}

/// Table I: Euclidean centre distance d (GU) to one of 19 levels. `0 <= d <= 15` is 1.0; then 18 bins
/// of 76.19 GU, `15 + 76.19*(k-1) < d <= 15 + 76.19*k` -> `0.95 - 0.05*(k-1)`, the last bin ending at
/// the arena diagonal 1386.54 (the paper's last row). Larger distances (impossible inside the arena)
/// are clamped to 0.10.
pub fn discretise_distance(d_gu: f64) -> f64 {
    if d_gu <= DISTANCE_FIRST_GU {
        return 1.0;
    }
    for k in 1..18u32 {
        if d_gu <= DISTANCE_FIRST_GU + DISTANCE_STEP_GU * k as f64 {
            return level(20 - k, 20);
        }
    }
    0.10
}

/// Table I: the first level's upper edge and the bin width, GU.
const DISTANCE_FIRST_GU: f64 = 15.0;
const DISTANCE_STEP_GU: f64 = 76.19;

/// `n / d` computed from integers so the levels are the exact nearest doubles of 0.95, 0.90, ...
fn level(n: u32, d: u32) -> f64 {
    n as f64 / d as f64
}

/// Magnitude-binned symmetric table shared by Tables III and IV: `|x| <= dead` is 0.0; bin k
/// (1-based) is `edge(k-1) < |x| <= edge(k)` -> `sign * k/10`; beyond the last edge clamps to +-1.0.
fn symmetric_tenths(x: f64, dead: f64, edges: &[f64; 10]) -> f64 {
    let magnitude = x.abs();
    if magnitude <= dead {
        return 0.0;
    }
    let k = edges.iter().position(|&e| magnitude <= e).map_or(10, |i| i + 1);
    level(k as u32, 10).copysign(x)
}

/// Table III dead zone, GU.
const DELTA_H_DEAD_GU: f64 = 15.0;

/// Table III upper edges in GU: 73.5, 132.0, ... (step 58.5) up to 541.5, then the paper's 584.0.
const DELTA_H_EDGES: [f64; 10] = [73.5, 132.0, 190.5, 249.0, 307.5, 366.0, 424.5, 483.0, 541.5, 584.0];

/// Table III: delta height (GU, target height minus MAV height; positive = target above) to
/// -1.0..=1.0 in tenths; `|dh| <= 15` is 0.0.
pub fn discretise_delta_h(delta_h_gu: f64) -> f64 {
    symmetric_tenths(delta_h_gu, DELTA_H_DEAD_GU, &DELTA_H_EDGES)
}

/// Table IV dead zone, degrees.
const ATTITUDE_DEAD_DEG: f64 = 2.0;

/// Table IV upper edges in degrees: 18, 36, ..., 180.
const ATTITUDE_EDGES: [f64; 10] = [18.0, 36.0, 54.0, 72.0, 90.0, 108.0, 126.0, 144.0, 162.0, 180.0];

/// Table IV: pitch (+ nose up) or roll (+ right wing down) in degrees to -1.0..=1.0 in tenths;
/// `|angle| <= 2` is 0.0, `2 < |angle| <= 18` is 0.1.
pub fn discretise_attitude(angle_deg: f64) -> f64 {
    symmetric_tenths(angle_deg, ATTITUDE_DEAD_DEG, &ATTITUDE_EDGES)
}

/// Tables I-IV in the form the model's arithmetic ([`crate::kernel::sense`]) compares against: the
/// same edges as the functions above, with the angle edges of Tables II and IV as sines and cosines
/// so no angle is ever computed from a pose (docs/model.md, "Discretisation without angles").
/// Built once per [`GrayCode`] from the table constants above.
#[derive(Debug, Clone, PartialEq)]
pub struct TableEdges {
    /// Table II code of psi = 0 (the first row), gray bits as 0.0/1.0.
    pub psi_first_code: [f64; 4],
    /// Table II's 16 edges as 8 mirror pairs (psi_j and 360 - psi_j, psi_j = 11.25 + 22.5 j).
    pub psi_pairs: [PsiEdgePair; 8],
    /// Table IV (pitch): sines of the dead zone and the edges below 90 degrees (|pitch| <= 90).
    pub pitch_sines: [f64; 5],
    /// Table IV (roll): (sin, cos) of the dead zone and the edges below 180 degrees.
    pub roll_edges: [(f64, f64); 10],
    /// Table III: the dead zone and the upper edges but the last, GU (beyond 541.5 is 1.0 anyway).
    pub delta_h_edges: [f64; 10],
    /// Table I: 15 GU and the 17 edges `15 + 76.19 k`, GU.
    pub distance_edges: [f64; 18],
}

/// Two Table II edges mirrored about the nose: the left one at psi_j, the right one at 360 - psi_j.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PsiEdgePair {
    pub sin: f64,
    pub cos: f64,
    pub left: PsiEdge,
    pub right: PsiEdge,
}

/// One Table II edge: whether psi exactly on it counts as beyond, and the gray bits that change
/// when psi crosses it counter-clockwise: `(bit, -1.0 or +1.0)`, the first `toggle_count` entries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PsiEdge {
    pub inclusive: bool,
    pub toggles: [(usize, f64); 4],
    pub toggle_count: usize,
}

impl PsiEdge {
    pub fn toggles(&self) -> &[(usize, f64)] {
        &self.toggles[..self.toggle_count]
    }
}

/// Table II's 16 psi edges, degrees.
fn psi_edge_deg(j: usize) -> f64 {
    11.25 + 22.5 * j as f64
}

impl TableEdges {
    /// The edges for a reading of Table II (built on first use, then shared).
    pub fn get(code: GrayCode) -> &'static TableEdges {
        static PAPER: std::sync::OnceLock<TableEdges> = std::sync::OnceLock::new();
        static GRAY16: std::sync::OnceLock<TableEdges> = std::sync::OnceLock::new();
        match code {
            GrayCode::PaperTable => PAPER.get_or_init(|| TableEdges::build(code)),
            GrayCode::Gray16 => GRAY16.get_or_init(|| TableEdges::build(code)),
        }
    }

    fn build(code: GrayCode) -> TableEdges {
        // The code of psi beyond exactly `count` edges, and whether an edge itself counts as beyond,
        // exactly as `discretise_psi` bins: the paper's rows close at their upper edge except the
        // last (`psi >= 348.75` is 0001); gray16 sectors are [lo, hi).
        let code_after = |count: usize| -> [u8; 4] {
            match code {
                GrayCode::PaperTable => match count {
                    0 => bits4(0b0000),
                    16 => bits4(0b0001),
                    c => bits4(PAPER_ROWS[c - 1].1),
                },
                GrayCode::Gray16 => gray16_code((count % 16) as u8),
            }
        };
        let inclusive = |j: usize| match code {
            GrayCode::PaperTable => j == 15,
            GrayCode::Gray16 => true,
        };
        let edge = |j: usize| {
            let (before, after) = (code_after(j), code_after(j + 1));
            let mut edge = PsiEdge { inclusive: inclusive(j), toggles: [(0, 0.0); 4], toggle_count: 0 };
            for b in 0..4 {
                if after[b] != before[b] {
                    edge.toggles[edge.toggle_count] = (b, after[b] as f64 - before[b] as f64);
                    edge.toggle_count += 1;
                }
            }
            edge
        };
        let sin_cos = |deg: f64| libm::sincos(deg.to_radians());
        let psi_pairs = core::array::from_fn(|j| {
            let (sin, cos) = sin_cos(psi_edge_deg(j));
            PsiEdgePair { sin, cos, left: edge(j), right: edge(15 - j) }
        });
        let attitude_edges: Vec<f64> = std::iter::once(ATTITUDE_DEAD_DEG).chain(ATTITUDE_EDGES).collect();
        TableEdges {
            psi_first_code: code_after(0).map(f64::from),
            psi_pairs,
            pitch_sines: core::array::from_fn(|i| libm::sin(attitude_edges[i].to_radians())),
            roll_edges: core::array::from_fn(|i| sin_cos(attitude_edges[i])),
            delta_h_edges: core::array::from_fn(|i| if i == 0 { DELTA_H_DEAD_GU } else { DELTA_H_EDGES[i - 1] }),
            distance_edges: core::array::from_fn(|k| DISTANCE_FIRST_GU + DISTANCE_STEP_GU * k as f64),
        }
    }
}

/// The raw (continuous) quantities behind the inputs, in the paper's conventions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RawInputs {
    /// Horizontal angle psi, degrees in [0, 360): 0 = heading at the target, counter-clockwise.
    pub psi_deg: f64,
    /// Pitch, degrees, + nose up.
    pub pitch_deg: f64,
    /// Roll, degrees, + right wing down.
    pub roll_deg: f64,
    /// Target height minus MAV height, GU.
    pub delta_h_gu: f64,
    /// Centre-to-centre distance to the target, GU.
    pub distance_gu: f64,
}

/// The 8 discretised inputs, in network order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Inputs {
    pub gray: [u8; 4],
    pub pitch: f64,
    pub roll: f64,
    pub delta_h: f64,
    pub distance: f64,
}

impl Inputs {
    /// Discretise raw quantities per Tables I-IV.
    pub fn from_raw(raw: &RawInputs, code: GrayCode) -> Self {
        Inputs {
            gray: discretise_psi(raw.psi_deg, code),
            pitch: discretise_attitude(raw.pitch_deg),
            roll: discretise_attitude(raw.roll_deg),
            delta_h: discretise_delta_h(raw.delta_h_gu),
            distance: discretise_distance(raw.distance_gu),
        }
    }

    /// From the network's input vector (the inverse of [`Inputs::as_array`]).
    pub fn from_vector(x: &[f64; INPUT_COUNT]) -> Self {
        Inputs { gray: [x[0] as u8, x[1] as u8, x[2] as u8, x[3] as u8], pitch: x[4], roll: x[5], delta_h: x[6], distance: x[7] }
    }

    /// The network's input vector, in the documented order.
    pub fn as_array(&self) -> [f64; INPUT_COUNT] {
        [self.gray[0] as f64, self.gray[1] as f64, self.gray[2] as f64, self.gray[3] as f64, self.pitch, self.roll, self.delta_h, self.distance]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BELOW: f64 = 1e-9;

    fn gray(psi: f64) -> [u8; 4] {
        discretise_psi(psi, GrayCode::PaperTable)
    }

    #[test]
    fn table_i_every_edge_both_sides() {
        assert_eq!(discretise_distance(0.0), 1.0);
        assert_eq!(discretise_distance(15.0), 1.0);
        assert_eq!(discretise_distance(15.0 + BELOW), 0.95);
        // Every printed/implied edge: 15 + 76.19k, k = 1..17, then the diagonal.
        let mut expected_below = 0.95;
        for k in 1..=17 {
            let edge = 15.0 + 76.19 * k as f64;
            assert_eq!(discretise_distance(edge), expected_below, "at edge {edge}");
            let above = discretise_distance(edge + BELOW);
            assert!((above - (expected_below - 0.05)).abs() < 1e-12, "above edge {edge}: {above}");
            expected_below = above;
        }
        assert_eq!(discretise_distance(1310.23), 0.15);
        assert_eq!(discretise_distance(1310.24), 0.10);
        assert_eq!(discretise_distance(ARENA_DIAGONAL_GU), 0.10);
        assert_eq!(discretise_distance(5000.0), 0.10);
        // The paper's printed rows.
        assert_eq!(discretise_distance(91.19), 0.95);
        assert_eq!(discretise_distance(91.20), 0.90);
        assert_eq!(discretise_distance(167.38), 0.90);
        assert_eq!(discretise_distance(243.57), 0.85);
        assert_eq!(discretise_distance(243.58), 0.80);
        // 19 distinct levels in all.
        let mut levels: Vec<u64> = (0..14000).map(|i| discretise_distance(i as f64 * 0.1).to_bits()).collect();
        levels.sort();
        levels.dedup();
        assert_eq!(levels.len(), 19);
    }

    #[test]
    fn table_ii_every_row_both_sides() {
        let rows: [(f64, [u8; 4]); 15] = [
            (33.75, [0, 0, 1, 1]),
            (56.25, [0, 0, 1, 0]),
            (78.75, [0, 1, 1, 0]),
            (101.25, [0, 1, 1, 1]),
            (123.75, [0, 1, 0, 1]),
            (146.25, [0, 1, 0, 0]),
            (168.75, [1, 1, 0, 0]),
            (191.25, [1, 1, 0, 1]),
            (213.75, [1, 1, 1, 1]),
            (236.25, [1, 1, 1, 0]),
            (258.75, [1, 0, 1, 0]),
            (281.25, [1, 0, 1, 1]),
            (303.75, [1, 0, 0, 1]),
            (326.25, [1, 0, 0, 0]),
            (348.75 - BELOW, [1, 0, 0, 0]),
        ];
        assert_eq!(gray(0.0), [0, 0, 0, 0]);
        assert_eq!(gray(11.25), [0, 0, 0, 0]);
        assert_eq!(gray(11.25 + BELOW), [0, 0, 1, 1]);
        let mut lower = 11.25;
        for (upper, code) in rows {
            assert_eq!(gray(lower + BELOW), code, "just above {lower}");
            assert_eq!(gray(upper), code, "at {upper}");
            lower = upper;
        }
        assert_eq!(gray(326.25 + BELOW), [1, 0, 0, 0]);
        assert_eq!(gray(348.75), [0, 0, 0, 1]);
        assert_eq!(gray(359.999), [0, 0, 0, 1]);
    }

    #[test]
    fn gray16_is_a_cyclic_gray_code() {
        let code = |psi: f64| discretise_psi(psi, GrayCode::Gray16);
        assert_eq!(code(0.0), [0, 0, 0, 0]);
        assert_eq!(code(11.25 - BELOW), [0, 0, 0, 0]);
        assert_eq!(code(11.25), [0, 0, 0, 1]);
        assert_eq!(code(348.75 - BELOW), [1, 0, 0, 0]);
        assert_eq!(code(348.75), [0, 0, 0, 0]);
        for k in 0..16 {
            let a = code(22.5 * k as f64);
            let b = code(22.5 * ((k + 1) % 16) as f64);
            let differing = a.iter().zip(b).filter(|(x, y)| **x != *y).count();
            assert_eq!(differing, 1, "sectors {k} and {}", k + 1);
        }
    }

    #[test]
    fn table_iii_every_edge_both_sides() {
        assert_eq!(discretise_delta_h(0.0), 0.0);
        assert_eq!(discretise_delta_h(15.0), 0.0);
        assert_eq!(discretise_delta_h(-15.0), 0.0);
        assert_eq!(discretise_delta_h(15.0 + BELOW), 0.1);
        assert_eq!(discretise_delta_h(-15.0 - BELOW), -0.1);
        for (i, edge) in DELTA_H_EDGES.iter().enumerate() {
            let tenths = (i + 1) as f64 / 10.0;
            assert_eq!(discretise_delta_h(*edge), tenths, "at {edge}");
            assert_eq!(discretise_delta_h(-*edge), -tenths, "at -{edge}");
            let next = ((i + 2).min(10)) as f64 / 10.0;
            assert_eq!(discretise_delta_h(*edge + BELOW), next, "above {edge}");
            assert_eq!(discretise_delta_h(-*edge - BELOW), -next, "below -{edge}");
        }
        assert_eq!(discretise_delta_h(73.5 - BELOW), 0.1);
        assert_eq!(discretise_delta_h(541.5 + BELOW), 1.0);
        assert_eq!(discretise_delta_h(-584.0), -1.0);
        assert_eq!(discretise_delta_h(-600.0), -1.0);
    }

    #[test]
    fn table_iv_every_edge_both_sides() {
        assert_eq!(discretise_attitude(2.0), 0.0);
        assert_eq!(discretise_attitude(-2.0), 0.0);
        assert_eq!(discretise_attitude(2.0 + BELOW), 0.1);
        assert_eq!(discretise_attitude(-2.0 - BELOW), -0.1);
        for (i, edge) in ATTITUDE_EDGES.iter().enumerate() {
            let tenths = (i + 1) as f64 / 10.0;
            assert_eq!(discretise_attitude(*edge), tenths, "at {edge}");
            assert_eq!(discretise_attitude(-*edge), -tenths, "at -{edge}");
            assert_eq!(discretise_attitude(*edge - BELOW), tenths, "below {edge}");
            if i < 9 {
                let next = (i + 2) as f64 / 10.0;
                assert_eq!(discretise_attitude(*edge + BELOW), next, "above {edge}");
                assert_eq!(discretise_attitude(-*edge - BELOW), -next, "below -{edge}");
            }
        }
        assert_eq!(discretise_attitude(180.0), 1.0);
        assert_eq!(discretise_attitude(-180.0), -1.0);
        assert_eq!(discretise_attitude(162.0 + BELOW), 1.0);
    }

    #[test]
    fn input_vector_order() {
        let raw = RawInputs { psi_deg: 90.0, pitch_deg: 10.0, roll_deg: -20.0, delta_h_gu: -100.0, distance_gu: 10.0 };
        let v = Inputs::from_raw(&raw, GrayCode::PaperTable).as_array();
        assert_eq!(v, [0.0, 1.0, 1.0, 1.0, 0.1, -0.2, -0.2, 1.0]);
    }
}
