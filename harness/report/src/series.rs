//! A run's tick frames beside the truth at the same instants.
//!
//! A tick's instant (vector time) is the time its frame's last byte left
//! the USART minus the step's cycles (the sensors are read at the start
//! of the step); the truth is interpolated linearly there. At 100 Hz and
//! above the LIDAR is pipelined: the reading a tick reports was measured
//! one tick earlier; below, just before the tick ([`lidar_lag_ticks`]).
//! The true height is the accuracy metrics' own
//! (`poda_runner::accuracy::Truth`: the world's surface below the LiDAR),
//! so the limit and the firmware are compared on the same footing.

use crate::limit::{self, LimitRun, LimitSummary, NoiseModel, StationLimit, TickInput};
use poda_proto::Tick;
use poda_vectors::scenario::Scenario;
use poda_vectors::TruthSample;

/// Ticks between the LIDAR measurement and the tick frame that reports it:
/// at 100 Hz and above the firmware reads the measurement started by the
/// read of the tick before (1); below it starts the measurement 12 ms
/// before the tick that reads it (0: the height ~7.5 ms before the tick;
/// firmware/src/drivers/lidar_lite_v3.c, PRE_TICK_MS).
pub fn lidar_lag_ticks(tick_hz: f64) -> usize {
    if tick_hz < 100.0 {
        0
    } else {
        1
    }
}
/// Ticks left out of the limit comparison: none, so the firmware's RMS is
/// over the same ticks as its accuracy metrics (`fused_h.rms`).
pub const SETTLE_TICKS: usize = 0;
/// CPU clock, Hz (cycles to time).
const F_CPU_HZ: f64 = 16e6;

/// One run, as the report needs it.
#[derive(Debug, Clone)]
pub struct RunData {
    /// Short name: the vector's (e.g. "landing-2min").
    pub label: String,
    /// The scenario that generated the vector (its sensor models), if known.
    pub scenario: Option<Scenario>,
    pub tick_hz: f64,
    /// Each tick with the vector time (ns) its sensors were read.
    pub ticks: Vec<(u64, Tick)>,
    pub truth: Vec<TruthSample>,
    /// The estimator profile the run used, if the run says.
    pub profile: Option<String>,
    /// Where the ticks came from ("simulated run of ...", "recording ...").
    pub origin: String,
    /// The accuracy metrics of the run (the `accuracy` object of
    /// `hil run --json`), when the run has truth.
    pub accuracy: Option<serde_json::Value>,
}

/// The read time of a tick received at `t_ns`.
pub fn read_time_ns(t_ns: u64, tick: &Tick) -> u64 {
    t_ns.saturating_sub((f64::from(tick.step_cycles) / F_CPU_HZ * 1e9) as u64)
}

/// The truth interpolated at `t_ns` (None outside the truth's span).
pub fn truth_at(truth: &[TruthSample], t_ns: u64) -> Option<TruthSample> {
    let i = truth.partition_point(|s| s.t_ns <= t_ns);
    if i == 0 {
        return (truth.first()?.t_ns == t_ns).then(|| truth[0]);
    }
    let a = truth[i - 1];
    let Some(b) = truth.get(i) else { return (a.t_ns == t_ns).then_some(a) };
    let w = (t_ns - a.t_ns) as f64 / (b.t_ns - a.t_ns) as f64;
    let lerp = |x: [f64; 3], y: [f64; 3]| [0, 1, 2].map(|k| x[k] + w * (y[k] - x[k]));
    let range_m = match (a.range_m, b.range_m) {
        // A step in range (an edge of the plate) is not interpolated across.
        (Some(x), Some(y)) if (y - x).abs() < 0.05 => Some(x + w * (y - x)),
        (Some(x), Some(y)) => Some(if w < 0.5 { x } else { y }),
        _ => None,
    };
    Some(TruthSample {
        t_ns,
        pos: lerp(a.pos, b.pos),
        vel: lerp(a.vel, b.vel),
        att: lerp(a.att, b.att),
        acc: lerp(a.acc, b.acc),
        range_m,
    })
}

/// The true height above the surface below: the range along the LIDAR's
/// axis times cos(roll)·cos(pitch) (flat, horizontal surfaces).
pub fn truth_height(s: &TruthSample) -> Option<f64> {
    s.range_m.map(|r| r * s.att[0].cos() * s.att[1].cos())
}

/// The estimator profile a run's last Config frame names (its `profile`
/// field: 0 paper, 1 flight; the boot configuration comes first, a host's
/// SetConfig after it), None when the Config has no such field.
pub fn profile_of(configs: &[poda_proto::Config]) -> Option<String> {
    let v = serde_json::to_value(configs.last()?).ok()?;
    Some(match v.get("profile")?.as_u64()? {
        0 => "paper".to_string(),
        1 => "flight".to_string(),
        n => format!("profile {n}"),
    })
}

/// The per-tick series of a run.
#[derive(Debug, Clone, Default)]
pub struct Series {
    /// Seconds since the first tick.
    pub t: Vec<f64>,
    pub truth: Vec<Option<TruthSample>>,
    /// True height at each tick.
    pub truth_h: Vec<Option<f64>>,
    /// True height when the tick's LIDAR reading was measured.
    pub truth_h_measured: Vec<Option<f64>>,
}

impl RunData {
    /// A simulated run as the report reads it: each tick at its sensor
    /// read time, the run's tick rate and profile, `accuracy` its metrics.
    pub fn of_run(
        label: String,
        scenario: Option<Scenario>,
        out: &poda_runner::RunOutput,
        truth: Vec<TruthSample>,
        accuracy: &poda_runner::accuracy::Accuracy,
        origin: String,
    ) -> Self {
        let times = poda_runner::accuracy::tick_times_ns(out);
        let ticks = out.ticks.iter().zip(times).map(|(r, t)| (t, r.frame)).collect();
        Self {
            label,
            scenario,
            tick_hz: f64::from(out.hello.frame.tick_hz),
            ticks,
            truth,
            profile: profile_of(&poda_runner::accuracy::configs_of(out)),
            origin,
            accuracy: serde_json::to_value(accuracy).ok(),
        }
    }

    /// The firmware's fused height against the achievable limit, as the
    /// report gives it: None when the run has no noise model (not a
    /// synthetic vector), is no height mission (the six-position
    /// calibration turns the LiDAR away from the floor) or has no truth height.
    pub fn limit_of(&self) -> Result<Option<LimitSummary>, limit::LimitError> {
        if !self.is_height_mission() {
            return Ok(None);
        }
        match self.limit() {
            None => Ok(None),
            Some(Err(e)) => Err(e),
            Some(Ok(l)) => Ok(self.limit_summary(&l)),
        }
    }

    /// What `hil run` adds to a simulated run's accuracy: the limit of the
    /// run of `scenario`, its ratio recorded in `report` and `envelope`
    /// checked again with it. Ok(None) when the run has no limit ([`Self::limit_of`]).
    pub fn limit_into(
        scenario: &Scenario,
        out: &poda_runner::RunOutput,
        truth: &[TruthSample],
        report: &mut poda_runner::accuracy::AccuracyReport,
        envelope: Option<&poda_runner::accuracy::Envelope>,
    ) -> Result<Option<LimitSummary>, limit::LimitError> {
        let run = Self::of_run(
            scenario.name.clone(),
            Some(scenario.clone()),
            out,
            truth.to_vec(),
            &report.accuracy,
            String::new(),
        );
        let summary = run.limit_of()?;
        if let Some(l) = &summary {
            report.set_limit_ratio(l.ratio_to_filter, l.worst_station_ratio(), envelope);
        }
        Ok(summary)
    }

    pub fn series(&self) -> Series {
        let t0 = self.ticks.first().map_or(0, |(_, t)| t.t_us);
        let t = self.ticks.iter().map(|(_, tk)| f64::from(tk.t_us.wrapping_sub(t0)) * 1e-6).collect();
        let truth: Vec<Option<TruthSample>> = self.ticks.iter().map(|(ns, _)| truth_at(&self.truth, *ns)).collect();
        // The true height as the accuracy metrics take it (the world's surface below the LiDAR).
        let acc_truth = poda_runner::accuracy::Truth::new(self.truth.clone(), self.scenario.as_ref());
        let truth_h: Vec<Option<f64>> = if acc_truth.has_height {
            self.ticks.iter().map(|(ns, _)| acc_truth.at(*ns).and_then(|t| t.height_m)).collect()
        } else {
            truth.iter().map(|s| s.as_ref().and_then(truth_height)).collect()
        };
        let truth_h_measured =
            (0..truth_h.len()).map(|k| k.checked_sub(self.lidar_lag()).and_then(|j| truth_h[j])).collect();
        Series { t, truth, truth_h, truth_h_measured }
    }

    /// The noise model of the generator, when the run knows its scenario.
    pub fn noise_model(&self) -> Option<Result<NoiseModel, limit::LimitError>> {
        self.scenario.as_ref().map(NoiseModel::of_scenario)
    }

    /// The limit filter and smoother on this run's raw values.
    pub fn limit(&self) -> Option<Result<LimitRun, limit::LimitError>> {
        let model = match self.noise_model()? {
            Ok(m) => m,
            Err(e) => return Some(Err(e)),
        };
        let inputs: Vec<TickInput> = self.ticks.iter().map(|(_, t)| TickInput::of_tick(t)).collect();
        Some(limit::estimate(&model, &inputs, self.tick_hz, self.lidar_lag()))
    }

    /// [`lidar_lag_ticks`] at this run's tick rate.
    pub fn lidar_lag(&self) -> usize {
        lidar_lag_ticks(self.tick_hz)
    }

    /// The firmware's fused-height RMS beside the limit's (None without
    /// truth heights or a noise model).
    pub fn limit_summary(&self, limit: &LimitRun) -> Option<LimitSummary> {
        let s = self.series();
        let fw: Vec<f64> = self.ticks.iter().map(|(_, t)| f64::from(t.fused_h)).collect();
        let mut summary = LimitSummary::of(&fw, limit, &s.truth_h, SETTLE_TICKS)?;
        let times_s: Vec<f64> = self.ticks.iter().map(|(ns, _)| *ns as f64 * 1e-9).collect();
        summary.stations =
            self.stations().into_iter().filter_map(|w| StationLimit::of(w, &times_s, &fw, limit, &s.truth_h)).collect();
        Some(summary)
    }

    /// The hovering stations of the run's accuracy metrics: (from_s, to_s,
    /// true height m), vector time.
    pub fn stations(&self) -> Vec<(f64, f64, f64)> {
        let Some(list) = self.accuracy.as_ref().and_then(|a| a.get("stations")).and_then(|s| s.as_array()) else {
            return Vec::new();
        };
        list.iter()
            .filter_map(|st| {
                let f = |k: &str| st.get(k).and_then(serde_json::Value::as_f64);
                Some((f("from_s")?, f("to_s")?, f("height_m")?))
            })
            .collect()
    }

    /// Whether the LiDAR looks at one surface below it throughout, so the
    /// limit applies: not the six-position calibration, which turns the
    /// board through six orientations.
    pub fn is_height_mission(&self) -> bool {
        self.mission_kind() != Some("six_position")
    }

    /// The mission kind ("landing", "gvi", ...), if known.
    pub fn mission_kind(&self) -> Option<&'static str> {
        self.scenario.as_ref().map(|s| s.mission.kind())
    }

    /// A landing with hovering stations (the paper's Fig. 10–12 and Table 1).
    pub fn has_stations(&self) -> bool {
        matches!(self.scenario.as_ref().map(|s| &s.mission), Some(poda_vectors::scenario::Mission::Landing(l)) if !l.stations_m.is_empty())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t_ns: u64, z: f64, range: Option<f64>) -> TruthSample {
        TruthSample { t_ns, pos: [0.0, 0.0, z], range_m: range, ..TruthSample::default() }
    }

    #[test]
    fn truth_interpolation() {
        let truth = [sample(0, 1.0, Some(1.0)), sample(100, 2.0, Some(1.02)), sample(200, 3.0, Some(0.6))];
        let s = truth_at(&truth, 50).expect("inside");
        assert!((s.pos[2] - 1.5).abs() < 1e-12);
        assert!((s.range_m.expect("range") - 1.01).abs() < 1e-12);
        // Across a step the nearer side is taken.
        assert_eq!(truth_at(&truth, 140).and_then(|s| s.range_m), Some(1.02));
        assert_eq!(truth_at(&truth, 160).and_then(|s| s.range_m), Some(0.6));
        assert_eq!(truth_at(&truth, 200).map(|s| s.pos[2]), Some(3.0));
        assert!(truth_at(&truth, 201).is_none());
        assert!(truth_at(&[], 0).is_none());
        // Tilted by 60° in roll: the range is twice the height.
        let tilted = TruthSample { att: [std::f64::consts::FRAC_PI_3, 0.0, 0.0], ..sample(0, 1.0, Some(2.0)) };
        assert!((truth_height(&tilted).expect("h") - 1.0).abs() < 1e-12);
    }
}
