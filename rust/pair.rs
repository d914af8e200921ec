//! Two `f64` lanes computed as one number: what the plant's evaluator runs both arms'
//! link-frame recursions on at once, arm 1 in lane 0 and arm 2 in lane 1, when the arms
//! have the same joint count. The recursions are chains of 3-vector sums and products
//! that leave SSE2's two-wide registers mostly half used (about two instructions a flop
//! on moves and shuffles); two arms side by side fill both lanes, one instruction for
//! both arms' flop. Each operation is the IEEE one lane by lane (no fused multiply-add, no
//! reassociation), so a recursion on pairs gives each arm's scalar result bit for bit
//! (tested in `dynamics`).
//!
//! [`Lane`] is what the recursions are written over: `f64` for one arm, [`Pair`] for two.

use std::fmt;
use std::ops::{Add, AddAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// A number the spatial recursions can run on: `f64`, or [`Pair`] (two `f64` at once).
pub trait Lane:
    nalgebra::Scalar
    + Copy
    + num_traits::Zero
    + num_traits::One
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// `x` in every lane.
    fn splat(x: f64) -> Self;
    /// Every lane equal to `x`: where a recursion may skip work (a joint without twist),
    /// it does so only when every lane may.
    fn all_eq(self, x: f64) -> bool;
}

impl Lane for f64 {
    #[inline(always)]
    fn splat(x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn all_eq(self, x: f64) -> bool {
        self == x
    }
}

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
mod imp {
    //! SSE2 (part of the x86-64 baseline, enabled for every x86-64 target): the
    //! intrinsics below read and write registers only, so calling them is sound here.
    use std::arch::x86_64::*;

    pub type Repr = __m128d;

    #[inline(always)]
    pub fn new(a: f64, b: f64) -> Repr {
        // SAFETY: SSE2 is enabled (module cfg); no memory is accessed.
        unsafe { _mm_set_pd(b, a) }
    }
    #[inline(always)]
    pub fn splat(x: f64) -> Repr {
        // SAFETY: as in `new`.
        unsafe { _mm_set1_pd(x) }
    }
    #[inline(always)]
    pub fn lanes(x: Repr) -> [f64; 2] {
        // SAFETY: as in `new`.
        unsafe { [_mm_cvtsd_f64(x), _mm_cvtsd_f64(_mm_unpackhi_pd(x, x))] }
    }
    #[inline(always)]
    pub fn add(a: Repr, b: Repr) -> Repr {
        // SAFETY: as in `new`.
        unsafe { _mm_add_pd(a, b) }
    }
    #[inline(always)]
    pub fn sub(a: Repr, b: Repr) -> Repr {
        // SAFETY: as in `new`.
        unsafe { _mm_sub_pd(a, b) }
    }
    #[inline(always)]
    pub fn mul(a: Repr, b: Repr) -> Repr {
        // SAFETY: as in `new`.
        unsafe { _mm_mul_pd(a, b) }
    }
    #[inline(always)]
    pub fn neg(a: Repr) -> Repr {
        // Flipping the sign bit, as scalar negation does (0 - x would turn -0 into +0).
        // SAFETY: as in `new`.
        unsafe { _mm_xor_pd(a, _mm_set1_pd(-0.0)) }
    }
}

#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
use portable as imp;

/// Lane by lane where SSE2 is not there: the same results, without the single
/// instruction. Compiled everywhere, so that its test runs on x86-64 too.
#[cfg_attr(all(target_arch = "x86_64", target_feature = "sse2"), allow(dead_code))]
mod portable {
    pub type Repr = [f64; 2];

    #[inline(always)]
    pub fn new(a: f64, b: f64) -> Repr {
        [a, b]
    }
    #[inline(always)]
    pub fn splat(x: f64) -> Repr {
        [x, x]
    }
    #[inline(always)]
    pub fn lanes(x: Repr) -> [f64; 2] {
        x
    }
    #[inline(always)]
    pub fn add(a: Repr, b: Repr) -> Repr {
        [a[0] + b[0], a[1] + b[1]]
    }
    #[inline(always)]
    pub fn sub(a: Repr, b: Repr) -> Repr {
        [a[0] - b[0], a[1] - b[1]]
    }
    #[inline(always)]
    pub fn mul(a: Repr, b: Repr) -> Repr {
        [a[0] * b[0], a[1] * b[1]]
    }
    #[inline(always)]
    pub fn neg(a: Repr) -> Repr {
        [-a[0], -a[1]]
    }
}

/// Two `f64` lanes; every operation acts on both, lane by lane.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub struct Pair(imp::Repr);

impl Pair {
    #[inline(always)]
    pub fn new(lane0: f64, lane1: f64) -> Pair {
        Pair(imp::new(lane0, lane1))
    }

    /// `[lane 0, lane 1]`.
    #[inline(always)]
    pub fn lanes(self) -> [f64; 2] {
        imp::lanes(self.0)
    }
}

impl Default for Pair {
    fn default() -> Pair {
        Pair::splat(0.0)
    }
}

impl PartialEq for Pair {
    /// Both lanes equal (IEEE: a NaN lane is unequal).
    fn eq(&self, o: &Pair) -> bool {
        let (a, b) = (self.lanes(), o.lanes());
        a[0] == b[0] && a[1] == b[1]
    }
}

impl fmt::Debug for Pair {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [a, b] = self.lanes();
        write!(f, "Pair({a:?}, {b:?})")
    }
}

impl Add for Pair {
    type Output = Pair;
    #[inline(always)]
    fn add(self, o: Pair) -> Pair {
        Pair(imp::add(self.0, o.0))
    }
}

impl Sub for Pair {
    type Output = Pair;
    #[inline(always)]
    fn sub(self, o: Pair) -> Pair {
        Pair(imp::sub(self.0, o.0))
    }
}

impl Mul for Pair {
    type Output = Pair;
    #[inline(always)]
    fn mul(self, o: Pair) -> Pair {
        Pair(imp::mul(self.0, o.0))
    }
}

impl Neg for Pair {
    type Output = Pair;
    #[inline(always)]
    fn neg(self) -> Pair {
        Pair(imp::neg(self.0))
    }
}

impl AddAssign for Pair {
    #[inline(always)]
    fn add_assign(&mut self, o: Pair) {
        *self = *self + o;
    }
}

impl SubAssign for Pair {
    #[inline(always)]
    fn sub_assign(&mut self, o: Pair) {
        *self = *self - o;
    }
}

impl MulAssign for Pair {
    #[inline(always)]
    fn mul_assign(&mut self, o: Pair) {
        *self = *self * o;
    }
}

impl num_traits::Zero for Pair {
    #[inline(always)]
    fn zero() -> Pair {
        Pair::splat(0.0)
    }
    fn is_zero(&self) -> bool {
        self.all_eq(0.0)
    }
}

impl num_traits::One for Pair {
    #[inline(always)]
    fn one() -> Pair {
        Pair::splat(1.0)
    }
}

impl Lane for Pair {
    #[inline(always)]
    fn splat(x: f64) -> Pair {
        Pair(imp::splat(x))
    }
    #[inline(always)]
    fn all_eq(self, x: f64) -> bool {
        let [a, b] = self.lanes();
        a == x && b == x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    /// Each operation is the scalar one in each lane, bit for bit, signed zeros,
    /// infinities and NaN included, lanes not mixed.
    #[test]
    fn every_operation_is_the_scalar_one_lane_by_lane() {
        let values = [0.0, -0.0, 1.5, -2.25, 1e308, -1e-308, 5e-324, f64::INFINITY, f64::NEG_INFINITY, f64::NAN, 0.1, 3.0];
        for &a0 in &values {
            for &b0 in &values {
                let (a1, b1) = (b0 * 0.75 - 1.0, a0 + 2.0);
                let (a, b) = (Pair::new(a0, a1), Pair::new(b0, b1));
                let ops: [(&str, Pair, [f64; 2]); 4] = [
                    ("+", a + b, [a0 + b0, a1 + b1]),
                    ("-", a - b, [a0 - b0, a1 - b1]),
                    ("*", a * b, [a0 * b0, a1 * b1]),
                    ("neg", -a, [-a0, -a1]),
                ];
                for (op, got, want) in ops {
                    let got = got.lanes();
                    for l in 0..2 {
                        assert!(same(got[l], want[l]), "{a0:e} {op} {b0:e} in lane {l}: {} vs {}", got[l], want[l]);
                    }
                }
                let mut c = a;
                c += b;
                c -= a;
                c *= b;
                let want = [((a0 + b0) - a0) * b0, ((a1 + b1) - a1) * b1];
                assert!(same(c.lanes()[0], want[0]) && same(c.lanes()[1], want[1]));
            }
        }
        assert_eq!(Pair::splat(2.5).lanes(), [2.5, 2.5]);
        assert!(Pair::new(1.0, 1.0).all_eq(1.0) && !Pair::new(1.0, 0.0).all_eq(1.0));
    }

    /// The lane-by-lane form other targets compile is the same, operation by operation,
    /// as the one this target runs (SSE2 here), to the bit.
    #[test]
    fn the_portable_lanes_are_the_intrinsics() {
        let values = [0.0, -0.0, 1.5, -2.25, 1e308, 5e-324, f64::INFINITY, f64::NAN, 0.1];
        for &a0 in &values {
            for &b0 in &values {
                let (a, b) = ([a0, -b0 * 3.0], [b0, a0 - 1.0]);
                let (pa, pb) = (Pair::new(a[0], a[1]), Pair::new(b[0], b[1]));
                let ops: [([f64; 2], [f64; 2]); 5] = [
                    ((pa + pb).lanes(), portable::add(a, b)),
                    ((pa - pb).lanes(), portable::sub(a, b)),
                    ((pa * pb).lanes(), portable::mul(a, b)),
                    ((-pa).lanes(), portable::neg(a)),
                    (Pair::splat(a0).lanes(), portable::lanes(portable::splat(a0))),
                ];
                for (got, want) in ops {
                    for l in 0..2 {
                        assert!(same(got[l], want[l]), "{a:?} {b:?} lane {l}: {} vs {}", got[l], want[l]);
                    }
                }
                assert_eq!(portable::new(a0, b0).map(f64::to_bits), [a0.to_bits(), b0.to_bits()]);
            }
        }
    }
}
