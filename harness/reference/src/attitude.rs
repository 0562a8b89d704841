//! Mirrors `firmware/src/estimator/attitude.c`: gyro bias calibration and
//! attitude from the rate gyros (Section 2.3).

use crate::estimator::EstState;

/// (π/180)/14.375: rad/s per ITG-3205 count at FS_SEL = 3.
pub const GYRO_RAD_PER_COUNT: f32 = 1.2141421e-3;

/// `gyro_bias_add`.
pub fn gyro_bias_add(s: &mut EstState, raw: [i16; 3], n: u16) {
    for i in 0..3 {
        s.gyro_sum[i] = s.gyro_sum[i].wrapping_add(raw[i] as i32);
    }
    s.gyro_n += 1;
    if s.gyro_n == n {
        let inv_n = 1.0f32 / n as f32;
        for i in 0..3 {
            s.gyro_bias[i] = s.gyro_sum[i] as f32 * inv_n;
        }
    }
}

/// `attitude_step`.
/// `k_dt` = GYRO_RAD_PER_COUNT·dt (`EstConfig::derive`).
pub fn attitude_step(s: &mut EstState, raw: [i16; 3], k_dt: f32) {
    for i in 0..3 {
        s.att[i] = s.att[i] + (raw[i] as f32 - s.gyro_bias[i]) * k_dt;
    }
}
