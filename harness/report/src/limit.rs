//! The achievable limit (issue 8, item 5): a host-side f64 Kalman filter
//! and Rauch–Tung–Striebel smoother of the height above the surface, which
//! know the generator's own noise model (the vector's scenario: the
//! accelerometer's misalignment, scales, offsets, white noise and motor
//! vibration; the gyro's initial bias; the LIDAR's bias and variance
//! tables) and run on the same raw values the firmware saw (its tick
//! frames).
//!
//! The model, per tick k (Δt = 1 / tick rate):
//! - state (z, v_z, a_z): the sensor's height above the first surface it
//!   saw, its vertical velocity and acceleration; constant acceleration
//!   over a tick, driven by white jerk ([`JERK_MS3`], the smooth
//!   trajectories' prior);
//! - the accelerometer measures a_z = (R f)_z − g: f the specific force
//!   from the raw counts through the exact inverse of the generator's
//!   model, f = g · A_m · diag(1/s) · (raw − o); R the attitude integrated
//!   from the gyro (its initial bias removed) and pulled towards the
//!   accelerometer's gravity direction ([`TILT_TAU_S`]); its noise:
//!   the white noise and, in flight, the vibration (both known per body
//!   axis), rotated into the vertical, plus the counts' quantisation. (In
//!   flight the vibration, 0.8 m²/s⁴, dwarfs the trajectory's own
//!   acceleration: used as a known input the accelerometer would make the
//!   velocity a random walk; as a measurement it is weighed against the
//!   trajectory's prior and the LIDAR.)
//! - measurement: the LIDAR reading with the model's bias removed (the
//!   true range r solving r + bias(r) = reading), times cos(roll)·cos(pitch)
//!   (the vertical distance to a horizontal surface), variance the model's
//!   table at r plus the whole-cm rounding (1/12 cm²); the invalid 1 cm
//!   reading is skipped;
//! - the reading of tick k measured the height at tick k − `lag` (1 where
//!   the firmware pipelines the LIDAR, 0 where it measures just before the
//!   tick), so the causal estimate at tick k is the prediction from the
//!   filter state that includes the readings of ticks ≤ k;
//! - the surface is piecewise flat (floor, plate): an innovation beyond
//!   [`STEP_SIGMAS`] standard deviations and [`STEP_MIN_M`] is a new surface
//!   level; the height is then counted from it (the surface's elevation
//!   s changes, the altitude z does not).
//!
//! The filter is causal (what an ideal on-board filter could do); the
//! smoother uses the whole run (an offline bound).

use poda_vectors::models::{interpolate, invert3, AccelModel, LidarModel, G, GYRO_COUNTS_PER_DPS};
use poda_vectors::scenario::Scenario;

/// An innovation this many standard deviations away is a surface step.
pub const STEP_SIGMAS: f64 = 6.0;
/// ... and at least this large, m.
pub const STEP_MIN_M: f64 = 0.12;
/// Time constant of the tilt's pull towards the accelerometer's gravity
/// direction, s: the gyro's bias random walk (0.005 °/s per √s) makes its
/// integral drift by degrees within minutes, while the accelerometer's
/// tilt is exact at rest and off by only the manoeuvres' few degrees in
/// flight (a quadrotor's specific force stays along its thrust), which
/// changes cos(tilt) by under 0.2 %.
pub const TILT_TAU_S: f64 = 2.0;

/// The trajectory's prior: the vertical acceleration is a random walk
/// driven by white jerk of this density, m/s³ (the generator's smooth
/// trajectories: a 30 cm descent in 2 s peaks near 1 m/s³).
pub const JERK_MS3: f64 = 0.5;

/// Why the limit cannot be computed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LimitError {
    #[error("the scenario's accelerometer misalignment matrix is singular")]
    SingularAccel,
    #[error("tick rate {0} Hz is not a positive number")]
    BadRate(f64),
    #[error("no valid LIDAR reading in {0} ticks: nothing to filter")]
    NoLidar(usize),
    #[error("LIDAR lag {0} ticks: only 0 or 1 is modelled")]
    BadLag(usize),
}

/// What the filter knows of the generator's sensors.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseModel {
    /// g · A_m · diag(1/s): counts (offset removed) to m/s², body frame.
    pub accel_to_ms2: [[f64; 3]; 3],
    pub accel_offset_counts: [f64; 3],
    /// Variance of the specific force per body axis, (m/s²)²: white noise,
    /// quantisation and (in flight) vibration.
    pub accel_var: [f64; 3],
    pub gyro_bias_dps: [f64; 3],
    pub lidar: LidarModel,
}

impl NoiseModel {
    /// The model of a scenario's sensors (its `sensors` table and whether
    /// the motors run).
    pub fn of_scenario(s: &Scenario) -> Result<Self, LimitError> {
        Self::new(&s.sensors.accel, s.sensors.gyro.bias_dps, &s.sensors.lidar, s.mission.motors_on())
    }

    pub fn new(
        accel: &AccelModel,
        gyro_bias_dps: [f64; 3],
        lidar: &LidarModel,
        vibrating: bool,
    ) -> Result<Self, LimitError> {
        let gain = accel.gain().ok_or(LimitError::SingularAccel)?;
        let inv = invert3(&gain).ok_or(LimitError::SingularAccel)?;
        let accel_to_ms2 = inv.map(|row| row.map(|v| v * G));
        // Noise in counts per axis (white + rounding), mapped through the
        // inverse gain; vibration is in m/s² on the body axes already.
        let counts_var = [0, 1, 2].map(|i| accel.noise_counts[i].powi(2) + 1.0 / 12.0);
        let accel_var = [0, 1, 2].map(|i| {
            let white: f64 = (0..3).map(|j| accel_to_ms2[i][j].powi(2) * counts_var[j]).sum();
            let vib = if vibrating { accel.vibration.rms_ms2[i].powi(2) } else { 0.0 };
            white + vib
        });
        Ok(Self {
            accel_to_ms2,
            accel_offset_counts: accel.offset_counts,
            accel_var,
            gyro_bias_dps,
            lidar: lidar.clone(),
        })
    }

    /// The specific force (m/s², body frame) of raw counts.
    pub fn specific_force(&self, raw: [i16; 3]) -> [f64; 3] {
        let c = [0, 1, 2].map(|i| f64::from(raw[i]) - self.accel_offset_counts[i]);
        [0, 1, 2].map(|i| (0..3).map(|j| self.accel_to_ms2[i][j] * c[j]).sum())
    }

    /// The true range (m) behind a reading (cm): r + bias(r) = reading, and
    /// the reading's variance (m²) at that range, rounding included.
    pub fn lidar_range(&self, reading_cm: u16) -> (f64, f64) {
        let reading = f64::from(reading_cm);
        let mut r = reading;
        for _ in 0..20 {
            let next = reading - interpolate(&self.lidar.bias_cm, r);
            if (next - r).abs() < 1e-9 {
                break;
            }
            r = next;
        }
        let var_cm2 = interpolate(&self.lidar.variance_cm2, r).max(0.0) + 1.0 / 12.0;
        (r / 100.0, var_cm2 * 1e-4)
    }
}

/// The raw values of one tick, as the firmware saw them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TickInput {
    pub accel: [i16; 3],
    pub gyro: [i16; 3],
    pub lidar_cm: u16,
    /// The LIDAR read succeeded this tick (health bit).
    pub lidar_ok: bool,
}

impl TickInput {
    pub fn of_tick(t: &poda_proto::Tick) -> Self {
        Self {
            accel: t.accel,
            gyro: t.gyro,
            lidar_cm: t.lidar_cm,
            lidar_ok: t.health & poda_proto::dev::LIDAR != 0 && t.lidar_cm != poda_vectors::models::LIDAR_INVALID_CM,
        }
    }
}

/// The limit's estimates, one per tick.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LimitRun {
    /// Causal filter: height above the surface below, m.
    pub filtered_h: Vec<f64>,
    /// Its standard deviation, m.
    pub filtered_sd: Vec<f64>,
    /// RTS smoother: height above the surface below, m.
    pub smoothed_h: Vec<f64>,
    /// RTS smoother: the sensor's altitude above the first surface it saw, m.
    pub smoothed_z: Vec<f64>,
    /// Elevation of the surface below relative to the first one, m (the
    /// surface steps found so far), per tick.
    pub surface: Vec<f64>,
    /// The height measurement of each tick (the reading of tick k + lag,
    /// bias removed, tilt compensated), m.
    pub measured_h: Vec<Option<f64>>,
    /// Surface steps found (ticks).
    pub steps: Vec<usize>,
    /// The attitude the filter integrated (roll, pitch), rad.
    pub tilt: Vec<[f64; 2]>,
}

type V3 = nalgebra::Vector3<f64>;
type M3 = nalgebra::Matrix3<f64>;

/// A scalar measurement update of (x, P) with H = e_i; returns the innovation
/// (H = e_i, variance r).
fn update(x: &mut V3, p: &mut M3, i: usize, y: f64, r: f64) {
    let nu = y - x[i];
    let s = p[(i, i)] + r;
    let k: V3 = p.column(i) / s;
    *x += k * nu;
    let row = p.row(i).into_owned();
    *p -= k * row;
    *p = (*p + p.transpose()) * 0.5;
}

/// Runs the filter and the smoother over a run's ticks. `lag`: ticks
/// between a LIDAR measurement and the tick that reports it (1 for the
/// firmware's pipelined read at 100 Hz and above, 0 below:
/// `series::lidar_lag_ticks`).
pub fn estimate(model: &NoiseModel, ticks: &[TickInput], tick_hz: f64, lag: usize) -> Result<LimitRun, LimitError> {
    if !(tick_hz > 0.0 && tick_hz.is_finite()) {
        return Err(LimitError::BadRate(tick_hz));
    }
    if lag > 1 {
        return Err(LimitError::BadLag(lag));
    }
    let n = ticks.len();
    let dt = 1.0 / tick_hz;
    let v = vertical(model, ticks, dt);
    let meas = measurements(model, ticks, &v.tilt, lag);
    let Some(first) = meas.iter().position(Option::is_some) else { return Err(LimitError::NoLidar(n)) };
    let a_m = M3::new(1.0, dt, 0.5 * dt * dt, 0.0, 1.0, dt, 0.0, 0.0, 1.0);
    let f = forward(&v, &meas, first, lag, dt, &a_m);
    let (filtered_h, filtered_sd): (Vec<f64>, Vec<f64>) = f.causal.iter().copied().unzip();
    let xs = smooth(&f, first, &a_m);
    let smoothed_h = (0..n).map(|k| xs[k][0] - f.surface[k]).collect();
    let smoothed_z = xs.iter().map(|x| x[0]).collect();
    let measured_h = meas.iter().map(|m| m.map(|(y, _)| y)).collect();
    Ok(LimitRun {
        filtered_h,
        filtered_sd,
        smoothed_h,
        smoothed_z,
        surface: f.surface,
        measured_h,
        steps: f.steps,
        tilt: v.tilt,
    })
}

/// Per tick: roll and pitch, the vertical acceleration and its variance.
struct Vertical {
    tilt: Vec<[f64; 2]>,
    acc_z: Vec<f64>,
    acc_var: Vec<f64>,
}

/// Attitude from the gyro (z-y-x Euler rates), and the vertical acceleration.
fn vertical(model: &NoiseModel, ticks: &[TickInput], dt: f64) -> Vertical {
    let n = ticks.len();
    let mut att = [0.0f64; 3];
    let blend = (dt / TILT_TAU_S).min(1.0);
    let mut tilt = Vec::with_capacity(n);
    let mut acc_z = Vec::with_capacity(n);
    let mut acc_var = Vec::with_capacity(n);
    for (k, t) in ticks.iter().enumerate() {
        // Roll and pitch: the gyro's integral pulled towards the gravity
        // direction the accelerometer sees (from it alone at the first tick).
        let f = model.specific_force(t.accel);
        let acc_tilt = [f[1].atan2(f[2]), (-f[0]).atan2((f[1] * f[1] + f[2] * f[2]).sqrt())];
        let w0 = if k == 0 { 1.0 } else { blend };
        att[0] += w0 * (acc_tilt[0] - att[0]);
        att[1] += w0 * (acc_tilt[1] - att[1]);
        let (sf, cf) = att[0].sin_cos();
        let (st, ct) = att[1].sin_cos();
        tilt.push([att[0], att[1]]);
        let row = [-st, ct * sf, ct * cf];
        acc_z.push(row[0] * f[0] + row[1] * f[1] + row[2] * f[2] - G);
        acc_var.push((0..3).map(|i| row[i] * row[i] * model.accel_var[i]).sum::<f64>());
        let w = [0, 1, 2].map(|i| (f64::from(t.gyro[i]) / GYRO_COUNTS_PER_DPS - model.gyro_bias_dps[i]).to_radians());
        let (p, q, r) = (w[0], w[1], w[2]);
        att[0] += (p + (q * sf + r * cf) * st / ct) * dt;
        att[1] += (q * cf - r * sf) * dt;
        att[2] += (q * sf + r * cf) / ct * dt;
    }
    Vertical { tilt, acc_z, acc_var }
}

/// Measurement j: the reading of tick j + lag, which measured the height
/// at tick j (tilt-compensated, with its variance).
fn measurements(model: &NoiseModel, ticks: &[TickInput], tilt: &[[f64; 2]], lag: usize) -> Vec<Option<(f64, f64)>> {
    (0..ticks.len())
        .map(|j| {
            let t = ticks.get(j + lag)?;
            if !t.lidar_ok {
                return None;
            }
            let (r, var) = model.lidar_range(t.lidar_cm);
            let [roll, pitch] = tilt[j];
            let c = roll.cos() * pitch.cos();
            Some((r * c, var * c * c))
        })
        .collect()
}

/// The forward pass: predictions and updates at every tick, the causal
/// height and its σ, the surface elevation and where it stepped.
struct Forward {
    xp: Vec<V3>,
    pp: Vec<M3>,
    xf: Vec<V3>,
    pf: Vec<M3>,
    causal: Vec<(f64, f64)>,
    surface: Vec<f64>,
    steps: Vec<usize>,
}

fn forward(v: &Vertical, meas: &[Option<(f64, f64)>], first: usize, lag: usize, dt: f64, a_m: &M3) -> Forward {
    let n = meas.len();
    let (z0, var0) = meas[first].unwrap_or_default();
    let g = V3::new(dt * dt * dt / 6.0, 0.5 * dt * dt, dt);
    let q = g * g.transpose() * JERK_MS3.powi(2);
    let mut x = V3::new(z0, 0.0, 0.0);
    let mut p = M3::from_diagonal(&V3::new(var0, 0.25, 1.0));
    let mut s = 0.0; // elevation of the surface below, relative to the first one
    let mut f = Forward {
        xp: vec![V3::zeros(); n],
        pp: vec![M3::zeros(); n],
        xf: vec![V3::zeros(); n],
        pf: vec![M3::zeros(); n],
        causal: vec![(0.0, 0.0); n],
        surface: vec![0.0; n],
        steps: Vec::new(),
    };
    for (k, m) in meas.iter().enumerate() {
        if k > first {
            x = a_m * x;
            p = a_m * p * a_m.transpose() + q;
        }
        f.xp[k] = x;
        f.pp[k] = p;
        if k >= first {
            // The accelerometer measures the vertical acceleration.
            update(&mut x, &mut p, 2, v.acc_z[k], v.acc_var[k]);
            if lag == 1 {
                f.causal[k] = (x[0] - s, p[(0, 0)].max(0.0).sqrt());
            }
            if let Some((y, r)) = *m {
                let nu = y - (x[0] - s);
                let sv = p[(0, 0)] + r;
                if nu * nu > STEP_SIGMAS * STEP_SIGMAS * sv && nu.abs() > STEP_MIN_M {
                    // A new surface under the sensor: its elevation moves by -nu.
                    s -= nu;
                    f.steps.push(k);
                } else {
                    update(&mut x, &mut p, 0, y + s, r);
                }
            }
            if lag == 0 {
                f.causal[k] = (x[0] - s, p[(0, 0)].max(0.0).sqrt());
            }
        }
        f.xf[k] = x;
        f.pf[k] = p;
        f.surface[k] = s;
    }
    f
}

/// RTS: x_s(k) = x_f(k) + C (x_s(k+1) - x_p(k+1)), C = P_f A^T P_p(k+1)^-1.
fn smooth(f: &Forward, first: usize, a_m: &M3) -> Vec<V3> {
    let n = f.xf.len();
    let mut xs = f.xf.clone();
    for k in (first..n.saturating_sub(1)).rev() {
        let inv = f.pp[k + 1].try_inverse().unwrap_or_else(M3::zeros);
        let c = f.pf[k] * a_m.transpose() * inv;
        xs[k] = f.xf[k] + c * (xs[k + 1] - f.xp[k + 1]);
    }
    xs
}

/// RMS of `est − truth` over the ticks where both exist (None if none).
pub fn rms(est: &[f64], truth: &[Option<f64>]) -> Option<f64> {
    let (sum, count) = est
        .iter()
        .zip(truth)
        .filter_map(|(e, t)| t.map(|t| (e - t).powi(2)))
        .fold((0.0, 0usize), |(s, c), v| (s + v, c + 1));
    (count > 0).then(|| (sum / count as f64).sqrt())
}

/// The firmware's height error beside the limit.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LimitSummary {
    /// Ticks compared (truth known and the filter started).
    pub ticks: usize,
    pub firmware_fused_h_rms_m: f64,
    pub limit_filter_rms_m: f64,
    pub limit_smoother_rms_m: f64,
    /// Firmware RMS / causal filter RMS (the gate: ≤ 1.5).
    pub ratio_to_filter: f64,
    /// Firmware RMS / smoother RMS (against the offline bound).
    pub ratio_to_smoother: f64,
    pub surface_steps: usize,
    /// The same at each hovering station of the run's accuracy metrics:
    /// what a causal filter could reach there, beside the firmware.
    pub stations: Vec<StationLimit>,
}

/// The firmware's height error at one hovering station beside the limit's.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StationLimit {
    /// The station's span (vector time, s) and true height (m), as the
    /// accuracy metrics found them.
    pub from_s: f64,
    pub to_s: f64,
    pub height_m: f64,
    pub ticks: usize,
    pub firmware_fused_h_rms_m: f64,
    pub limit_filter_rms_m: f64,
    pub limit_smoother_rms_m: f64,
}

impl LimitSummary {
    /// The largest, over the stations, of the firmware's fused-height RMS
    /// as a ratio to the limit filter's at the same station (None without
    /// stations, or where the filter's RMS is 0).
    pub fn worst_station_ratio(&self) -> Option<f64> {
        self.stations
            .iter()
            .filter(|s| s.limit_filter_rms_m > 0.0)
            .map(|s| s.firmware_fused_h_rms_m / s.limit_filter_rms_m)
            .reduce(f64::max)
    }
}

impl StationLimit {
    /// The station `[from_s, to_s]` at `height_m`: the ticks read (vector
    /// time `times_s`) within it that have a truth height.
    pub fn of(
        (from_s, to_s, height_m): (f64, f64, f64),
        times_s: &[f64],
        firmware: &[f64],
        limit: &LimitRun,
        truth: &[Option<f64>],
    ) -> Option<Self> {
        let t: Vec<Option<f64>> =
            truth.iter().zip(times_s).map(|(v, &ts)| if ts >= from_s && ts <= to_s { *v } else { None }).collect();
        Some(Self {
            from_s,
            to_s,
            height_m,
            ticks: t.iter().filter(|v| v.is_some()).count(),
            firmware_fused_h_rms_m: rms(firmware, &t)?,
            limit_filter_rms_m: rms(&limit.filtered_h, &t)?,
            limit_smoother_rms_m: rms(&limit.smoothed_h, &t)?,
        })
    }
}

impl LimitSummary {
    /// Compares the firmware's `fused_h` with the limit over the ticks from
    /// `skip` on that have a truth height.
    pub fn of(firmware: &[f64], limit: &LimitRun, truth: &[Option<f64>], skip: usize) -> Option<Self> {
        let t: Vec<Option<f64>> = truth.iter().enumerate().map(|(k, v)| if k < skip { None } else { *v }).collect();
        let fw = rms(firmware, &t)?;
        let f = rms(&limit.filtered_h, &t)?;
        let s = rms(&limit.smoothed_h, &t)?;
        Some(Self {
            ticks: t.iter().filter(|v| v.is_some()).count(),
            firmware_fused_h_rms_m: fw,
            limit_filter_rms_m: f,
            limit_smoother_rms_m: s,
            ratio_to_filter: fw / f,
            ratio_to_smoother: fw / s,
            surface_steps: limit.steps.len(),
            stations: Vec::new(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use poda_vectors::noise::Rng;

    /// A synthetic run made here: a vertical profile with known
    /// acceleration, raw counts from the model's forward direction
    /// (ideal_counts + noise), LIDAR readings from the model's tables.
    pub(super) fn synth_pub(
        model_accel: &AccelModel,
        lidar: &LidarModel,
        plate_at: Option<(usize, usize)>,
        seed: u64,
    ) -> (Vec<TickInput>, Vec<f64>) {
        let mut rng = Rng::new(seed);
        let n = 1200;
        let dt = 0.1;
        let mut inputs = Vec::new();
        let mut heights = Vec::new();
        // h(t) = 1.0 + 0.3 sin(2π t / 20): a ≤ 0.03 m/s².
        let w = std::f64::consts::TAU / 20.0;
        let h = |t: f64| 1.0 + 0.3 * (w * t).sin();
        let a = |t: f64| -0.3 * w * w * (w * t).sin();
        let vib = model_accel.vibration.rms_ms2;
        for k in 0..n {
            let t = k as f64 * dt;
            let f = [vib[0] * rng.gaussian(), vib[1] * rng.gaussian(), a(t) + G + vib[2] * rng.gaussian()];
            let ideal = model_accel.ideal_counts(f.map(|v| v / G)).expect("invertible");
            let accel = [0, 1, 2].map(|i| (ideal[i] + model_accel.noise_counts[i] * rng.gaussian()).round() as i16);
            let plate = plate_at.is_some_and(|(a, b)| (a..b).contains(&k));
            let true_h = h(t) - if plate { 0.4 } else { 0.0 };
            heights.push(true_h);
            // Reading of tick k measures tick k - 1.
            let hm = if k == 0 { true_h } else { heights[k - 1] };
            let cm = hm * 100.0;
            let bias = interpolate(&lidar.bias_cm, cm);
            let sd = interpolate(&lidar.variance_cm2, cm).sqrt();
            let lidar_cm = (cm + bias + sd * rng.gaussian()).round() as u16;
            inputs.push(TickInput { accel, gyro: [0; 3], lidar_cm, lidar_ok: true });
        }
        (inputs, heights)
    }

    #[test]
    fn limit_beats_raw_lidar_and_smoother_beats_filter() {
        let accel = AccelModel::default();
        let lidar = LidarModel::default();
        let model = NoiseModel::new(&accel, [0.0; 3], &lidar, true).expect("model");
        let (inputs, truth) = synth_pub(&accel, &lidar, None, 7);
        let run = estimate(&model, &inputs, 10.0, 1).expect("limit");
        let truth: Vec<Option<f64>> = truth.into_iter().map(Some).collect();
        // Raw LIDAR, bias removed, aligned with its measurement time.
        let raw: Vec<f64> =
            (0..inputs.len()).map(|k| inputs.get(k + 1).map_or(0.0, |t| model.lidar_range(t.lidar_cm).0)).collect();
        let raw_rms = rms(&raw[..inputs.len() - 1], &truth[..inputs.len() - 1]).expect("rms");
        let f = rms(&run.filtered_h[10..], &truth[10..]).expect("rms");
        let s = rms(&run.smoothed_h[10..], &truth[10..]).expect("rms");
        assert!(raw_rms > 0.01 && raw_rms < 0.02, "raw {raw_rms}");
        assert!(f < raw_rms, "filter {f} vs raw {raw_rms}");
        assert!(s < f, "smoother {s} vs filter {f}");
        assert!(s < 0.8 * raw_rms, "smoother {s} vs raw {raw_rms}");
        assert!(run.steps.is_empty(), "{:?}", run.steps);
        // The filter's own sd is honest: the error stays within 4 sd nearly everywhere.
        let outside = (10..inputs.len())
            .filter(|&k| (run.filtered_h[k] - truth[k].unwrap_or_default()).abs() > 4.0 * run.filtered_sd[k])
            .count();
        assert!(outside < 5, "{outside} ticks beyond 4 sd");
    }

    #[test]
    fn a_plate_is_a_surface_step_not_a_climb() {
        let accel = AccelModel::default();
        let lidar = LidarModel::default();
        let model = NoiseModel::new(&accel, [0.0; 3], &lidar, true).expect("model");
        let (inputs, truth) = synth_pub(&accel, &lidar, Some((300, 340)), 11);
        let run = estimate(&model, &inputs, 10.0, 1).expect("limit");
        assert_eq!(run.steps.len(), 2, "{:?}", run.steps);
        assert!((299..=302).contains(&run.steps[0]), "{:?}", run.steps);
        let truth: Vec<Option<f64>> = truth.into_iter().map(Some).collect();
        let f = rms(&run.filtered_h[10..], &truth[10..]).expect("rms");
        assert!(f < 0.03, "{f}");
    }

    #[test]
    fn a_wrong_model_does_worse() {
        // The same data filtered with the accelerometer's offsets unknown:
        // the limit knows the model, a filter that does not is worse.
        let accel = AccelModel::default();
        let lidar = LidarModel::default();
        let (inputs, truth) = synth_pub(&accel, &lidar, None, 3);
        let truth: Vec<Option<f64>> = truth.into_iter().map(Some).collect();
        let good = NoiseModel::new(&accel, [0.0; 3], &lidar, true).expect("model");
        let wrong_lidar = LidarModel { bias_cm: vec![[0.0, 0.0]], ..lidar.clone() };
        let bad = NoiseModel::new(&accel, [0.0; 3], &wrong_lidar, true).expect("model");
        let g = rms(&estimate(&good, &inputs, 10.0, 1).expect("limit").smoothed_h, &truth).expect("rms");
        let b = rms(&estimate(&bad, &inputs, 10.0, 1).expect("limit").smoothed_h, &truth).expect("rms");
        assert!(b > 2.0 * g, "bias unknown {b} vs known {g}");
    }

    #[test]
    fn bad_input_is_an_error() {
        let model = NoiseModel::new(&AccelModel::default(), [0.0; 3], &LidarModel::default(), false).expect("model");
        let dead = vec![TickInput::default(); 5];
        assert_eq!(estimate(&model, &dead, 10.0, 1), Err(LimitError::NoLidar(5)));
        assert_eq!(estimate(&model, &dead, 0.0, 1), Err(LimitError::BadRate(0.0)));
        assert_eq!(estimate(&model, &dead, 10.0, 2), Err(LimitError::BadLag(2)));
        let singular =
            AccelModel { misalignment: [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], ..Default::default() };
        assert_eq!(NoiseModel::new(&singular, [0.0; 3], &LidarModel::default(), false), Err(LimitError::SingularAccel));
    }

    #[test]
    fn lidar_bias_inversion() {
        let model = NoiseModel::new(&AccelModel::default(), [0.0; 3], &LidarModel::default(), false).expect("model");
        // 120 cm true reads 122.5 (bias 2.5 cm): the inversion gives 1.20 m back.
        let (r, var) = model.lidar_range(123);
        assert!((r - 1.2046).abs() < 2e-3, "{r}");
        assert!((var - (1.69 + 1.0 / 12.0) * 1e-4).abs() < 5e-6, "{var}");
        // Level and still: the specific force is +g on z.
        let c = AccelModel::default().ideal_counts([0.0, 0.0, 1.0]).expect("invertible");
        let f = model.specific_force(c.map(|v| v.round() as i16));
        assert!((f[2] - G).abs() < 0.05 && f[0].abs() < 0.05 && f[1].abs() < 0.05, "{f:?}");
    }

    #[test]
    fn tilt_holds_against_an_unknown_gyro_bias() {
        // Level and still for 2 min with 0.3 °/s of gyro bias the model does
        // not know: the integral alone would tilt by 36°; the accelerometer
        // keeps the tilt within a degree and the height right.
        let accel = AccelModel { vibration: still(), ..Default::default() };
        let lidar = LidarModel::default();
        let model = NoiseModel::new(&accel, [0.0; 3], &lidar, false).expect("model");
        let (mut inputs, truth) = synth_pub(&accel, &lidar, None, 5);
        for t in &mut inputs {
            t.gyro = [(0.3 * GYRO_COUNTS_PER_DPS) as i16; 3];
        }
        let run = estimate(&model, &inputs, 10.0, 1).expect("limit");
        let worst = run.tilt.iter().map(|t| t[0].abs().max(t[1].abs())).fold(0.0, f64::max);
        assert!(worst < 1f64.to_radians(), "tilt {worst} rad");
        let truth: Vec<Option<f64>> = truth.into_iter().map(Some).collect();
        assert!(rms(&run.smoothed_h, &truth).expect("rms") < 0.01);
    }

    #[test]
    fn a_station_compares_only_its_own_ticks() {
        // Ticks at 0.0, 0.1, ... 1.9 s; truth 1 m throughout; the firmware
        // 2 cm off inside [0.5, 0.9] s and 50 cm off outside; the filter
        // 1 cm off, the smoother exact.
        let n = 20;
        let times: Vec<f64> = (0..n).map(|k| f64::from(k) * 0.1).collect();
        let truth = vec![Some(1.0); n as usize];
        let fw: Vec<f64> = times.iter().map(|&t| if (0.5..=0.9).contains(&t) { 1.02 } else { 1.5 }).collect();
        let run = LimitRun {
            filtered_h: vec![1.01; n as usize],
            filtered_sd: vec![0.01; n as usize],
            smoothed_h: vec![1.0; n as usize],
            smoothed_z: vec![1.0; n as usize],
            surface: vec![0.0; n as usize],
            measured_h: vec![None; n as usize],
            steps: Vec::new(),
            tilt: vec![[0.0; 2]; n as usize],
        };
        let st = StationLimit::of((0.45, 0.95, 1.0), &times, &fw, &run, &truth).expect("station");
        assert_eq!(st.ticks, 5);
        assert!((st.firmware_fused_h_rms_m - 0.02).abs() < 1e-9, "{st:?}");
        assert!((st.limit_filter_rms_m - 0.01).abs() < 1e-9, "{st:?}");
        assert!(st.limit_smoother_rms_m.abs() < 1e-12, "{st:?}");
        // No tick inside: no row.
        assert!(StationLimit::of((5.0, 6.0, 1.0), &times, &fw, &run, &truth).is_none());
    }

    /// The worst station's ratio is the largest firmware/filter ratio, not
    /// the ratio of the largest RMS values; a station where the filter is
    /// exact (RMS 0) has no ratio.
    #[test]
    fn the_worst_station_ratio_is_the_largest_per_station_ratio() {
        let station = |fw: f64, filter: f64| StationLimit {
            from_s: 0.0,
            to_s: 1.0,
            height_m: 1.0,
            ticks: 10,
            firmware_fused_h_rms_m: fw,
            limit_filter_rms_m: filter,
            limit_smoother_rms_m: 0.0,
        };
        let summary = |stations| LimitSummary {
            ticks: 10,
            firmware_fused_h_rms_m: 0.02,
            limit_filter_rms_m: 0.02,
            limit_smoother_rms_m: 0.01,
            ratio_to_filter: 1.0,
            ratio_to_smoother: 2.0,
            surface_steps: 0,
            stations,
        };
        // 3 cm against 2.9 cm (1.03), 1.4 cm against 1.0 cm (1.4): 1.4.
        let r = summary(vec![station(0.03, 0.029), station(0.014, 0.010), station(0.01, 0.0)]).worst_station_ratio();
        assert!((r.expect("a ratio") - 1.4).abs() < 1e-9, "{r:?}");
        assert_eq!(summary(Vec::new()).worst_station_ratio(), None);
    }

    fn still() -> poda_vectors::models::Vibration {
        poda_vectors::models::Vibration { rms_ms2: [0.0; 3], ..Default::default() }
    }
}
