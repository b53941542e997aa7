//! The model's arithmetic, written once over [`Real`] and used by every path: the scalar
//! [`crate::episode::World::step`] (the evolver's reference path, the sim node, the DDS controller's
//! inputs) and the batched [`crate::batch`] runner, N episodes per instruction.
//!
//! Nothing here is an approximation of the functions used before it existed: the rotation sine and
//! cosine are musl's `__sin`/`__cos` kernels (what `libm::sincos` runs for |x| <= pi/4), tanh is
//! musl's `tanh` with its `expm1`, branches turned into lane selects, and the quaternion and vector
//! formulas are glam's, operation for operation. Results are the same bits as `libm`/`glam`; the
//! tests below check that on millions of arguments. The only change of definition is in the
//! discretisation: Tables II and IV compare the pose's vectors against precomputed sines and cosines
//! of the table edges instead of computing angles with atan2/asin (see [`crate::sensors::TableEdges`]);
//! the two agree except within rounding of an edge.

use glam::{DQuat, DVec3};

use crate::architecture::{GeneLayout, DISTANCE_INPUT};
use crate::lanes::Real;
use crate::sensors::{TableEdges, INPUT_COUNT};

/// A 3-vector of lanes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct V3<R> {
    pub x: R,
    pub y: R,
    pub z: R,
}

/// A quaternion of lanes, body (FLU) to world (ENU).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quat<R> {
    pub x: R,
    pub y: R,
    pub z: R,
    pub w: R,
}

// By-value helpers named after the operations they are, kept as methods (not operator traits) so the
// kernel's formulas read in glam's operation order.
#[allow(clippy::should_implement_trait)]
impl<R: Real> V3<R> {
    #[inline(always)]
    pub fn splat(x: f64, y: f64, z: f64) -> Self {
        V3 { x: R::splat(x), y: R::splat(y), z: R::splat(z) }
    }
    #[inline(always)]
    pub fn sub(self, o: Self) -> Self {
        V3 { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }
    #[inline(always)]
    pub fn add(self, o: Self) -> Self {
        V3 { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }
    #[inline(always)]
    pub fn scale(self, s: R) -> Self {
        V3 { x: self.x * s, y: self.y * s, z: self.z * s }
    }
    /// glam's `DVec3::dot`: (x*x' + y*y') + z*z'.
    #[inline(always)]
    pub fn dot(self, o: Self) -> R {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// glam's `DVec3::cross`.
    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        V3 { x: self.y * o.z - o.y * self.z, y: self.z * o.x - o.z * self.x, z: self.x * o.y - o.x * self.y }
    }
    #[inline(always)]
    pub fn select(mask: R::Mask, a: Self, b: Self) -> Self {
        V3 { x: R::select(mask, a.x, b.x), y: R::select(mask, a.y, b.y), z: R::select(mask, a.z, b.z) }
    }
}

impl From<DVec3> for V3<f64> {
    fn from(v: DVec3) -> Self {
        V3 { x: v.x, y: v.y, z: v.z }
    }
}

impl From<V3<f64>> for DVec3 {
    fn from(v: V3<f64>) -> Self {
        DVec3::new(v.x, v.y, v.z)
    }
}

impl From<DQuat> for Quat<f64> {
    fn from(q: DQuat) -> Self {
        Quat { x: q.x, y: q.y, z: q.z, w: q.w }
    }
}

impl From<Quat<f64>> for DQuat {
    fn from(q: Quat<f64>) -> Self {
        DQuat::from_xyzw(q.x, q.y, q.z, q.w)
    }
}

/// glam's `DVec3::distance`: sqrt of the squared length of a - b.
#[inline(always)]
pub fn distance<R: Real>(a: V3<R>, b: V3<R>) -> R {
    let d = a.sub(b);
    d.dot(d).sqrt()
}

#[allow(clippy::should_implement_trait)]
impl<R: Real> Quat<R> {
    /// glam's `DQuat::mul_quat` (self * rhs).
    #[inline(always)]
    pub fn mul(self, rhs: Self) -> Self {
        let (x0, y0, z0, w0) = (self.x, self.y, self.z, self.w);
        let (x1, y1, z1, w1) = (rhs.x, rhs.y, rhs.z, rhs.w);
        Quat {
            x: w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1,
            y: w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1,
            z: w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1,
            w: w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1,
        }
    }

    /// glam's `DQuat::normalize`: times 1 / sqrt(((x*x + y*y) + z*z) + w*w).
    #[inline(always)]
    pub fn normalize(self) -> Self {
        let length = (self.x * self.x + self.y * self.y + self.z * self.z + self.w * self.w).sqrt();
        let recip = R::splat(1.0) / length;
        Quat { x: self.x * recip, y: self.y * recip, z: self.z * recip, w: self.w * recip }
    }

    /// glam's `DQuat::mul_vec3`.
    #[inline(always)]
    pub fn rotate(self, v: V3<R>) -> V3<R> {
        let w = self.w;
        let b = V3 { x: self.x, y: self.y, z: self.z };
        let b2 = b.dot(b);
        v.scale(w * w - b2).add(b.scale(v.dot(b) * R::splat(2.0))).add(b.cross(v).scale(w * R::splat(2.0)))
    }

    #[inline(always)]
    pub fn select(mask: R::Mask, a: Self, b: Self) -> Self {
        Quat { x: R::select(mask, a.x, b.x), y: R::select(mask, a.y, b.y), z: R::select(mask, a.z, b.z), w: R::select(mask, a.w, b.w) }
    }

    /// A rotation of `angle_rad` about the unit `axis`: (axis * sin(angle/2), cos(angle/2)).
    #[inline(always)]
    fn about_axis(axis: [f64; 3], angle_rad: R) -> Self {
        let (s, c) = sincos_quarter_turn(angle_rad * R::splat(0.5));
        Quat { x: R::splat(axis[0]) * s, y: R::splat(axis[1]) * s, z: R::splat(axis[2]) * s, w: c }
    }
}

/// The body axes the model reads: the nose (forward, world frame) and the world-z components of the
/// left wing and the up axis (for roll).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axes<R> {
    pub forward: V3<R>,
    pub left_z: R,
    pub up_z: R,
}

/// Body axes of an attitude, each as glam's `attitude * axis`.
#[inline(always)]
pub fn axes<R: Real>(attitude: Quat<R>) -> Axes<R> {
    Axes {
        forward: attitude.rotate(V3::splat(1.0, 0.0, 0.0)),
        left_z: attitude.rotate(V3::splat(0.0, 1.0, 0.0)).z,
        up_z: attitude.rotate(V3::splat(0.0, 0.0, 1.0)).z,
    }
}

/// One step's rotation: yaw, then pitch, then roll about the body axes as they stand after the
/// previous one (FLU angles, radians; [`crate::flight::paper_to_flu`] gives them), renormalised.
#[inline(always)]
pub fn rotate_body<R: Real>(attitude: Quat<R>, about_x_rad: R, about_y_rad: R, about_z_rad: R) -> Quat<R> {
    apply_turn(attitude, &turn(about_x_rad, about_y_rad, about_z_rad))
}

/// The three body-axis rotations of a step, (yaw about z, pitch about y, roll about x): a function
/// of the command alone, so a caller may keep it while the command stays the same.
#[inline(always)]
pub fn turn<R: Real>(about_x_rad: R, about_y_rad: R, about_z_rad: R) -> [Quat<R>; 3] {
    [Quat::about_axis([0.0, 0.0, 1.0], about_z_rad), Quat::about_axis([0.0, 1.0, 0.0], about_y_rad), Quat::about_axis([1.0, 0.0, 0.0], about_x_rad)]
}

/// `((attitude * yaw) * pitch) * roll`, renormalised.
#[inline(always)]
pub fn apply_turn<R: Real>(attitude: Quat<R>, turn: &[Quat<R>; 3]) -> Quat<R> {
    attitude.mul(turn[0]).mul(turn[1]).mul(turn[2]).normalize()
}

/// Upper end of the arguments [`sincos_quarter_turn`] serves exactly: musl's |x| <~ pi/4 branch
/// (high word <= 0x3fe921fb). Half of a 90 degree turn is inside it.
pub const SINCOS_LIMIT_RAD: f64 = 0.785_398_185_253_143_3;

/// `libm::sincos(x)` for |x| <= [`SINCOS_LIMIT_RAD`], bit for bit: musl's `__sin(x, 0, 0)` and
/// `__cos(x, 0)`, and (x, 1) below 2^-27 * sqrt(2) as musl returns.
// musl's constants, digit for digit as its source writes them.
#[allow(clippy::excessive_precision)]
#[inline(always)]
pub fn sincos_quarter_turn<R: Real>(x: R) -> (R, R) {
    const S1: f64 = -1.666_666_666_666_663_243_48e-1;
    const S2: f64 = 8.333_333_333_322_489_461_24e-3;
    const S3: f64 = -1.984_126_982_985_794_931_34e-4;
    const S4: f64 = 2.755_731_370_707_006_767_89e-6;
    const S5: f64 = -2.505_076_025_340_686_341_95e-8;
    const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    const C1: f64 = 4.166_666_666_666_660_190_37e-2;
    const C2: f64 = -1.388_888_888_887_410_957_49e-3;
    const C3: f64 = 2.480_158_728_947_672_941_78e-5;
    const C4: f64 = -2.755_731_435_139_066_330_35e-7;
    const C5: f64 = 2.087_572_321_298_174_827_90e-9;
    const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    let k = R::splat;
    let z = x * x;
    let w = z * z;
    let r = k(S2) + z * (k(S3) + z * k(S4)) + z * w * (k(S5) + z * k(S6));
    let v = z * x;
    let sin = x + v * (k(S1) + z * r);
    let r = z * (k(C1) + z * (k(C2) + z * k(C3))) + w * w * (k(C4) + z * (k(C5) + z * k(C6)));
    let hz = k(0.5) * z;
    let one_minus_hz = k(1.0) - hz;
    let cos = one_minus_hz + (((k(1.0) - one_minus_hz) - hz) + (z * r - x * k(0.0)));
    // |x| < 2^-27 * sqrt(2): high word < 0x3e46a09e.
    let tiny = x.abs().lt(k(f64::from_bits(0x3e46_a09e_0000_0000)));
    (R::select(tiny, x, sin), R::select(tiny, k(1.0), cos))
}

/// `libm::tanh(x)`, bit for bit, for every finite x: musl's branches (|x| > 20, > log(3)/2,
/// > log(5/3)/2, normal, subnormal) evaluated as selects around one shared expm1.
#[inline(always)]
pub fn tanh<R: Real>(x: R) -> R {
    let k = R::splat;
    let a = x.abs();
    // musl compares the high word w of |x|; `w > H` is `|x| >= bits((H + 1) << 32)`.
    let above_log3_half = a.ge(k(f64::from_bits(0x3fe1_93eb_0000_0000)));
    let above_20 = a.ge(k(f64::from_bits(0x4034_0001_0000_0000)));
    let above_log53_half = a.ge(k(f64::from_bits(0x3fd0_58af_0000_0000)));
    let normal = a.ge(k(f64::MIN_POSITIVE));
    let arg = R::select(above_log53_half, k(2.0) * a, k(-2.0) * a);
    let t = expm1_for_tanh(arg);
    // The three branches divide by the same t + 2: one division with the branch's numerator
    // (2, t or -t) gives each branch's quotient exactly.
    let numerator = R::select(above_log3_half, k(2.0), R::select(above_log53_half, t, -t));
    let quotient = numerator / (t + k(2.0));
    let magnitude = R::select(above_log3_half, R::select(above_20, k(1.0), k(1.0) - quotient), R::select(normal, quotient, a));
    R::select(x.sign_bit(), -magnitude, magnitude)
}

/// `libm::expm1(x)`, bit for bit, on the arguments tanh passes it: x in [-0.52, 40.1] (and any
/// x >= -0.5 ln 2 up to 56 ln 2 + ...; the huge/negative-huge early returns are not reproduced).
// musl's constants, digit for digit as its source writes them (INVLN2 is log2(e)).
#[allow(clippy::excessive_precision, clippy::approx_constant)]
#[inline(always)]
fn expm1_for_tanh<R: Real>(x: R) -> R {
    const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
    const INVLN2: f64 = 1.442_695_040_888_963_387_00e0;
    const Q1: f64 = -3.333_333_333_333_313_164_28e-2;
    const Q2: f64 = 1.587_301_587_254_814_601_65e-3;
    const Q3: f64 = -7.936_507_578_674_879_424_73e-5;
    const Q4: f64 = 4.008_217_827_329_362_395_52e-6;
    const Q5: f64 = -2.010_992_181_836_243_713_26e-7;
    let c = R::splat;
    let a = x.abs();
    let negative = x.sign_bit();
    // |x| > 0.5 ln2 (high word > 0x3fd62e42): reduce by k ln2.
    let reduce = a.ge(c(f64::from_bits(0x3fd6_2e43_0000_0000)));
    // and |x| < 1.5 ln2 (high word < 0x3ff0a2b2): k = +-1.
    let unit_k = a.lt(c(f64::from_bits(0x3ff0_a2b2_0000_0000)));
    let signed_one = R::select(negative, c(-1.0), c(1.0));
    let rounded_k = (c(INVLN2) * x + c(0.5).copysign(x)).trunc();
    let k = R::select(reduce, R::select(unit_k, signed_one, rounded_k), c(0.0));
    let hi = R::select(unit_k, x - signed_one * c(LN2_HI), x - k * c(LN2_HI));
    let lo = k * c(LN2_LO);
    let reduced = hi - lo;
    let xr = R::select(reduce, reduced, x);
    let carry = R::select(reduce, (hi - reduced) - lo, c(0.0));
    // |x| < 2^-54 (high word < 0x3c900000): expm1(x) = x.
    let tiny = a.lt(c(f64::from_bits(0x3c90_0000_0000_0000)));

    let hfx = c(0.5) * xr;
    let hxs = xr * hfx;
    let r1 = c(1.0) + hxs * (c(Q1) + hxs * (c(Q2) + hxs * (c(Q3) + hxs * (c(Q4) + hxs * c(Q5)))));
    let t = c(3.0) - r1 * hfx;
    let e0 = hxs * ((r1 - t) / (c(6.0) - xr * t));
    let k_zero = xr - (xr * e0 - hxs);
    let e = xr * (e0 - carry) - carry - hxs;
    let k_minus_one = c(0.5) * (xr - e) - c(0.5);
    let k_one = R::select(xr.lt(c(-0.25)), c(-2.0) * (e - (xr + c(0.5))), c(1.0) + c(2.0) * (xr - e));
    let two_pow_k = k.exp2_int();
    let two_pow_minus_k = (-k).exp2_int();
    let far = (xr - e + c(1.0)) * two_pow_k - c(1.0);
    let below_20 = (xr - e + (c(1.0) - two_pow_minus_k)) * two_pow_k;
    let from_20 = (xr - (e + two_pow_minus_k) + c(1.0)) * two_pow_k;
    let general = R::select(k.le(c(-2.0)) | k.gt(c(56.0)), far, R::select(k.lt(c(20.0)), below_20, from_20));
    let by_k = R::select(
        k.ge(c(0.0)) & k.le(c(0.0)),
        k_zero,
        R::select(k.ge(c(-1.0)) & k.le(c(-1.0)), k_minus_one, R::select(k.ge(c(1.0)) & k.le(c(1.0)), k_one, general)),
    );
    R::select(tiny & !reduce, x, by_k)
}

/// `value` beyond `edge`: `>=` for an inclusive edge, else `>`.
#[inline(always)]
fn beyond<R: Real>(value: R, edge: R, inclusive: bool) -> R::Mask {
    if inclusive {
        value.ge(edge)
    } else {
        value.gt(edge)
    }
}

/// Number of `edges` that `magnitude` lies beyond (strictly), as a lane count 0.0..=len.
#[inline(always)]
fn count_beyond<R: Real>(magnitude: R, edges: &[f64]) -> R {
    let mut count = R::splat(0.0);
    for &e in edges {
        count = count + R::one_where(magnitude.gt(R::splat(e)));
    }
    count
}

/// Number of angle edges (given by their sine and cosine) that the angle of the vector
/// (cos_part, sin_part) with sin_part >= 0 lies beyond, strictly: the sign of the cross product.
#[inline(always)]
fn count_angles_beyond<R: Real>(cos_part: R, sin_part: R, edges: &[(f64, f64)]) -> R {
    let mut count = R::splat(0.0);
    for &(sin_e, cos_e) in edges {
        count = count + R::one_where((sin_part * R::splat(cos_e) - cos_part * R::splat(sin_e)).gt(R::splat(0.0)));
    }
    count
}

/// `0.0` for bin 0, else `sign * bin / 10` (Tables III and IV's tenths).
#[inline(always)]
fn signed_tenths<R: Real>(bin: R, sign: R) -> R {
    R::select(bin.gt(R::splat(0.0)), (bin / R::splat(10.0)).copysign(sign), R::splat(0.0))
}

/// The 8 discretised inputs (Tables I-IV, network order `[gray0..3, pitch, roll, delta_h,
/// distance]`) of a MAV at `position` with body `axes`, for a target centre; and the centre
/// distance, GU.
#[inline(always)]
pub fn sense<R: Real>(position: V3<R>, axes: &Axes<R>, target: V3<R>, tables: &TableEdges) -> ([R; INPUT_COUNT], R) {
    let zero = R::splat(0.0);
    let f = axes.forward;
    // Table II: the angle psi from the nose's ground projection to the target's, counter-clockwise.
    let to_target = target.sub(position);
    let cross = f.x * to_target.y - f.y * to_target.x;
    let dot = f.x * to_target.x + f.y * to_target.y;
    let right_half = cross.lt(zero);
    let unsigned_cross = cross.abs();
    let mut gray = tables.psi_first_code.map(R::splat);
    for pair in &tables.psi_pairs {
        // The pair's left edge psi_j (< 180) and right edge 360 - psi_j share the test of the unsigned
        // angle (dot, |cross|) against psi_j: its cross product s. Left of the nose, psi is beyond
        // psi_j when s > 0; right of it, psi = 360 - unsigned angle is beyond 360 - psi_j when s < 0.
        let s = unsigned_cross * R::splat(pair.cos) - dot * R::splat(pair.sin);
        let left_edge_beyond = right_half | beyond(s, zero, pair.left.inclusive);
        let right_edge_beyond = right_half & beyond(-s, zero, pair.right.inclusive);
        for (edge, is_beyond) in [(&pair.left, left_edge_beyond), (&pair.right, right_edge_beyond)] {
            for &(bit, toggle) in edge.toggles() {
                gray[bit] = gray[bit] + R::select(is_beyond, R::splat(toggle), zero);
            }
        }
    }
    // Table IV, pitch: |pitch| beyond an edge e < 90 degrees is |forward.z| > sin(e).
    let pitch_bin = count_beyond(f.z.abs(), &tables.pitch_sines);
    // Table IV, roll: the angle of (up.z, |left.z|) against each edge.
    let roll_bin = count_angles_beyond(axes.up_z, axes.left_z.abs(), &tables.roll_edges);
    // Table III.
    let delta_h = target.z - position.z;
    let delta_h_bin = count_beyond(delta_h.abs(), &tables.delta_h_edges);
    // Table I.
    // |target - position| has the bits of glam's position.distance(target): (-d)^2 = d^2 exactly.
    let distance_gu = to_target.dot(to_target).sqrt();
    let distance_bin = count_beyond(distance_gu, &tables.distance_edges);
    let distance_level = (R::splat(20.0) - distance_bin) / R::splat(20.0);
    (
        [
            gray[0],
            gray[1],
            gray[2],
            gray[3],
            signed_tenths(pitch_bin, f.z),
            signed_tenths(roll_bin, axes.left_z),
            signed_tenths(delta_h_bin, delta_h),
            distance_level,
        ],
        distance_gu,
    )
}

/// Network outputs of one step: yaw, pitch, roll in [-1, 1] (paper signs), the detonation mask and
/// the self-organised signal in [-1, 1] (0 for an architecture without it).
#[derive(Debug, Clone, Copy)]
pub struct Outputs<R: Real> {
    pub yaw: R,
    pub pitch: R,
    pub roll: R,
    pub detonate: R::Mask,
    pub signal: R,
}

/// The paper's network (Fig. 3) on G genes, I inputs and H hidden units (layout in
/// [`crate::architecture`]; G = 29, I = 8, H = 0 is the paper's): yaw, pitch, roll =
/// tanh(0 + w0 x0 + ... + w(I-1) x(I-1) + bias + v0 h0 + ... + v(H-1) h(H-1)), summed in that
/// order; detonate when w x7 + bias > 0 (the distance input). Hidden unit j is
/// h_j = tanh(0 + u0 x0 + ... + bias), summed the same way; with H = 0 the sums are the
/// perceptron's, bit for bit. Signal-unit genes (section VI.C) are what the genes beyond the plain
/// and hidden layout make; the signal unit reads the inputs only.
#[inline(always)]
pub fn act<R: Real, const G: usize, const I: usize, const H: usize>(genes: &[R; G], x: &[R; I]) -> Outputs<R> {
    let layout = const { GeneLayout::of_units(I, G, H) };
    const { assert!(G == GeneLayout::of_units(I, G, H).count && GeneLayout::of_units(I, G, H).signals <= 1, "gene count of the layout") };
    let weighted = |first: usize, bias: usize| {
        let mut sum = R::splat(0.0);
        for i in 0..I {
            sum = sum + genes[first + i] * x[i];
        }
        sum + genes[bias]
    };
    // Plain loops around tanh: written through a closure calling tanh, this halved the batched
    // path (docs/performance.md, "A hidden layer"), most likely because the closure was not
    // inlined into the pools that carry the AVX-512 and AVX2 target features.
    let mut hidden = [R::splat(0.0); H];
    for (j, h) in hidden.iter_mut().enumerate() {
        let first = layout.hidden_unit(j);
        *h = tanh(weighted(first, first + I));
    }
    // Yaw, pitch, roll: their weighted inputs and bias, then each hidden unit's weight to them.
    let mut sums = [weighted(layout.yaw, layout.biases), weighted(layout.pitch, layout.biases + 1), weighted(layout.roll, layout.biases + 2)];
    for (j, h) in hidden.iter().enumerate() {
        for (k, sum) in sums.iter_mut().enumerate() {
            *sum = *sum + genes[layout.hidden_unit(j) + I + 1 + k] * *h; // after its weights and bias
        }
    }
    Outputs {
        yaw: tanh(sums[0]),
        pitch: tanh(sums[1]),
        roll: tanh(sums[2]),
        detonate: (genes[layout.detonation] * x[DISTANCE_INPUT] + genes[layout.biases + 3]).gt(R::splat(0.0)),
        signal: if layout.signals == 1 { tanh(weighted(layout.signal, layout.signal + I)) } else { R::splat(0.0) },
    }
}

/// The one conversion from the paper's angle signs to FLU body rotations, radians: the paper's
/// positive yaw (nose right) is a negative rotation about z, positive pitch (nose up) negative about
/// y, positive roll (right wing down) positive about x. Returns (about x, about y, about z).
#[inline(always)]
pub fn paper_to_flu_rad<R: Real>(yaw_deg: R, pitch_deg: R, roll_deg: R) -> (R, R, R) {
    let to_rad = R::splat(core::f64::consts::PI / 180.0);
    (roll_deg * to_rad, -(pitch_deg * to_rad), -(yaw_deg * to_rad))
}

/// A step's network outputs as FLU body rotations, radians: each output times `max_turn_deg`.
#[inline(always)]
pub fn flu_rotation<R: Real>(out: &Outputs<R>, max_turn_deg: f64) -> (R, R, R) {
    let turn = R::splat(max_turn_deg);
    paper_to_flu_rad(out.yaw * turn, out.pitch * turn, out.roll * turn)
}

/// Squared minimum distance between two points moving linearly a0->a1 and b0->b1 over one step.
#[inline(always)]
pub fn closest_approach_sq<R: Real>(a0: V3<R>, a1: V3<R>, b0: V3<R>, b1: V3<R>) -> R {
    let d0 = a0.sub(b0);
    let dv = a1.sub(a0).sub(b1.sub(b0));
    let dv2 = dv.dot(dv);
    let zero = R::splat(0.0);
    let one = R::splat(1.0);
    let raw = -d0.dot(dv) / dv2;
    // f64::clamp(0, 1): below 0 -> 0, above 1 -> 1.
    let clamped = R::select(raw.lt(zero), zero, R::select(raw.gt(one), one, raw));
    let t = R::select(dv2.gt(zero), clamped, zero);
    let d = d0.add(dv.scale(t));
    d.dot(d)
}

/// Inside the arena box [0, x] x [0, y] x [0, z], faces included.
#[inline(always)]
pub fn inside_box<R: Real>(p: V3<R>, extent: [f64; 3]) -> R::Mask {
    let zero = R::splat(0.0);
    p.x.ge(zero) & p.x.le(R::splat(extent[0])) & p.y.ge(zero) & p.y.le(R::splat(extent[1])) & p.z.ge(zero) & p.z.le(R::splat(extent[2]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::Lanes;
    use crate::rng::ModelRng;

    fn lanes_agree(xs: [f64; 4], f: impl Fn(f64) -> f64, g: impl Fn(Lanes<4>) -> Lanes<4>) {
        let scalar = xs.map(&f);
        let lanes = g(Lanes(xs)).0;
        assert_eq!(scalar.map(f64::to_bits), lanes.map(f64::to_bits), "{xs:?}");
    }

    #[test]
    fn tanh_is_libm_tanh_bit_for_bit() {
        let mut rng = ModelRng::from_seed(1);
        let mut special = vec![0.0, -0.0, 1e-310, -1e-310, f64::MIN_POSITIVE, 1e-17, -3e-9, 20.0, -20.0, 20.000001, 1e6, -1e300];
        for bits in
            [0x3fe1_93ea_ffff_ffffu64, 0x3fe1_93eb_0000_0000, 0x3fd0_58ae_ffff_ffff, 0x3fd0_58af_0000_0000, 0x4034_0000_ffff_ffff, 0x4034_0001_0000_0000]
        {
            special.push(f64::from_bits(bits));
            special.push(-f64::from_bits(bits));
        }
        let mut xs = special;
        for i in 0..2_000_000 {
            let scale = [0.01, 0.3, 1.0, 4.0, 25.0][i % 5];
            xs.push(rng.symmetric(scale));
        }
        for x in &xs {
            assert_eq!(tanh(*x).to_bits(), libm::tanh(*x).to_bits(), "tanh({x:e})");
        }
        for chunk in xs.chunks_exact(4) {
            lanes_agree([chunk[0], chunk[1], chunk[2], chunk[3]], libm::tanh, tanh);
        }
    }

    #[test]
    fn sincos_is_libm_sincos_bit_for_bit() {
        let mut rng = ModelRng::from_seed(2);
        let mut xs = vec![0.0, -0.0, 1e-9, -1e-9, 1.0e-8, 1.05e-8, SINCOS_LIMIT_RAD, -SINCOS_LIMIT_RAD, core::f64::consts::FRAC_PI_4];
        xs.push(f64::from_bits(0x3e46_a09e_0000_0000));
        xs.push(f64::from_bits(0x3e46_a09d_ffff_ffff));
        for i in 0..1_000_000 {
            let scale = [0.0087, 1e-6, 0.2, SINCOS_LIMIT_RAD][i % 4];
            xs.push(rng.symmetric(scale));
        }
        for x in &xs {
            let (s, c) = sincos_quarter_turn(*x);
            let (ls, lc) = libm::sincos(*x);
            assert_eq!((s.to_bits(), c.to_bits()), (ls.to_bits(), lc.to_bits()), "sincos({x:e})");
        }
        for chunk in xs.chunks_exact(4) {
            let x = [chunk[0], chunk[1], chunk[2], chunk[3]];
            lanes_agree(x, |v| libm::sincos(v).0, |v| sincos_quarter_turn(v).0);
            lanes_agree(x, |v| libm::sincos(v).1, |v| sincos_quarter_turn(v).1);
        }
    }

    #[test]
    fn quaternion_formulas_are_glams() {
        use glam::{DQuat, DVec3};
        let mut rng = ModelRng::from_seed(3);
        for _ in 0..100_000 {
            let mut r = || rng.symmetric(1.0);
            let a = DQuat::from_xyzw(r(), r(), r(), r()).normalize();
            let b = DQuat::from_xyzw(r(), r(), r(), r());
            let v = DVec3::new(r(), r(), r());
            let qa = Quat { x: a.x, y: a.y, z: a.z, w: a.w };
            let qb = Quat { x: b.x, y: b.y, z: b.z, w: b.w };
            let m = qa.mul(qb);
            let gm = a * b;
            assert_eq!([m.x, m.y, m.z, m.w].map(f64::to_bits), gm.to_array().map(f64::to_bits));
            let n = qb.normalize();
            assert_eq!([n.x, n.y, n.z, n.w].map(f64::to_bits), b.normalize().to_array().map(f64::to_bits));
            let rv = qa.rotate(V3 { x: v.x, y: v.y, z: v.z });
            assert_eq!([rv.x, rv.y, rv.z].map(f64::to_bits), (a * v).to_array().map(f64::to_bits));
            let ax = axes(qa);
            assert_eq!(ax.forward.x.to_bits(), (a * DVec3::X).x.to_bits());
            assert_eq!(ax.left_z.to_bits(), (a * DVec3::Y).z.to_bits());
            assert_eq!(ax.up_z.to_bits(), (a * DVec3::Z).z.to_bits());
        }
    }

    /// The comparisons against edge sines and cosines bin every pose as the degree tables of
    /// `sensors` do on the pose's angles (away from rounding distance of an edge).
    #[test]
    fn sense_agrees_with_the_degree_tables() {
        use crate::episode::{inputs, raw_inputs};
        use crate::sensors::{GrayCode, Inputs};
        use glam::{DQuat, DVec3};
        let mut rng = ModelRng::from_seed(4);
        for code in [GrayCode::PaperTable, GrayCode::Gray16] {
            for i in 0..200_000 {
                let mut r = |h: f64| rng.symmetric(h);
                let attitude = if i % 4 == 0 {
                    // Level, heading anywhere: pitch and roll exactly 0.
                    crate::flight::level_attitude(r(3.2))
                } else {
                    DQuat::from_xyzw(r(1.0), r(1.0), r(1.0), r(1.0)).normalize()
                };
                let position = DVec3::new(500.0 + r(500.0), 375.0 + r(375.0), 300.0 + r(300.0));
                let target = DVec3::new(500.0 + r(250.0), 375.0 + r(190.0), 15.0);
                let by_kernel = inputs(position, attitude, target, code);
                let by_degrees = Inputs::from_raw(&raw_inputs(position, attitude, target), code);
                assert_eq!(by_kernel, by_degrees, "{code:?} pose {i}: {position} {attitude} target {target}");
            }
        }
    }
}
