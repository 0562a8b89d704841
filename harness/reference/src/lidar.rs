//! Mirrors `firmware/src/estimator/lidar.c`: the LIDAR bias correction
//! (Section 2.2, the residual bias the paper removes before its campaigns),
//! applied in both profiles before the range pre-filter.

use crate::estimator::EstConfig;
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
    if !(reading > at[0]) {
        return reading - b[0];
    }
    if !(reading < at[n - 1]) {
        return reading - b[n - 1];
    }
    let (mut lo, mut hi) = (0usize, n - 1);
    while hi - lo > 1 {
        let mid = (lo + hi) >> 1;
        if reading < at[mid] {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    reading - (b[lo] + (reading - at[lo]) * c.lidar_slope[hi])
}
