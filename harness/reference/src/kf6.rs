//! Mirrors `firmware/src/estimator/kf6.c`: the 6-state position/velocity
//! Kalman filter, Eqs. (4)–(12), "paper" profile. The three per-axis 2×2
//! covariance blocks are equal (the recursion is data-independent and A,
//! H, R, P0 are the same per axis), so one symmetric block serves all three.

use crate::estimator::{EstConfig, EstState};

/// `kf6_init`.
pub fn kf6_init(s: &mut EstState, c: &EstConfig) {
    s.pos = [0.0; 3];
    s.vel = [0.0; 3];
    s.p = [c.kf_p0_pos, 0.0, c.kf_p0_vel];
}

/// `kf6_cov_step`: Eqs. (8), (9), (11) for p = [pp, pv, vv]; returns (k0, k1).
pub fn kf6_cov_step(p: &mut [f32; 3], dt: f32, h: f32, r: f32, floor: f32) -> (f32, f32) {
    // Eq. (8)
    let pv = p[1] + dt * p[2];
    let pp = p[0] + dt * p[1] + dt * pv;
    let vv = p[2];
    // Eq. (9)
    let s = vv * h * h + r;
    let hs = h / s;
    let k0 = pv * hs;
    let k1 = vv * hs;
    // Eq. (11)
    let a = k0 * h;
    let b = k1 * h;
    let n0 = pp - a * pv;
    let n1 = pv - a * vv;
    let n2 = vv - b * vv;
    p[0] = if n0 < floor { floor } else { n0 };
    p[1] = n1;
    p[2] = if n2 < floor { floor } else { n2 };
    (k0, k1)
}

/// `kf6_axis_update`: Eqs. (7) and (10) for one axis.
#[allow(clippy::too_many_arguments)]
pub fn kf6_axis_update(pos: &mut f32, vel: &mut f32, u: f32, z: f32, dt: f32, half_dt2: f32, h: f32, k0: f32, k1: f32) {
    let xp = *pos + dt * *vel + half_dt2 * u;
    let xv = *vel + dt * u;
    let innov = z - h * xv;
    *pos = xp + k0 * innov;
    *vel = xv + k1 * innov;
}

/// `kf6_step`: gravity removed from z; u and z are the same acceleration.
pub fn kf6_step(s: &mut EstState, c: &EstConfig, acc: [f32; 3]) {
    let dt = c.dt;
    let h = 1.0f32 / dt;
    let half_dt2 = 0.5f32 * dt * dt;
    let (k0, k1) = kf6_cov_step(&mut s.p, dt, h, c.kf_r, c.var_floor);
    for i in 0..3 {
        let u = if i == 2 { acc[i] - c.g } else { acc[i] };
        kf6_axis_update(&mut s.pos[i], &mut s.vel[i], u, u, dt, half_dt2, h, k0, k1);
    }
}
