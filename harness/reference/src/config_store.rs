//! Mirrors the configuration half of `firmware/src/config_store.c`: the
//! configuration frame to and from [`EstConfig`] (`config_from_wire`,
//! `config_to_wire`) and what `config_valid` accepts (its EEPROM half is
//! poda_runner::eeprom).

use crate::estimator::EstConfig;
use crate::kf1d::Kf1dParams;
use poda_proto::{profile, Config, LIDAR_BIAS_MAX};

impl EstConfig {
    /// From a config frame (`config_from_wire` in firmware/src/config_store.c).
    pub fn from_wire(w: &Config) -> Self {
        let mut c = Self {
            x: w.x,
            g: w.g,
            dt: w.dt,
            acc_f: Kf1dParams { q: w.acc_q, r: w.acc_r },
            range_f: Kf1dParams { q: w.range_q, r: w.range_r },
            kf_r: w.kf_r,
            kf_p0_pos: w.kf_p0_pos,
            kf_p0_vel: w.kf_p0_vel,
            var_floor: w.var_floor,
            sigma2_lidar: w.sigma2_lidar,
            sigma2_acc: w.sigma2_acc,
            obstacle_m: w.obstacle_m,
            landing_m: w.landing_m,
            touchdown_m: w.touchdown_m,
            hysteresis_m: w.hysteresis_m,
            gyro_bias_n: w.gyro_bias_n,
            profile: w.profile,
            lidar_bias_n: w.lidar_bias_n,
            lidar_bias_at: w.lidar_bias_at_m,
            lidar_bias: w.lidar_bias_m,
            fl_acc_q: w.fl_acc_q,
            fl_hacc_q: w.fl_hacc_q,
            fl_range_r: w.fl_range_r,
            fl_gate_k2: w.fl_gate_k2,
            fl_reinit_n: w.fl_reinit_n,
            fl_cos_tilt: w.fl_cos_tilt,
            fl_vel_tau: w.fl_vel_tau,
            fl_zupt_r: w.fl_zupt_r,
            fl_still_a2: w.fl_still_a2,
            fl_still_n: w.fl_still_n,
            fl_still_counts: w.fl_still_counts,
            fl_att_tau: w.fl_att_tau,
            fl_p0_vz: w.fl_p0_vz,
            fl_gm: 0.0,
            fl_gm2: 0.0,
            fl_dtgm: 0.0,
            fl_qz: [0.0; 3],
            fl_qxy: [0.0; 3],
            fl_g2: 0.0,
            gyro_k_dt: 0.0,
            xg: [0.0; 12],
            fl_att_k: 0.0,
            fl_att_1mk: 0.0,
            fl_half_g: 0.0,
            obstacle_clear_m: 0.0,
            landing_clear_m: 0.0,
            touchdown_clear_m: 0.0,
            hysteresis2: 0.0,
            lidar_slope: [0.0; LIDAR_BIAS_MAX],
        };
        c.derive();
        c
    }

    /// To a config frame body (`config_to_wire`).
    pub fn to_wire(&self, effective_seq: u32, source: u8) -> Config {
        Config {
            effective_seq,
            source,
            x: self.x,
            g: self.g,
            dt: self.dt,
            acc_q: self.acc_f.q,
            acc_r: self.acc_f.r,
            range_q: self.range_f.q,
            range_r: self.range_f.r,
            kf_r: self.kf_r,
            kf_p0_pos: self.kf_p0_pos,
            kf_p0_vel: self.kf_p0_vel,
            var_floor: self.var_floor,
            sigma2_lidar: self.sigma2_lidar,
            sigma2_acc: self.sigma2_acc,
            obstacle_m: self.obstacle_m,
            landing_m: self.landing_m,
            touchdown_m: self.touchdown_m,
            hysteresis_m: self.hysteresis_m,
            gyro_bias_n: self.gyro_bias_n,
            profile: self.profile,
            lidar_bias_n: self.lidar_bias_n,
            lidar_bias_at_m: self.lidar_bias_at,
            lidar_bias_m: self.lidar_bias,
            // The firmware's send_config fills this in after config_to_wire.
            lidar_bias_source: 0,
            fl_acc_q: self.fl_acc_q,
            fl_hacc_q: self.fl_hacc_q,
            fl_range_r: self.fl_range_r,
            fl_gate_k2: self.fl_gate_k2,
            fl_reinit_n: self.fl_reinit_n,
            fl_cos_tilt: self.fl_cos_tilt,
            fl_vel_tau: self.fl_vel_tau,
            fl_zupt_r: self.fl_zupt_r,
            fl_still_a2: self.fl_still_a2,
            fl_still_n: self.fl_still_n,
            fl_still_counts: self.fl_still_counts,
            fl_att_tau: self.fl_att_tau,
            fl_p0_vz: self.fl_p0_vz,
        }
    }
}

/// Why the firmware would reject a configuration (`config_valid`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("config field {field} = {value} is out of range ({rule})")]
    Field { field: &'static str, value: f32, rule: &'static str },
    #[error("unknown estimator profile {0} (0 = paper, 1 = flight)")]
    Profile(u8),
    #[error("LIDAR bias table has {n} points, at most {LIDAR_BIAS_MAX} fit")]
    LidarTableTooLong { n: usize },
    #[error("LIDAR bias table point {i}: reading {at} m, bias {bias} m ({rule})")]
    LidarPoint { i: usize, at: f32, bias: f32, rule: &'static str },
}

/// `is_finite` of config_store.c: not NaN, |v| < 3e38.
fn finite(v: f32) -> bool {
    !v.is_nan() && v < 3.0e38 && v > -3.0e38
}

/// A rejection of `field` = `value` by `rule`.
fn bad(field: &'static str, value: f32, rule: &'static str) -> Result<(), ConfigError> {
    Err(ConfigError::Field { field, value, rule })
}

/// Mirrors `config_valid` in firmware/src/config_store.c, naming the first
/// field it would reject: X, the profile, the LIDAR table, the positive
/// parameters, the flight profile's, then the thresholds.
pub fn config_check(w: &Config) -> Result<(), ConfigError> {
    for v in w.x {
        if !finite(v) {
            return bad("x", v, "finite");
        }
    }
    if w.profile > profile::FLIGHT {
        return Err(ConfigError::Profile(w.profile));
    }
    lidar_table_check(w)?;
    positive_check(w)?;
    flight_check(w)?;
    thresholds_check(w)
}

/// `lidar_table_valid`: at most 16 points, finite, readings strictly
/// increasing by at least 1 mm, biases within ±10 m.
fn lidar_table_check(w: &Config) -> Result<(), ConfigError> {
    let n = w.lidar_bias_n as usize;
    if n > LIDAR_BIAS_MAX {
        return Err(ConfigError::LidarTableTooLong { n });
    }
    for i in 0..n {
        let (at, bias) = (w.lidar_bias_at_m[i], w.lidar_bias_m[i]);
        let point = |rule| Err(ConfigError::LidarPoint { i, at, bias, rule });
        if !(finite(at) && at > -1.0e4 && at < 1.0e4) {
            return point("the reading must be finite, within ±10 km");
        }
        if !(bias > -10.0 && bias < 10.0) {
            return point("the bias must be finite, within ±10 m");
        }
        if i > 0 && !(at - w.lidar_bias_at_m[i - 1] >= 1.0e-3) {
            return point("readings must increase by at least 1 mm");
        }
    }
    Ok(())
}

/// Every parameter `config_valid` and `flight_valid` take through `positive`.
fn positive_check(w: &Config) -> Result<(), ConfigError> {
    let positive: [(&'static str, f32); 17] = [
        ("fl_acc_q", w.fl_acc_q),
        ("fl_hacc_q", w.fl_hacc_q),
        ("fl_range_r", w.fl_range_r),
        ("fl_gate_k2", w.fl_gate_k2),
        ("fl_cos_tilt", w.fl_cos_tilt),
        ("fl_vel_tau", w.fl_vel_tau),
        ("fl_zupt_r", w.fl_zupt_r),
        ("g", w.g),
        ("dt", w.dt),
        ("acc_r", w.acc_r),
        ("range_r", w.range_r),
        ("kf_r", w.kf_r),
        ("kf_p0_pos", w.kf_p0_pos),
        ("kf_p0_vel", w.kf_p0_vel),
        ("var_floor", w.var_floor),
        ("sigma2_lidar", w.sigma2_lidar),
        ("sigma2_acc", w.sigma2_acc),
    ];
    for (field, v) in positive {
        if !(finite(v) && v > 0.0) {
            return bad(field, v, "positive and finite");
        }
    }
    Ok(())
}

/// The rest of `flight_valid`: counts at least 1, cos(tilt) at most 1, the
/// time constants at least dt, the stillness band not negative.
fn flight_check(w: &Config) -> Result<(), ConfigError> {
    if w.fl_reinit_n == 0 {
        return bad("fl_reinit_n", 0.0, "at least 1");
    }
    if !(w.fl_cos_tilt <= 1.0) {
        return bad("fl_cos_tilt", w.fl_cos_tilt, "at most 1");
    }
    if !(w.fl_vel_tau >= w.dt) {
        return bad("fl_vel_tau", w.fl_vel_tau, "at least dt");
    }
    if !(finite(w.fl_still_a2) && w.fl_still_a2 >= 0.0) {
        return bad("fl_still_a2", w.fl_still_a2, "finite, not negative");
    }
    if w.fl_still_n == 0 {
        return bad("fl_still_n", 0.0, "at least 1");
    }
    if !(finite(w.fl_att_tau) && w.fl_att_tau > 0.0 && w.fl_att_tau >= w.dt) {
        return bad("fl_att_tau", w.fl_att_tau, "positive, at least dt");
    }
    if !(finite(w.fl_p0_vz) && w.fl_p0_vz > 0.0) {
        return bad("fl_p0_vz", w.fl_p0_vz, "positive");
    }
    Ok(())
}

/// The rest of `config_valid`: the process noises and the hysteresis not
/// negative, the detection thresholds finite, the gyro bias count at least 1.
fn thresholds_check(w: &Config) -> Result<(), ConfigError> {
    for (field, v) in [("acc_q", w.acc_q), ("range_q", w.range_q), ("hysteresis_m", w.hysteresis_m)] {
        if !(finite(v) && v >= 0.0) {
            return bad(field, v, "finite, not negative");
        }
    }
    for (field, v) in [("obstacle_m", w.obstacle_m), ("landing_m", w.landing_m), ("touchdown_m", w.touchdown_m)] {
        if !finite(v) {
            return bad(field, v, "finite");
        }
    }
    if w.gyro_bias_n == 0 {
        return bad("gyro_bias_n", 0.0, "at least 1");
    }
    Ok(())
}
