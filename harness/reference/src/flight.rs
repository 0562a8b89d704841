//! Mirrors `firmware/src/estimator/flight.c`: the flight profile. Vertical
//! [h, v_z] driven by the world-frame vertical acceleration with process
//! noise, measured by the bias-corrected, tilt-compensated range (tilt
//! limit, innovation gate, re-initialisation after a run of rejections);
//! horizontal [p, v] per axis with a Gauss–Markov velocity (semi-implicit
//! Euler); at rest a zero-velocity update and no integration
//! (docs/estimator.md, "flight profile").

use crate::estimator::{est_abs_lt, est_gt_pos, est_lt_pos, EstConfig, EstMemo, EstState};
use crate::trig::trig_sincos;

/// `flight_init`.
pub fn flight_init(s: &mut EstState, c: &EstConfig) {
    s.fl_pz = [c.fl_range_r, 0.0, c.fl_p0_vz];
    s.fl_pxy = [c.var_floor, 0.0, c.kf_p0_vel];
    s.fl_pxy_fixed = None;
    s.fl_h_init = false;
    s.fl_rejects = 0;
    s.fl_still = 0;
    s.fl_unaided = 0;
}

/// `flight_rotate`: w = Rz(yaw) Ry(pitch) Rx(roll) a, sc = [sφ, cφ, sθ, cθ, sψ, cψ].
pub fn flight_rotate(sc: &[f32; 6], a: &[f32; 3]) -> [f32; 3] {
    let y1 = sc[1] * a[1] - sc[0] * a[2];
    let z1 = sc[0] * a[1] + sc[1] * a[2];
    let x2 = sc[3] * a[0] + sc[2] * z1;
    let w2 = sc[3] * z1 - sc[2] * a[0];
    let w0 = sc[5] * x2 - sc[4] * y1;
    let w1 = sc[4] * x2 + sc[5] * y1;
    [w0, w1, w2]
}

/// `flight_cov_predict`: P = A P Aᵀ + Q, A = [1 b; 0 a], `a2` = a²; pp +
/// (2b·pv + b²·vv + qpp) as pp + inc, inc = b·(pv + (pv + b·vv)) + qpp, a
/// function of pv and vv only. Returns inc.
pub fn flight_cov_predict(p: &mut [f32; 3], b: f32, a: f32, a2: f32, q: &[f32; 3], floor: f32) -> f32 {
    let pv = p[1] + b * p[2];
    let inc = b * (p[1] + pv) + q[0];
    let pp = p[0] + inc;
    let vv = a2 * p[2] + q[2];
    let pv = a * pv + q[1];
    p[0] = if est_lt_pos(pp, floor) { floor } else { pp };
    p[1] = pv;
    p[2] = if est_lt_pos(vv, floor) { floor } else { vv };
    inc
}

/// `flight_cov_predict_xy`: the horizontal covariance's prediction; once its
/// velocity terms are at their fixed point, only pp + inc (the same bits as
/// the whole prediction; `flight_zupt` and `est_config_changed` forget it).
pub fn flight_cov_predict_xy(s: &mut EstState, c: &EstConfig) {
    let floor = c.var_floor;
    if let Some(inc) = s.fl_pxy_fixed {
        let pp = s.fl_pxy[0] + inc;
        s.fl_pxy[0] = if est_lt_pos(pp, floor) { floor } else { pp };
        return;
    }
    let (pv, vv) = (s.fl_pxy[1].to_bits(), s.fl_pxy[2].to_bits());
    let inc = flight_cov_predict(&mut s.fl_pxy, c.fl_dtgm, c.fl_gm, c.fl_gm2, &c.fl_qxy, floor);
    if s.fl_pxy[1].to_bits() == pv && s.fl_pxy[2].to_bits() == vv {
        s.fl_pxy_fixed = Some(inc);
    }
}

/// `flight_cov_predict_cv`: the same for A = [1 dt; 0 1].
pub fn flight_cov_predict_cv(p: &mut [f32; 3], dt: f32, q: &[f32; 3], floor: f32) {
    let pv = p[1] + dt * p[2];
    let pp = p[0] + dt * (p[1] + pv) + q[0];
    let vv = p[2] + q[2];
    let pv = pv + q[1];
    p[0] = if est_lt_pos(pp, floor) { floor } else { pp };
    p[1] = pv;
    p[2] = if est_lt_pos(vv, floor) { floor } else { vv };
}

/// `flight_cov_predict_cv_memo`: the same through a memo (the vertical
/// covariance's fixed point or two-tick cycle in flight).
pub fn flight_cov_predict_cv_memo(m: &mut EstMemo, p: &mut [f32; 3], dt: f32, q: &[f32; 3], floor: f32) {
    if let Some(v) = m.find(p) {
        p.copy_from_slice(&v[..3]);
        return;
    }
    let val = m.claim(p);
    flight_cov_predict_cv(p, dt, q, floor);
    val[..3].copy_from_slice(p);
}

/// `flight_q`: Q = q G Gᵀ, G = [g0, dt].
pub fn flight_q(q: f32, dt: f32, g0: f32) -> [f32; 3] {
    let qg = g0 * q;
    [g0 * qg, dt * qg, dt * (dt * q)]
}

/// `flight_pos_gain`: the gain P Hᵀ / S (H = [1 0], S = `sv`) and the
/// updated covariance (I − k H) P, S = pp + r, its first row as k0·r, k1·r.
pub fn flight_pos_gain(p: &mut [f32; 3], sv: f32, r: f32, floor: f32) -> [f32; 2] {
    let inv_s = 1.0f32 / sv;
    let k0 = p[0] * inv_s;
    let k1 = p[1] * inv_s;
    let pp = k0 * r;
    let pv = k1 * r;
    let vv = p[2] - k1 * p[1];
    p[0] = if est_lt_pos(pp, floor) { floor } else { pp };
    p[1] = pv;
    p[2] = if est_lt_pos(vv, floor) { floor } else { vv };
    [k0, k1]
}

/// `flight_pos_update`: the state update with that gain, innovation `nu`.
pub fn flight_pos_update(pos: &mut f32, vel: &mut f32, k: [f32; 2], nu: f32) {
    let (k0, k1) = (k[0], k[1]);
    *pos = *pos + k0 * nu;
    *vel = *vel + k1 * nu;
}

/// `flight_zupt`: at rest, every velocity zero (known to `fl_zupt_r`),
/// nothing integrated; the height's variance still grows by its process
/// noise (`fl_qz[0]`), so the range keeps moving it.
pub fn flight_zupt(s: &mut EstState, c: &EstConfig) {
    let r = c.fl_zupt_r;
    s.vel = [0.0; 3];
    s.fl_pxy[1] = 0.0;
    s.fl_pxy[2] = r;
    s.fl_pxy_fixed = None;
    s.fl_pz[1] = 0.0;
    s.fl_pz[2] = r;
    if s.fl_h_init {
        s.fl_pz[0] = s.fl_pz[0] + c.fl_qz[0];
    }
}

/// `flight_range`: the range as a height measurement; true when the
/// height took it (first, accepted or restarted from it).
pub fn flight_range(s: &mut EstState, c: &EstConfig, range: f32, cos_tilt: f32) -> bool {
    if est_lt_pos(cos_tilt, c.fl_cos_tilt) {
        return false;
    }
    let z = range * cos_tilt;
    if !s.fl_h_init {
        s.pos[2] = z;
        s.vel[2] = 0.0;
        s.fl_pz = [c.fl_range_r, 0.0, c.fl_p0_vz];
        s.fl_h_init = true;
        return true;
    }
    let nu = z - s.pos[2];
    let sv = s.fl_pz[0] + c.fl_range_r;
    if est_gt_pos(nu * nu, c.fl_gate_k2 * sv) {
        s.fl_rejects += 1;
        if s.fl_rejects >= c.fl_reinit_n {
            s.pos[2] = z;
            s.fl_pz[0] = c.fl_range_r;
            s.fl_pz[1] = 0.0;
            s.fl_rejects = 0;
            return true;
        }
        return false;
    }
    s.fl_rejects = 0;
    // the gain and the covariance depend on the covariance and the
    // configuration only: memoised (the fixed point of predict + update)
    let p = &mut s.fl_pz;
    let m = &mut s.fl_pz_upd;
    let k = if let Some(v) = m.find(p) {
        p.copy_from_slice(&v[..3]);
        [v[3], v[4]]
    } else {
        let val = m.claim(p);
        let k = flight_pos_gain(p, sv, c.fl_range_r, c.var_floor);
        val[..3].copy_from_slice(p);
        val[3..].copy_from_slice(&k);
        k
    };
    let (mut h, mut v) = (s.pos[2], s.vel[2]);
    flight_pos_update(&mut h, &mut v, k, nu);
    s.pos[2] = h;
    s.vel[2] = v;
    true
}

/// `flight_unaided`: the height has taken no range for fl_vel_tau.
pub fn flight_unaided(s: &EstState, c: &EstConfig) -> bool {
    s.fl_unaided != 0 && !est_lt_pos(f32::from(s.fl_unaided) * c.dt, c.fl_vel_tau)
}

/// `flight_tilt`: roll and pitch towards the accelerometer's gravity direction.
pub fn flight_tilt(s: &mut EstState, c: &EstConfig) {
    let a = s.acc_cal;
    if !est_gt_pos(a[2], c.fl_half_g) {
        return;
    }
    // att + k·(g_angle − att) as (1 − k)·att + (k/a_z)·a
    let kinv = c.fl_att_k / a[2];
    s.att[0] = c.fl_att_1mk * s.att[0] + kinv * a[1];
    s.att[1] = c.fl_att_1mk * s.att[1] - kinv * a[0];
}

/// `flight_calm`: no raw axis changed by more than `counts` since the last tick.
pub fn flight_calm(s: &mut EstState, raw: [i16; 3], counts: u16) -> bool {
    let mut calm = s.fl_prev_set;
    for i in 0..3 {
        let d = (raw[i] as i32 - s.fl_prev_accel[i] as i32).abs();
        if d > counts as i32 {
            calm = false;
        }
        s.fl_prev_accel[i] = raw[i];
    }
    s.fl_prev_set = true;
    calm
}

/// `flight_step`.
pub fn flight_step(s: &mut EstState, c: &EstConfig, raw: [i16; 3], accel_ok: bool, range_ok: bool, range: f32) {
    if accel_ok && s.gyro_n >= c.gyro_bias_n {
        flight_tilt(s, c);
    }
    let (s0, c0) = trig_sincos(s.att[0]);
    let (s1, c1) = trig_sincos(s.att[1]);
    let mut sc = [s0, c0, s1, c1, 0.0, 0.0];
    if accel_ok {
        let a = s.acc_cal;
        let mut still = false;
        if flight_calm(s, raw, c.fl_still_counts) {
            let a2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
            let d = a2 - c.fl_g2;
            still = est_abs_lt(d, c.fl_still_a2);
        }
        if still {
            if s.fl_still < c.fl_still_n {
                s.fl_still += 1;
            }
        } else {
            s.fl_still = 0;
        }
        if s.fl_still >= c.fl_still_n {
            flight_zupt(s, c);
        } else {
            let dt = c.dt;
            let (s2, c2) = trig_sincos(s.att[2]);
            sc[4] = s2;
            sc[5] = c2;
            let w = flight_rotate(&sc, &s.acc_f.x);
            if s.fl_h_init {
                if flight_unaided(s, c) {
                    // no range for fl_vel_tau: the height holds
                    s.vel[2] = c.fl_gm * s.vel[2];
                    s.pos[2] = s.pos[2] + dt * s.vel[2];
                    flight_cov_predict(&mut s.fl_pz, c.fl_dtgm, c.fl_gm, c.fl_gm2, &c.fl_qz, c.var_floor);
                } else {
                    let u = w[2] - c.g;
                    s.vel[2] = s.vel[2] + dt * u;
                    s.pos[2] = s.pos[2] + dt * s.vel[2];
                    flight_cov_predict_cv_memo(&mut s.fl_pz_pred, &mut s.fl_pz, dt, &c.fl_qz, c.var_floor);
                }
            }
            for i in 0..2 {
                s.vel[i] = c.fl_gm * s.vel[i] + dt * w[i];
                s.pos[i] = s.pos[i] + dt * s.vel[i];
            }
            flight_cov_predict_xy(s, c);
        }
    }
    if range_ok && flight_range(s, c, range, sc[1] * sc[3]) {
        s.fl_unaided = 0;
    } else {
        // saturating, as the C's `if (fl_unaided < 0xFFFF) fl_unaided++`
        s.fl_unaided = s.fl_unaided.saturating_add(1);
    }
}
