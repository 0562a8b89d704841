//! Sensor error models: from the true state to the raw values each device
//! serves, with the paper's figures (Ponte et al. 2020) and the
//! datasheets' (shared/SENSORS.md) as defaults.
//!
//! * [`AccelModel`], ADXL345: specific force in the body frame,
//!   f = Rᵀ(a − g_w) with g_w = (0, 0, −9.8066) m/s² (level and still it
//!   reads +1 g on z), plus motor vibration, in g; then the inverse of
//!   Eq. (1): raw = diag(s) A_m⁻¹ a_c + o, plus white noise, rounded and
//!   clipped to the ±16 g full-resolution range (−4096…4095 counts).
//! * [`GyroModel`], ITG-3205: body rates in °/s plus a bias that drifts as
//!   a random walk plus white noise, × 14.375 counts per °/s; temperature
//!   raw = (T − 35)·280 − 13200.
//! * [`MagModel`], HMC5883L: the earth's field rotated into the body frame,
//!   soft iron (a matrix) then hard iron (an offset) plus noise, × 1090
//!   counts per gauss, −4096 outside −2048…2047 (overflow, SENSORS.md §5.1.4).
//! * [`BaroModel`], BMP280: pressure from height by the barometric formula
//!   p = p₀ (1 − h/44330)^(1/0.1903) (SENSORS.md §6.8 step 7) plus noise,
//!   rounded to Pa, then raw adc values by inverting the firmware's
//!   compensation with the datasheet calibration (§6.8; about 2 % of
//!   whole-Pa values are never output by the 32-bit integer routine, and
//!   those come out 1 Pa off).
//! * [`LidarModel`], LIDAR-Lite v3: the true range plus a range-dependent
//!   bias and Gaussian noise of range-dependent variance (piecewise-linear
//!   tables; Figs. 4–5 and Table 1), rounded to whole cm; the invalid
//!   reading (1 cm) with a small probability, and when nothing is within
//!   the 40 m maximum range.
//!
//! Each simulator owns its own random stream, so changing one sensor's
//! rate or parameters does not change the noise of the others.

use crate::fmath::{exp, pow, sin_cos_turns, RAD_PER_DEG};
use crate::noise::Rng;
use crate::trajectory::{rotate_t, rotation_matrix, Mat3, State};
use crate::world::World;
use poda_devices::bmp280::Calibration;
use poda_devices::{AccelSample, BaroSample, GyroSample, LidarSample, MagSample};

/// The paper's g at 45° latitude, m/s² (Section 2.3).
pub const G: f64 = 9.8066;
/// ADXL345 full resolution: 1/3.9 mg counts per g (≈ 256.4).
pub const ACCEL_COUNTS_PER_G: f64 = 1.0 / 0.0039;
/// Full-resolution ±16 g output range (the firmware's DATA_FORMAT 0x0B).
pub const ACCEL_MIN_COUNTS: f64 = -4096.0;
/// See [`ACCEL_MIN_COUNTS`].
pub const ACCEL_MAX_COUNTS: f64 = 4095.0;
/// ITG-3205 at FS_SEL = 3: counts per °/s.
pub const GYRO_COUNTS_PER_DPS: f64 = 14.375;
/// HMC5883L at ±1.3 Ga (CRB 0x20): counts per gauss.
pub const MAG_COUNTS_PER_GA: f64 = 1090.0;
/// HMC5883L output range: −2048…2047; outside it the register holds −4096.
pub const MAG_OVERFLOW: i16 = -4096;
/// LIDAR-Lite v3's invalid reading, cm.
pub const LIDAR_INVALID_CM: u16 = 1;
/// The barometric formula's scale height term, m.
pub const BARO_H0_M: f64 = 44_330.0;
/// The barometric formula's exponent 1/0.1903.
pub const BARO_EXPONENT: f64 = 1.0 / 0.190_3;

/// Accelerometer (ADXL345) error model, Eq. (1):
/// a_c = A_m · diag(1/s) · (raw − o), a_c in g.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AccelModel {
    /// A_m, the misalignment matrix (rows), dimensionless. Default: about
    /// 0.5–1° between the sensing axes and the body axes, which with
    /// `offset_counts` gives the ±0.2 m/s² level offsets on x and y of
    /// Section 3 (Fig. 11).
    pub misalignment: [[f64; 3]; 3],
    /// s_x, s_y, s_z, counts per g (nominal 256.4; default within ±2 %).
    pub scale_counts_per_g: [f64; 3],
    /// o_x, o_y, o_z, counts (1 count = 3.9 mg ≈ 0.038 m/s²).
    pub offset_counts: [f64; 3],
    /// White output noise σ per axis, counts (SENSORS.md §3.8: 0.75 on
    /// x/y, 1.1 on z at ≤ 100 Hz).
    pub noise_counts: [f64; 3],
    /// Motor vibration, added to the specific force while the motors run
    /// (flight missions only).
    pub vibration: Vibration,
}

impl Default for AccelModel {
    fn default() -> Self {
        Self {
            misalignment: [[1.0, 0.012, -0.008], [-0.010, 1.0, 0.015], [0.006, -0.011, 1.0]],
            scale_counts_per_g: [259.0, 253.0, 251.0],
            offset_counts: [3.0, -2.0, 6.0],
            noise_counts: [0.75, 0.75, 1.1],
            vibration: Vibration::default(),
        }
    }
}

/// Motor vibration as a narrow-band Gaussian process per body axis:
/// x(t) = c(t) cos 2πft + s(t) sin 2πft with c, s independent
/// Ornstein–Uhlenbeck processes of correlation time 1/(2π·bandwidth), so
/// x has rms `rms_ms2` and its spectrum is centred on `freq_hz`. Sampled
/// slower than the bandwidth it is white Gaussian noise of that rms.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Vibration {
    /// rms per body axis, m/s². Default √0.80: the raw in-flight variance
    /// 0.80 m²/s⁴ of Table 1 (120 cm) and Eq. (12).
    pub rms_ms2: [f64; 3],
    /// Centre frequency, Hz. Default 54 Hz: the AR.Drone 2.0's 28,500 rpm
    /// motors through its 8.75:1 gears (an assumption).
    pub freq_hz: f64,
    /// Bandwidth, Hz (> 0). Default 10 Hz.
    pub bandwidth_hz: f64,
}

impl Default for Vibration {
    fn default() -> Self {
        let rms = 0.80f64.sqrt();
        Self { rms_ms2: [rms; 3], freq_hz: 54.0, bandwidth_hz: 10.0 }
    }
}

/// Gyro (ITG-3205) error model.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GyroModel {
    /// Initial bias per axis, °/s (SENSORS.md §4.7: 0.80 °/s measured on a real SEN0140).
    pub bias_dps: [f64; 3],
    /// Bias random walk, °/s per √s (each axis): the drift the paper
    /// removes (Section 3). Default 0.005.
    pub drift_dps_per_sqrt_s: f64,
    /// White noise σ, °/s (SENSORS.md §4.7: 0.05 °/s measured at 42 Hz DLPF).
    pub noise_dps: f64,
    /// Die temperature, °C.
    pub temp_c: f64,
}

impl Default for GyroModel {
    fn default() -> Self {
        Self { bias_dps: [0.8, -0.5, 0.3], drift_dps_per_sqrt_s: 0.005, noise_dps: 0.05, temp_c: 25.0 }
    }
}

/// Magnetometer (HMC5883L) error model: m = S·Rᵀ·B + h + noise.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MagModel {
    /// The earth's field B in the world frame (x north, y west, z up), Ga.
    /// Default: Naples, 0.455 Ga, inclination 56° down, declination 4° E.
    pub field_ga: [f64; 3],
    /// Hard iron h (an offset in the sensor frame), Ga.
    pub hard_iron_ga: [f64; 3],
    /// Soft iron S (rows), dimensionless.
    pub soft_iron: [[f64; 3]; 3],
    /// White noise σ, Ga (SENSORS.md §5.1.7: 2 mG noise floor).
    pub noise_ga: f64,
}

impl Default for MagModel {
    fn default() -> Self {
        Self {
            field_ga: [0.254, -0.018, -0.377],
            hard_iron_ga: [0.025, -0.015, 0.040],
            soft_iron: [[1.03, 0.02, -0.01], [0.02, 0.97, 0.015], [-0.01, 0.015, 1.01]],
            noise_ga: 0.002,
        }
    }
}

/// Barometer (BMP280) model.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BaroModel {
    /// Pressure at world z = 0, Pa.
    pub p0_pa: f64,
    /// Temperature, °C (served through the compensation to 0.01 °C).
    pub temp_c: f64,
    /// White pressure noise σ, Pa (SENSORS.md §6.9: 3.2 Pa, the datasheet's
    /// ×1 oversampling figure without the IIR filter; conservative).
    pub noise_pa: f64,
}

impl Default for BaroModel {
    fn default() -> Self {
        Self { p0_pa: 101_325.0, temp_c: 25.0, noise_pa: 3.2 }
    }
}

/// LIDAR-Lite v3 error model. The tables are lists of
/// `[range_cm, value]` with strictly increasing ranges, interpolated
/// linearly and held constant beyond their ends.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LidarModel {
    /// Bias (reading − true range), cm, as a function of the true range.
    /// Default: below the paper's 9 cm (Section 2.2), largest at short
    /// range and falling to 0 by 5 m; the shape is illustrative, not read
    /// off Fig. 4 (which shows the data after bias removal).
    pub bias_cm: Vec<[f64; 2]>,
    /// Variance of a raw reading, cm², as a function of the true range.
    /// Default: Table 1 at 30 cm (10.4), 90 cm (0.755) and 120 cm (1.69),
    /// and values within Fig. 5's 1.5–4.7 cm² at the other stations of
    /// 30–180 cm (an illustrative shape, not digitised); beyond, the
    /// manual's accuracy (±2.5 cm below 5 m, read as 1σ: 6.25 cm² at 5 m;
    /// ±10 cm at 40 m, read as 2σ: 25 cm²) ❓.
    pub variance_cm2: Vec<[f64; 2]>,
    /// Probability that a reading is the invalid 1 cm (no correlation peak).
    pub invalid_probability: f64,
    /// Maximum range, m (the sensor's 40 m); beyond it the reading is 1 cm.
    pub max_range_m: f64,
    /// The sensor's position relative to the trajectory's reference point,
    /// body frame, m.
    pub mount_offset_m: [f64; 3],
}

impl Default for LidarModel {
    fn default() -> Self {
        Self {
            bias_cm: vec![
                [30.0, 8.5],
                [40.0, 7.0],
                [50.0, 5.5],
                [60.0, 4.5],
                [80.0, 3.5],
                [100.0, 3.0],
                [120.0, 2.5],
                [150.0, 2.0],
                [180.0, 1.5],
                [500.0, 0.0],
            ],
            variance_cm2: vec![
                [30.0, 10.4],
                [35.0, 4.7],
                [40.0, 3.8],
                [45.0, 3.1],
                [50.0, 2.6],
                [55.0, 2.2],
                [60.0, 1.9],
                [65.0, 1.7],
                [70.0, 1.6],
                [75.0, 1.5],
                [80.0, 1.5],
                [85.0, 1.6],
                [90.0, 0.755],
                [95.0, 1.6],
                [100.0, 1.7],
                [105.0, 1.7],
                [110.0, 1.6],
                [115.0, 1.65],
                [120.0, 1.69],
                [125.0, 1.8],
                [130.0, 2.0],
                [135.0, 2.2],
                [140.0, 2.4],
                [145.0, 2.6],
                [150.0, 2.9],
                [155.0, 3.2],
                [160.0, 3.5],
                [165.0, 3.8],
                [170.0, 4.1],
                [175.0, 4.4],
                [180.0, 4.7],
                [500.0, 6.25],
                [4000.0, 25.0],
            ],
            invalid_probability: 0.002,
            max_range_m: 40.0,
            mount_offset_m: [0.0; 3],
        }
    }
}

/// Linear interpolation in a `[x, y]` table with increasing x, constant
/// beyond the ends (0 for an empty table).
pub fn interpolate(table: &[[f64; 2]], x: f64) -> f64 {
    let (Some(first), Some(last)) = (table.first(), table.last()) else {
        return 0.0;
    };
    if x <= first[0] {
        return first[1];
    }
    if x >= last[0] {
        return last[1];
    }
    let i = table.partition_point(|p| p[0] <= x);
    let ([x0, y0], [x1, y1]) = (table[i - 1], table[i]);
    y0 + (y1 - y0) * (x - x0) / (x1 - x0)
}

/// Determinant of a 3×3 matrix.
pub fn det3(m: &Mat3) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// Inverse of a 3×3 matrix by the adjugate, None if singular.
pub fn invert3(m: &Mat3) -> Option<Mat3> {
    let d = det3(m);
    if d.is_nan() || d.abs() <= 1e-12 {
        return None;
    }
    let c = |r0: usize, c0: usize, r1: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    let adj = [
        [c(1, 1, 2, 2), -c(0, 1, 2, 2), c(0, 1, 1, 2)],
        [-c(1, 0, 2, 2), c(0, 0, 2, 2), -c(0, 0, 1, 2)],
        [c(1, 0, 2, 1), -c(0, 0, 2, 1), c(0, 0, 1, 1)],
    ];
    Some(adj.map(|row| row.map(|v| v / d)))
}

fn mat_vec(m: &Mat3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
}

impl AccelModel {
    /// diag(s)·A_m⁻¹ (counts per g), None if A_m is singular.
    pub fn gain(&self) -> Option<Mat3> {
        let inv = invert3(&self.misalignment)?;
        Some([0, 1, 2].map(|i| inv[i].map(|v| v * self.scale_counts_per_g[i])))
    }

    /// The noise-free raw output (before rounding) for a calibrated
    /// acceleration `a_c_g` in g: diag(s)·A_m⁻¹·a_c + o.
    pub fn ideal_counts(&self, a_c_g: [f64; 3]) -> Option<[f64; 3]> {
        let g = self.gain()?;
        let v = mat_vec(&g, a_c_g);
        Some([0, 1, 2].map(|i| v[i] + self.offset_counts[i]))
    }
}

fn clamp_round(x: f64, lo: f64, hi: f64) -> f64 {
    x.round().clamp(lo, hi)
}

/// One axis of a narrow-band vibration (two OU quadratures).
#[derive(Debug, Clone, Copy, Default)]
struct NarrowBand {
    c: f64,
    s: f64,
}

/// Turns truth into ADXL345 samples.
#[derive(Debug, Clone)]
pub struct AccelSim {
    model: AccelModel,
    gain: Mat3,
    rng: Rng,
    vib: [NarrowBand; 3],
    last_t: Option<f64>,
}

impl AccelSim {
    /// None if the misalignment matrix is singular.
    pub fn new(model: &AccelModel, seed: u64) -> Option<Self> {
        let gain = model.gain()?;
        let mut rng = Rng::new(seed);
        let r = model.vibration.rms_ms2;
        let vib = [0, 1, 2].map(|i| NarrowBand { c: r[i] * rng.gaussian(), s: r[i] * rng.gaussian() });
        Some(Self { model: model.clone(), gain, rng, vib, last_t: None })
    }

    /// The vibration (m/s², body frame) at `t_s`, advancing the processes.
    fn vibration(&mut self, t_s: f64) -> [f64; 3] {
        let v = &self.model.vibration;
        let dt = self.last_t.map_or(0.0, |t0| (t_s - t0).max(0.0));
        self.last_t = Some(t_s);
        let tau = 1.0 / (std::f64::consts::TAU * v.bandwidth_hz);
        let rho = exp(-dt / tau);
        let k = (1.0 - rho * rho).max(0.0).sqrt();
        let (sn, cs) = sin_cos_turns(v.freq_hz * t_s);
        let mut out = [0.0; 3];
        for (i, nb) in self.vib.iter_mut().enumerate() {
            let r = v.rms_ms2[i];
            nb.c = rho * nb.c + r * k * self.rng.gaussian();
            nb.s = rho * nb.s + r * k * self.rng.gaussian();
            out[i] = nb.c * cs + nb.s * sn;
        }
        out
    }

    /// The sample at the state `st`; `vibrating` while the motors run.
    pub fn sample(&mut self, st: &State, vibrating: bool) -> AccelSample {
        let r = rotation_matrix(st.att);
        let f = rotate_t(&r, [st.acc[0], st.acc[1], st.acc[2] + G]);
        // Always advance the vibration, so the noise stream does not depend on the mission.
        let vib = self.vibration(st.t_s);
        let a_c = [0, 1, 2].map(|i| (f[i] + if vibrating { vib[i] } else { 0.0 }) / G);
        let ideal = mat_vec(&self.gain, a_c);
        let mut raw = [0i16; 3];
        for i in 0..3 {
            let x = ideal[i] + self.model.offset_counts[i] + self.model.noise_counts[i] * self.rng.gaussian();
            raw[i] = clamp_round(x, ACCEL_MIN_COUNTS, ACCEL_MAX_COUNTS) as i16;
        }
        AccelSample { raw }
    }
}

/// The ITG-3205 temperature register for a temperature in °C.
pub fn gyro_temp_raw(temp_c: f64) -> i16 {
    clamp_round((temp_c - 35.0) * 280.0 - 13_200.0, -32768.0, 32767.0) as i16
}

/// Turns truth into ITG-3205 samples.
#[derive(Debug, Clone)]
pub struct GyroSim {
    model: GyroModel,
    rng: Rng,
    bias: [f64; 3],
    last_t: Option<f64>,
}

impl GyroSim {
    pub fn new(model: &GyroModel, seed: u64) -> Self {
        Self { model: model.clone(), rng: Rng::new(seed), bias: model.bias_dps, last_t: None }
    }

    /// The sample at the state `st`.
    pub fn sample(&mut self, st: &State) -> GyroSample {
        let dt = self.last_t.map_or(0.0, |t0| (st.t_s - t0).max(0.0));
        self.last_t = Some(st.t_s);
        let walk = self.model.drift_dps_per_sqrt_s * dt.sqrt();
        let mut rate = [0i16; 3];
        for (i, (out, bias)) in rate.iter_mut().zip(self.bias.iter_mut()).enumerate() {
            *bias += walk * self.rng.gaussian();
            let dps = st.body_rate[i] / RAD_PER_DEG + *bias + self.model.noise_dps * self.rng.gaussian();
            *out = clamp_round(dps * GYRO_COUNTS_PER_DPS, -32768.0, 32767.0) as i16;
        }
        GyroSample { temp: gyro_temp_raw(self.model.temp_c), rate }
    }

    /// The current bias, °/s (initial bias plus the drift so far).
    pub fn bias_dps(&self) -> [f64; 3] {
        self.bias
    }
}

/// HMC5883L counts for a field in Ga: rounded, −4096 outside −2048…2047.
pub fn mag_counts(ga: f64) -> i16 {
    let c = (ga * MAG_COUNTS_PER_GA).round();
    if (-2048.0..=2047.0).contains(&c) {
        c as i16
    } else {
        MAG_OVERFLOW
    }
}

/// Turns truth into HMC5883L samples.
#[derive(Debug, Clone)]
pub struct MagSim {
    model: MagModel,
    rng: Rng,
}

impl MagSim {
    pub fn new(model: &MagModel, seed: u64) -> Self {
        Self { model: model.clone(), rng: Rng::new(seed) }
    }

    /// The noise-free field the sensor measures at attitude `att`, Ga.
    pub fn ideal_ga(model: &MagModel, att: [f64; 3]) -> [f64; 3] {
        let b = rotate_t(&rotation_matrix(att), model.field_ga);
        let m = mat_vec(&model.soft_iron, b);
        [0, 1, 2].map(|i| m[i] + model.hard_iron_ga[i])
    }

    /// The sample at the state `st`.
    pub fn sample(&mut self, st: &State) -> MagSample {
        let m = Self::ideal_ga(&self.model, st.att);
        let raw = m.map(|v| mag_counts(v + self.model.noise_ga * self.rng.gaussian()));
        MagSample { raw }
    }
}

/// Pressure at height `h_m` above the z = 0 datum where it is `p0_pa`.
pub fn pressure_at(p0_pa: f64, h_m: f64) -> f64 {
    p0_pa * pow((1.0 - h_m / BARO_H0_M).max(1e-9), BARO_EXPONENT)
}

/// Turns truth into BMP280 samples.
#[derive(Debug, Clone)]
pub struct BaroSim {
    model: BaroModel,
    rng: Rng,
    calibration: Calibration,
}

impl BaroSim {
    pub fn new(model: &BaroModel, seed: u64) -> Self {
        Self { model: model.clone(), rng: Rng::new(seed), calibration: Calibration::default() }
    }

    /// The pressure (Pa, rounded) and temperature (0.01 °C) the sample
    /// encodes, for a height `h_m`.
    pub fn target(&mut self, h_m: f64) -> (i32, u32) {
        let p = pressure_at(self.model.p0_pa, h_m) + self.model.noise_pa * self.rng.gaussian();
        let temp_centi = (self.model.temp_c * 100.0).round() as i32;
        (temp_centi, p.round().clamp(0.0, f64::from(u32::MAX)) as u32)
    }

    /// The sample at the state `st`.
    pub fn sample(&mut self, st: &State) -> BaroSample {
        let (t, p) = self.target(st.pos[2]);
        self.calibration.invert(t, p)
    }
}

/// Turns truth into LIDAR-Lite v3 samples.
#[derive(Debug, Clone)]
pub struct LidarSim {
    model: LidarModel,
    rng: Rng,
}

impl LidarSim {
    pub fn new(model: &LidarModel, seed: u64) -> Self {
        Self { model: model.clone(), rng: Rng::new(seed) }
    }

    /// The true range at the state `st` in `world`, m (None: nothing within range).
    pub fn true_range(model: &LidarModel, world: &World, st: &State) -> Option<f64> {
        world.lidar_range(st.pos, st.att, model.mount_offset_m, model.max_range_m)
    }

    /// A reading for a true range (m; None when nothing is within range).
    pub fn reading(&mut self, range_m: Option<f64>) -> LidarSample {
        // Draw both numbers every time, so the stream stays aligned.
        let u = self.rng.uniform();
        let n = self.rng.gaussian();
        let distance_cm = match range_m {
            Some(r) if u >= self.model.invalid_probability => {
                let cm = r * 100.0;
                let bias = interpolate(&self.model.bias_cm, cm);
                let sigma = interpolate(&self.model.variance_cm2, cm).max(0.0).sqrt();
                clamp_round(cm + bias + sigma * n, 0.0, f64::from(u16::MAX)) as u16
            }
            _ => LIDAR_INVALID_CM,
        };
        LidarSample { distance_cm }
    }

    /// The sample at the state `st` in `world`.
    pub fn sample(&mut self, world: &World, st: &State) -> LidarSample {
        let r = Self::true_range(&self.model, world, st);
        self.reading(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation() {
        let t = [[30.0, 10.0], [90.0, 1.0], [120.0, 4.0]];
        assert_eq!(interpolate(&t, 0.0), 10.0);
        assert_eq!(interpolate(&t, 30.0), 10.0);
        assert_eq!(interpolate(&t, 60.0), 5.5);
        assert_eq!(interpolate(&t, 90.0), 1.0);
        assert_eq!(interpolate(&t, 100.0), 2.0);
        assert_eq!(interpolate(&t, 1000.0), 4.0);
        assert_eq!(interpolate(&[], 5.0), 0.0);
        let m = LidarModel::default();
        assert_eq!(interpolate(&m.variance_cm2, 30.0), 10.4);
        assert_eq!(interpolate(&m.variance_cm2, 90.0), 0.755);
        assert_eq!(interpolate(&m.variance_cm2, 120.0), 1.69);
        assert!(m.bias_cm.iter().all(|p| p[1].abs() < 9.0));
    }

    #[test]
    fn inverse_and_ideal_counts() {
        let m = AccelModel::default();
        let inv = invert3(&m.misalignment).expect("invertible");
        let id = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| m.misalignment[i][k] * inv[k][j]).sum::<f64>()));
        for (i, row) in id.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                assert!((v - f64::from(u8::from(i == j))).abs() < 1e-14);
            }
        }
        // Level: +1 g on z, and the x/y offsets of about ±0.2 m/s² (Section 3).
        let c = m.ideal_counts([0.0, 0.0, 1.0]).expect("invertible");
        assert!((c[2] - 257.0).abs() < 1.0, "{c:?}");
        for v in &c[..2] {
            let ms2 = v / ACCEL_COUNTS_PER_G * G;
            assert!(ms2.abs() > 0.1 && ms2.abs() < 0.3, "{ms2}");
        }
        assert!(invert3(&[[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]]).is_none());
    }

    #[test]
    fn level_and_still_reads_plus_one_g() {
        let model =
            AccelModel { misalignment: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], ..Default::default() };
        let model = AccelModel {
            scale_counts_per_g: [ACCEL_COUNTS_PER_G; 3],
            offset_counts: [0.0; 3],
            noise_counts: [0.0; 3],
            ..model
        };
        let mut sim = AccelSim::new(&model, 1).expect("invertible");
        let s = sim.sample(&State::default(), false);
        assert_eq!(s.raw, [0, 0, 256]);
        // Upside down (roll 180°): −1 g.
        let st = State { att: [std::f64::consts::PI, 0.0, 0.0], ..State::default() };
        assert_eq!(sim.sample(&st, false).raw, [0, 0, -256]);
        // Free fall: 0 g.
        let st = State { acc: [0.0, 0.0, -G], ..State::default() };
        assert_eq!(sim.sample(&st, false).raw, [0, 0, 0]);
    }

    #[test]
    fn baro_inversion_round_trips() {
        // The served raw values compensate back to the target: exactly,
        // except for the ~2 % of whole-Pa values the 32-bit integer routine
        // never outputs, which come out 1 Pa off.
        let cal = Calibration::default();
        let mut misses = 0;
        for p in 85_000..=106_000u32 {
            let s = cal.invert(2500, p);
            let (t_fine, t) = cal.compensate_t(s.adc_t);
            assert_eq!(t, 2500);
            let err = cal.compensate_p(s.adc_p, t_fine).abs_diff(p);
            assert!(err <= 1, "{p} Pa: {err} Pa off");
            misses += usize::from(err != 0);
        }
        assert!(misses < 21_001 * 3 / 100, "{misses} targets missed");
        let mut sim = BaroSim::new(&BaroModel { noise_pa: 0.0, ..Default::default() }, 1);
        assert_eq!(sim.target(0.0), (2500, 101_325));
    }

    #[test]
    fn gyro_mag_baro_lidar_units() {
        assert_eq!(gyro_temp_raw(25.0), -16000);
        assert_eq!(gyro_temp_raw(35.0), -13200);
        let mut g =
            GyroSim::new(&GyroModel { bias_dps: [0.0; 3], drift_dps_per_sqrt_s: 0.0, noise_dps: 0.0, temp_c: 25.0 }, 1);
        let st = State { body_rate: [100.0 * RAD_PER_DEG, -100.0 * RAD_PER_DEG, 0.0], ..State::default() };
        assert_eq!(g.sample(&st).rate, [1438, -1438, 0]);
        assert_eq!(mag_counts(0.5), 545);
        assert_eq!(mag_counts(2.0), MAG_OVERFLOW);
        assert_eq!(mag_counts(-1.879), -2048);
        assert!((pressure_at(101_325.0, 0.0) - 101_325.0).abs() < 1e-9);
        // About 12 Pa per metre near sea level (SENSORS.md §6.9: 0.13 hPa per metre).
        let dp = pressure_at(101_325.0, 0.0) - pressure_at(101_325.0, 1.0);
        assert!((dp - 12.0).abs() < 0.2, "{dp}");
        let mut l = LidarSim::new(&LidarModel { invalid_probability: 0.0, ..Default::default() }, 1);
        assert_eq!(l.reading(None).distance_cm, LIDAR_INVALID_CM);
        let mut l = LidarSim::new(&LidarModel { invalid_probability: 1.0, ..Default::default() }, 1);
        assert_eq!(l.reading(Some(1.0)).distance_cm, LIDAR_INVALID_CM);
    }
}
