//! Accuracy envelopes: a scenario's `[expect]` bounds
//! ([`poda_vectors::expect::Expect`]) checked against an [`Accuracy`].
//!
//! Each key names one metric ([`metric`]); the run meets its envelope when
//! every metric is ≤ its bound. A latency bound on a flag that missed a
//! crossing is exceeded (the latency is infinite). A metric the run cannot
//! measure (no station in it, no truth crossing, no true height) is listed
//! as not measured, not failed: `hil run --duration 5` on a landing vector
//! has no landing to time.

use super::{Accuracy, ErrorStats, FlagReport};
use poda_vectors::expect::Expect;
use serde::Serialize;

/// A scenario's bounds.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Envelope {
    pub expect: Expect,
}

/// One bound a run exceeded.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Exceeded {
    pub metric: &'static str,
    /// The run's value (None: infinite, a flag missed a crossing).
    pub value: Option<f64>,
    pub bound: f64,
}

impl std::fmt::Display for Exceeded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.value {
            Some(v) => write!(f, "{} = {} exceeds its bound {}", self.metric, fmt_value(v), self.bound),
            None => write!(f, "{} = never (a crossing was missed) exceeds its bound {}", self.metric, self.bound),
        }
    }
}

/// A value at a precision fit for a message (4 significant digits).
fn fmt_value(v: f64) -> String {
    if v == 0.0 || v.fract() == 0.0 && v.abs() < 1e9 {
        return format!("{v}");
    }
    let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

/// The outcome of an envelope check, as `hil run` reports it.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct EnvelopeVerdict {
    pub bounds: Expect,
    pub exceeded: Vec<Exceeded>,
    /// Bounded metrics this run could not measure.
    pub not_measured: Vec<&'static str>,
}

impl EnvelopeVerdict {
    pub fn met(&self) -> bool {
        self.exceeded.is_empty()
    }
}

/// Why an `[expect]` table could not be read from a vector's metadata.
#[derive(Debug, thiserror::Error)]
pub enum EnvelopeError {
    #[error("the scenario's [expect] table: {0}")]
    Parse(String),
    #[error("the scenario's {key}: {message}")]
    Invalid { key: String, message: String },
}

impl Envelope {
    /// The envelope of a vector's scenario (its metadata's `scenario`
    /// JSON); None when it sets no bound.
    pub fn from_scenario_json(scenario: &serde_json::Value) -> Result<Option<Envelope>, EnvelopeError> {
        let Some(table) = scenario.get("expect") else { return Ok(None) };
        let expect: Expect = serde_json::from_value(table.clone()).map_err(|e| EnvelopeError::Parse(e.to_string()))?;
        if let Some((key, message)) = expect.invalid() {
            return Err(EnvelopeError::Invalid { key, message });
        }
        Ok((!expect.is_empty()).then_some(Envelope { expect }))
    }

    /// The bounds `acc` exceeds, in the table's order.
    pub fn check(&self, acc: &Accuracy) -> Vec<Exceeded> {
        self.verdict(acc).exceeded
    }

    /// The full outcome: exceeded and unmeasured bounds.
    pub fn verdict(&self, acc: &Accuracy) -> EnvelopeVerdict {
        let mut v = EnvelopeVerdict { bounds: self.expect.clone(), exceeded: Vec::new(), not_measured: Vec::new() };
        for (name, bound) in self.expect.bounds() {
            match metric(acc, name) {
                Some(x) if x > bound => {
                    v.exceeded.push(Exceeded { metric: name, value: x.is_finite().then_some(x), bound })
                }
                Some(_) => {}
                None => v.not_measured.push(name),
            }
        }
        v
    }
}

fn max_of(it: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    it.flatten().reduce(f64::max)
}

/// The flags' reports, as the metrics see them: none over no compared
/// tick, where a flag has no miss and no false alarm only vacuously
/// (every tick inside a fault window, say), so a bound on them is not
/// reported met.
fn flag_reports(acc: &Accuracy) -> &[FlagReport] {
    if acc.ticks_compared > 0 {
        &acc.flags
    } else {
        &[]
    }
}

fn flag<'a>(acc: &'a Accuracy, name: &str) -> Option<&'a FlagReport> {
    flag_reports(acc).iter().find(|f| f.flag == name)
}

/// A flag's latency metric: the largest latency, infinite after a miss,
/// None without a crossing.
fn latency(acc: &Accuracy, name: &str) -> Option<f64> {
    let f = flag(acc, name)?;
    if f.misses > 0 {
        Some(f64::INFINITY)
    } else {
        f.latency_max_s
    }
}

fn false_alarms(acc: &Accuracy, name: &str) -> Option<f64> {
    flag(acc, name).map(|f| f.false_alarm_ticks as f64)
}

fn false_alarm_s(acc: &Accuracy, name: &str) -> Option<f64> {
    flag(acc, name).map(|f| f.false_alarm_s)
}

fn deg(e: Option<ErrorStats>) -> Option<f64> {
    e.map(|e| e.max_abs.to_degrees())
}

/// The value of the metric an `[expect]` key names (units in the key);
/// None when the run cannot measure it. Every key of
/// [`Expect::NAMES`] is known here (a test checks it).
pub fn metric(acc: &Accuracy, name: &str) -> Option<f64> {
    let cm = |e: Option<ErrorStats>, f: fn(&ErrorStats) -> f64| e.map(|e| f(&e) * 100.0);
    let st = |f: fn(&super::Station) -> Option<f64>| max_of(acc.stations.iter().map(f));
    let flags = flag_reports(acc);
    match name {
        "fused_h_rms_cm" => cm(acc.fused_h, |e| e.rms),
        "fused_h_limit_ratio" => acc.fused_h_limit_ratio,
        "station_fused_h_limit_ratio" => acc.station_fused_h_limit_ratio,
        "fault_fused_h_abs_max_cm" => cm(acc.during_faults.as_ref().and_then(|d| d.fused_h), |e| e.max_abs),
        "fused_h_abs_max_cm" => cm(acc.fused_h, |e| e.max_abs),
        "station_fused_h_rms_cm" => st(|s| s.fused_h_rms_cm),
        "station_fused_h_bias_cm" => st(|s| s.fused_h_bias_cm.map(f64::abs)),
        "station_range_f_var_cm2" => st(|s| s.range_f_var_cm2),
        "station_fused_h_var_cm2" => st(|s| s.fused_h_var_cm2),
        "range_f_rms_cm" => cm(acc.range_f, |e| e.rms),
        "range_f_abs_max_cm" => cm(acc.range_f, |e| e.max_abs),
        "pos_xy_abs_max_m" => (acc.ticks_compared > 0).then_some(acc.pos_xy_abs_max_m),
        "pos_z_abs_max_m" => acc.pos.z.map(|e| e.max_abs),
        "vel_abs_max_ms" => (acc.ticks_compared > 0).then_some(acc.vel_abs_max_ms),
        "vel_err_rms_ms" => (acc.ticks_compared > 0).then_some(acc.vel_err_rms_ms),
        "att_abs_max_deg" => max_of([deg(acc.att.roll), deg(acc.att.pitch)].into_iter()),
        "yaw_abs_max_deg" => deg(acc.att.yaw),
        "obstacle_latency_s" => latency(acc, "obstacle"),
        "landing_zone_latency_s" => latency(acc, "landing_zone"),
        "touchdown_latency_s" => latency(acc, "touchdown"),
        "obstacle_false_alarm_ticks" => false_alarms(acc, "obstacle"),
        "landing_zone_false_alarm_ticks" => false_alarms(acc, "landing_zone"),
        "touchdown_false_alarm_ticks" => false_alarms(acc, "touchdown"),
        "false_alarm_ticks" => (!flags.is_empty()).then(|| flags.iter().map(|f| f.false_alarm_ticks as f64).sum()),
        "obstacle_false_alarm_s" => false_alarm_s(acc, "obstacle"),
        "landing_zone_false_alarm_s" => false_alarm_s(acc, "landing_zone"),
        "touchdown_false_alarm_s" => false_alarm_s(acc, "touchdown"),
        "misses" => (!flags.is_empty()).then(|| flags.iter().map(|f| f.misses as f64).sum()),
        _ => None,
    }
}
