//! Mirrors `firmware/src/estimator/trig.c`: sin and cos from + − × and an
//! integer conversion (no library transcendental, DESIGN.md §4).

// The literals are written digit for digit as in trig.c (they round to the
// same f32), and the clamp is the C's two comparisons.
#![allow(clippy::excessive_precision, clippy::manual_clamp)]

use crate::estimator::est_abs_lt;

const PIO4: f32 = 0.78539819;
const TWO_OVER_PI: f32 = 0.63661975;
const PIO2_HI: f32 = 1.5707964;
/// PIO2_HI − π/2.
const PIO2_LO_NEG: f32 = 4.3711388e-8;

/// `trig_sincos`: (sin x, cos x). Reduction to |r| ≤ π/4 by the nearest
/// multiple of π/2 (skipped when |x| < π/4), Taylor to r⁵ (sin) and r⁴ (cos):
/// error ≤ r⁷/7! and r⁶/6! (3.7e-5 and 3.3e-4 at |r| = π/4).
pub fn trig_sincos(x: f32) -> (f32, f32) {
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
