//! Mirrors `firmware/src/estimator/lidar.c`: the LIDAR bias correction
//! (Section 2.2, the residual bias the paper removes before its campaigns),
//! applied in both profiles before the range pre-filter.

use crate::estimator::{est_gt_pos, est_lt_pos, EstConfig};
use poda_proto::LIDAR_BIAS_MAX;

/// `lidar_slopes`: the bias slope into each point (`EstConfig::derive`).
pub fn lidar_slopes(c: &mut EstConfig) {
    c.lidar_slope[0] = 0.0;
    for i in 1..LIDAR_BIAS_MAX {
        c.lidar_slope[i] = if i < c.lidar_bias_n as usize {
            (c.lidar_bias[i] - c.lidar_bias[i - 1]) / (c.lidar_bias_at[i] - c.lidar_bias_at[i - 1])
        } else {
            0.0
        };
    }
}

/// `lidar_correct`: reading − b(reading), b interpolated linearly in the
/// configuration's table and constant beyond its ends; no table, no change.
pub fn lidar_correct(c: &EstConfig, reading: f32) -> f32 {
    let n = c.lidar_bias_n as usize;
    if n == 0 {
        return reading;
    }
    let at = &c.lidar_bias_at;
    let b = &c.lidar_bias;
    // a reading is positive (over 1 cm): its comparisons are the bit patterns'
    if !est_gt_pos(reading, at[0]) {
        return reading - b[0];
    }
    if !est_lt_pos(reading, at[n - 1]) {
        return reading - b[n - 1];
    }
    let (mut lo, mut hi) = (0usize, n - 1);
    while hi - lo > 1 {
        let mid = (lo + hi) >> 1;
        if est_lt_pos(reading, at[mid]) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    reading - (b[lo] + (reading - at[lo]) * c.lidar_slope[hi])
}

#[cfg(test)]
mod tests {
    use super::lidar_correct;
    use crate::EstConfig;

    #[test]
    fn interpolates_between_points_and_holds_the_ends() {
        let mut c = EstConfig::default_for(0.1);
        assert_eq!(lidar_correct(&c, 0.5), 0.5, "no table, no correction");
        c.set_lidar_bias(&[(0.4, 0.08), (0.8, 0.04), (1.2, 0.02)]).unwrap();
        let close = |a: f32, b: f32| (a - b).abs() < 1e-6;
        assert!(close(lidar_correct(&c, 0.2), 0.2 - 0.08), "below the first point");
        assert!(close(lidar_correct(&c, 0.4), 0.4 - 0.08));
        assert!(close(lidar_correct(&c, 0.6), 0.6 - 0.06), "{}", lidar_correct(&c, 0.6));
        assert!(close(lidar_correct(&c, 0.8), 0.8 - 0.04));
        assert!(close(lidar_correct(&c, 1.0), 1.0 - 0.03));
        assert!(close(lidar_correct(&c, 3.0), 3.0 - 0.02), "beyond the last point");
        // Every interval of a full table is found by the bisection.
        let pts: Vec<(f32, f32)> = (0..16).map(|i| (0.3 + 0.1 * i as f32, 0.001 * i as f32)).collect();
        c.set_lidar_bias(&pts).unwrap();
        for k in 0..150 {
            let r = 0.3 + 0.01 * k as f32;
            let expect = r - 0.01 * (r - 0.3).clamp(0.0, 1.5);
            assert!((lidar_correct(&c, r) - expect).abs() < 2e-6, "{r}: {} vs {expect}", lidar_correct(&c, r));
        }
    }

    #[test]
    fn a_bad_table_is_refused_with_its_point() {
        let mut c = EstConfig::default_for(0.1);
        let e = c.set_lidar_bias(&[(0.5, 0.05), (0.4, 0.04)]).unwrap_err();
        assert!(e.to_string().contains("point 1"), "{e}");
        let e = c.set_lidar_bias(&[(0.1, 0.0); 17]).unwrap_err();
        assert!(e.to_string().contains("17 points"), "{e}");
        assert_eq!(c.lidar_bias_n, 0, "a refused table leaves the configuration as it was");
    }
}
