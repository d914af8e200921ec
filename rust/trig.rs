//! `sin` and `cos` of one angle together, for the joint angles forward kinematics turns
//! into rotations ten times per closed-chain evaluation (about 60 times per closed-loop
//! step). The C library's `sincos` spends about 125 instructions on an argument of any
//! size; a joint angle is a few radians, so one Cody-Waite reduction by `pi/2` and two
//! minimax polynomials on `[-pi/4, pi/4]` do it in about a third of that, within an
//! ulp or two of the library (tested). Arguments beyond [`REDUCED_RANGE`] (and NaN or
//! infinities) go to the library.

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

/// `(sin x, cos x)`.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    // `!(a < b)` also sends NaN to the library.
    if !(x.abs() < REDUCED_RANGE) {
        return x.sin_cos();
    }
    // Round to the nearest integer by adding and removing 1.5 * 2^52 (ties to even):
    // `f64::round` is a library call on the baseline x86-64 target.
    let k = (x * std::f64::consts::FRAC_2_PI + ROUNDER) - ROUNDER;
    let r = ((x - k * PIO2_HI) - k * PIO2_MID) - k * PIO2_LO;
    let z = r * r;
    let s = r + r * z * (S[0] + z * (S[1] + z * (S[2] + z * (S[3] + z * (S[4] + z * S[5])))));
    let tail = z * z * (C[0] + z * (C[1] + z * (C[2] + z * (C[3] + z * (C[4] + z * C[5])))));
    // 1 - z/2 rounded, and what that rounding lost put back with the tail (fdlibm's
    // `w + ((1 - w) - hz)`), so that cos keeps its last bit near r = pi/4.
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let c = w + (((1.0 - w) - hz) + tail);
    // The quadrant k mod 4 (k is an exact integer below 2^17 here).
    match (k as i64) & 3 {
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
