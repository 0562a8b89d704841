//! Mirrors `firmware/src/estimator/estimator.c` (the stage order) and the
//! `est_config_t` / `est_state_t` / `est_input_t` types of estimator.h.

use crate::attitude::{attitude_step, gyro_bias_add, GYRO_RAD_PER_COUNT};
use crate::calib::{calib_apply, calib_default};
pub use crate::config_store::{config_check, ConfigError};
use crate::detect::detect_step;
use crate::flight::{flight_init, flight_q, flight_step};
use crate::fusion::fusion_height;
use crate::kf1d::{Kf1d, Kf1d3, Kf1dParams};
use crate::kf6::{kf6_init, kf6_step};
use crate::lidar::{lidar_correct, lidar_slopes};
use poda_proto::{dev, est, profile, LIDAR_BIAS_MAX};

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
    pub fl_still_counts: u16,
    pub fl_att_tau: f32,
    /// Variance of the vertical velocity when the height starts from its
    /// first range, m²/s².
    pub fl_p0_vz: f32,
    /// Derived by [`EstConfig::derive`] (`est_config_derive`), not on the wire: 1 − dt/fl_vel_tau.
    pub fl_gm: f32,
    /// fl_gm².
    pub fl_gm2: f32,
    /// dt·fl_gm.
    pub fl_dtgm: f32,
    /// Vertical Q = fl_acc_q·G·Gᵀ as [pp, pv, vv], G = [dt², dt].
    pub fl_qz: [f32; 3],
    /// Horizontal Q = fl_hacc_q·G·Gᵀ.
    pub fl_qxy: [f32; 3],
    /// g².
    pub fl_g2: f32,
    /// dt/fl_att_tau.
    pub fl_att_k: f32,
    /// 1 − fl_att_k.
    pub fl_att_1mk: f32,
    /// g/2.
    pub fl_half_g: f32,
    /// obstacle_m + hysteresis_m: OBSTACLE clears above it (`detect.c`).
    pub obstacle_clear_m: f32,
    /// landing_m + hysteresis_m.
    pub landing_clear_m: f32,
    /// touchdown_m + hysteresis_m.
    pub touchdown_clear_m: f32,
    /// hysteresis_m²: the flight height is known while P_hh is below it.
    pub hysteresis2: f32,
    /// GYRO_RAD_PER_COUNT·dt.
    pub gyro_k_dt: f32,
    /// g·X: Eq. (2) in m/s² (`calib_apply`).
    pub xg: [f32; 12],
    /// Bias slope into each table point (`lidar_slopes`).
    pub lidar_slope: [f32; LIDAR_BIAS_MAX],
}

impl EstConfig {
    /// `est_config_derive`: the flight profile's constants from the fields
    /// (the firmware derives them whenever it takes a configuration;
    /// [`Estimator::new`] and [`EstConfig::from_wire`] do it here).
    pub fn derive(&mut self) {
        let dt = self.dt;
        self.fl_gm = 1.0f32 - dt / self.fl_vel_tau;
        self.fl_gm2 = self.fl_gm * self.fl_gm;
        self.fl_dtgm = dt * self.fl_gm;
        self.fl_qz = flight_q(self.fl_acc_q, dt, dt * dt);
        self.fl_qxy = flight_q(self.fl_hacc_q, dt, dt * dt);
        self.fl_g2 = self.g * self.g;
        self.fl_att_k = dt / self.fl_att_tau;
        self.fl_att_1mk = 1.0f32 - self.fl_att_k;
        self.fl_half_g = 0.5f32 * self.g;
        self.obstacle_clear_m = self.obstacle_m + self.hysteresis_m;
        self.landing_clear_m = self.landing_m + self.hysteresis_m;
        self.touchdown_clear_m = self.touchdown_m + self.hysteresis_m;
        self.hysteresis2 = self.hysteresis_m * self.hysteresis_m;
        self.gyro_k_dt = GYRO_RAD_PER_COUNT * dt;
        for i in 0..12 {
            self.xg[i] = self.x[i] * self.g;
        }
        lidar_slopes(self);
    }

    /// `est_config_default`.
    pub fn default_for(dt: f32) -> Self {
        let mut c = Self {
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
            fl_acc_q: 0.32,
            fl_hacc_q: 0.32,
            fl_range_r: 4.0e-4,
            fl_gate_k2: 25.0,
            // 0.02 s of readings, at least one (estimator.c)
            fl_reinit_n: ((0.02f32 / dt + 0.5f32) as u16).max(1),
            fl_cos_tilt: 0.70710677,
            fl_vel_tau: 1.0,
            fl_zupt_r: 1.0e-4,
            fl_still_a2: 2.5,
            fl_still_n: (0.5f32 / dt + 0.5f32) as u16,
            fl_still_counts: 6,
            fl_att_tau: 5.0,
            fl_p0_vz: 0.01,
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
        c.derive();
        *self = c;
        Ok(())
    }

    /// What the firmware's `config_valid` (firmware/src/config_store.c)
    /// accepts, with the reason when it would reject.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let w = self.to_wire(0, 0);
        config_check(&w)
    }
}

/// `est_lt_pos` (estimator.h): a < b where a > 0 or b > 0, neither NaN, on
/// the bit patterns (f32 values of one sign order as their patterns do as
/// integers, and a negative pattern is below every positive one; the result
/// is the float comparison's).
pub fn est_lt_pos(a: f32, b: f32) -> bool {
    (a.to_bits() as i32) < (b.to_bits() as i32)
}

/// `est_gt_pos`: a > b, on the same terms.
pub fn est_gt_pos(a: f32, b: f32) -> bool {
    (a.to_bits() as i32) > (b.to_bits() as i32)
}

/// `est_abs_lt`: |a| < b for b ≥ 0.
pub fn est_abs_lt(a: f32, b: f32) -> bool {
    ((a.to_bits() & 0x7FFF_FFFF) as i32) < (b.to_bits() as i32)
}

/// `EST_MEMO_KEY`, `EST_MEMO_VAL`, `EST_MEMO_SLOTS`.
pub const MEMO_KEY: usize = 3;
pub const MEMO_VAL: usize = 5;
pub const MEMO_SLOTS: usize = 2;

/// `est_memo_t`: a memo of a data-independent covariance step, the
/// covariance of the last two computations (bit patterns) and what they
/// gave (a fixed point or a two-tick cycle of the f32 recursion hits every
/// tick). The configuration is not in the key: [`est_config_changed`]
/// forgets every memo.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstMemo {
    pub key: [[u32; MEMO_KEY]; MEMO_SLOTS],
    pub val: [[f32; MEMO_VAL]; MEMO_SLOTS],
    /// Bit i: slot i holds a result.
    pub set: u8,
    /// The slot the next result goes to.
    pub next: u8,
}

impl EstMemo {
    /// `est_memo_find`: the result stored for exactly this covariance (bit patterns).
    pub fn find(&self, key: &[f32; MEMO_KEY]) -> Option<[f32; MEMO_VAL]> {
        (0..MEMO_SLOTS)
            .find(|&j| self.set & (1 << j) != 0 && self.key[j].iter().zip(key).all(|(a, b)| *a == b.to_bits()))
            .map(|j| self.val[j])
    }

    /// `est_memo_find1`: the same for a key of one float (the others zero).
    pub fn find1(&self, key: f32) -> Option<[f32; MEMO_VAL]> {
        (0..MEMO_SLOTS).find(|&j| self.set & (1 << j) != 0 && self.key[j][0] == key.to_bits()).map(|j| self.val[j])
    }

    /// `est_memo_claim1`: [`EstMemo::claim`] for a key of one float.
    pub fn claim1(&mut self, key: f32) -> &mut [f32; MEMO_VAL] {
        self.claim(&[key, 0.0, 0.0])
    }

    /// `est_memo_claim`: the older slot takes the key, and the caller
    /// writes the values it uses into the slot returned.
    pub fn claim(&mut self, key: &[f32; MEMO_KEY]) -> &mut [f32; MEMO_VAL] {
        let j = self.next as usize;
        self.key[j] = key.map(f32::to_bits);
        self.set |= 1 << j;
        self.next = ((j + 1) % MEMO_SLOTS) as u8;
        &mut self.val[j]
    }
}

/// `est_config_changed`: a new configuration; the memos were computed with the old one.
pub fn est_config_changed(s: &mut EstState) {
    s.acc_f.memo.set = 0;
    s.range_f.memo.set = 0;
    s.fl_pz_pred.set = 0;
    s.fl_pz_upd.set = 0;
    s.fl_pxy_fixed = None;
    s.cal_raw = None;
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
    /// The last valid range, bias-corrected (Eq. 13's z_L), m.
    pub range_c: f32,
    pub fused_h: f32,
    pub z0_set: bool,
    pub flags: u8,
    /// Flight: vertical covariance [hh, hv, vv].
    pub fl_pz: [f32; 3],
    /// Flight: horizontal covariance, shared by x and y.
    pub fl_pxy: [f32; 3],
    pub fl_rejects: u16,
    /// Flight: ticks since the height last took a range (saturates).
    pub fl_unaided: u16,
    pub fl_still: u16,
    pub fl_h_init: bool,
    pub fl_prev_accel: [i16; 3],
    pub fl_prev_set: bool,
    /// The vertical covariance prediction's memo.
    pub fl_pz_pred: EstMemo,
    /// The vertical range update's memo (covariance and gain).
    pub fl_pz_upd: EstMemo,
    /// `fl_pxy_fixed`, `fl_pxy_inc`: the horizontal prediction's pp
    /// increment once its velocity terms are at their fixed point (a memo,
    /// [`flight_cov_predict_xy`](crate::flight::flight_cov_predict_xy)).
    pub fl_pxy_fixed: Option<f32>,
    /// `cal_raw`, `cal_raw_set`: the raw sample `acc_cal` was calibrated
    /// from (a memo, as the covariance memos).
    pub cal_raw: Option<[i16; 3]>,
}

/// The devices whose readings the estimator takes (`est_input_t`'s fields):
/// the magnetometer and the barometer are read and sent, not estimated from.
pub const EST_INPUT_DEVICES: u8 = dev::ACCEL | dev::GYRO | dev::LIDAR;

/// `est_input_t`: one tick's raw inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, schemars::JsonSchema)]
pub struct EstInput {
    pub accel: [i16; 3],
    pub gyro: [i16; 3],
    pub lidar_cm: u16,
    pub health: u8,
}

impl EstInput {
    /// The inputs a tick frame carries: as main.c's estimate(), the health
    /// is the devices whose values are usable (read, and not flagged
    /// invalid, stale or out of range: [`poda_proto::Tick::usable`]).
    pub fn from_tick(t: &poda_proto::Tick) -> Self {
        Self { accel: t.accel, gyro: t.gyro, lidar_cm: t.lidar_cm, health: t.usable() }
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
    pub fn new(mut config: EstConfig) -> Self {
        config.derive();
        let mut state = EstState::default();
        kf6_init(&mut state, &config);
        flight_init(&mut state, &config);
        Self { config, state }
    }

    /// A new configuration from the next step on (`config_from_wire`, which
    /// derives, then `est_config_changed` in the firmware's SetConfig
    /// handling); the state is kept.
    pub fn set_config(&mut self, config: EstConfig) {
        self.config = config;
        self.config.derive();
        est_config_changed(&mut self.state);
    }

    /// `est_step`.
    pub fn step(&mut self, input: &EstInput) {
        let c = &self.config;
        let s = &mut self.state;
        let accel_ok = input.health & dev::ACCEL != 0;
        // 1. calibration, Eq. (2), of a raw sample other than the one
        //    acc_cal came from (the same sample read again gives the same
        //    acc_cal; set_config forgets it)
        if accel_ok && s.cal_raw != Some(input.accel) {
            calib_apply(&c.xg, input.accel, &mut s.acc_cal);
            s.cal_raw = Some(input.accel);
        }
        // 2. pre-filters
        if accel_ok {
            s.acc_f.step(&c.acc_f, c.var_floor, s.acc_cal);
        }
        let range_ok = input.health & dev::LIDAR != 0 && input.lidar_cm > 1;
        if range_ok {
            let z = lidar_correct(c, input.lidar_cm as f32 * 0.01f32);
            s.range_c = z;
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
                attitude_step(s, input.gyro, c.gyro_k_dt);
            }
        }
        // 4. paper: position/velocity KF, Eqs. (7)-(11); flight: flight.c
        if c.profile == profile::PAPER {
            if accel_ok {
                let acc = s.acc_f.x;
                kf6_step(s, c, acc);
            }
        } else {
            let range = s.range_c;
            flight_step(s, c, input.accel, accel_ok, range_ok, range);
        }
        // 5. paper: height fusion, Eq. (13), z_L the bias-corrected reading;
        //    flight: the filter's height
        if c.profile == profile::PAPER {
            let z_acc = s.z0 + s.pos[2];
            s.fused_h = if s.z0_set { fusion_height(s.range_c, z_acc, c.sigma2_lidar, c.sigma2_acc) } else { z_acc };
        } else {
            s.fused_h = s.pos[2];
        }
        // 6. detection
        est_flags_step(s, c, range_ok);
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
            p_diag: est_p_diag(s, &self.config),
            est_flags: s.flags,
        }
    }
}

/// `est_p_diag`: the tick frame's p_diag (position variances x, y, z, then velocity).
pub fn est_p_diag(s: &EstState, c: &EstConfig) -> [f32; 6] {
    if c.profile == profile::PAPER {
        [s.p[0], s.p[0], s.p[0], s.p[2], s.p[2], s.p[2]]
    } else {
        [s.fl_pxy[0], s.fl_pxy[0], s.fl_pz[0], s.fl_pxy[2], s.fl_pxy[2], s.fl_pz[2]]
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

/// `est_flags_step`: stage 6 of `est_step`, the detection flags and the
/// status bits. The height is known under the paper profile always, under
/// the flight profile while P_hh < hysteresis^2 and the last range was not
/// rejected by the gate (estimator.c).
fn est_flags_step(s: &mut EstState, c: &EstConfig, range_ok: bool) {
    let height_ok =
        c.profile == profile::PAPER || (s.fl_h_init && s.fl_rejects == 0 && est_lt_pos(s.fl_pz[0], c.hysteresis2));
    let mut flags = detect_step(s.flags, c, s.range_f.x, s.range_f.init, s.fused_h, height_ok);
    flags &= !(est::GYRO_BIAS_READY | est::RANGE_VALID);
    if s.gyro_n >= c.gyro_bias_n {
        flags |= est::GYRO_BIAS_READY;
    }
    if range_ok {
        flags |= est::RANGE_VALID;
    }
    s.flags = flags;
}

#[cfg(test)]
mod tests {
    use super::{EstConfig, EstInput, Estimator};
    use poda_proto::dev;

    /// The pre-filter variance after one step from `p` (kf1d_gain written out).
    fn next_p(p: f32, q: f32, r: f32) -> f32 {
        let pp = p + q;
        let k = pp / (pp + r);
        k * r
    }

    /// Tick k of a level board that vibrates (±20 counts on every axis, so
    /// never a ZUPT), with the LiDAR reading `lidar_cm`.
    fn vibrating(k: u32, lidar_cm: u16, health: u8) -> EstInput {
        let shake = if k.is_multiple_of(2) { 20 } else { -20 };
        EstInput { accel: [shake, -shake, 264 + shake], gyro: [0; 3], lidar_cm, health }
    }

    /// Flight profile over a step in the surface (the GVI plate's edge): at
    /// 25 cm LANDING_ZONE is on; the first range from 70 cm is rejected by
    /// the gate and the height, still at 25 cm, is in doubt, so the flag
    /// clears at once; the next restarts the height at 70 cm.
    #[test]
    fn a_rejected_range_clears_the_landing_flags_until_the_height_restarts() {
        let all = dev::ACCEL | dev::GYRO | dev::LIDAR;
        let mut c = EstConfig::default_for(0.1);
        // at 10 Hz the height restarts at the first rejected range (the
        // reading measured just before its tick); two, as at 100 Hz, leave
        // a tick in doubt between
        assert_eq!(c.fl_reinit_n, 1);
        c.fl_reinit_n = 2;
        let mut e = Estimator::new(c);
        let input = |k: u32, lidar_cm: u16| vibrating(k, lidar_cm, all);
        for k in 0..100 {
            e.step(&input(k, 25));
        }
        assert_ne!(e.state.flags & poda_proto::est::LANDING_ZONE, 0, "on at 25 cm: {}", e.outputs().fused_h);
        e.step(&input(100, 70));
        assert_eq!(e.state.fl_rejects, 1, "the step is rejected once");
        assert!(e.outputs().fused_h < 0.3, "the height has not moved yet: {}", e.outputs().fused_h);
        assert_eq!(
            e.state.flags & (poda_proto::est::LANDING_ZONE | poda_proto::est::TOUCHDOWN),
            0,
            "but it is in doubt"
        );
        e.step(&input(101, 70));
        assert_eq!(e.state.fl_rejects, 0);
        assert!((e.outputs().fused_h - 0.7).abs() < 0.01, "restarted: {}", e.outputs().fused_h);
        assert_eq!(e.state.flags & poda_proto::est::LANDING_ZONE, 0);

        // The 10 Hz default: restarted at the step's first reading.
        let mut e = Estimator::new(EstConfig::default_for(0.1));
        for k in 0..100 {
            e.step(&input(k, 25));
        }
        e.step(&input(100, 70));
        assert_eq!(e.state.fl_rejects, 0);
        assert!((e.outputs().fused_h - 0.7).abs() < 0.01, "restarted at once: {}", e.outputs().fused_h);
        assert_eq!(e.state.flags & poda_proto::est::LANDING_ZONE, 0);
    }

    /// Flight profile, LiDAR gone for 10 s while the accelerometer reads a
    /// vertical bias (z 8 counts high, ≈ 0.3 m/s², vibrating so no ZUPT):
    /// dead reckoning alone would put the height ~15 m off; after
    /// fl_vel_tau without a range the height holds (flight_unaided) and
    /// its variance grows past what the landing flags accept.
    #[test]
    fn without_a_range_the_flight_height_holds() {
        let all = dev::ACCEL | dev::GYRO | dev::LIDAR;
        let mut e = Estimator::new(EstConfig::default_for(0.1));
        let input = |k: u32, health: u8| vibrating(k, 120, health);
        for k in 0..100 {
            e.step(&input(k, all));
        }
        let h0 = e.outputs().fused_h;
        assert!((h0 - 1.2).abs() < 0.05, "{h0}");
        for k in 100..200 {
            e.step(&input(k, all & !dev::LIDAR));
            if k == 108 {
                assert!(!super::super::flight::flight_unaided(&e.state, &e.config), "dead reckoning for fl_vel_tau");
            }
        }
        assert!(super::super::flight::flight_unaided(&e.state, &e.config));
        let o = e.outputs();
        // a τ²/2 dead-reckoned, then a τ² as the velocity decays: ≈ 0.45 m (15 m without the hold).
        assert!((o.fused_h - h0).abs() < 1.0, "the height held: {} after {h0}", o.fused_h);
        assert!(o.vel[2].abs() < 0.01, "the vertical velocity decayed: {}", o.vel[2]);
        let hyst = e.config.hysteresis_m;
        assert!(o.p_diag[2] > hyst * hyst, "the height is no longer known: P_hh {}", o.p_diag[2]);
        // The range back: the height takes it again.
        for k in 200..230 {
            e.step(&input(k, all));
        }
        assert!((e.outputs().fused_h - 1.2).abs() < 0.05 && e.state.fl_unaided == 0);
    }

    #[test]
    fn the_same_raw_sample_read_again_is_not_calibrated_again_but_a_new_x_is_applied() {
        let input = EstInput {
            accel: [10, -20, 250],
            gyro: [0; 3],
            lidar_cm: 120,
            health: dev::ACCEL | dev::GYRO | dev::LIDAR,
        };
        let mut e = Estimator::new(EstConfig::default_for(0.004));
        e.step(&input);
        let first = e.state.acc_cal;
        assert_eq!(e.state.cal_raw, Some(input.accel));
        e.step(&input);
        assert_eq!(e.state.acc_cal.map(f32::to_bits), first.map(f32::to_bits));
        // A new X (SetConfig, or the six-position result's Config frame):
        // the same raw sample is calibrated with it at the next step.
        let mut c = e.config;
        c.x[0] *= 1.01;
        e.set_config(c);
        assert_eq!(e.state.cal_raw, None);
        e.step(&input);
        let mut expect = [0.0f32; 3];
        crate::calib::calib_apply(&e.config.xg, input.accel, &mut expect);
        assert_eq!(e.state.acc_cal.map(f32::to_bits), expect.map(f32::to_bits));
        assert_ne!(expect[0].to_bits(), first[0].to_bits());
    }

    #[test]
    fn a_new_configuration_is_not_answered_from_the_memos() {
        let input =
            EstInput { accel: [0, 0, 256], gyro: [0; 3], lidar_cm: 120, health: dev::ACCEL | dev::GYRO | dev::LIDAR };
        let mut e = Estimator::new(EstConfig::default_for(0.1));
        for _ in 0..200 {
            e.step(&input);
        }
        // Settled: the memo answers, and agrees with the recursion.
        let p = e.state.acc_f.p;
        assert_eq!(next_p(p, 0.02, 0.8).to_bits(), p.to_bits(), "the default pre-filter settled on a fixed point");
        assert!(e.state.acc_f.memo.set != 0 && e.state.fl_pz_upd.set != 0);

        let mut c = e.config;
        c.acc_f.q = 0.05;
        let mut stale = e.clone();
        e.set_config(c);
        e.step(&input);
        assert_eq!(e.state.acc_f.p.to_bits(), next_p(p, 0.05, 0.8).to_bits(), "computed with the new q");

        // Assigning the configuration without set_config would keep the old answer:
        // what the test guards against.
        stale.config = c;
        stale.step(&input);
        assert_ne!(stale.state.acc_f.p.to_bits(), next_p(p, 0.05, 0.8).to_bits());
    }
}
