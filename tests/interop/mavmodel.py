"""The controller side of the model in pure Python, operation for operation as mavteam-core computes it,
so that a Python peer flying a MAV produces the same commands bit for bit.

IEEE doubles make +, -, *, / and sqrt identical in Python and Rust when done in the same order; the
order here follows core/src/kernel.rs (glam's DQuat/DVec3 formulas, musl's functions). tanh is a
port of the `libm` crate's (musl's) tanh and expm1, because CPython's math.tanh (the platform libm)
differs from it in the last bit for about 2% of arguments. For Tables II and IV this port takes
atan2/asin angles, where the Rust model compares the pose's vectors against the edges' sines and
cosines (docs/model.md, "Discretisation without angles"); the two bin alike except within rounding
(~1e-13 degrees) of an edge.
"""

import math
import struct

GENE_COUNT = 29
RAD_TO_DEG = 180.0 / math.pi


def _bits(x):
    return struct.unpack("<Q", struct.pack("<d", x))[0]


def _from_bits(b):
    return struct.unpack("<d", struct.pack("<Q", b))[0]


# --- libm (musl / FreeBSD msun) expm1 and tanh ---------------------------------------------------
_O_THRESHOLD = 7.09782712893383973096e+02
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INVLN2 = 1.44269504088896338700e+00
_Q1 = -3.33333333333331316428e-02
_Q2 = 1.58730158725481460165e-03
_Q3 = -7.93650757867487942473e-05
_Q4 = 4.00821782732936239552e-06
_Q5 = -2.01099218183624371326e-07


def expm1(x):
    ui = _bits(x)
    hx = (ui >> 32) & 0x7FFFFFFF
    sign = ui >> 63
    if hx >= 0x4043687A:
        if math.isnan(x):
            return x
        if sign:
            return -1.0
        if x > _O_THRESHOLD:
            return x * _from_bits(0x7FE0000000000000)
    if hx > 0x3FD62E42:
        if hx < 0x3FF0A2B2:
            if sign == 0:
                hi, lo, k = x - _LN2_HI, _LN2_LO, 1
            else:
                hi, lo, k = x + _LN2_HI, -_LN2_LO, -1
        else:
            k = int(_INVLN2 * x + (-0.5 if sign else 0.5))
            t = float(k)
            hi = x - t * _LN2_HI
            lo = t * _LN2_LO
        x = hi - lo
        c = (hi - x) - lo
    elif hx < 0x3C900000:
        return x
    else:
        c = 0.0
        k = 0
    hfx = 0.5 * x
    hxs = x * hfx
    r1 = 1.0 + hxs * (_Q1 + hxs * (_Q2 + hxs * (_Q3 + hxs * (_Q4 + hxs * _Q5))))
    t = 3.0 - r1 * hfx
    e = hxs * ((r1 - t) / (6.0 - x * t))
    if k == 0:
        return x - (x * e - hxs)
    e = x * (e - c) - c
    e -= hxs
    if k == -1:
        return 0.5 * (x - e) - 0.5
    if k == 1:
        if x < -0.25:
            return -2.0 * (e - (x + 0.5))
        return 1.0 + 2.0 * (x - e)
    twopk = _from_bits((0x3FF + k) << 52)
    if not (0 <= k <= 56):
        y = x - e + 1.0
        y = y * 2.0 * _from_bits(0x7FE0000000000000) if k == 1024 else y * twopk
        return y - 1.0
    uf = _from_bits((0x3FF - k) << 52)
    if k < 20:
        return (x - e + (1.0 - uf)) * twopk
    return (x - (e + uf) + 1.0) * twopk


def tanh(x):
    ui = _bits(x)
    sign = ui >> 63
    ui &= 0x7FFFFFFFFFFFFFFF
    x = _from_bits(ui)
    w = ui >> 32
    if w > 0x3FE193EA:
        if w > 0x40340000:
            t = 1.0 - 0.0 / x if x != 0 else 1.0
        else:
            t = expm1(2.0 * x)
            t = 1.0 - 2.0 / (t + 2.0)
    elif w > 0x3FD058AE:
        t = expm1(2.0 * x)
        t = t / (t + 2.0)
    elif w >= 0x00100000:
        t = expm1(-2.0 * x)
        t = -t / (t + 2.0)
    else:
        t = x
    return -t if sign else t


# --- glam's DQuat * DVec3 and DVec3 ---------------------------------------------------------------
def _dot(a, b):
    return (a[0] * b[0] + a[1] * b[1]) + a[2] * b[2]


def _cross(a, b):
    return (a[1] * b[2] - b[1] * a[2], a[2] * b[0] - b[2] * a[0], a[0] * b[1] - b[0] * a[1])


def rotate(q, v):
    """glam DQuat::mul_vec3; q = (x, y, z, w)."""
    w = q[3]
    b = (q[0], q[1], q[2])
    b2 = _dot(b, b)
    s = w * w - b2
    t = _dot(v, b) * 2.0
    c = _cross(b, v)
    u = w * 2.0
    return tuple((v[i] * s + b[i] * t) + c[i] * u for i in range(3))


# --- sensors (Tables I-IV), core/src/sensors.rs ---------------------------------------------------
_PSI_ROWS = [(33.75, 0b0011), (56.25, 0b0010), (78.75, 0b0110), (101.25, 0b0111), (123.75, 0b0101), (146.25, 0b0100),
             (168.75, 0b1100), (191.25, 0b1101), (213.75, 0b1111), (236.25, 0b1110), (258.75, 0b1010), (281.25, 0b1011),
             (303.75, 0b1001), (326.25, 0b1000), (348.75, 0b1000)]
_DH_EDGES = [73.5, 132.0, 190.5, 249.0, 307.5, 366.0, 424.5, 483.0, 541.5, 584.0]
_ATT_EDGES = [18.0, 36.0, 54.0, 72.0, 90.0, 108.0, 126.0, 144.0, 162.0, 180.0]


def _bits4(code):
    return [(code >> 3) & 1, (code >> 2) & 1, (code >> 1) & 1, code & 1]


def gray_paper_table(psi):
    if psi <= 11.25:
        return _bits4(0)
    if psi >= 348.75:
        return _bits4(1)
    for upper, code in _PSI_ROWS:
        if psi <= upper:
            return _bits4(code)
    return _bits4(1)


def discretise_distance(d):
    if d <= 15.0:
        return 1.0
    for k in range(1, 18):
        if d <= 15.0 + 76.19 * float(k):
            return float(20 - k) / 20.0
    return 0.10


def _symmetric_tenths(x, dead, edges):
    m = abs(x)
    if m <= dead:
        return 0.0
    k = next((i + 1 for i, e in enumerate(edges) if m <= e), 10)
    return math.copysign(float(k) / 10.0, x)


def inputs(position, q, target):
    """The 8 network inputs for a pose (position GU, quaternion (x, y, z, w)) and a target centre."""
    f = rotate(q, (1.0, 0.0, 0.0))
    left = rotate(q, (0.0, 1.0, 0.0))
    up = rotate(q, (0.0, 0.0, 1.0))
    tt = tuple(target[i] - position[i] for i in range(3))
    cross = f[0] * tt[1] - f[1] * tt[0]
    dot = f[0] * tt[0] + f[1] * tt[1]
    psi = math.atan2(cross, dot) * RAD_TO_DEG
    psi = psi + 360.0 if psi < 0.0 else psi
    if psi >= 360.0:
        psi = 0.0
    pitch = math.asin(max(-1.0, min(1.0, f[2]))) * RAD_TO_DEG
    roll = math.atan2(left[2], up[2]) * RAD_TO_DEG
    delta_h = target[2] - position[2]
    diff = tuple(position[i] - target[i] for i in range(3))
    distance = math.sqrt(_dot(diff, diff))
    g = gray_paper_table(psi)
    return [float(g[0]), float(g[1]), float(g[2]), float(g[3]), _symmetric_tenths(pitch, 2.0, _ATT_EDGES),
            _symmetric_tenths(roll, 2.0, _ATT_EDGES), _symmetric_tenths(delta_h, 15.0, _DH_EDGES), discretise_distance(distance)]


def act(genes, x):
    """core/src/controller.rs Network::act: (yaw, pitch, roll, detonate)."""
    assert len(genes) == GENE_COUNT

    def weighted(first, bias):
        s = 0.0
        for w, xi in zip(genes[first:first + 8], x):
            s += w * xi
        return s + genes[25 + bias]

    detonate = genes[24] * x[7] + genes[28] > 0.0
    return tanh(weighted(0, 0)), tanh(weighted(8, 1)), tanh(weighted(16, 2)), detonate
