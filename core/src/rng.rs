//! Seeded randomness. The generator is ChaCha8 (`rand_chacha`), whose output stream is fixed by its
//! specification; uniform floats are built here from raw 64-bit words so that the bytes of every
//! episode do not depend on the sampling algorithms of a `rand` release.

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The model's random generator.
#[derive(Debug, Clone)]
pub struct ModelRng(ChaCha8Rng);

impl ModelRng {
    pub fn from_seed(seed: u64) -> Self {
        ModelRng(ChaCha8Rng::seed_from_u64(seed))
    }

    /// Uniform in [0, 1), 53 random bits.
    pub fn unit(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform in [-half_width, +half_width).
    pub fn symmetric(&mut self, half_width: f64) -> f64 {
        self.uniform(-half_width, half_width)
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

/// SplitMix64 finaliser: a bijective mix of 64 bits.
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A seed derived from a root seed, a purpose tag and a path of indices (e.g. replication,
/// generation, team, epoch). Distinct paths give unrelated streams; the result depends on nothing else,
/// so evaluation order and thread count cannot change it.
pub fn derive_seed(root: u64, tag: &str, path: &[u64]) -> u64 {
    let mut h = mix64(root ^ 0x6d61_7674_6561_6d00); // "mavteam\0"
    for b in tag.bytes() {
        h = mix64(h ^ b as u64);
    }
    for &p in path {
        h = mix64(h.wrapping_add(0x9e37_79b9_7f4a_7c15) ^ p);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stream_is_pinned() {
        // ChaCha8 seeded with 42: these values must never change, or every stored result changes.
        let mut r = ModelRng::from_seed(42);
        let first: Vec<f64> = (0..3).map(|_| r.unit()).collect();
        // Test vector (bits of the first three uniforms), recorded when the stream was fixed: a
        // rand_chacha release that changed the stream fails here before it changes any result.
        assert_eq!(first.iter().map(|u| u.to_bits()).collect::<Vec<_>>(), [4604317194420431787, 4606734539489062706, 4601373070768303508]);
        let mut again = ModelRng::from_seed(42);
        assert_eq!(first, (0..3).map(|_| again.unit()).collect::<Vec<_>>());
        assert!(first.iter().all(|u| (0.0..1.0).contains(u)));
        assert_ne!(first[0], first[1]);
    }

    #[test]
    fn derived_seeds_differ_by_every_path_element() {
        let base = derive_seed(1, "epoch", &[0, 3, 7]);
        assert_ne!(base, derive_seed(2, "epoch", &[0, 3, 7]));
        assert_ne!(base, derive_seed(1, "init", &[0, 3, 7]));
        assert_ne!(base, derive_seed(1, "epoch", &[0, 7, 3]));
        assert_ne!(base, derive_seed(1, "epoch", &[0, 3, 7, 0]));
        assert_eq!(base, derive_seed(1, "epoch", &[0, 3, 7]));
        // Test vector: seed derivation is part of every stored result too.
        assert_eq!(base, 5288438340089523037);
    }
}
