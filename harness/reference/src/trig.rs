//! Mirrors `firmware/src/estimator/trig.c`: sin and cos from + − × and an
//! integer conversion (no library transcendental, DESIGN.md §4).

// The literals are written digit for digit as in trig.c (they round to the
// same f32), and the clamp is the C's two comparisons.
#![allow(clippy::excessive_precision, clippy::manual_clamp)]

use crate::estimator::est_abs_lt;

/// 1/32 rad, exact: below it one term less of each series.
const SMALL: f32 = 0.03125;
const PIO4: f32 = 0.78539819;
const TWO_OVER_PI: f32 = 0.63661975;
const PIO2_HI: f32 = 1.5707964;
/// PIO2_HI − π/2.
const PIO2_LO_NEG: f32 = 4.3711388e-8;

/// `trig_sincos`: (sin x, cos x). Reduction to |r| ≤ π/4 by the nearest
/// multiple of π/2 (skipped when |x| < π/4), Taylor to r⁵ (sin) and r⁴ (cos):
/// error ≤ r⁷/7! and r⁶/6! (3.7e-5 and 3.3e-4 at |r| = π/4); below
/// |x| < 1/32, to x³ and x² (error ≤ x⁵/5! and x⁴/4!: 2.5e-10 and 4.1e-8).
pub fn trig_sincos(x: f32) -> (f32, f32) {
    if est_abs_lt(x, SMALL) {
        let x2 = x * x;
        return (x + (x * x2) * -1.6666667e-1f32, 1.0f32 + x2 * -0.5f32);
    }
    let mut x = x;
    let mut q: i32 = 0;
    let mut r = x;
    if !est_abs_lt(x, PIO4) {
        // the clamp and the sign on the bit patterns (|x| ≥ π/4 here)
        if !est_abs_lt(x, 1.0e5) {
            x = if (x.to_bits() as i32) < 0 { -1.0e5 } else { 1.0e5 };
        }
        let t = x * TWO_OVER_PI;
        q = (if (t.to_bits() as i32) < 0 { t - 0.5f32 } else { t + 0.5f32 }) as i32;
        let fq = q as f32;
        r = (x - fq * PIO2_HI) + fq * PIO2_LO_NEG;
    }
    let r2 = r * r;
    let sn = r + (r * r2) * (-1.6666667e-1f32 + r2 * 8.3333333e-3f32);
    let cs = 1.0f32 + r2 * (-0.5f32 + r2 * 4.1666668e-2f32);
    match (q & 3) as u8 {
        0 => (sn, cs),
        1 => (cs, -sn),
        2 => (-sn, -cs),
        _ => (-cs, sn),
    }
}

#[cfg(test)]
mod tests {
    use super::trig_sincos;

    #[test]
    fn agrees_with_f64_sin_cos_over_many_turns() {
        let mut worst = 0.0f64;
        for k in -20_000..=20_000 {
            let x = k as f32 * 1.0e-3 * 1.7;
            let (s, c) = trig_sincos(x);
            let (es, ec) = (x as f64).sin_cos();
            worst = worst.max((s as f64 - es).abs()).max((c as f64 - ec).abs());
        }
        assert!(worst < 3.4e-4, "worst error {worst}");
    }

    /// Below 1/32 rad the shorter series are within one ulp of sin and cos
    /// (and of the longer series), on both sides of the switch.
    #[test]
    fn small_angles_within_an_ulp() {
        let mut x = -0.04f32;
        while x < 0.04 {
            let (s, c) = trig_sincos(x);
            let (es, ec) = (x as f64).sin_cos();
            let ulp = |v: f64| f32::EPSILON as f64 * v.abs().max(f32::MIN_POSITIVE as f64);
            assert!((s as f64 - es).abs() <= ulp(es), "sin {x}: {s} vs {es}");
            assert!((c as f64 - ec).abs() <= ulp(ec), "cos {x}: {c} vs {ec}");
            x += 1.0e-5;
        }
        assert_eq!(trig_sincos(0.0), (0.0, 1.0));
    }

    #[test]
    fn quadrants_and_the_clamp() {
        let (s, c) = trig_sincos(std::f32::consts::FRAC_PI_2);
        assert!((s - 1.0).abs() < 1e-6 && c.abs() < 1e-6, "{s} {c}");
        let (s, c) = trig_sincos(-std::f32::consts::PI);
        assert!(s.abs() < 1e-6 && (c + 1.0).abs() < 1e-6);
        let (s, c) = trig_sincos(1.0e9);
        assert!(s.is_finite() && c.is_finite() && (s * s + c * c - 1.0).abs() < 1e-3);
    }
}
