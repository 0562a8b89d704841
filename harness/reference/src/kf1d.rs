//! Mirrors `firmware/src/estimator/kf1d.c`: the 1-D Kalman low-pass
//! pre-filter (Sections 2.2 and 2.5), and three of them sharing one
//! variance (`kf1d3_t`).

/// `kf1d_params_t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kf1dParams {
    pub q: f32,
    pub r: f32,
}

use crate::estimator::{est_lt_pos, EstMemo};

/// `kf1d_gain`: predicts the variance, returns the gain, updates the
/// variance; the memo returns the stored result for a variance it was
/// computed from (the recursion's fixed point: no division then).
pub fn kf1d_gain(p: &mut f32, par: &Kf1dParams, floor: f32, m: &mut EstMemo) -> f32 {
    let key = *p;
    if let Some(v) = m.find1(key) {
        *p = v[0];
        return v[1];
    }
    let pp = *p + par.q;
    let k = pp / (pp + par.r);
    let pn = k * par.r; // (1 − k)·pp = k·r
    *p = if est_lt_pos(pn, floor) { floor } else { pn };
    let val = m.claim1(key);
    val[0] = *p;
    val[1] = k;
    k
}

/// `kf1d_t`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Kf1d {
    pub x: f32,
    pub p: f32,
    pub init: bool,
    /// `kf1d_gain`'s memo.
    pub memo: EstMemo,
}

impl Kf1d {
    /// `kf1d_step`.
    pub fn step(&mut self, par: &Kf1dParams, floor: f32, z: f32) {
        if !self.init {
            self.x = z;
            self.p = par.r;
            self.init = true;
            return;
        }
        let k = kf1d_gain(&mut self.p, par, floor, &mut self.memo);
        self.x = self.x + k * (z - self.x);
    }
}

/// `kf1d3_t`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Kf1d3 {
    pub x: [f32; 3],
    pub p: f32,
    pub init: bool,
    /// `kf1d_gain`'s memo.
    pub memo: EstMemo,
}

impl Kf1d3 {
    /// `kf1d3_step`.
    pub fn step(&mut self, par: &Kf1dParams, floor: f32, z: [f32; 3]) {
        if !self.init {
            self.x = z;
            self.p = par.r;
            self.init = true;
            return;
        }
        let k = kf1d_gain(&mut self.p, par, floor, &mut self.memo);
        for i in 0..3 {
            self.x[i] = self.x[i] + k * (z[i] - self.x[i]);
        }
    }
}
