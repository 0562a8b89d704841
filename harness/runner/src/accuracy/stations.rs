//! Hovering stations, found in the truth, and their Table 1 rows.
//!
//! The truth is still while its speed is below `still_vel_ms` and every
//! attitude angle turns slower than `still_rate_rads`. A still stretch is a
//! station when, after skipping `settle_s` from the arrival (the filters
//! settling after the move), at least `min_window_s` remain; the station's
//! window is that remainder. Its row: the variances (sample variance, n − 1)
//! over the window's ticks of the raw LiDAR reading, range_f and fused_h
//! (cm², as Table 1), of the calibrated (raw) and pre-filtered a_x, a_y
//! (acc_cal, acc_f; m²/s⁴), and the fused-height error there.

use super::{wrap, Aligned, Options, Truth};
use poda_devices::Nanos;
use poda_proto::dev;
use serde::Serialize;

/// A time window of the truth, ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub start_ns: Nanos,
    pub end_ns: Nanos,
}

/// The station windows of `truth`, in time order.
pub fn find(truth: &Truth, o: &Options) -> Vec<Window> {
    let s = &truth.samples;
    let still = |i: usize| {
        let speed = s[i].vel.iter().map(|v| v * v).sum::<f64>().sqrt();
        // Attitude rate from the neighbouring samples.
        let rate = |a: usize, b: usize| {
            let dt = (s[b].t_ns.saturating_sub(s[a].t_ns)) as f64 / 1e9;
            if dt <= 0.0 {
                return 0.0;
            }
            (0..3).map(|k| wrap(s[b].att[k] - s[a].att[k]).abs() / dt).fold(0.0, f64::max)
        };
        let r = if i + 1 < s.len() { rate(i, i + 1) } else { 0.0 }.max(if i > 0 { rate(i - 1, i) } else { 0.0 });
        speed < o.still_vel_ms && r < o.still_rate_rads
    };
    let mut out = Vec::new();
    let mut i = 0;
    while i < s.len() {
        if !still(i) {
            i += 1;
            continue;
        }
        let start = i;
        while i + 1 < s.len() && still(i + 1) {
            i += 1;
        }
        let (a, b) = (s[start].t_ns, s[i].t_ns);
        let settle = (o.settle_s * 1e9) as Nanos;
        if b.saturating_sub(a) as f64 >= (o.settle_s + o.min_window_s) * 1e9 {
            out.push(Window { start_ns: a + settle, end_ns: b });
        }
        i += 1;
    }
    out
}

/// One hovering station: a row of Table 1 and its fused-height error.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Station {
    /// The window used (after the settling), s.
    pub from_s: f64,
    pub to_s: f64,
    pub ticks: u64,
    /// Mean true height of the LiDAR above the surface below, m (None without a scenario).
    pub height_m: Option<f64>,
    /// Mean true range along the LiDAR axis, m.
    pub range_m: Option<f64>,
    /// σ²_L,raw: the raw LiDAR readings (valid ones), cm².
    pub lidar_raw_var_cm2: Option<f64>,
    /// σ²_L,f: range_f, cm².
    pub range_f_var_cm2: Option<f64>,
    /// σ²_f of the fusion: fused_h, cm².
    pub fused_h_var_cm2: Option<f64>,
    /// σ²_a,raw of a_x, a_y (acc_cal), m²/s⁴.
    pub acc_raw_var_ms4: [Option<f64>; 2],
    /// σ²_a,f of a_x, a_y (acc_f), m²/s⁴.
    pub acc_f_var_ms4: [Option<f64>; 2],
    /// Mean of range_f minus the true range, cm.
    pub range_f_bias_cm: Option<f64>,
    /// fused_h against the true height, cm.
    pub fused_h_rms_cm: Option<f64>,
    pub fused_h_bias_cm: Option<f64>,
}

/// Sample variance (n − 1); None below two values.
pub fn variance(v: &[f64]) -> Option<f64> {
    if v.len() < 2 {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    Some(v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0))
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// The row of the station `w` from the compared ticks; None if no tick falls in it.
pub fn row(w: Window, aligned: &[Aligned]) -> Option<Station> {
    let ticks: Vec<&Aligned> = aligned.iter().filter(|a| a.t_ns >= w.start_ns && a.t_ns <= w.end_ns).collect();
    if ticks.is_empty() {
        return None;
    }
    let col = |f: &dyn Fn(&Aligned) -> Option<f64>| ticks.iter().filter_map(|a| f(a)).collect::<Vec<f64>>();
    let lidar = col(&|a| (a.tick.health & dev::LIDAR != 0 && a.tick.lidar_cm > 1).then(|| f64::from(a.tick.lidar_cm)));
    let range_f = col(&|a| Some(f64::from(a.tick.range_f) * 100.0));
    let fused = col(&|a| Some(f64::from(a.tick.fused_h) * 100.0));
    let acc_ok = |a: &Aligned| a.tick.health & dev::ACCEL != 0;
    let acc_raw = [0, 1].map(|k| variance(&col(&|a| acc_ok(a).then(|| f64::from(a.tick.acc_cal[k])))));
    let acc_f = [0, 1].map(|k| variance(&col(&|a| acc_ok(a).then(|| f64::from(a.tick.acc_f[k])))));
    let range_err = col(&|a| a.truth.range_m.map(|r| (f64::from(a.tick.range_f) - r) * 100.0));
    let fused_err = col(&|a| a.truth.height_m.map(|h| (f64::from(a.tick.fused_h) - h) * 100.0));
    Some(Station {
        from_s: w.start_ns as f64 / 1e9,
        to_s: w.end_ns as f64 / 1e9,
        ticks: ticks.len() as u64,
        height_m: mean(&col(&|a| a.truth.height_m)),
        range_m: mean(&col(&|a| a.truth.range_m)),
        lidar_raw_var_cm2: variance(&lidar),
        range_f_var_cm2: variance(&range_f),
        fused_h_var_cm2: variance(&fused),
        acc_raw_var_ms4: acc_raw,
        acc_f_var_ms4: acc_f,
        range_f_bias_cm: mean(&range_err),
        fused_h_rms_cm: mean(&fused_err.iter().map(|e| e * e).collect::<Vec<_>>()).map(f64::sqrt),
        fused_h_bias_cm: mean(&fused_err),
    })
}
