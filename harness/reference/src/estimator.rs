//! Mirrors `firmware/src/estimator/estimator.c` (the stage order) and the
//! `est_config_t` / `est_state_t` / `est_input_t` types of estimator.h.

use crate::attitude::{attitude_step, gyro_bias_add};
use crate::calib::{calib_apply, calib_default};
use crate::detect::detect_step;
use crate::fusion::fusion_height;
use crate::kf1d::{Kf1d, Kf1d3, Kf1dParams};
use crate::kf6::{kf6_init, kf6_step};
use poda_proto::{dev, est, Config};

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
        }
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
        }
    }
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
