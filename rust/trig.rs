//! `sin` and `cos` of one angle together, for the joint angles forward kinematics turns
//! into rotations ten times per closed-chain evaluation (about 60 times per closed-loop
//! step). The C library's `sincos` spends about 125 instructions on an argument of any
//! size; a joint angle is a few radians, so one Cody-Waite reduction by `pi/2` and two
//! minimax polynomials on `[-pi/4, pi/4]` do it in about a third of that, within an
//! ulp or two of the library (tested). Arguments beyond `REDUCED_RANGE` (and NaN or
//! infinities) go to the library.

use crate::pair::{Lane, Pair};

/// |x| (rad) up to which the two-constant reduction is exact enough: `k * PIO2_HI` is
/// exact while `k < 2^20` (`PIO2_HI` has 33 significant bits), and the error of the
/// reduced argument stays below `k * 2^-80`. Far beyond any joint angle.
const REDUCED_RANGE: f64 = 1.0e5;

/// 1.5 * 2^52: below it, adding it to a number of magnitude below 2^51 rounds that
/// number to an integer.
const ROUNDER: f64 = 6_755_399_441_055_744.0;

/// `pi/2` split as `PIO2_HI + PIO2_MID + PIO2_LO`, the first two with 33 significant bits
/// so that their products with a quadrant count below 2^20 are exact (fdlibm's split).
const PIO2_HI: f64 = 1.570_796_326_734_125_614_17e0;
const PIO2_MID: f64 = 6.077_100_506_303_965_976_60e-11;
const PIO2_LO: f64 = 2.022_266_248_795_950_631_54e-21;

/// Minimax coefficients of `(sin r - r) / r^3` in `r^2` on `[-pi/4, pi/4]` (the published
/// fdlibm set; error below 2^-58).
const S: [f64; 6] = [
    -1.666_666_666_666_663_243_48e-1,
    8.333_333_333_322_489_461_24e-3,
    -1.984_126_982_985_794_931_34e-4,
    2.755_731_370_707_006_767_89e-6,
    -2.505_076_025_340_686_341_95e-8,
    1.589_690_995_211_550_102_21e-10,
];

/// Minimax coefficients of `(cos r - 1 + r^2/2) / r^4` in `r^2` on `[-pi/4, pi/4]`
/// (fdlibm; error below 2^-58).
const C: [f64; 6] = [
    4.166_666_666_666_660_190_37e-2,
    -1.388_888_888_887_410_957_49e-3,
    2.480_158_728_947_672_941_78e-5,
    -2.755_731_435_139_066_330_35e-7,
    2.087_572_321_298_174_827_90e-9,
    -1.135_964_755_778_819_482_65e-11,
];

/// The quadrant `k mod 4` from `x 2/pi + ROUNDER`: that sum lies in `[2^52, 2^53)`,
/// where a double's unit in the last place is 1, so its last mantissa bits are those of
/// the integer `k` (two's complement for a negative `k`, `|k| < 2^17` here). No
/// float-to-integer conversion.
#[inline(always)]
fn quadrant(rounded: f64) -> u64 {
    rounded.to_bits() & 3
}

/// `(sin x, cos x)`.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    // `!(a < b)` also sends NaN to the library.
    if !(x.abs() < REDUCED_RANGE) {
        return x.sin_cos();
    }
    let (rounded, s, c) = reduced(x);
    by_quadrant(quadrant(rounded), s, c)
}

/// [`sin_cos`] of two angles at once: the same reduction and polynomials on a [`Pair`]
/// (SSE2's two-wide registers on x86-64, one instruction for both lanes), so lane by lane
/// the same operations in the same order and bit for bit the same results (tested). The
/// plant pairs joint i of robot 1 with joint i of robot 2. Either argument beyond
/// `REDUCED_RANGE` (or NaN) sends both to [`sin_cos`].
#[inline]
pub fn sin_cos_pair(x: [f64; 2]) -> [(f64, f64); 2] {
    if !(x[0].abs() < REDUCED_RANGE && x[1].abs() < REDUCED_RANGE) {
        return [sin_cos(x[0]), sin_cos(x[1])];
    }
    let (rounded, s, c) = reduced(Pair::new(x[0], x[1]));
    let (rounded, s, c) = (rounded.lanes(), s.lanes(), c.lanes());
    [0, 1].map(|l| by_quadrant(quadrant(rounded[l]), s[l], c[l]))
}

/// `x 2/pi + ROUNDER` (whose last bits are the quadrant) and the sine and cosine of the
/// reduced argument, for `|x|` within `REDUCED_RANGE`: of one angle or of a pair.
#[inline(always)]
fn reduced<T: Lane>(x: T) -> (T, T, T) {
    let c = T::splat;
    // Round to the nearest integer by adding and removing 1.5 * 2^52 (ties to even):
    // `f64::round` is a library call on the baseline x86-64 target.
    let rounded = x * c(std::f64::consts::FRAC_2_PI) + c(ROUNDER);
    let k = rounded - c(ROUNDER);
    let r = ((x - k * c(PIO2_HI)) - k * c(PIO2_MID)) - k * c(PIO2_LO);
    let z = r * r;
    // Horner from the highest coefficient.
    let horner = |p: &[f64; 6]| p[..5].iter().rev().fold(c(p[5]), |acc, &coef| c(coef) + z * acc);
    let s = r + r * z * horner(&S);
    let tail = z * z * horner(&C);
    // 1 - z/2 rounded, and what that rounding lost put back with the tail (fdlibm's
    // `w + ((1 - w) - hz)`), so that cos keeps its last bit near r = pi/4.
    let hz = c(0.5) * z;
    let w = c(1.0) - hz;
    (rounded, s, w + (((c(1.0) - w) - hz) + tail))
}

/// `(sin x, cos x)` from those of the reduced argument in quadrant `q`.
#[inline(always)]
fn by_quadrant(q: u64, s: f64, c: f64) -> (f64, f64) {
    match q {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units of the last place of `b` (at least the smallest normal's ulp
    /// scaled to 1e-300, so exact zeros compare by absolute distance).
    fn ulps(a: f64, b: f64) -> f64 {
        let scale = b.abs().max(1e-300);
        (a - b).abs() / (scale * f64::EPSILON)
    }

    /// Against the C library's `sin_cos` (an independent implementation), over a dense grid
    /// of joint-like angles, wide angles and the neighbourhoods of multiples of pi/2 (where
    /// the reduction cancels): within 2 ulps of the library, or within 2e-16 absolute where
    /// the value itself is near zero (the library's own error there is a fraction of
    /// that).
    #[test]
    fn matches_the_library_within_two_ulps() {
        let mut worst = 0.0f64;
        let mut check = |x: f64| {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            for (a, b) in [(s, s0), (c, c0)] {
                let close = ulps(a, b) <= 2.0 || (a - b).abs() <= 2e-16;
                assert!(close, "x = {x:e}: {a:e} vs the library's {b:e} ({} ulps)", ulps(a, b));
                if b.abs() > 1e-3 {
                    worst = worst.max(ulps(a, b));
                }
            }
        };
        let n = 200_000;
        for i in 0..=n {
            check(-20.0 + 40.0 * i as f64 / n as f64);
            check((-1.0 + 2.0 * i as f64 / n as f64) * 9.9e4);
        }
        for k in -2000i32..=2000 {
            let base = k as f64 * std::f64::consts::FRAC_PI_2;
            for d in [0.0, 1e-300, 1e-17, -1e-12, 3e-9, -0.7853981, 0.7853982] {
                check(base + d);
            }
        }
        for x in [0.0, -0.0, 1e-310, 5e-324, 1e-8, std::f64::consts::FRAC_PI_4] {
            check(x);
        }
        assert!(worst <= 2.0, "worst {worst} ulps");
    }

    #[test]
    fn beyond_the_reduced_range_and_special_values_are_the_library() {
        for x in [1.0e5, -1.0e5, 3.3e7, 1e300, f64::INFINITY, f64::NEG_INFINITY] {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            assert!(s.to_bits() == s0.to_bits() || (s.is_nan() && s0.is_nan()), "{x}");
            assert!(c.to_bits() == c0.to_bits() || (c.is_nan() && c0.is_nan()), "{x}");
        }
        let (s, c) = sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
    }

    /// The pair is [`sin_cos`] lane by lane, bit for bit, in every quadrant, at the
    /// reduction's edges and beyond its range (where both lanes go to the scalar path).
    #[test]
    fn the_pair_is_two_single_calls_bit_for_bit() {
        let mut xs: Vec<f64> = (0..20_000).map(|i| -30.0 + 3e-3 * i as f64 + 1.1e-7).collect();
        for k in -40i32..=40 {
            for d in [0.0, 1e-17, -1e-12, -0.7853981, 0.7853982] {
                xs.push(k as f64 * std::f64::consts::FRAC_PI_2 + d);
            }
        }
        xs.extend([0.0, -0.0, 5e-324, 9.99e4, 1.0e5, -3.3e7, f64::INFINITY, f64::NAN]);
        let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
        for w in xs.windows(2) {
            let pair = sin_cos_pair([w[0], w[1]]);
            for (l, &x) in w.iter().enumerate() {
                let (s, c) = sin_cos(x);
                assert!(same(pair[l].0, s) && same(pair[l].1, c), "x = {x:e} in lane {l}");
            }
        }
    }

    /// An identity the library is not consulted for: sin^2 + cos^2 = 1 to rounding, and
    /// the odd/even symmetries exactly (the reduction is symmetric in the sign of x).
    #[test]
    fn pythagoras_and_symmetry() {
        for i in 0..100_000 {
            let x = -50.0 + 1e-3 * i as f64 + 1.234_567e-7;
            let (s, c) = sin_cos(x);
            assert!((s * s + c * c - 1.0).abs() <= 4.0 * f64::EPSILON, "x = {x}");
            let (sn, cn) = sin_cos(-x);
            assert_eq!(sn, -s, "x = {x}");
            assert_eq!(cn, c, "x = {x}");
        }
    }
}
