//! The calibration of a board, as the paper's bench procedures obtain it
//! (Sections 2.2–2.3), and the calibration a synthetic vector carries.
//!
//! - Accelerometer: the six-position procedure (Eq. (3)), the firmware's
//!   `calib6` (here its bit-exact reference, [`poda_reference::calib`]), on
//!   the raw counts read once per tick.
//! - LiDAR: at each static station, the mean raw reading minus the known
//!   distance (the truth, or a tape measure) is the bias at that reading;
//!   the table is resampled to at most [`MAX_POINTS`] points for the
//!   firmware (corrected range = reading − interp(bias)).
//!
//! [`of_models`] runs both procedures on a scenario's sensor models: it
//! generates the built-in six-position and lidar-static missions with those
//! models (their own noise, from a seed derived from the vector's) and
//! computes X and the table from the readings exactly as `hil calibrate`
//! does from what the firmware measured. It never looks at the models'
//! parameters.

use crate::scenario::{self, Scenario, Sensors};
use crate::TruthSample;
use poda_devices::{AccelSample, LidarSample, Nanos, Track};
use poda_reference::calib::Calib6;

/// Points the firmware's LiDAR bias table holds.
pub const MAX_POINTS: usize = 16;
/// Six-position settings `hil calibrate accel` sends (and [`of_models`] uses):
/// samples averaged per position, and samples an orientation must hold first.
pub const CAL6_N: u16 = 50;
pub const CAL6_SETTLE: u16 = 10;
/// A LiDAR station: the truth (or the vehicle) still for at least this long.
pub const MIN_STATION_S: f64 = 3.0;
/// Readings of a station's first second are not used (the move just ended;
/// the LIDAR reading of a tick was measured up to a tick before it).
pub const STATION_SETTLE_S: f64 = 1.0;
/// The LIDAR-Lite's "no measurement" value, cm.
pub const LIDAR_INVALID_CM: u16 = crate::models::LIDAR_INVALID_CM;
/// Tick rate the bench procedures of [`of_models`] read at (the default firmware's).
pub const BENCH_TICK_HZ: u64 = 10;

/// The calibration a vector carries in its metadata (key `calibration`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// Eq. (2) matrix X, row-major 3×4 (raw counts → g).
    pub x: [f32; 12],
    /// LiDAR bias table: (reading, bias = reading − true range), m, readings strictly increasing.
    pub lidar_bias: Vec<[f32; 2]>,
    /// How it was obtained.
    pub how: String,
}

/// Why a calibration could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    #[error("six-position calibration incomplete: samples per position (+x −x +y −y +z −z) {counts:?}, {n} needed each (hold each orientation still longer, or lower n)")]
    Incomplete { counts: [u16; 6], n: u16 },
    #[error("six-position calibration: the system of Eq. (3) is singular (the six positions are not distinct)")]
    Singular,
    #[error("LiDAR calibration: {0}")]
    Lidar(String),
}

/// One static LiDAR station: when it holds (ns) and its distance (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Station {
    pub t0_ns: Nanos,
    pub t1_ns: Nanos,
    pub distance_m: f64,
}

/// The six-position procedure on per-tick raw samples, as the firmware runs
/// it: X, or why not.
pub fn six_position(
    samples: impl IntoIterator<Item = [i16; 3]>,
    n: u16,
    settle: u16,
) -> Result<[f32; 12], CalibrationError> {
    let mut c = Calib6::start(n, settle);
    let mut done = false;
    for raw in samples {
        if c.add(raw) {
            done = true;
            break;
        }
    }
    if !done {
        return Err(CalibrationError::Incomplete { counts: c.count, n });
    }
    c.solve().ok_or(CalibrationError::Singular)
}

/// The static stations of a truth track: runs where the true range stays
/// within 1 mm and the vehicle is still, lasting [`MIN_STATION_S`] or more.
pub fn stations_from_truth(truth: &[TruthSample]) -> Vec<Station> {
    let mut out = Vec::new();
    let still = |s: &TruthSample| s.vel.iter().all(|v| v.abs() < 1e-6) && s.range_m.is_some();
    let mut i = 0;
    while i < truth.len() {
        if !still(&truth[i]) {
            i += 1;
            continue;
        }
        let r0 = truth[i].range_m.unwrap_or(0.0);
        let mut j = i;
        while j + 1 < truth.len() && still(&truth[j + 1]) && (truth[j + 1].range_m.unwrap_or(0.0) - r0).abs() < 1e-3 {
            j += 1;
        }
        let (t0, t1) = (truth[i].t_ns, truth[j].t_ns);
        if (t1 - t0) as f64 / 1e9 >= MIN_STATION_S {
            out.push(Station { t0_ns: t0, t1_ns: t1, distance_m: r0 });
        }
        i = j + 1;
    }
    out
}

/// Mean reading (m) of each station from (time, cm) readings: those from
/// [`STATION_SETTLE_S`] after the station starts to its end, invalid readings left out.
pub fn station_means(readings: &[(Nanos, u16)], stations: &[Station]) -> Result<Vec<f64>, CalibrationError> {
    stations
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let from = s.t0_ns + (STATION_SETTLE_S * 1e9) as Nanos;
            let v: Vec<f64> = readings
                .iter()
                .filter(|(t, cm)| *t >= from && *t <= s.t1_ns && *cm != LIDAR_INVALID_CM)
                .map(|(_, cm)| f64::from(*cm) / 100.0)
                .collect();
            if v.len() < 5 {
                return Err(CalibrationError::Lidar(format!(
                    "station {} ({:.3} m, {:.1}-{:.1} s): {} valid readings, 5 or more needed",
                    k + 1,
                    s.distance_m,
                    s.t0_ns as f64 / 1e9,
                    s.t1_ns as f64 / 1e9,
                    v.len()
                )));
            }
            Ok(v.iter().sum::<f64>() / v.len() as f64)
        })
        .collect()
}

/// The bias table from (mean reading, distance) pairs, m: bias = reading −
/// distance at each reading, sorted by reading (equal readings averaged),
/// resampled by linear interpolation to [`MAX_POINTS`] readings evenly
/// spaced between the first and the last when there are more.
pub fn lidar_table(stations: &[(f64, f64)]) -> Result<Vec<[f32; 2]>, CalibrationError> {
    if stations.is_empty() {
        return Err(CalibrationError::Lidar("no stations".into()));
    }
    if let Some((r, d)) = stations.iter().find(|(r, d)| !(r.is_finite() && d.is_finite() && *d > 0.0)) {
        return Err(CalibrationError::Lidar(format!("station with reading {r} m and distance {d} m")));
    }
    let mut pts: Vec<(f64, f64)> = stations.iter().map(|(r, d)| (*r, r - d)).collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut merged: Vec<(f64, f64, u32)> = Vec::new();
    for (r, b) in pts {
        match merged.last_mut() {
            Some(m) if (m.0 - r).abs() < 1e-9 => {
                m.1 += b;
                m.2 += 1;
            }
            _ => merged.push((r, b, 1)),
        }
    }
    let pts: Vec<(f64, f64)> = merged.into_iter().map(|(r, b, n)| (r, b / f64::from(n))).collect();
    let out: Vec<(f64, f64)> = if pts.len() <= MAX_POINTS {
        pts
    } else {
        let (lo, hi) = (pts[0].0, pts[pts.len() - 1].0);
        (0..MAX_POINTS)
            .map(|i| {
                let r = lo + (hi - lo) * i as f64 / (MAX_POINTS - 1) as f64;
                (r, interp(&pts, r))
            })
            .collect()
    };
    Ok(out.into_iter().map(|(r, b)| [r as f32, b as f32]).collect())
}

/// Piecewise-linear interpolation in (x, y) points sorted by x, constant beyond the ends.
pub fn interp(pts: &[(f64, f64)], x: f64) -> f64 {
    let Some(first) = pts.first() else { return 0.0 };
    if x <= first.0 {
        return first.1;
    }
    for w in pts.windows(2) {
        if x <= w[1].0 {
            let f = (x - w[0].0) / (w[1].0 - w[0].0);
            return w[0].1 + (w[1].1 - w[0].1) * f;
        }
    }
    pts[pts.len() - 1].1
}

/// Tick times of the bench procedures: every 1/[`BENCH_TICK_HZ`] s up to `until`.
fn ticks(until: Nanos) -> impl Iterator<Item = Nanos> {
    let period = 1_000_000_000 / BENCH_TICK_HZ;
    (0..=until / period).map(move |k| k * period)
}

fn bench_scenario(name: &str, sensors: &Sensors) -> Result<Scenario, crate::generate::GenerateError> {
    let mut s = scenario::find(name)?;
    s.sensors = sensors.clone();
    Ok(s)
}

/// The calibration of the board `sensors` describe: the six-position and
/// the lidar-static missions generated with those models (noise seeded from
/// `seed`), read once per tick as the firmware does, through
/// [`six_position`] and [`lidar_table`].
pub fn of_models(sensors: &Sensors, seed: u64) -> Result<Calibration, crate::generate::GenerateError> {
    use crate::generate::{generate_tracks, stream_seed, GenerateError};
    let err = |e: CalibrationError| GenerateError::Calibration(e.to_string());
    let six = bench_scenario("six-position", sensors)?;
    let six_seed = stream_seed(seed, 6);
    let g = generate_tracks(&six, six_seed)?;
    let accel: &Track<AccelSample> = &g.tracks.accel;
    let until = accel.samples().last().map_or(0, |s| s.0);
    let x = six_position(ticks(until).map(|t| accel.at(t).raw), CAL6_N, CAL6_SETTLE).map_err(err)?;

    let lid = bench_scenario("lidar-static", sensors)?;
    let lid_seed = stream_seed(seed, 7);
    let g = generate_tracks(&lid, lid_seed)?;
    let lidar: &Track<LidarSample> = &g.tracks.lidar;
    let until = lidar.samples().last().map_or(0, |s| s.0);
    let readings: Vec<(Nanos, u16)> = ticks(until).map(|t| (t, lidar.at(t).distance_cm)).collect();
    let stations = stations_from_truth(&g.truth);
    let means = station_means(&readings, &stations).map_err(err)?;
    let pairs: Vec<(f64, f64)> = means.iter().zip(&stations).map(|(m, s)| (*m, s.distance_m)).collect();
    let lidar_bias = lidar_table(&pairs).map_err(err)?;
    Ok(Calibration {
        x,
        lidar_bias,
        how: format!(
            "this vector's sensor models on the bench: six-position mission (seed {six_seed}) read at {BENCH_TICK_HZ} Hz through the firmware's calib6 (n {CAL6_N}, settle {CAL6_SETTLE}); lidar-static mission (seed {lid_seed}, {} stations) read at {BENCH_TICK_HZ} Hz, mean reading minus true range, resampled to {} points",
            stations.len(),
            MAX_POINTS.min(stations.len())
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_bias_at_each_reading_and_resampled_to_16() {
        let t = lidar_table(&[(1.25, 1.2), (0.385, 0.3)]).expect("two stations");
        assert_eq!(t.len(), 2);
        assert_eq!(t[0][0], 0.385);
        assert!((t[0][1] - 0.085).abs() < 1e-6 && (t[1][1] - 0.05).abs() < 1e-6, "{t:?}");
        let many: Vec<(f64, f64)> = (0..31).map(|k| 0.3 + 0.05 * k as f64).map(|d| (d + 0.1 - 0.05 * d, d)).collect();
        let t = lidar_table(&many).expect("31 stations");
        assert_eq!(t.len(), MAX_POINTS);
        assert!(t.windows(2).all(|w| w[1][0] > w[0][0]));
        // A linear bias stays exactly linear through the resampling.
        for [r, b] in &t {
            let d = (f64::from(*r) - 0.1) / 0.95;
            assert!((f64::from(*b) - (0.1 - 0.05 * d)).abs() < 1e-6, "{r} {b}");
        }
        assert!(lidar_table(&[]).is_err());
        assert!(lidar_table(&[(1.0, -1.0)]).is_err());
    }

    #[test]
    fn stations_are_the_still_runs_of_the_truth() {
        let mk = |t_s: f64, v: f64, r: f64| TruthSample {
            t_ns: (t_s * 1e9) as u64,
            vel: [0.0, 0.0, v],
            range_m: Some(r),
            ..Default::default()
        };
        let mut truth: Vec<TruthSample> = (0..50).map(|k| mk(k as f64 * 0.1, 0.0, 0.5)).collect();
        truth.extend((50..60).map(|k| mk(k as f64 * 0.1, 0.1, 0.5 + 0.01 * (k - 50) as f64)));
        truth.extend((60..70).map(|k| mk(k as f64 * 0.1, 0.0, 0.6))); // 0.9 s: too short
        let s = stations_from_truth(&truth);
        assert_eq!(s, vec![Station { t0_ns: 0, t1_ns: 4_900_000_000, distance_m: 0.5 }]);
        let readings: Vec<(Nanos, u16)> =
            (0..50).map(|k| (k * 100_000_000, if k % 2 == 0 { 52 } else { 54 })).collect();
        let m = station_means(&readings, &s).expect("means");
        assert!((m[0] - 0.53).abs() < 1e-12, "{m:?}");
        let e = station_means(&[], &s).expect_err("no readings").to_string();
        assert!(e.contains("station 1") && e.contains("0 valid readings"), "{e}");
    }

    #[test]
    fn incomplete_six_position_names_the_counts() {
        let e = six_position([[0i16, 0, 256]; 100], 50, 10).expect_err("one position only");
        assert_eq!(e, CalibrationError::Incomplete { counts: [0, 0, 0, 0, 50, 0], n: 50 });
    }
}
