//! The few elementary functions the generator needs, from `+ − × ÷` (and
//! exact operations: `round`, `floor`, bit manipulation) only.
//!
//! The platform's `sin`, `cos`, `exp`, `ln`, `powf` are not correctly
//! rounded and differ between libm implementations, so a vector generated
//! with them could differ by an ulp from one machine to the next. These are
//! written once here, in plain IEEE 754 double arithmetic (correctly rounded
//! on every machine, and Rust never fuses `a * b + c` on its own), so the
//! same scenario and seed give the same bytes everywhere (DESIGN.md §6).
//! They are accurate to a few ulps over the ranges the generator uses; the
//! unit tests compare them with `std` to 1e-12 relative.

use std::f64::consts::{FRAC_PI_2, LN_2, SQRT_2};

/// π/2 split in three parts for Cody–Waite argument reduction (fdlibm's
/// `pio2_1`, `pio2_2`, `pio2_2t`): `k · PIO2_1` is exact for |k| < 2²⁰.
const PIO2_1: f64 = 1.570_796_326_734_125_6;
const PIO2_2: f64 = 6.077_100_506_303_966e-11;
const PIO2_3: f64 = 2.022_266_248_795_950_6e-21;
/// ln 2 split in two (fdlibm's `ln2_hi`, `ln2_lo`): `k · LN2_HI` is exact
/// for the |k| < 2¹¹ that `exp` needs.
const LN2_HI: f64 = 6.931_471_803_691_238e-1;
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;

/// Degrees to radians.
pub const RAD_PER_DEG: f64 = std::f64::consts::PI / 180.0;

/// sin r and cos r for |r| ≤ π/4, by the Taylor series in Horner form
/// (the truncation error at π/4 is below 1e-24).
fn sin_cos_reduced(r: f64) -> (f64, f64) {
    let r2 = r * r;
    // sin r = r (1 − r²/(2·3) (1 − r²/(4·5) (1 − …))), up to r^23.
    let mut s = 1.0;
    let mut k = 22.0;
    while k >= 2.0 {
        s = 1.0 - r2 * s / (k * (k + 1.0));
        k -= 2.0;
    }
    // cos r = 1 − r²/(1·2) (1 − r²/(3·4) (1 − …)), up to r^22.
    let mut c = 1.0;
    let mut k = 21.0;
    while k >= 1.0 {
        c = 1.0 - r2 * c / (k * (k + 1.0));
        k -= 2.0;
    }
    (r * s, c)
}

/// sin x and cos x together. Accurate to a few ulps for |x| < 10⁶ (the
/// reduction to [−π/4, π/4] is exact there); for larger |x| reduce the
/// argument first (see [`sin_cos_turns`]).
pub fn sin_cos(x: f64) -> (f64, f64) {
    if !x.is_finite() {
        return (f64::NAN, f64::NAN);
    }
    if x.abs() <= std::f64::consts::FRAC_PI_4 {
        return sin_cos_reduced(x);
    }
    let k = (x * (1.0 / FRAC_PI_2)).round();
    let r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
    let (s, c) = sin_cos_reduced(r);
    // x = k·π/2 + r: rotate by the quadrant k mod 4.
    match (k.rem_euclid(4.0)) as u8 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// sin x.
pub fn sin(x: f64) -> f64 {
    sin_cos(x).0
}

/// cos x.
pub fn cos(x: f64) -> f64 {
    sin_cos(x).1
}

/// sin and cos of `turns` full turns (2π·turns radians). The whole turns
/// are removed exactly first, so this stays accurate for phases like
/// f·t of a vibration at 50 Hz after an hour.
pub fn sin_cos_turns(turns: f64) -> (f64, f64) {
    let frac = turns - turns.round();
    sin_cos(frac * std::f64::consts::TAU)
}

/// e^x. Overflows to +∞ above about 709.78 and underflows to 0 below about
/// −745.1, like `f64::exp`.
pub fn exp(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x > 709.782_712_893_384 {
        return f64::INFINITY;
    }
    if x < -745.133_219_101_941_2 {
        return 0.0;
    }
    // x = k·ln 2 + r, |r| ≤ ln 2 / 2.
    let k = (x * (1.0 / LN_2)).round();
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // e^r = 1 + r (1 + r/2 (1 + r/3 (…))), to r^22 (truncation < 1e-30).
    let mut p = 1.0;
    let mut n = 22.0;
    while n >= 1.0 {
        p = 1.0 + r * p / n;
        n -= 1.0;
    }
    scale_by_pow2(p, k as i32)
}

/// x·2^k, exact unless the result is subnormal.
fn scale_by_pow2(x: f64, k: i32) -> f64 {
    let pow2 = |e: i32| f64::from_bits(((e + 1023) as u64) << 52);
    if k > 1023 {
        x * pow2(1023) * pow2(k - 1023)
    } else if k < -1022 {
        // Two steps, so the intermediate stays normal.
        x * pow2(-1022) * pow2((k + 1022).max(-1022))
    } else {
        x * pow2(k)
    }
}

/// Natural logarithm. NaN for x < 0 or NaN, −∞ for 0, +∞ for +∞.
pub fn ln(x: f64) -> f64 {
    if x.is_nan() || x < 0.0 {
        return f64::NAN;
    }
    if x == 0.0 {
        return f64::NEG_INFINITY;
    }
    if x.is_infinite() {
        return f64::INFINITY;
    }
    // Scale subnormals up so the exponent field is meaningful.
    let (x, e_adj) = if x.is_normal() { (x, 0) } else { (x * f64::from_bits((54 + 1023) << 52), -54) };
    let bits = x.to_bits();
    let mut e = ((bits >> 52) & 0x7FF) as i64 - 1023 + e_adj;
    let mut m = f64::from_bits((bits & 0x000F_FFFF_FFFF_FFFF) | 0x3FF0_0000_0000_0000);
    // m in [1/√2, √2), so ln m is small and there is no cancellation
    // against e·ln 2 for x just below 1.
    if m >= SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    // ln m = 2 atanh(s) = 2 (s + s³/3 + s⁵/5 + …), s = (m−1)/(m+1), |s| < 0.172.
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let mut sum = 0.0;
    let mut k = 41.0;
    while k >= 1.0 {
        sum = 1.0 / k + s2 * sum;
        k -= 2.0;
    }
    let ef = e as f64;
    ef * LN2_HI + (2.0 * s * sum + ef * LN2_LO)
}

/// x^y for x > 0 (e^(y ln x)); 0^y = 0 for y > 0 and 1 for y = 0; NaN for
/// x < 0.
pub fn pow(x: f64, y: f64) -> f64 {
    if y == 0.0 {
        return 1.0;
    }
    if x == 0.0 {
        return if y > 0.0 { 0.0 } else { f64::INFINITY };
    }
    exp(y * ln(x))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, rel: f64, abs: f64) -> bool {
        (a - b).abs() <= rel * b.abs() + abs
    }

    /// A deterministic spread of arguments (no RNG dependency).
    fn spread(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
        (0..=n).map(move |i| lo + (hi - lo) * (i as f64 / n as f64) * (1.0 + 1e-7 * (i % 7) as f64))
    }

    #[test]
    fn sin_cos_match_std() {
        for x in spread(-1000.0, 1000.0, 200_000).chain([0.0, -0.0, 1e-300, 1e-8, 0.5, FRAC_PI_2, 3.0, 1e5, -7e5]) {
            let (s, c) = sin_cos(x);
            // Relative 1e-12, with an absolute floor for values near a zero
            // (there the exact reduction leaves ~1e-16 absolute error).
            assert!(close(s, x.sin(), 1e-12, 1e-15), "sin({x}) = {s}, std {}", x.sin());
            assert!(close(c, x.cos(), 1e-12, 1e-15), "cos({x}) = {c}, std {}", x.cos());
            assert_eq!(sin(x), s);
            assert_eq!(cos(x), c);
        }
        // Away from the zeros the relative error is tiny everywhere.
        for x in spread(0.1, 3.0, 10_000) {
            assert!(close(sin(x), x.sin(), 1e-14, 0.0), "sin({x})");
        }
        assert!(sin(f64::NAN).is_nan() && cos(f64::INFINITY).is_nan());
    }

    #[test]
    fn sin_cos_turns_matches_std() {
        for t in spread(-2e5, 2e5, 100_000) {
            let (s, c) = sin_cos_turns(t);
            let frac = t - t.round();
            let x = frac * std::f64::consts::TAU;
            assert!(close(s, x.sin(), 1e-12, 1e-15) && close(c, x.cos(), 1e-12, 1e-15), "turns {t}");
        }
        let (s, c) = sin_cos_turns(0.25);
        assert!(close(s, 1.0, 1e-15, 0.0) && c.abs() < 1e-15);
    }

    #[test]
    fn exp_matches_std() {
        for x in spread(-745.0, 709.0, 200_000).chain([0.0, 1e-300, -1e-12, 1.0, 0.5, -0.3, 700.0]) {
            let (a, b) = (exp(x), x.exp());
            assert!(close(a, b, 1e-12, 0.0) || (b < 1e-300 && close(a, b, 1e-6, 1e-320)), "exp({x}) = {a}, std {b}");
        }
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(1000.0), f64::INFINITY);
        assert_eq!(exp(-1000.0), 0.0);
        assert!(exp(f64::NAN).is_nan());
    }

    #[test]
    fn ln_matches_std() {
        let special = [1e-310, 1e-300, 1e-9, 0.001, 0.5, 0.999, 0.999_999_9, 1.0, 1.000_000_1, 1.5, 2.0, 10.0, 1e300];
        for x in spread(1e-6, 1e6, 200_000).chain(special).chain(spread(0.99, 1.01, 10_000)) {
            let (a, b) = (ln(x), x.ln());
            assert!(close(a, b, 1e-12, 1e-16), "ln({x}) = {a}, std {b}");
        }
        assert_eq!(ln(1.0), 0.0);
        assert_eq!(ln(0.0), f64::NEG_INFINITY);
        assert!(ln(-1.0).is_nan());
    }

    #[test]
    fn pow_matches_std() {
        // The barometric formula's range: (1 − h/44330)^5.255 for h in −500…5000 m.
        for h in spread(-500.0, 5000.0, 50_000) {
            let x = 1.0 - h / 44_330.0;
            let y = 1.0 / 0.190_3;
            let (a, b) = (pow(x, y), x.powf(y));
            assert!(close(a, b, 1e-12, 0.0), "pow({x}, {y}) = {a}, std {b}");
        }
        for (x, y) in [(2.0, 10.0), (10.0, -3.0), (0.5, 0.5), (1e-3, 2.5), (7.0, 0.0)] {
            assert!(close(pow(x, y), f64::powf(x, y), 1e-12, 0.0), "pow({x}, {y})");
        }
        assert_eq!(pow(0.0, 2.0), 0.0);
    }
}
