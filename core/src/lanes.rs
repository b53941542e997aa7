//! The number type the model's arithmetic is written over: one `f64` (the scalar path, the sim node,
//! the DDS controller) or [`Lanes`] of N `f64`s (the batched path, N episodes at once).
//!
//! Every operation is an IEEE-754 correctly rounded one (add, sub, mul, div, sqrt, compare, select,
//! sign manipulation), applied lane by lane, and nothing is fused (Rust never contracts `a * b + c`
//! into an FMA). So a function written once over [`Real`] gives the same bits in every lane as it
//! does on one `f64`, for any N and whatever SIMD instructions the compiler picks: this is what
//! makes the scalar and batched paths byte-identical by construction (and the tests check it).
//!
//! [`Lanes`] is plain arrays with element-wise loops; the compiler vectorises them (SSE2 on any
//! x86-64, NEON on aarch64, AVX2 where [`crate::batch`] detects it at run time).

// Lane loops index several arrays by the same lane; written as index loops they vectorise.
#![allow(clippy::needless_range_loop)]

use core::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// A lane-wise boolean of a [`Real`].
pub trait Mask: Copy + BitAnd<Output = Self> + BitOr<Output = Self> + Not<Output = Self> {
    fn splat(v: bool) -> Self;
    /// Is any lane true?
    fn any(self) -> bool;
}

/// The number type of the model's arithmetic.
pub trait Real: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self> {
    type Mask: Mask;
    fn splat(v: f64) -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    /// Magnitude of `self` with the sign bit of `sign`.
    fn copysign(self, sign: Self) -> Self;
    /// Lanes whose sign bit is set (-0.0 included).
    fn sign_bit(self) -> Self::Mask;
    fn lt(self, other: Self) -> Self::Mask;
    fn le(self, other: Self) -> Self::Mask;
    fn gt(self, other: Self) -> Self::Mask;
    fn ge(self, other: Self) -> Self::Mask;
    /// `if mask { a } else { b }`, lane by lane.
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self;
    /// 2^k for lanes holding integers k in -1022..=1023 (exact; built from the exponent bits).
    fn exp2_int(self) -> Self;

    /// 1.0 where `mask`, else 0.0.
    #[inline(always)]
    fn one_where(mask: Self::Mask) -> Self {
        Self::select(mask, Self::splat(1.0), Self::splat(0.0))
    }

    /// Rounding toward zero, exact for |x| < 2^52 (and the identity beyond, where every double is an
    /// integer already).
    #[inline(always)]
    fn trunc(self) -> Self {
        let magnitude = self.abs();
        let two52 = Self::splat(4_503_599_627_370_496.0);
        let nearest = (magnitude + two52) - two52;
        let down = Self::select(nearest.gt(magnitude), nearest - Self::splat(1.0), nearest);
        Self::select(magnitude.lt(two52), down, magnitude).copysign(self)
    }

    /// Rounding toward -infinity, exact wherever [`Real::trunc`] is.
    #[inline(always)]
    fn floor(self) -> Self {
        let t = self.trunc();
        Self::select(t.gt(self), t - Self::splat(1.0), t)
    }
}

/// Bits of `k + 1023 + 2^52` hold the biased exponent 1023 + k in their low bits; shifting them to
/// the exponent field gives 2^k.
const EXP2_MAGIC: f64 = 4_503_599_627_371_519.0;

impl Mask for bool {
    #[inline(always)]
    fn splat(v: bool) -> Self {
        v
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
}

impl Real for f64 {
    type Mask = bool;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        f64::copysign(self, sign)
    }
    #[inline(always)]
    fn sign_bit(self) -> bool {
        self.is_sign_negative()
    }
    #[inline(always)]
    fn lt(self, other: Self) -> bool {
        self < other
    }
    #[inline(always)]
    fn le(self, other: Self) -> bool {
        self <= other
    }
    #[inline(always)]
    fn gt(self, other: Self) -> bool {
        self > other
    }
    #[inline(always)]
    fn ge(self, other: Self) -> bool {
        self >= other
    }
    #[inline(always)]
    fn select(mask: bool, a: Self, b: Self) -> Self {
        if mask {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn exp2_int(self) -> Self {
        f64::from_bits((self + EXP2_MAGIC).to_bits() << 52)
    }
}

/// N doubles processed lane by lane.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct Lanes<const N: usize>(pub [f64; N]);

/// Lane-wise boolean of [`Lanes`]: all bits set (true) or clear (false), so selects are bit blends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(transparent)]
pub struct LaneMask<const N: usize>(pub [u64; N]);

impl<const N: usize> LaneMask<N> {
    #[inline(always)]
    pub fn lane(self, i: usize) -> bool {
        self.0[i] != 0
    }
}

impl<const N: usize> Lanes<N> {
    /// The lanes where every vector of `a` holds the same bits as its partner in `b` (so -0.0 and
    /// 0.0 differ, and a NaN matches its own bits): the differences or-ed as integers and tested
    /// once, which compiles to plain vector integer operations.
    #[inline(always)]
    pub fn all_same_bits(a: &[Self], b: &[Self]) -> LaneMask<N> {
        let mut differ = [0u64; N];
        for (a, b) in a.iter().zip(b) {
            for i in 0..N {
                differ[i] |= a.0[i].to_bits() ^ b.0[i].to_bits();
            }
        }
        LaneMask(differ.map(|d| if d == 0 { u64::MAX } else { 0 }))
    }

    #[inline(always)]
    fn map2(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut out = [0.0; N];
        for i in 0..N {
            out[i] = f(self.0[i], other.0[i]);
        }
        Lanes(out)
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut out = [0.0; N];
        for i in 0..N {
            out[i] = f(self.0[i]);
        }
        Lanes(out)
    }
    #[inline(always)]
    fn compare(self, other: Self, f: impl Fn(f64, f64) -> bool) -> LaneMask<N> {
        let mut out = [0u64; N];
        for i in 0..N {
            out[i] = if f(self.0[i], other.0[i]) { u64::MAX } else { 0 };
        }
        LaneMask(out)
    }
    #[inline(always)]
    fn bits(self, f: impl Fn(u64) -> u64) -> Self {
        self.map(|v| f64::from_bits(f(v.to_bits())))
    }
}

macro_rules! lane_binop {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const N: usize> $trait for Lanes<N> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                self.map2(other, |a, b| a $op b)
            }
        }
    };
}
lane_binop!(Add, add, +);
lane_binop!(Sub, sub, -);
lane_binop!(Mul, mul, *);
lane_binop!(Div, div, /);

impl<const N: usize> Neg for Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

macro_rules! mask_binop {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const N: usize> $trait for LaneMask<N> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                let mut out = [0u64; N];
                for i in 0..N {
                    out[i] = self.0[i] $op other.0[i];
                }
                LaneMask(out)
            }
        }
    };
}
mask_binop!(BitAnd, bitand, &);
mask_binop!(BitOr, bitor, |);

impl<const N: usize> Not for LaneMask<N> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        LaneMask(self.0.map(|m| !m))
    }
}

impl<const N: usize> Mask for LaneMask<N> {
    #[inline(always)]
    fn splat(v: bool) -> Self {
        LaneMask([if v { u64::MAX } else { 0 }; N])
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0.iter().fold(0, |acc, m| acc | m) != 0
    }
}

const SIGN: u64 = 1 << 63;

impl<const N: usize> Real for Lanes<N> {
    type Mask = LaneMask<N>;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Lanes([v; N])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.bits(|b| b & !SIGN)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        self.map2(sign, |m, s| f64::from_bits((m.to_bits() & !SIGN) | (s.to_bits() & SIGN)))
    }
    #[inline(always)]
    fn sign_bit(self) -> LaneMask<N> {
        let mut out = [0u64; N];
        for i in 0..N {
            // Arithmetic shift spreads the sign bit over the lane.
            out[i] = ((self.0[i].to_bits() as i64) >> 63) as u64;
        }
        LaneMask(out)
    }
    #[inline(always)]
    fn lt(self, other: Self) -> LaneMask<N> {
        self.compare(other, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, other: Self) -> LaneMask<N> {
        self.compare(other, |a, b| a <= b)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> LaneMask<N> {
        self.compare(other, |a, b| a > b)
    }
    #[inline(always)]
    fn ge(self, other: Self) -> LaneMask<N> {
        self.compare(other, |a, b| a >= b)
    }
    #[inline(always)]
    fn select(mask: LaneMask<N>, a: Self, b: Self) -> Self {
        let mut out = [0.0; N];
        for i in 0..N {
            out[i] = f64::from_bits((a.0[i].to_bits() & mask.0[i]) | (b.0[i].to_bits() & !mask.0[i]));
        }
        Lanes(out)
    }
    #[inline(always)]
    fn exp2_int(self) -> Self {
        (self + Self::splat(EXP2_MAGIC)).bits(|b| b << 52)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trunc_and_exp2_match_std() {
        for v in [0.0, -0.0, 0.5, -0.5, 1.0, 1.5, -1.5, 2.999, -57.7, 58.49, 1e15 + 0.5, 4.6e15, -9.1e15, 1e300] {
            assert_eq!(Real::trunc(v).to_bits(), v.trunc().to_bits(), "trunc {v}");
            assert_eq!(Lanes::<2>([v, -v]).trunc().0.map(f64::to_bits), [v.trunc().to_bits(), (-v).trunc().to_bits()]);
        }
        for k in -1022..=1023 {
            let expected = 2f64.powi(k);
            assert_eq!(Real::exp2_int(k as f64), expected, "2^{k}");
            assert_eq!(Lanes::<4>::splat(k as f64).exp2_int().0, [expected; 4]);
        }
    }

    #[test]
    fn masks_and_signs() {
        let x = Lanes([-0.0, 0.0, -2.0, 3.0]);
        assert_eq!(x.sign_bit(), LaneMask([u64::MAX, 0, u64::MAX, 0]));
        assert_eq!(Lanes::splat(1.5).copysign(x).0, [-1.5, 1.5, -1.5, 1.5]);
        assert_eq!(x.abs().0.map(f64::to_bits), [0.0f64.to_bits(), 0.0f64.to_bits(), 2.0f64.to_bits(), 3.0f64.to_bits()]);
        let m = x.gt(Lanes::splat(0.0));
        assert_eq!(Lanes::select(m, Lanes::splat(1.0), Lanes::splat(7.0)).0, [7.0, 7.0, 7.0, 1.0]);
        assert!(m.any() && !(!m & m).any());
        let (a, b) = ([x, Lanes([f64::NAN, 1.0, 2.0, 3.0])], [Lanes([0.0, 0.0, -2.0, 3.0]), Lanes([f64::NAN, 1.0, 2.0, 3.5])]);
        assert_eq!(Lanes::all_same_bits(&a, &b), LaneMask([0, u64::MAX, u64::MAX, 0]), "-0 is not 0; NaN is its own bits; 3.5 is not 3");
        assert_eq!(Lanes::all_same_bits(&a[..1], &b[..1]), LaneMask([0, u64::MAX, u64::MAX, u64::MAX]));
    }
}

/// `x.floor()` of one `f64`, the same bits for every `x`, without the library call that baseline
/// x86-64 (no SSE4.1 `roundsd`) makes of `floor`: the grid walk takes several floors per ray.
/// [`Real::floor`] (built on [`Real::trunc`]: exact, and keeps the sign of a zero).
#[inline(always)]
pub fn floor(x: f64) -> f64 {
    <f64 as Real>::floor(x)
}

#[cfg(test)]
mod floor_tests {
    use super::Real;

    #[test]
    fn floor_is_the_library_floor_bit_for_bit() {
        let mut specials = vec![0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 2.5, -2.5, 1e-300, -1e-300, 4_503_599_627_370_495.5, -4_503_599_627_370_495.5];
        specials.extend([
            4.5e15,
            -4.5e15,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            f64::NAN,
        ]);
        let mut rng = crate::rng::ModelRng::from_seed(1);
        specials.extend((0..100_000).map(|_| rng.symmetric(1000.0)));
        specials.extend((0..10_000).map(|_| f64::from_bits(rng.uniform(0.0, u64::MAX as f64) as u64)));
        for x in specials.iter().copied() {
            let (a, b) = (super::floor(x), x.floor());
            assert!(a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()), "{x:e}: {a:e} vs {b:e}");
        }
        // Side by side, the same bits per lane.
        for x in specials.chunks_exact(3) {
            let lanes = super::Lanes::<3>([x[0], x[1], x[2]]).floor().0.map(f64::to_bits);
            assert_eq!(lanes, [x[0], x[1], x[2]].map(|v| super::floor(v).to_bits()), "{x:?}");
        }
    }
}
