//! The estimates against the truth (docs/accuracy.md).
//!
//! [`compute`] takes a run's tick frames, the virtual time of each tick
//! ([`tick_times_ns`]), the truth ([`Truth`]) and the configurations the
//! firmware reported, and returns an [`Accuracy`]:
//! - per estimate (pos, vel, att, range_f, fused_h): RMS, bias (mean error)
//!   and the largest |error|, over every tick the truth covers;
//! - per hovering station found in the truth ([`stations`]): the rows of
//!   the paper's Table 1 (variances of raw LiDAR, range_f, fused_h, raw and
//!   filtered a_x, a_y) and the station's fused-height error;
//! - per detection flag ([`flags`]): latency after the truth crosses the
//!   flag's threshold, false-alarm ticks, misses.
//!
//! [`envelope`] checks an [`Accuracy`] against a scenario's `[expect]`
//! bounds. Errors are estimate minus truth. A tick's time is the virtual
//! time of its sensor reads (when its inputs were sampled); the truth is
//! linearly interpolated to it.

pub mod envelope;
pub mod flags;
mod human;
pub mod stations;

pub use envelope::{Envelope, EnvelopeVerdict, Exceeded};
pub use flags::FlagReport;
pub use stations::Station;

use crate::run::RunOutput;
use poda_devices::{Adxl345, Bmp280, Hmc5883l, Itg3205, LidarLiteV3, Nanos};
use poda_proto::{dev, est, Config, Frame, Tick};
use poda_vectors::scenario::Scenario;
use poda_vectors::TruthSample;
use serde::Serialize;

/// How stations are found and what counts as a false alarm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Options {
    /// The truth is still while |velocity| is below this, m/s.
    pub still_vel_ms: f64,
    /// … and every attitude angle changes slower than this, rad/s.
    pub still_rate_rads: f64,
    /// Time skipped after arriving at a station (the filters settle), s.
    pub settle_s: f64,
    /// Shortest station window kept after the settling, s.
    pub min_window_s: f64,
    /// A flag on while the truth is this far or more above its threshold
    /// is a false alarm, m (issue 8: 10 cm).
    pub false_alarm_margin_m: f64,
    /// The truth must go this far below a threshold to cross it, m: a
    /// truth resting on the threshold (the paper's 30 cm station sits on
    /// LANDING_ZONE's 0.30 m) has not crossed it.
    pub crossing_tolerance_m: f64,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            still_vel_ms: 0.01,
            still_rate_rads: 0.01,
            settle_s: 5.0,
            min_window_s: 3.0,
            false_alarm_margin_m: 0.10,
            crossing_tolerance_m: 0.001,
        }
    }
}

/// The truth of a run: the samples, and the true height of the LiDAR
/// above the surface below it at each (from the scenario's world and the
/// LiDAR's mount offset; unknown without a scenario).
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    pub samples: Vec<TruthSample>,
    /// Per sample; None: nothing below, or no scenario to say.
    pub height_m: Vec<Option<f64>>,
    /// Whether the heights are known (a scenario was given).
    pub has_height: bool,
    /// Spans of virtual time (ns, [start, end)) not compared: a fault
    /// applied and its recovery ([`Truth::excluding`]). The estimates there
    /// are judged on their own ([`Accuracy::during_faults`]).
    pub excluded: Vec<(Nanos, Nanos)>,
}

/// How long after a fault window the estimates still count as recovering
/// (not compared with the run's envelope), s: the same settling a station
/// is given.
pub const FAULT_RECOVERY_S: f64 = 5.0;

/// The fused height while faults were applied (and for their recovery).
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct DuringFaults {
    /// The excluded spans, s of virtual time (end None: to the end of the run).
    pub windows_s: Vec<(f64, Option<f64>)>,
    /// Ticks in them with a truth.
    pub ticks: u64,
    pub fused_h: Option<ErrorStats>,
}

impl Truth {
    /// The truth of a vector generated from `scenario` (None: heights unknown).
    pub fn new(samples: Vec<TruthSample>, scenario: Option<&Scenario>) -> Self {
        let height_m = match scenario {
            Some(s) => {
                let world = s.world_with_objects();
                let offset = s.sensors.lidar.mount_offset_m;
                samples.iter().map(|t| world.height_below(t.pos, t.att, offset)).collect()
            }
            None => vec![None; samples.len()],
        };
        Self { samples, height_m, has_height: scenario.is_some(), excluded: Vec::new() }
    }

    /// The same truth with the spans `windows` (virtual ns, [start, end))
    /// left out of the comparison: the ticks there are not compared and
    /// count only in [`Accuracy::during_faults`]. Kept as their union, in
    /// order: faults on several devices over one window leave it out once.
    pub fn excluding(mut self, mut windows: Vec<(Nanos, Nanos)>) -> Self {
        windows.sort_unstable();
        let mut union: Vec<(Nanos, Nanos)> = Vec::with_capacity(windows.len());
        for (a, b) in windows {
            match union.last_mut() {
                Some(last) if a <= last.1 => last.1 = last.1.max(b),
                _ => union.push((a, b)),
            }
        }
        self.excluded = union;
        self
    }

    pub fn is_excluded(&self, t_ns: Nanos) -> bool {
        self.excluded.iter().any(|&(a, b)| t_ns >= a && t_ns < b)
    }

    /// The truth at `t_ns`, linearly interpolated (angles the short way
    /// round); None outside the samples and in an excluded span.
    pub fn at(&self, t_ns: Nanos) -> Option<TruthAt> {
        if self.is_excluded(t_ns) {
            return None;
        }
        self.at_any(t_ns)
    }

    /// [`Truth::at`], excluded spans included.
    pub fn at_any(&self, t_ns: Nanos) -> Option<TruthAt> {
        let s = &self.samples;
        let j = s.partition_point(|x| x.t_ns <= t_ns);
        if j == 0 {
            return None;
        }
        let i = j - 1;
        if s[i].t_ns == t_ns || j == s.len() {
            return (s[i].t_ns == t_ns).then(|| self.sample(i));
        }
        let (a, b) = (&s[i], &s[j]);
        let f = (t_ns - a.t_ns) as f64 / (b.t_ns - a.t_ns) as f64;
        let lerp = |x: f64, y: f64| x + (y - x) * f;
        let opt = |x: Option<f64>, y: Option<f64>| match (x, y) {
            (Some(x), Some(y)) => Some(lerp(x, y)),
            _ => {
                if f < 0.5 {
                    x
                } else {
                    y
                }
            }
        };
        Some(TruthAt {
            pos: [0, 1, 2].map(|k| lerp(a.pos[k], b.pos[k])),
            vel: [0, 1, 2].map(|k| lerp(a.vel[k], b.vel[k])),
            att: [0, 1, 2].map(|k| a.att[k] + wrap(b.att[k] - a.att[k]) * f),
            range_m: opt(a.range_m, b.range_m),
            height_m: opt(self.height_m[i], self.height_m[j]),
        })
    }

    fn sample(&self, i: usize) -> TruthAt {
        let s = &self.samples[i];
        TruthAt { pos: s.pos, vel: s.vel, att: s.att, range_m: s.range_m, height_m: self.height_m[i] }
    }
}

/// The truth at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthAt {
    pub pos: [f64; 3],
    pub vel: [f64; 3],
    pub att: [f64; 3],
    pub range_m: Option<f64>,
    pub height_m: Option<f64>,
}

/// An angle wrapped into (−π, π].
pub fn wrap(a: f64) -> f64 {
    use std::f64::consts::PI;
    let w = a.rem_euclid(2.0 * PI);
    if w > PI {
        w - 2.0 * PI
    } else {
        w
    }
}

/// RMS, bias (mean) and largest |error| of one estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct ErrorStats {
    /// Ticks compared.
    pub n: u64,
    pub rms: f64,
    pub bias: f64,
    pub max_abs: f64,
    /// Virtual time of the largest |error|, s.
    pub max_at_s: f64,
}

/// Accumulates errors into [`ErrorStats`].
#[derive(Debug, Clone, Copy, Default)]
struct Errors {
    n: u64,
    sum: f64,
    sum2: f64,
    max_abs: f64,
    max_at_ns: Nanos,
}

impl Errors {
    fn add(&mut self, e: f64, t_ns: Nanos) {
        self.n += 1;
        self.sum += e;
        self.sum2 += e * e;
        if e.abs() > self.max_abs || self.n == 1 {
            self.max_abs = e.abs();
            self.max_at_ns = t_ns;
        }
    }

    fn stats(&self) -> Option<ErrorStats> {
        (self.n > 0).then(|| {
            let n = self.n as f64;
            ErrorStats {
                n: self.n,
                rms: (self.sum2 / n).sqrt(),
                bias: self.sum / n,
                max_abs: self.max_abs,
                max_at_s: self.max_at_ns as f64 / 1e9,
            }
        })
    }
}

/// Three axes of one estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Xyz {
    pub x: Option<ErrorStats>,
    pub y: Option<ErrorStats>,
    pub z: Option<ErrorStats>,
}

/// Roll, pitch and yaw errors, rad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Rpy {
    pub roll: Option<ErrorStats>,
    pub pitch: Option<ErrorStats>,
    pub yaw: Option<ErrorStats>,
}

/// What pos[2] is compared with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum PosZ {
    /// The KF's vertical displacement since the first tick (the paper profile).
    Displacement,
    /// The height above the surface below (the flight profile).
    Height,
}

/// What pos[2] means under a configuration: the flight profile's height
/// above the surface below, or the paper profile's KF z displacement
/// (Eq. 13's z_acc = z0 + pos[2]).
pub fn pos_z_meaning(config: &Config) -> PosZ {
    if config.profile == poda_proto::profile::FLIGHT {
        PosZ::Height
    } else {
        PosZ::Displacement
    }
}

/// The estimates against the truth. Lengths in m, angles in rad, unless a
/// field name says otherwise.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Accuracy {
    /// Ticks the truth covers (the others are not compared).
    pub ticks_compared: u64,
    pub ticks_total: u64,
    /// pos[0], pos[1]: displacement since the first compared tick; pos[2]: see `pos_z`.
    pub pos: Xyz,
    pub pos_z: PosZ,
    /// Largest horizontal position error (length of the x-y error).
    pub pos_xy_abs_max_m: f64,
    pub vel: Xyz,
    /// Largest |estimated velocity| (its length), m/s.
    pub vel_abs_max_ms: f64,
    /// RMS of the length of the velocity error, m/s.
    pub vel_err_rms_ms: f64,
    /// Largest true speed, m/s (for scale).
    pub truth_speed_max_ms: f64,
    /// Roll, pitch; yaw relative to the first compared tick.
    pub att: Rpy,
    /// Along the LiDAR axis, once the range filter has a first reading.
    pub range_f: Option<ErrorStats>,
    /// Against the true height (None without a scenario).
    pub fused_h: Option<ErrorStats>,
    /// The hovering stations, in time order (the rows of Table 1).
    pub stations: Vec<Station>,
    /// The fused height in the spans the truth excludes (faults applied and
    /// their recovery), None when it excludes none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub during_faults: Option<DuringFaults>,
    /// `fused_h`'s RMS as a ratio to the achievable limit's (the causal
    /// limit filter of `poda_report::limit`), when the caller computed it
    /// ([`AccuracyReport::set_limit_ratio`]); this crate cannot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fused_h_limit_ratio: Option<f64>,
    /// The largest, over the hovering stations, of the fused-height RMS
    /// there as a ratio to the limit filter's RMS at the same station (set
    /// with `fused_h_limit_ratio`, when there are stations).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub station_fused_h_limit_ratio: Option<f64>,
    /// OBSTACLE, LANDING_ZONE, TOUCHDOWN (the last two need the true height).
    pub flags: Vec<FlagReport>,
    pub options: Options,
}

/// The accuracy of a run and, when its scenario sets one, the envelope's
/// verdict: what `hil run` prints, puts in `--json` and records.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
#[schemars(title = "poda.AccuracyReport")]
pub struct AccuracyReport {
    pub accuracy: Accuracy,
    pub envelope: Option<EnvelopeVerdict>,
}

impl AccuracyReport {
    /// The accuracy of `out` against `truth`, checked against `envelope`.
    pub fn of_run(out: &RunOutput, truth: &Truth, envelope: Option<&Envelope>) -> Self {
        let accuracy = of_run(out, truth, &Options::default());
        let envelope = envelope.map(|e| e.verdict(&accuracy));
        Self { accuracy, envelope }
    }

    /// Records the fused height's ratio to the achievable limit, over the
    /// run and at its worst station, and checks `envelope` again with them
    /// (its `fused_h_limit_ratio` and `station_fused_h_limit_ratio` bounds
    /// are not measured until then).
    pub fn set_limit_ratio(&mut self, ratio: f64, station_ratio: Option<f64>, envelope: Option<&Envelope>) {
        self.accuracy.fused_h_limit_ratio = Some(ratio);
        self.accuracy.station_fused_h_limit_ratio = station_ratio;
        self.envelope = envelope.map(|e| e.verdict(&self.accuracy));
    }

    /// Lines for the run summary.
    pub fn human(&self) -> String {
        let mut s = self.accuracy.human();
        if let Some(v) = &self.envelope {
            s += &v.human();
        }
        s
    }
}

/// One compared tick: its index, time and the truth there.
#[derive(Debug, Clone, Copy)]
pub struct Aligned<'a> {
    /// Index in the run's ticks.
    pub index: usize,
    pub tick: &'a Tick,
    pub config: &'a Config,
    pub t_ns: Nanos,
    pub truth: TruthAt,
}

/// The virtual time of each tick's sensor reads. The firmware stamps each
/// tick with `t_us` from its first tick (exact, from its tick counter);
/// the emulated devices log the virtual time of every read they serve, so
/// the first served accelerometer read (else gyro, magnetometer,
/// barometer, LiDAR) anchors that count to the simulation's clock. With no
/// device read at all, the first tick frame's arrival is the anchor.
pub fn tick_times_ns(out: &RunOutput) -> Vec<Nanos> {
    let bus = &out.bus;
    let first = [
        (dev::ACCEL, bus.device::<Adxl345>().and_then(|d| d.served().first().map(|s| s.t_ns))),
        (dev::GYRO, bus.device::<Itg3205>().and_then(|d| d.served().first().map(|s| s.t_ns))),
        (dev::MAG, bus.device::<Hmc5883l>().and_then(|d| d.served().first().map(|s| s.t_ns))),
        (dev::BARO, bus.device::<Bmp280>().and_then(|d| d.served().first().map(|s| s.t_ns))),
        (dev::LIDAR, bus.device::<LidarLiteV3>().and_then(|d| d.served().first().map(|s| s.t_ns))),
    ];
    let anchor = first.iter().find_map(|(bit, t)| {
        let t = (*t)?;
        let k = out.ticks.iter().find(|r| r.frame.health & bit != 0)?;
        Some((k.frame.t_us, t))
    });
    let (t_us0, t0) = anchor.or_else(|| out.ticks.first().map(|r| (r.frame.t_us, r.t_ns))).unwrap_or((0, 0));
    out.ticks
        .iter()
        .map(|r| {
            let dt_ns = (i128::from(r.frame.t_us) - i128::from(t_us0)) * 1000;
            (i128::from(t0) + dt_ns).max(0) as Nanos
        })
        .collect()
}

/// The configurations a run reported (its Config frames, in order).
pub fn configs_of(out: &RunOutput) -> Vec<Config> {
    out.frames.iter().filter_map(|f| if let Frame::Config(c) = &f.frame { Some(*c) } else { None }).collect()
}

/// [`compute`] on a whole run.
pub fn of_run(out: &RunOutput, truth: &Truth, options: &Options) -> Accuracy {
    let ticks: Vec<Tick> = out.ticks.iter().map(|t| t.frame).collect();
    compute(&ticks, &tick_times_ns(out), truth, &configs_of(out), options)
}

/// The configuration in effect at tick `seq`: the last one whose
/// effective_seq is ≤ seq (the first one before any takes effect).
fn config_at<'a>(configs: &'a [Config], fallback: &'a Config, seq: u32) -> &'a Config {
    configs.iter().rev().find(|c| c.effective_seq <= seq).or(configs.first()).unwrap_or(fallback)
}

/// The estimates of `ticks` (at `times_ns`, one per tick) against `truth`,
/// under `configs` (the Config frames the firmware sent; with none, the
/// firmware's defaults).
pub fn compute(ticks: &[Tick], times_ns: &[Nanos], truth: &Truth, configs: &[Config], options: &Options) -> Accuracy {
    let fallback = poda_reference::EstConfig::default_for(0.1).to_wire(0, 0);
    let aligned: Vec<Aligned> = ticks
        .iter()
        .zip(times_ns)
        .enumerate()
        .filter_map(|(index, (tick, &t_ns))| {
            let config = config_at(configs, &fallback, tick.seq);
            truth.at(t_ns).map(|truth| Aligned { index, tick, config, t_ns, truth })
        })
        .collect();
    let pos_z = aligned.first().map_or(PosZ::Displacement, |a| pos_z_meaning(a.config));
    let (mut pos, mut vel, mut att) = ([Errors::default(); 3], [Errors::default(); 3], [Errors::default(); 3]);
    let (mut range_f, mut fused_h) = (Errors::default(), Errors::default());
    let (mut xy_max, mut v_max, mut v_err2, mut speed_max) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let origin = aligned.first().map(|a| a.truth);
    // RANGE_VALID on any tick up to this one (compared or not): range_f has a value.
    let range_seen: Vec<bool> = ticks
        .iter()
        .scan(false, |seen, t| {
            *seen |= t.est_flags & est::RANGE_VALID != 0;
            Some(*seen)
        })
        .collect();
    for a in &aligned {
        let (t, tr, o) = (a.tick, &a.truth, origin.unwrap_or(a.truth));
        let e = |est: f32, truth: f64| f64::from(est) - truth;
        let ex = e(t.pos[0], tr.pos[0] - o.pos[0]);
        let ey = e(t.pos[1], tr.pos[1] - o.pos[1]);
        pos[0].add(ex, a.t_ns);
        pos[1].add(ey, a.t_ns);
        xy_max = xy_max.max(ex.hypot(ey));
        let z_truth = match pos_z {
            PosZ::Displacement => Some(tr.pos[2] - o.pos[2]),
            PosZ::Height => tr.height_m,
        };
        if let Some(z) = z_truth {
            pos[2].add(e(t.pos[2], z), a.t_ns);
        }
        let ev = [0, 1, 2].map(|k| e(t.vel[k], tr.vel[k]));
        for k in 0..3 {
            vel[k].add(ev[k], a.t_ns);
        }
        v_err2 += ev.iter().map(|x| x * x).sum::<f64>();
        v_max = v_max.max(t.vel.iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>().sqrt());
        speed_max = speed_max.max(tr.vel.iter().map(|v| v * v).sum::<f64>().sqrt());
        att[0].add(wrap(e(t.att[0], tr.att[0])), a.t_ns);
        att[1].add(wrap(e(t.att[1], tr.att[1])), a.t_ns);
        att[2].add(wrap(f64::from(t.att[2]) - wrap(tr.att[2] - o.att[2])), a.t_ns);
        if let (true, Some(r)) = (range_seen[a.index], tr.range_m) {
            range_f.add(e(t.range_f, r), a.t_ns);
        }
        if let Some(h) = tr.height_m {
            fused_h.add(e(t.fused_h, h), a.t_ns);
        }
    }
    let n = aligned.len() as u64;
    Accuracy {
        ticks_compared: n,
        ticks_total: ticks.len() as u64,
        pos: Xyz { x: pos[0].stats(), y: pos[1].stats(), z: pos[2].stats() },
        pos_z,
        pos_xy_abs_max_m: xy_max,
        vel: Xyz { x: vel[0].stats(), y: vel[1].stats(), z: vel[2].stats() },
        vel_abs_max_ms: v_max,
        vel_err_rms_ms: if n > 0 { (v_err2 / n as f64).sqrt() } else { 0.0 },
        truth_speed_max_ms: speed_max,
        att: Rpy { roll: att[0].stats(), pitch: att[1].stats(), yaw: att[2].stats() },
        range_f: range_f.stats(),
        fused_h: fused_h.stats(),
        stations: stations::find(truth, options).into_iter().filter_map(|w| stations::row(w, &aligned)).collect(),
        flags: flags::reports(&aligned, truth.has_height, options),
        fused_h_limit_ratio: None,
        station_fused_h_limit_ratio: None,
        during_faults: during_faults(ticks, times_ns, truth),
        options: *options,
    }
}

/// The fused height against the truth in the truth's excluded spans.
fn during_faults(ticks: &[Tick], times_ns: &[Nanos], truth: &Truth) -> Option<DuringFaults> {
    if truth.excluded.is_empty() {
        return None;
    }
    let mut fused_h = Errors::default();
    let mut n = 0;
    for (t, &t_ns) in ticks.iter().zip(times_ns) {
        if !truth.is_excluded(t_ns) {
            continue;
        }
        if let Some(h) = truth.at_any(t_ns).and_then(|tr| tr.height_m) {
            fused_h.add(f64::from(t.fused_h) - h, t_ns);
            n += 1;
        }
    }
    let s = |ns: Nanos| ns as f64 * 1e-9;
    Some(DuringFaults {
        windows_s: truth.excluded.iter().map(|&(a, b)| (s(a), (b != Nanos::MAX).then(|| s(b)))).collect(),
        ticks: n,
        fused_h: fused_h.stats(),
    })
}

#[cfg(test)]
pub(crate) mod tests;
