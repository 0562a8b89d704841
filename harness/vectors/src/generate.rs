//! The generator: scenario + seed → the per-sensor tracks of raw values the
//! emulated devices serve, and the truth.
//!
//! Each track is sampled on its own clock at the scenario's rate from
//! t = 0 to the scenario's length inclusive (sample i at round(i·10⁹/f) ns);
//! the devices serve them sample-and-hold at the firmware's read times
//! (DESIGN.md §2), so the firmware's own rate may differ. The truth is
//! sampled the same way at `rates.truth_hz`.
//!
//! Deterministic: the same scenario and seed give identical tracks on every
//! machine (only `+ − × ÷ sqrt` and [`crate::fmath`], and one random stream
//! per sensor derived from the seed, so changing one sensor's rate leaves
//! the others' noise unchanged).

use crate::models::{AccelSim, BaroSim, GyroSim, LidarSim, MagSim};
use crate::noise::Rng;
use crate::scenario::{Scenario, ScenarioError};
use crate::trajectory::Trajectory;
use crate::{Generated, TruthSample};
use poda_devices::{Nanos, Track, TrackError, Tracks};

/// Why a vector could not be generated.
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("scenario {scenario:?}: the {sensor} track: {source}")]
    Track {
        scenario: String,
        sensor: &'static str,
        #[source]
        source: TrackError,
    },
    #[error("calibrating the board of the sensor models: {0}")]
    Calibration(String),
}

/// Random stream numbers, one per sensor.
mod stream {
    pub const ACCEL: u64 = 1;
    pub const GYRO: u64 = 2;
    pub const MAG: u64 = 3;
    pub const BARO: u64 = 4;
    pub const LIDAR: u64 = 5;
}

/// The seed of one sensor's random stream.
pub fn stream_seed(seed: u64, stream: u64) -> u64 {
    Rng::new(seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03)).next_u64()
}

/// Sample times, ns: every `period_ns` (rounded to whole ns) from 0 to
/// `duration_ns` inclusive.
pub fn sample_times(duration_ns: Nanos, period_ns: f64) -> Vec<Nanos> {
    let mut out = Vec::new();
    let mut i: u64 = 0;
    loop {
        let t = (i as f64 * period_ns).round();
        if t > duration_ns as f64 {
            break;
        }
        out.push(t as Nanos);
        i += 1;
    }
    out
}

fn seconds(t: Nanos) -> f64 {
    t as f64 * 1e-9
}

/// Generates the vector of `scenario` with noise from `seed`. The
/// scenario is validated first; the returned [`Generated`] holds it with
/// `duration_s` filled in, and the calibration of the board its sensor
/// models describe ([`crate::calibration::of_models`]).
pub fn generate(scenario: &Scenario, seed: u64) -> Result<Generated, GenerateError> {
    let mut g = generate_tracks(scenario, seed)?;
    g.calibration = Some(crate::calibration::of_models(&g.scenario.sensors, seed)?);
    Ok(g)
}

/// [`generate`] without the calibration (`calibration` is None).
pub fn generate_tracks(scenario: &Scenario, seed: u64) -> Result<Generated, GenerateError> {
    scenario.validate()?;
    let mut scenario = scenario.clone();
    let length_s = scenario.length_s();
    scenario.duration_s = Some(length_s);
    let duration_ns = (length_s * 1e9).round() as Nanos;
    let traj = Trajectory::for_mission(&scenario.mission);
    let world = scenario.world_with_objects();
    let sensors = &scenario.sensors;
    let rates = &scenario.rates;
    let motors = scenario.mission.motors_on();
    let period = |hz: f64| 1e9 / hz;

    let track_err = |sensor: &'static str| {
        let name = scenario.name.clone();
        move |source| GenerateError::Track { scenario: name, sensor, source }
    };

    let mut accel_sim =
        AccelSim::new(&sensors.accel, stream_seed(seed, stream::ACCEL)).ok_or_else(|| ScenarioError::Invalid {
            origin: format!("scenario {:?}", scenario.name),
            field: "sensors.accel.misalignment".into(),
            message: "the matrix is singular".into(),
        })?;
    let accel = sample_times(duration_ns, period(rates.accel_hz))
        .into_iter()
        .map(|t| (t, accel_sim.sample(&traj.state(seconds(t)), motors)))
        .collect();

    let mut gyro_sim = GyroSim::new(&sensors.gyro, stream_seed(seed, stream::GYRO));
    let gyro = sample_times(duration_ns, period(rates.gyro_hz))
        .into_iter()
        .map(|t| (t, gyro_sim.sample(&traj.state(seconds(t)))))
        .collect();

    let mut mag_sim = MagSim::new(&sensors.mag, stream_seed(seed, stream::MAG));
    let mag = sample_times(duration_ns, period(rates.mag_hz))
        .into_iter()
        .map(|t| (t, mag_sim.sample(&traj.state(seconds(t)))))
        .collect();

    let mut baro_sim = BaroSim::new(&sensors.baro, stream_seed(seed, stream::BARO));
    let baro = sample_times(duration_ns, rates.baro_period_ms * 1e6)
        .into_iter()
        .map(|t| (t, baro_sim.sample(&traj.state(seconds(t)))))
        .collect();

    let mut lidar_sim = LidarSim::new(&sensors.lidar, stream_seed(seed, stream::LIDAR));
    let lidar = sample_times(duration_ns, period(rates.lidar_hz))
        .into_iter()
        .map(|t| (t, lidar_sim.sample(&world, &traj.state(seconds(t)))))
        .collect();

    let truth = sample_times(duration_ns, period(rates.truth_hz))
        .into_iter()
        .map(|t_ns| {
            let st = traj.state(seconds(t_ns));
            TruthSample {
                t_ns,
                pos: st.pos,
                vel: st.vel,
                att: st.att,
                acc: st.acc,
                range_m: LidarSim::true_range(&sensors.lidar, &world, &st),
            }
        })
        .collect();

    let tracks = Tracks {
        accel: Track::new(accel).map_err(track_err("accel"))?,
        gyro: Track::new(gyro).map_err(track_err("gyro"))?,
        mag: Track::new(mag).map_err(track_err("mag"))?,
        baro: Track::new(baro).map_err(track_err("baro"))?,
        lidar: Track::new(lidar).map_err(track_err("lidar"))?,
    };
    Ok(Generated { scenario, seed, tracks, truth, calibration: None })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_times_include_both_ends() {
        assert_eq!(
            sample_times(1_000_000_000, 250_000_000.0),
            vec![0, 250_000_000, 500_000_000, 750_000_000, 1_000_000_000]
        );
        assert_eq!(sample_times(0, 1e7), vec![0]);
        let t = sample_times(1_000_000_000, 1e9 / 75.0);
        assert_eq!(t.len(), 76);
        assert_eq!(t[1], 13_333_333);
        assert_eq!(t[2], 26_666_667);
    }

    #[test]
    fn streams_differ() {
        let s: Vec<u64> = (1..=5).map(|k| stream_seed(7, k)).collect();
        for i in 0..s.len() {
            for j in 0..i {
                assert_ne!(s[i], s[j]);
            }
        }
    }
}
