//! The built-in synthetic sources. [`builtin_hover`] is the hover of `hil
//! run` and `hil sim` without a vector: the generator's hover scenario
//! (`poda_vectors::scenario::hover`), with its truth and world. [`Hover`]
//! is the older, simpler model the end-to-end tests, their snapshots and
//! `hil bench` are pinned to: the quadcopter hovering at a fixed height
//! with sensor noise at the paper's and the datasheets' levels.

use crate::noise::Rng;
use crate::source::{SampleSource, SourceError, Tracks};
use crate::vector::VectorSource;
use poda_devices::bmp280::Calibration;
use poda_devices::{AccelSample, BaroSample, GyroSample, LidarSample, MagSample, Nanos, Track};
use std::path::PathBuf;

/// The built-in hover: the generator's hover scenario at `height_m` for
/// `duration_s`, generated from `seed`, as a vector in memory named for
/// messages ("built-in hover at 1.2 m, seed 1"). Errors name the value out
/// of range.
pub fn builtin_hover(height_m: f64, duration_s: f64, seed: u64) -> Result<VectorSource, SourceError> {
    let name = format!("built-in hover at {height_m} m, seed {seed}");
    let invalid = |message: String| SourceError::Invalid { source_name: name.clone(), message };
    let scenario = poda_vectors::scenario::hover(height_m, duration_s).map_err(|e| invalid(e.to_string()))?;
    let generated = poda_vectors::generate::generate(&scenario, seed).map_err(|e| invalid(e.to_string()))?;
    let path = PathBuf::from(&name);
    let bytes = poda_vectors::mcap_format::synthetic_bytes(&generated).map_err(|e| invalid(e.to_string()))?;
    let vector = poda_vectors::mcap_format::read_bytes(&bytes, &path).map_err(|e| invalid(e.to_string()))?;
    Ok(VectorSource { path, vector })
}

/// ADXL345 full resolution: 3.9 mg per count.
pub const ACCEL_G_PER_COUNT: f64 = 0.0039;
/// Standard gravity, m/s² (the paper's value).
pub const G: f64 = 9.8066;
/// ITG-3205 at FS_SEL = 3: 14.375 counts per °/s.
pub const GYRO_COUNTS_PER_DPS: f64 = 14.375;
/// HMC5883L at ±1.3 Ga: 1090 counts per gauss.
pub const MAG_COUNTS_PER_GAUSS: f64 = 1090.0;

/// Hover at `height_m` over a flat floor, level, not rotating.
#[derive(Debug, Clone, PartialEq)]
pub struct Hover {
    pub height_m: f64,
    pub duration_s: f64,
    pub seed: u64,
    /// Accelerometer noise σ per axis, m/s² (Table 1: raw variance ≈ 0.8 m²/s⁴).
    pub accel_sigma: f64,
    /// Gyro bias per axis, °/s, and noise σ, °/s (SENSORS.md §4.7, a real SEN0140).
    pub gyro_bias_dps: [f64; 3],
    pub gyro_sigma_dps: f64,
    /// Barometer noise σ, Pa.
    pub baro_sigma_pa: f64,
    /// LIDAR noise σ, cm (Table 1: 1.69 cm² at 120 cm).
    pub lidar_sigma_cm: f64,
    /// Ground-level pressure, Pa, and temperature, °C.
    pub p0_pa: f64,
    pub temp_c: f64,
}

impl Default for Hover {
    fn default() -> Self {
        Self {
            height_m: 1.2,
            duration_s: 30.0,
            seed: 1,
            accel_sigma: 0.8f64.sqrt(),
            gyro_bias_dps: [0.8, -0.5, 0.3],
            gyro_sigma_dps: 0.05,
            baro_sigma_pa: 3.2,
            lidar_sigma_cm: 1.69f64.sqrt(),
            p0_pa: 101_325.0,
            temp_c: 25.0,
        }
    }
}

fn clamp_i16(x: f64) -> i16 {
    x.round().clamp(i16::MIN as f64, i16::MAX as f64) as i16
}

/// Sample times at `hz` over `duration_ns`.
fn times(duration_ns: Nanos, hz: u64) -> impl Iterator<Item = Nanos> {
    let period = 1_000_000_000 / hz;
    (0..=duration_ns / period).map(move |i| i * period)
}

impl SampleSource for Hover {
    fn name(&self) -> String {
        format!("hover at {:.2} m (seed {})", self.height_m, self.seed)
    }

    fn duration_ns(&self) -> Nanos {
        (self.duration_s * 1e9) as Nanos
    }

    fn tracks(&self) -> Result<Tracks, SourceError> {
        let invalid = |message: String| SourceError::Invalid { source_name: self.name(), message };
        if !(self.height_m >= 0.0 && self.height_m <= 40.0) {
            return Err(invalid(format!("height {} m is outside the LIDAR's 0–40 m", self.height_m)));
        }
        if !(self.duration_s > 0.0 && self.duration_s <= 24.0 * 3600.0) {
            return Err(invalid(format!("duration {} s is not in (0, 86400]", self.duration_s)));
        }
        let d = self.duration_ns();
        let mut rng = Rng::new(self.seed);
        let counts_per_ms2 = 1.0 / (ACCEL_G_PER_COUNT * G);

        // ADXL345 at its 100 Hz ODR: level, so gravity on +z.
        let accel = times(d, 100)
            .map(|t| {
                let a = [
                    rng.normal(0.0, self.accel_sigma),
                    rng.normal(0.0, self.accel_sigma),
                    rng.normal(G, self.accel_sigma),
                ];
                (t, AccelSample { raw: a.map(|v| clamp_i16(v * counts_per_ms2)) })
            })
            .collect();
        // ITG-3205 at 100 Hz (SMPLRT_DIV 9, DLPF 42 Hz).
        let temp_raw = clamp_i16((self.temp_c - 35.0) * 280.0 - 13200.0);
        let gyro = times(d, 100)
            .map(|t| {
                let rate =
                    self.gyro_bias_dps.map(|b| clamp_i16(rng.normal(b, self.gyro_sigma_dps) * GYRO_COUNTS_PER_DPS));
                (t, GyroSample { temp: temp_raw, rate })
            })
            .collect();
        // HMC5883L at 75 Hz: a 0.5 Ga field, inclined 60° down, pointing north.
        let field_ga = [0.25, 0.0, 0.433];
        let mag = times(d, 75)
            .map(|t| {
                let raw = field_ga.map(|f| clamp_i16(rng.normal(f, 0.002) * MAG_COUNTS_PER_GAUSS).clamp(-2048, 2047));
                (t, MagSample { raw })
            })
            .collect();
        // BMP280 every 38 ms (osrs_t ×2, osrs_p ×16, normal mode): pressure
        // from the hypsometric law, inverted through the compensation.
        let calib = Calibration::default();
        let p_h = self.p0_pa * (1.0 - self.height_m / 44_330.0).powf(1.0 / 0.190_3);
        let temp_centi = (self.temp_c * 100.0).round() as i32;
        let baro = (0..=d / 38_000_000)
            .map(|i| {
                let p = rng.normal(p_h, self.baro_sigma_pa).round().max(30_000.0) as u32;
                let s: BaroSample = calib.invert(temp_centi, p);
                (i * 38_000_000, s)
            })
            .collect();
        // LIDAR: the range to the floor, whole cm.
        let lidar = times(d, 500)
            .map(|t| {
                let cm = rng.normal(self.height_m * 100.0, self.lidar_sigma_cm).round().clamp(1.0, 4000.0) as u16;
                (t, LidarSample { distance_cm: cm })
            })
            .collect();

        let track_err = |name: &str, e: poda_devices::TrackError| invalid(format!("{name} track: {e}"));
        Ok(Tracks {
            accel: Track::new(accel).map_err(|e| track_err("accel", e))?,
            gyro: Track::new(gyro).map_err(|e| track_err("gyro", e))?,
            mag: Track::new(mag).map_err(|e| track_err("mag", e))?,
            baro: Track::new(baro).map_err(|e| track_err("baro", e))?,
            lidar: Track::new(lidar).map_err(|e| track_err("lidar", e))?,
        })
    }
}
