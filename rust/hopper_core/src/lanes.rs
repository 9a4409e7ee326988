//! One arithmetic for one system and for groups of systems stepped in SIMD lanes.
//!
//! The physics (dynamics, contact, integrator) is written once over [`Lane`]: `f64` for
//! one system, [`V`] for a group of 4 (AVX2) or 8 (AVX-512) systems, the width picked at
//! run time by pulp (`pulp::Arch`), with a one-lane portable fallback. Every lane
//! operation is the IEEE operation on each lane alone (no fused multiply-add, no
//! reassociation), branches are selects between values computed by the same
//! operations, and the lanes' sines and cosines are libm's to the bit
//! ([`Lane::sincos`], tested against `libm::sincos`). So a system's results do not depend
//! on the lane width, on the other systems in its group, or on the thread that runs it.

use core::ops::{Add, Div, Mul, Neg, Sub};

use std::sync::atomic::{AtomicUsize, Ordering};

use pulp::Simd;

use crate::math::Real;

/// A number for one system (`f64`) or for one group of systems (a SIMD vector).
pub trait Lane:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<Real, Output = Self>
    + Sub<Real, Output = Self>
    + Mul<Real, Output = Self>
    + Div<Real, Output = Self>
{
    /// Per-lane truth values.
    type Mask: Copy;
    /// Number of lanes.
    const LANES: usize;
    /// Lane `i` = `values[i]` for the first [`Self::LANES`] values (`self` supplies the type).
    fn with_lanes_of(self, values: &[Real; MAX_LANES]) -> Self;
    /// The lanes, in the first [`Self::LANES`] entries.
    fn to_array(self) -> [Real; MAX_LANES];
    /// The lanes of a mask, in the first [`Self::LANES`] entries.
    fn mask_to_array(mask: Self::Mask) -> [bool; MAX_LANES];
    /// `x` in every lane (`self` only supplies the lane type).
    fn splat(self, x: Real) -> Self;
    /// Square root, correctly rounded.
    fn sqrt(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// `self < other` (false where either is NaN).
    fn lt(self, other: Self) -> Self::Mask;
    /// `self <= other` (false where either is NaN).
    fn le(self, other: Self) -> Self::Mask;
    /// `yes` where `mask`, `no` elsewhere.
    fn select(mask: Self::Mask, yes: Self, no: Self) -> Self;
    /// Lane-wise and.
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// Lane-wise or.
    fn or(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// Lane-wise not.
    fn not(a: Self::Mask) -> Self::Mask;
    /// True in any lane.
    fn any(a: Self::Mask) -> bool;
    /// The magnitude of `self` with the sign of `sign`.
    fn copysign(self, sign: Self) -> Self;
    /// `(sin, cos)`, bit-identical to `libm::sincos` in every lane.
    fn sincos(self) -> (Self, Self);
    /// `2^e` for `e` the exponent of `self` (the bits of `self` but its exponent cleared).
    fn exponent_floor(self) -> Self;
}

impl Lane for Real {
    type Mask = bool;
    const LANES: usize = 1;
    #[inline(always)]
    fn with_lanes_of(self, values: &[Real; MAX_LANES]) -> Real {
        values[0]
    }
    #[inline(always)]
    fn to_array(self) -> [Real; MAX_LANES] {
        let mut out = [0.0; MAX_LANES];
        out[0] = self;
        out
    }
    #[inline(always)]
    fn mask_to_array(mask: bool) -> [bool; MAX_LANES] {
        let mut out = [false; MAX_LANES];
        out[0] = mask;
        out
    }
    #[inline(always)]
    fn splat(self, x: Real) -> Real {
        x
    }
    #[inline(always)]
    fn sqrt(self) -> Real {
        Real::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Real {
        Real::abs(self)
    }
    #[inline(always)]
    fn lt(self, other: Real) -> bool {
        self < other
    }
    #[inline(always)]
    fn le(self, other: Real) -> bool {
        self <= other
    }
    #[inline(always)]
    fn select(mask: bool, yes: Real, no: Real) -> Real {
        if mask {
            yes
        } else {
            no
        }
    }
    #[inline(always)]
    fn and(a: bool, b: bool) -> bool {
        a && b
    }
    #[inline(always)]
    fn or(a: bool, b: bool) -> bool {
        a || b
    }
    #[inline(always)]
    fn not(a: bool) -> bool {
        !a
    }
    #[inline(always)]
    fn any(a: bool) -> bool {
        a
    }
    #[inline(always)]
    fn copysign(self, sign: Real) -> Real {
        Real::copysign(self, sign)
    }
    #[inline(always)]
    fn sincos(self) -> (Real, Real) {
        // libm's fused sincos shares the argument reduction (std calls sin and cos
        // separately), and being pure Rust it gives the same bits on every platform.
        libm::sincos(self)
    }
    #[inline(always)]
    fn exponent_floor(self) -> Real {
        Real::from_bits(self.to_bits() & 0x7ff0_0000_0000_0000)
    }
}

/// `[f(0), f(1), …]`. Unlike `std::array::from_fn` it is always inlined, so that the
/// lane operations in `f` compile with the instruction set of the code that calls it.
#[inline(always)]
pub fn each<T: Copy, const N: usize>(mut f: impl FnMut(usize) -> T) -> [T; N] {
    let mut out = [f(0); N];
    for (i, o) in out.iter_mut().enumerate().skip(1) {
        *o = f(i);
    }
    out
}

/// A mask with lane `i` set where `a[i]` (`unit` only supplies the lane type).
#[inline(always)]
pub fn mask_from<T: Lane>(unit: T, a: &[bool; MAX_LANES]) -> T::Mask {
    unit.splat(0.0).lt(unit.with_lanes_of(&a.map(|b| if b { 1.0 } else { 0.0 })))
}

/// Most lanes of any instruction set here (AVX-512: 8 × f64).
pub const MAX_LANES: usize = 8;

/// A SIMD vector of `f64`, one lane per system, with the pulp token that operates on it.
#[derive(Clone, Copy)]
pub struct V<S: Simd> {
    simd: S,
    v: S::f64s,
}

/// Per-lane truth values of a [`V`].
#[derive(Clone, Copy)]
pub struct M<S: Simd> {
    simd: S,
    m: S::m64s,
}

impl<S: Simd> V<S> {
    /// Lane `i` = `values[i]` for the first [`Lane::LANES`] values.
    #[inline(always)]
    pub fn load(simd: S, values: &[Real; MAX_LANES]) -> V<S> {
        V { simd, v: bytemuck::pod_read_unaligned(bytemuck::cast_slice(&values[..S::F64_LANES])) }
    }

    /// `x` in every lane.
    #[inline(always)]
    pub fn splat_with(simd: S, x: Real) -> V<S> {
        V { simd, v: simd.splat_f64s(x) }
    }

    #[inline(always)]
    fn bits_and(self, mask: u64) -> V<S> {
        let s = self.simd;
        let b = s.and_u64s(s.transmute_u64s_f64s(self.v), s.splat_u64s(mask));
        V { simd: s, v: s.transmute_f64s_u64s(b) }
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $op:ident) => {
        impl<S: Simd> $tr for V<S> {
            type Output = V<S>;
            #[inline(always)]
            fn $f(self, o: V<S>) -> V<S> {
                V { simd: self.simd, v: self.simd.$op(self.v, o.v) }
            }
        }
        impl<S: Simd> $tr<Real> for V<S> {
            type Output = V<S>;
            #[inline(always)]
            fn $f(self, o: Real) -> V<S> {
                V { simd: self.simd, v: self.simd.$op(self.v, self.simd.splat_f64s(o)) }
            }
        }
    };
}
binop!(Add, add, add_f64s);
binop!(Sub, sub, sub_f64s);
binop!(Mul, mul, mul_f64s);
binop!(Div, div, div_f64s);

impl<S: Simd> Neg for V<S> {
    type Output = V<S>;
    #[inline(always)]
    fn neg(self) -> V<S> {
        V { simd: self.simd, v: self.simd.neg_f64s(self.v) }
    }
}

impl<S: Simd> Lane for V<S> {
    type Mask = M<S>;
    const LANES: usize = S::F64_LANES;
    #[inline(always)]
    fn with_lanes_of(self, values: &[Real; MAX_LANES]) -> V<S> {
        V::load(self.simd, values)
    }
    #[inline(always)]
    fn to_array(self) -> [Real; MAX_LANES] {
        let mut out = [0.0; MAX_LANES];
        bytemuck::cast_slice_mut(&mut out[..S::F64_LANES]).copy_from_slice(bytemuck::bytes_of(&self.v));
        out
    }
    #[inline(always)]
    fn mask_to_array(mask: M<S>) -> [bool; MAX_LANES] {
        let one = V::splat_with(mask.simd, 1.0);
        let ones = V::select(mask, one, one.splat(0.0)).to_array();
        each(|i| ones[i] != 0.0)
    }
    #[inline(always)]
    fn splat(self, x: Real) -> V<S> {
        V { simd: self.simd, v: self.simd.splat_f64s(x) }
    }
    #[inline(always)]
    fn sqrt(self) -> V<S> {
        V { simd: self.simd, v: self.simd.sqrt_f64s(self.v) }
    }
    #[inline(always)]
    fn abs(self) -> V<S> {
        V { simd: self.simd, v: self.simd.abs_f64s(self.v) }
    }
    #[inline(always)]
    fn lt(self, o: V<S>) -> M<S> {
        M { simd: self.simd, m: self.simd.less_than_f64s(self.v, o.v) }
    }
    #[inline(always)]
    fn le(self, o: V<S>) -> M<S> {
        M { simd: self.simd, m: self.simd.less_than_or_equal_f64s(self.v, o.v) }
    }
    #[inline(always)]
    fn select(mask: M<S>, yes: V<S>, no: V<S>) -> V<S> {
        V { simd: mask.simd, v: mask.simd.select_f64s(mask.m, yes.v, no.v) }
    }
    #[inline(always)]
    fn and(a: M<S>, b: M<S>) -> M<S> {
        M { simd: a.simd, m: a.simd.and_m64s(a.m, b.m) }
    }
    #[inline(always)]
    fn or(a: M<S>, b: M<S>) -> M<S> {
        M { simd: a.simd, m: a.simd.or_m64s(a.m, b.m) }
    }
    #[inline(always)]
    fn not(a: M<S>) -> M<S> {
        M { simd: a.simd, m: a.simd.not_m64s(a.m) }
    }
    #[inline(always)]
    fn any(a: M<S>) -> bool {
        a.simd.first_true_m64s(a.m) < Self::LANES
    }
    #[inline(always)]
    fn copysign(self, sign: V<S>) -> V<S> {
        let s = self.simd;
        let mag = s.transmute_u64s_f64s(self.abs().v);
        let sgn = s.and_u64s(s.transmute_u64s_f64s(sign.v), s.splat_u64s(1 << 63));
        V { simd: s, v: s.transmute_f64s_u64s(s.or_u64s(mag, sgn)) }
    }
    #[inline(always)]
    fn sincos(self) -> (V<S>, V<S>) {
        sincos_lanes(self)
    }
    #[inline(always)]
    fn exponent_floor(self) -> V<S> {
        self.bits_and(0x7ff0_0000_0000_0000)
    }
}

// libm's (FreeBSD msun's) constants, bit for bit.
/// 1.5 / f64::EPSILON: adding and subtracting it rounds to an integer.
const TO_INT: Real = f64::from_bits(0x4338_0000_0000_0000);
const INV_PIO2: Real = f64::from_bits(0x3FE4_5F30_6DC9_C883);
const PIO2_1: Real = f64::from_bits(0x3FF9_21FB_5440_0000);
const PIO2_1T: Real = f64::from_bits(0x3DD0_B461_1A62_6331);
const PIO2_2: Real = f64::from_bits(0x3DD0_B461_1A60_0000);
const PIO2_2T: Real = f64::from_bits(0x3BA3_198A_2E03_7073);
const PIO2_3: Real = f64::from_bits(0x3BA3_198A_2E00_0000);
const PIO2_3T: Real = f64::from_bits(0x397B_839A_2520_49C1);
const S1: Real = f64::from_bits(0xBFC5_5555_5555_5549);
const S2: Real = f64::from_bits(0x3F81_1111_1110_F8A6);
const S3: Real = f64::from_bits(0xBF2A_01A0_19C1_61D5);
const S4: Real = f64::from_bits(0x3EC7_1DE3_57B1_FE7D);
const S5: Real = f64::from_bits(0xBE5A_E5E6_8A2B_9CEB);
const S6: Real = f64::from_bits(0x3DE5_D93A_5ACF_D57C);
const C1: Real = f64::from_bits(0x3FA5_5555_5555_554C);
const C2: Real = f64::from_bits(0xBF56_C16C_16C1_5177);
const C3: Real = f64::from_bits(0x3EFA_01A0_19CB_1590);
const C4: Real = f64::from_bits(0xBE92_7E4F_809C_52AD);
const C5: Real = f64::from_bits(0x3E21_EE9E_BDB4_B1C4);
const C6: Real = f64::from_bits(0xBDA8_FAE9_BE88_38D4);

/// The smallest non-negative double whose high word is `high`: libm branches on the
/// high word of |x|, and for non-negative doubles the bits are ordered like the values.
const fn high(high: u64) -> Real {
    f64::from_bits(high << 32)
}

/// `libm::sincos` in every lane, branch-free: libm's argument reduction (`rem_pio2`:
/// its fast paths for |x| ≲ 9π/4, its medium path with up to three rounds near
/// multiples of π/2) and kernels, each lane taking the value of the branch libm would
/// take. Arguments beyond 2²⁰ π/2 (or not finite) are rare here (every state component
/// is bounded, `state::BOUNDS`), and those lanes alone go through libm itself.
#[inline(always)]
pub fn sincos_lanes<L: Lane>(x: L) -> (L, L) {
    // Macros, not closures: a closure would be compiled without the lanes' instruction set.
    macro_rules! c {
        ($v:expr) => {
            x.splat($v)
        };
    }
    let ax = x.abs();
    macro_rules! within {
        ($h:expr) => {
            L::and(c!(high($h)).le(ax), ax.lt(c!(high($h + 1))))
        };
    }
    let tiny = ax.lt(c!(high(0x3e46a09e)));
    let small = ax.lt(c!(high(0x3fe921fc)));
    // rem_pio2: the fast paths up to 9π/4 but for the windows it sends to the medium path.
    let near_multiple = L::or(
        L::or(within!(0x3ff921fb), within!(0x400921fb)),
        L::or(within!(0x4012d97c), within!(0x401921fb)),
    );
    let fast = L::and(ax.lt(c!(high(0x401c463c))), L::not(near_multiple));
    let k = L::select(
        ax.lt(c!(high(0x4002d97d))),
        c!(1.0),
        L::select(
            ax.lt(c!(high(0x400f6a7b))),
            c!(2.0),
            L::select(ax.lt(c!(high(0x4015fdbd))), c!(3.0), c!(4.0)),
        ),
    )
    .copysign(x);
    let z = x - k * PIO2_1;
    let y0_fast = z - k * PIO2_1T;
    let y1_fast = (z - y0_fast) - k * PIO2_1T;
    // The medium path, where any lane needs it.
    let medium = L::and(L::not(small), L::not(fast));
    let (y0_med, y1_med, f_n) = if L::any(medium) { rem_pio2_medium(x, ax) } else { (y0_fast, y1_fast, k) };
    // The kernels, on x itself where |x| <= π/4.
    let y = L::select(small, x, L::select(fast, y0_fast, y0_med));
    let yt = L::select(small, c!(0.0), L::select(fast, y1_fast, y1_med));
    let n = L::select(small, c!(0.0), L::select(fast, k, f_n));
    let zz = y * y;
    let ww = zz * zz;
    let rs = c!(S2) + zz * (c!(S3) + zz * S4) + zz * ww * (c!(S5) + zz * S6);
    let v = zz * y;
    let sin_plain = y + v * (c!(S1) + zz * rs);
    let sin_tail = y - ((zz * (yt * 0.5 - v * rs) - yt) - v * S1);
    let s = L::select(small, sin_plain, sin_tail);
    let rc = zz * (c!(C1) + zz * (c!(C2) + zz * C3)) + ww * ww * (c!(C4) + zz * (c!(C5) + zz * C6));
    let hz = zz * 0.5;
    let wc = c!(1.0) - hz;
    let co = wc + (((c!(1.0) - wc) - hz) + (zz * rc - y * yt));
    // n & 3 from the integer-valued n: the fraction of n/4 is 0, 1/4, ±1/2 or -1/4.
    let q = n * 0.25;
    let frac = q - ((q + TO_INT) - TO_INT);
    let q1 = L::and(c!(0.25).le(frac), frac.le(c!(0.25)));
    let q2 = c!(0.5).le(frac.abs());
    let q3 = L::and(c!(-0.25).le(frac), frac.le(c!(-0.25)));
    let sin = L::select(q1, co, L::select(q2, -s, L::select(q3, -co, s)));
    let cos = L::select(q1, -s, L::select(q2, -co, L::select(q3, s, co)));
    let sin = L::select(tiny, x, sin);
    let cos = L::select(tiny, c!(1.0), cos);
    let huge = L::not(ax.lt(c!(high(0x413921fb))));
    if !L::any(huge) {
        return (sin, cos);
    }
    let (xs, mut ss, mut cs) = (x.to_array(), sin.to_array(), cos.to_array());
    let huge = L::mask_to_array(huge);
    for i in 0..L::LANES {
        if huge[i] {
            (ss[i], cs[i]) = libm::sincos(xs[i]);
        }
    }
    (x.with_lanes_of(&ss), x.with_lanes_of(&cs))
}

/// libm's `rem_pio2` medium path in lanes: `(y0, y1, n)`, with a second (third) round
/// where the first (second) cancelled more than 16 (49) bits: libm's exponent test, as
/// a comparison with 2^(exponent of x).
#[inline(always)]
fn rem_pio2_medium<L: Lane>(x: L, ax: L) -> (L, L, L) {
    let f_n = (x * INV_PIO2 + TO_INT) - TO_INT;
    let r1 = x - f_n * PIO2_1;
    let w1 = f_n * PIO2_1T;
    let y01 = r1 - w1;
    let pow2 = ax.exponent_floor();
    let second = y01.abs().lt(pow2 * high(0x3ef00000)); // 2^-16
    if !L::any(second) {
        return (y01, (r1 - y01) - w1, f_n);
    }
    let w2 = f_n * PIO2_2;
    let r2 = r1 - w2;
    let w2 = f_n * PIO2_2T - ((r1 - r2) - w2);
    let y02 = r2 - w2;
    let third = L::and(second, y02.abs().lt(pow2 * high(0x3ce00000))); // 2^-49
    let w3 = f_n * PIO2_3;
    let r3 = r2 - w3;
    let w3 = f_n * PIO2_3T - ((r2 - r3) - w3);
    let y03 = r3 - w3;
    let r = L::select(third, r3, L::select(second, r2, r1));
    let w = L::select(third, w3, L::select(second, w2, w1));
    let y0 = L::select(third, y03, L::select(second, y02, y01));
    (y0, (r - y0) - w, f_n)
}

/// Widest lanes [`dispatch`] may use ([`MAX_LANES`] = all this code has), see [`limit_width`].
static WIDTH_LIMIT: AtomicUsize = AtomicUsize::new(MAX_LANES);

/// Makes [`dispatch`] use at most `width` lanes (8 = AVX-512, 4 = AVX2, 1 = one system
/// at a time), for tests and benchmarks that compare the widths on one machine:
/// results are the same at every width.
pub fn limit_width(width: usize) {
    WIDTH_LIMIT.store(width, Ordering::Relaxed);
}

/// Runs `f` with the widest vectors this CPU has (AVX-512, AVX2, else one f64), within
/// [`limit_width`].
#[inline]
pub fn dispatch<R>(f: impl WithLanes<Output = R>) -> R {
    let limit = WIDTH_LIMIT.load(Ordering::Relaxed);
    #[cfg(target_arch = "x86_64")]
    {
        if limit >= 8 {
            if let Some(v4) = pulp::x86::V4::try_new() {
                return Simd::vectorize(v4, Dispatch(f));
            }
        }
        if limit >= 4 {
            if let Some(v3) = pulp::x86::V3::try_new() {
                return Simd::vectorize(v3, Dispatch(f));
            }
        }
    }
    let _ = limit;
    Simd::vectorize(pulp::Scalar::new(), Dispatch(f))
}

/// Code generic over the lane type, for [`dispatch`].
pub trait WithLanes {
    /// What the code returns.
    type Output;
    /// Runs with `simd`'s lanes.
    fn with_lanes<S: Simd>(self, simd: S) -> Self::Output;
}

struct Dispatch<F>(F);

impl<F: WithLanes> pulp::WithSimd for Dispatch<F> {
    type Output = F::Output;
    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> F::Output {
        self.0.with_lanes(simd)
    }
}

/// Lanes of the widest instruction set [`dispatch`] picks (8 with AVX-512, 4 with AVX2,
/// else 1).
pub fn lane_width() -> usize {
    struct Width;
    impl WithLanes for Width {
        type Output = usize;
        fn with_lanes<S: Simd>(self, _: S) -> usize {
            S::F64_LANES
        }
    }
    dispatch(Width)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Every lane of every instruction set against libm, over each of libm's branches:
    /// both sides of every high-word boundary, near multiples of π/2 (where the second
    /// and third rounds run), tiny, huge and non-finite arguments, and random ones.
    #[test]
    fn lane_sincos_is_libm_to_the_bit() {
        let mut xs: Vec<Real> =
            vec![0.0, -0.0, 1e-300, 5e-324, Real::INFINITY, -Real::INFINITY, Real::NAN, 1e7, -3e9];
        for h in [
            0x3e46a09e_u64,
            0x3fe921fb,
            0x3ff921fb,
            0x400921fb,
            0x4002d97c,
            0x400f6a7a,
            0x4012d97c,
            0x4015fdbc,
            0x401921fb,
            0x401c463b,
            0x413921fb,
        ] {
            for d in [-2i64, -1, 0, 1, 2] {
                let b = ((h as i64 + d) as u64) << 32;
                xs.extend([
                    f64::from_bits(b),
                    f64::from_bits(b.wrapping_sub(1)),
                    f64::from_bits(b + 0xffff_ffff),
                ]);
            }
        }
        for k in 1..200 {
            let m = k as Real * std::f64::consts::FRAC_PI_2;
            let b = m.to_bits();
            for d in 0..40u64 {
                xs.extend([
                    f64::from_bits(b + d),
                    f64::from_bits(b - d),
                    f64::from_bits(b + (d << 20)),
                    f64::from_bits(b - (d << 20)),
                ]);
            }
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        // Offsets from multiples of π/2 from 1e-14 to 1e-2: each side of the rounds' tests.
        for _ in 0..200_000 {
            let m = rng.random_range(1..40) as Real * std::f64::consts::FRAC_PI_2;
            xs.push(
                m + 10f64.powf(rng.random_range(-14.0..-2.0)) * if rng.random_bool(0.5) { 1.0 } else { -1.0 },
            );
        }
        for _ in 0..400_000 {
            let scale = [1e-9, 1e-3, 0.8, 3.0, 8.0, 30.0, 1e4, 1e6][rng.random_range(0..8)];
            xs.push(rng.random_range(-scale..scale));
        }
        let xs: Vec<Real> = xs.iter().flat_map(|&x| [x, -x]).collect();
        struct Check<'a>(&'a [Real]);
        impl WithLanes for Check<'_> {
            type Output = usize;
            fn with_lanes<S: Simd>(self, simd: S) -> usize {
                check(simd, self.0)
            }
        }
        fn check<S: Simd>(simd: S, xs: &[Real]) -> usize {
            let w = S::F64_LANES;
            for chunk in xs.chunks(w) {
                let mut a = [0.0; MAX_LANES];
                a[..chunk.len()].copy_from_slice(chunk);
                let (s, c) = V::load(simd, &a).sincos();
                let (s, c) = (s.to_array(), c.to_array());
                for (i, &x) in chunk.iter().enumerate() {
                    let (ls, lc) = libm::sincos(x);
                    // The same emulation on one plain f64.
                    let (es, ec) = sincos_lanes(x);
                    assert!(es.to_bits() == ls.to_bits() || (es.is_nan() && ls.is_nan()), "sin({x:e})");
                    assert!(ec.to_bits() == lc.to_bits() || (ec.is_nan() && lc.is_nan()), "cos({x:e})");
                    assert!(
                        s[i].to_bits() == ls.to_bits() || (s[i].is_nan() && ls.is_nan()),
                        "sin({x:e}) = {} not {ls}",
                        s[i]
                    );
                    assert!(
                        c[i].to_bits() == lc.to_bits() || (c[i].is_nan() && lc.is_nan()),
                        "cos({x:e}) = {} not {lc}",
                        c[i]
                    );
                }
            }
            w
        }
        assert_eq!(dispatch(Check(&xs)), lane_width());
        assert_eq!(check(pulp::Scalar::new(), &xs), 1);
        #[cfg(target_arch = "x86_64")]
        if let Some(v3) = pulp::x86::V3::try_new() {
            assert_eq!(check(v3, &xs), 4);
        }
    }
}
