//! The detection flags against the truth.
//!
//! OBSTACLE should be on while the true range (along the LiDAR axis) is
//! below obstacle_m, LANDING_ZONE while the true height is below
//! landing_m, TOUCHDOWN below touchdown_m: the thresholds (and the
//! hysteresis band) of the configuration in effect at each tick. On the
//! truth sampled at the ticks:
//! - a **crossing** is the truth going below the threshold by more than
//!   `crossing_tolerance_m` (1 mm: a truth resting on the threshold has not
//!   crossed it; its time interpolated between the two ticks), or being
//!   below it at the first compared tick (the crossing is then that tick); the next crossing can
//!   only come once the truth has risen above threshold + hysteresis (as
//!   the firmware's flag can only clear there);
//! - its **latency** is from the crossing to the first tick with the flag
//!   on (0 if it was already on at the tick before), looked for until the
//!   truth rises above threshold + hysteresis again; no such tick is a
//!   **miss**;
//! - a **false-alarm tick** is a tick with the flag on while the truth is
//!   `false_alarm_margin_m` (10 cm) or more above the threshold; the
//!   false-alarm time is those ticks' periods summed (the same bound then
//!   holds at every tick rate).
//!
//! No range (nothing within the LiDAR's reach) counts as far above every
//! threshold.

use super::{Aligned, Options};
use poda_proto::{est, Config};
use serde::Serialize;

/// One flag against the truth.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct FlagReport {
    /// "obstacle", "landing_zone", "touchdown".
    pub flag: &'static str,
    /// What the threshold applies to: "range" or "height".
    pub truth: &'static str,
    /// The threshold at the first compared tick, m.
    pub threshold_m: f64,
    pub crossings: u64,
    /// Latency of each crossing the flag followed, s.
    pub latencies_s: Vec<f64>,
    pub latency_max_s: Option<f64>,
    pub misses: u64,
    pub false_alarm_ticks: u64,
    /// The false-alarm ticks' periods summed, s.
    pub false_alarm_s: f64,
    /// When the first false-alarm tick came (vector time, s), to look at.
    pub false_alarm_first_s: Option<f64>,
    /// Ticks with the flag on.
    pub on_ticks: u64,
}

struct Spec {
    flag: &'static str,
    bit: u8,
    truth: &'static str,
    threshold: fn(&Config) -> f32,
    value: fn(&Aligned) -> Option<f64>,
}

const SPECS: [Spec; 3] = [
    Spec {
        flag: "obstacle",
        bit: est::OBSTACLE,
        truth: "range",
        threshold: |c| c.obstacle_m,
        value: |a| a.truth.range_m,
    },
    Spec {
        flag: "landing_zone",
        bit: est::LANDING_ZONE,
        truth: "height",
        threshold: |c| c.landing_m,
        value: |a| a.truth.height_m,
    },
    Spec {
        flag: "touchdown",
        bit: est::TOUCHDOWN,
        truth: "height",
        threshold: |c| c.touchdown_m,
        value: |a| a.truth.height_m,
    },
];

/// The three flags (the height ones only when the true height is known).
pub fn reports(aligned: &[Aligned], has_height: bool, o: &Options) -> Vec<FlagReport> {
    SPECS.iter().filter(|s| s.truth == "range" || has_height).map(|s| report(s, aligned, o)).collect()
}

fn report(spec: &Spec, aligned: &[Aligned], o: &Options) -> FlagReport {
    let n = aligned.len();
    let v: Vec<f64> = aligned.iter().map(|a| (spec.value)(a).unwrap_or(f64::INFINITY)).collect();
    let thr: Vec<f64> = aligned.iter().map(|a| f64::from((spec.threshold)(a.config))).collect();
    let below: Vec<f64> = thr.iter().map(|t| t - o.crossing_tolerance_m).collect();
    let release: Vec<f64> = aligned.iter().zip(&thr).map(|(a, t)| t + f64::from(a.config.hysteresis_m)).collect();
    let on: Vec<bool> = aligned.iter().map(|a| a.tick.est_flags & spec.bit != 0).collect();
    let t_s: Vec<f64> = aligned.iter().map(|a| a.t_ns as f64 / 1e9).collect();
    let mut r = FlagReport {
        flag: spec.flag,
        truth: spec.truth,
        threshold_m: thr.first().copied().unwrap_or(f64::NAN),
        crossings: 0,
        latencies_s: Vec::new(),
        latency_max_s: None,
        misses: 0,
        false_alarm_ticks: 0,
        false_alarm_s: 0.0,
        false_alarm_first_s: None,
        on_ticks: on.iter().filter(|x| **x).count() as u64,
    };
    let mut armed = true;
    for k in 0..n {
        if on[k] && v[k] >= thr[k] + o.false_alarm_margin_m {
            r.false_alarm_ticks += 1;
            r.false_alarm_s += f64::from(aligned[k].config.dt);
            r.false_alarm_first_s.get_or_insert(t_s[k]);
        }
        if !armed {
            armed = v[k] > release[k];
            continue;
        }
        if v[k] >= below[k] {
            continue;
        }
        armed = false;
        r.crossings += 1;
        let t_cross = if k == 0 {
            t_s[0]
        } else if v[k - 1].is_finite() && v[k - 1] != v[k] {
            let f = ((v[k - 1] - below[k]) / (v[k - 1] - v[k])).clamp(0.0, 1.0);
            t_s[k - 1] + f * (t_s[k] - t_s[k - 1])
        } else {
            t_s[k]
        };
        let end = (k + 1..n).find(|&j| v[j] > release[j]).unwrap_or(n);
        let from = k.saturating_sub(1);
        match (from..end).find(|&i| on[i]) {
            Some(i) => r.latencies_s.push((t_s[i] - t_cross).max(0.0)),
            None => r.misses += 1,
        }
    }
    r.latency_max_s = r.latencies_s.iter().copied().reduce(f64::max);
    r
}
