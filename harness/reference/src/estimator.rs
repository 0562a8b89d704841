//! Mirrors `firmware/src/estimator/estimator.c` (the stage order) and the
//! `est_config_t` / `est_state_t` / `est_input_t` types of estimator.h.

use crate::attitude::{attitude_step, gyro_bias_add};
use crate::calib::{calib_apply, calib_default};
use crate::detect::detect_step;
use crate::fusion::fusion_height;
use crate::kf1d::{Kf1d, Kf1d3, Kf1dParams};
use crate::kf6::{kf6_init, kf6_step};
use poda_proto::{dev, est, profile, Config, LIDAR_BIAS_MAX};

/// `est_config_t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstConfig {
    pub x: [f32; 12],
    pub g: f32,
    pub dt: f32,
    pub acc_f: Kf1dParams,
    pub range_f: Kf1dParams,
    pub kf_r: f32,
    pub kf_p0_pos: f32,
    pub kf_p0_vel: f32,
    pub var_floor: f32,
    pub sigma2_lidar: f32,
    pub sigma2_acc: f32,
    pub obstacle_m: f32,
    pub landing_m: f32,
    pub touchdown_m: f32,
    pub hysteresis_m: f32,
    pub gyro_bias_n: u16,
    /// `EST_PROFILE_PAPER` (0) or `EST_PROFILE_FLIGHT` (1): poda_proto::profile.
    pub profile: u8,
    /// Points used in the LIDAR bias table (0: no correction).
    pub lidar_bias_n: u8,
    /// LIDAR readings of the bias table, m, strictly increasing.
    pub lidar_bias_at: [f32; LIDAR_BIAS_MAX],
    /// Bias (reading − true range) at each reading, m.
    pub lidar_bias: [f32; LIDAR_BIAS_MAX],
    pub fl_acc_q: f32,
    pub fl_hacc_q: f32,
    pub fl_range_r: f32,
    pub fl_gate_k2: f32,
    pub fl_reinit_n: u16,
    pub fl_cos_tilt: f32,
    pub fl_vel_tau: f32,
    pub fl_zupt_r: f32,
    pub fl_still_a2: f32,
    pub fl_still_n: u16,
}

impl EstConfig {
    /// `est_config_default`.
    pub fn default_for(dt: f32) -> Self {
        Self {
            x: calib_default(),
            g: 9.8066,
            dt,
            acc_f: Kf1dParams { q: 0.02, r: 0.8 },
            range_f: Kf1dParams { q: 1.0e-5, r: 1.69e-4 },
            kf_r: 0.8,
            kf_p0_pos: 1.0,
            kf_p0_vel: 1.0,
            var_floor: 1.0e-12,
            sigma2_lidar: 1.69e-4,
            sigma2_acc: 1.0e-4,
            obstacle_m: 0.5,
            landing_m: 0.3,
            touchdown_m: 0.05,
            hysteresis_m: 0.05,
            gyro_bias_n: 50,
            profile: profile::FLIGHT,
            lidar_bias_n: 0,
            lidar_bias_at: [0.0; LIDAR_BIAS_MAX],
            lidar_bias: [0.0; LIDAR_BIAS_MAX],
            fl_acc_q: 0.8,
            fl_hacc_q: 0.8,
            fl_range_r: 4.0e-4,
            fl_gate_k2: 25.0,
            fl_reinit_n: (0.5f32 / dt + 0.5f32) as u16,
            fl_cos_tilt: 0.70710677,
            fl_vel_tau: 1.0,
            fl_zupt_r: 1.0e-4,
            fl_still_a2: 2.5,
            fl_still_n: (0.5f32 / dt + 0.5f32) as u16,
        }
    }

    /// The paper profile with the same defaults otherwise.
    pub fn paper_for(dt: f32) -> Self {
        Self { profile: profile::PAPER, ..Self::default_for(dt) }
    }

    /// Sets the LIDAR bias table from (reading m, bias m) points: at most
    /// [`LIDAR_BIAS_MAX`], readings strictly increasing (checked by the
    /// firmware's SetConfig validation as by [`EstConfig::validate`]).
    pub fn set_lidar_bias(&mut self, points: &[(f32, f32)]) -> Result<(), ConfigError> {
        if points.len() > LIDAR_BIAS_MAX {
            return Err(ConfigError::LidarTableTooLong { n: points.len() });
        }
        let mut c = *self;
        c.lidar_bias_n = points.len() as u8;
        c.lidar_bias_at = [0.0; LIDAR_BIAS_MAX];
        c.lidar_bias = [0.0; LIDAR_BIAS_MAX];
        for (i, (at, b)) in points.iter().enumerate() {
            c.lidar_bias_at[i] = *at;
            c.lidar_bias[i] = *b;
        }
        c.validate()?;
        *self = c;
        Ok(())
    }

    /// What the firmware's `config_valid` (firmware/src/config_store.c)
    /// accepts, with the reason when it would reject.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let w = self.to_wire(0, 0);
        config_check(&w)
    }

    /// From a config frame (`config_from_wire` in firmware/src/config_store.c).
    pub fn from_wire(w: &Config) -> Self {
        Self {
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
        }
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

/// Mirrors `config_valid` in firmware/src/config_store.c, naming the first
/// field it would reject.
pub fn config_check(w: &Config) -> Result<(), ConfigError> {
    let bad = |field: &'static str, value: f32, rule: &'static str| Err(ConfigError::Field { field, value, rule });
    for v in w.x {
        if !finite(v) {
            return bad("x", v, "finite");
        }
    }
    if w.profile > profile::FLIGHT {
        return Err(ConfigError::Profile(w.profile));
    }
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
    let positive: [(&'static str, f32); 16] = [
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
    ];
    for (field, v) in positive {
        if !(finite(v) && v > 0.0) {
            return bad(field, v, "positive and finite");
        }
    }
    if !(finite(w.sigma2_acc) && w.sigma2_acc > 0.0) {
        return bad("sigma2_acc", w.sigma2_acc, "positive and finite");
    }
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

/// `est_state_t`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstState {
    pub acc_cal: [f32; 3],
    pub acc_f: Kf1d3,
    pub range_f: Kf1d,
    pub gyro_sum: [i32; 3],
    pub gyro_n: u16,
    pub gyro_bias: [f32; 3],
    pub att: [f32; 3],
    pub pos: [f32; 3],
    pub vel: [f32; 3],
    /// The shared per-axis covariance block [pp, pv, vv].
    pub p: [f32; 3],
    pub z0: f32,
    pub fused_h: f32,
    pub z0_set: bool,
    pub flags: u8,
}

/// `est_input_t`: one tick's raw inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct EstInput {
    pub accel: [i16; 3],
    pub gyro: [i16; 3],
    pub lidar_cm: u16,
    pub health: u8,
}

impl EstInput {
    /// The inputs a tick frame carries.
    pub fn from_tick(t: &poda_proto::Tick) -> Self {
        Self { accel: t.accel, gyro: t.gyro, lidar_cm: t.lidar_cm, health: t.health }
    }
}

/// The estimator: configuration and state.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimator {
    pub config: EstConfig,
    pub state: EstState,
}

impl Estimator {
    /// `est_init`.
    pub fn new(config: EstConfig) -> Self {
        let mut state = EstState::default();
        kf6_init(&mut state, &config);
        Self { config, state }
    }

    /// `est_step`.
    pub fn step(&mut self, input: &EstInput) {
        let c = &self.config;
        let s = &mut self.state;
        let accel_ok = input.health & dev::ACCEL != 0;
        // 1. calibration, Eq. (2)
        if accel_ok {
            calib_apply(&c.x, c.g, input.accel, &mut s.acc_cal);
        }
        // 2. pre-filters
        if accel_ok {
            s.acc_f.step(&c.acc_f, c.var_floor, s.acc_cal);
        }
        let range_ok = input.health & dev::LIDAR != 0 && input.lidar_cm > 1;
        if range_ok {
            let z = input.lidar_cm as f32 * 0.01f32;
            s.range_f.step(&c.range_f, c.var_floor, z);
            if !s.z0_set {
                s.z0 = z;
                s.z0_set = true;
            }
        }
        // 3. gyro bias, then attitude
        if input.health & dev::GYRO != 0 {
            if s.gyro_n < c.gyro_bias_n {
                gyro_bias_add(s, input.gyro, c.gyro_bias_n);
            } else {
                attitude_step(s, input.gyro, c.dt);
            }
        }
        // 4. position/velocity KF, Eqs. (7)-(11)
        if accel_ok {
            let acc = s.acc_f.x;
            kf6_step(s, c, acc);
        }
        // 5. height fusion, Eq. (13)
        let z_acc = s.z0 + s.pos[2];
        s.fused_h =
            if s.range_f.init { fusion_height(s.range_f.x, z_acc, c.sigma2_lidar, c.sigma2_acc) } else { z_acc };
        // 6. detection
        let mut flags = detect_step(s.flags, c, s.range_f.x, s.range_f.init, s.fused_h);
        flags &= !(est::GYRO_BIAS_READY | est::RANGE_VALID);
        if s.gyro_n >= c.gyro_bias_n {
            flags |= est::GYRO_BIAS_READY;
        }
        if range_ok {
            flags |= est::RANGE_VALID;
        }
        s.flags = flags;
    }

    /// The estimate fields of a tick frame, as this estimator has them now
    /// (`estimate()` in firmware/src/main.c), in field order.
    pub fn outputs(&self) -> Outputs {
        let s = &self.state;
        Outputs {
            acc_cal: s.acc_cal,
            acc_f: s.acc_f.x,
            range_f: s.range_f.x,
            att: s.att,
            pos: s.pos,
            vel: s.vel,
            fused_h: s.fused_h,
            p_diag: [s.p[0], s.p[0], s.p[0], s.p[2], s.p[2], s.p[2]],
            est_flags: s.flags,
        }
    }
}

/// The estimates a tick frame carries.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outputs {
    pub acc_cal: [f32; 3],
    pub acc_f: [f32; 3],
    pub range_f: f32,
    pub att: [f32; 3],
    pub pos: [f32; 3],
    pub vel: [f32; 3],
    pub fused_h: f32,
    pub p_diag: [f32; 6],
    pub est_flags: u8,
}

impl Outputs {
    /// The same fields as a tick frame has them (CALIBRATING masked off:
    /// the checker compares that bit separately).
    pub fn of_tick(t: &poda_proto::Tick) -> Self {
        Self {
            acc_cal: t.acc_cal,
            acc_f: t.acc_f,
            range_f: t.range_f,
            att: t.att,
            pos: t.pos,
            vel: t.vel,
            fused_h: t.fused_h,
            p_diag: t.p_diag,
            est_flags: t.est_flags & !est::CALIBRATING,
        }
    }

    /// Every float field as (name, index, value), in frame order.
    pub fn floats(&self) -> impl Iterator<Item = (&'static str, usize, f32)> + '_ {
        let groups: [(&'static str, &[f32]); 9] = [
            ("acc_cal", &self.acc_cal),
            ("acc_f", &self.acc_f),
            ("range_f", std::slice::from_ref(&self.range_f)),
            ("att", &self.att),
            ("pos", &self.pos),
            ("vel", &self.vel),
            ("fused_h", std::slice::from_ref(&self.fused_h)),
            ("p_diag", &self.p_diag),
            ("", &[]),
        ];
        groups.into_iter().flat_map(|(name, vals)| vals.iter().enumerate().map(move |(i, v)| (name, i, *v)))
    }
}
