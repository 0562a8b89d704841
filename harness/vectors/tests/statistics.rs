//! Statistics tests: the generated data match their models.
//!
//! Every bound is a two-sided confidence interval of the stated level for
//! the *family* of tests in one function (Bonferroni: each of m tests at
//! α/m), with exact normal and chi-square quantiles (tests/common). The
//! seeds are fixed, so the tests are deterministic; the bounds say how
//! surprising a failure would be for a correct generator.
//!
//! Rounding to whole counts / cm / Pa adds variance 1/12 (Sheppard's
//! correction, exact to e^(−2π²σ²) for σ ≥ 0.5 count, which holds for every
//! noise here) and leaves the mean unbiased to the same order.

// Per-axis index loops read like the equations here.
#![allow(clippy::needless_range_loop)]

mod common;

use common::{builtin, mean_var, normal_two_sided, variance_bounds};
use poda_devices::bmp280::Calibration;
use poda_vectors::generate::generate;
use poda_vectors::models::{
    interpolate, pressure_at, MagSim, GYRO_COUNTS_PER_DPS, LIDAR_INVALID_CM, MAG_COUNTS_PER_GA,
};
use poda_vectors::scenario::{Mission, Scenario};
use poda_vectors::trajectory::{rotate_t, rotation_matrix, Trajectory};

const Q: f64 = 1.0 / 12.0;

/// Like `assert!`, but returns the failure, so a check can run over many seeds.
macro_rules! check {
    ($cond:expr, $($fmt:tt)+) => {
        let ok: bool = $cond;
        if !ok {
            return Err(format!($($fmt)+));
        }
    };
}

fn seconds(t_ns: u64) -> f64 {
    t_ns as f64 * 1e-9
}

/// Samples of a track whose time is in [t0, t1] s.
fn window<T: Copy>(samples: &[(u64, T)], t0: f64, t1: f64) -> Vec<T> {
    samples.iter().filter(|(t, _)| seconds(*t) >= t0 - 1e-9 && seconds(*t) <= t1 + 1e-9).map(|(_, s)| *s).collect()
}

#[test]
fn quantiles_are_right() {
    // Textbook values, so the bounds below are what they say.
    assert!((normal_two_sided(0.05) - 1.959_964).abs() < 1e-5);
    assert!((normal_two_sided(0.001) - 3.290_527).abs() < 1e-5);
    assert!((common::chi2_quantile(10.0, 0.95) - 18.307_04).abs() < 1e-4);
    assert!((common::chi2_quantile(10.0, 0.001) - 1.479).abs() < 1e-3);
    assert!((common::chi2_quantile(100.0, 0.999) - 149.449).abs() < 1e-2);
}

/// LIDAR static characterisation (Section 2.2): at each of the 31
/// stations, the sample variance of the valid readings is within the
/// chi-square bounds of the configured variance (+1/12 cm² for the cm
/// rounding), and the sample mean within the normal bounds of the true
/// range plus the configured bias. 62 tests at a 99.9 % family level.
fn lidar_stations(s: &Scenario, seed: u64, per_station: usize) -> Result<(), String> {
    let g = generate(s, seed).map_err(|e| e.to_string())?;
    let Mission::StaticLidar(m) = &g.scenario.mission else { panic!("static_lidar") };
    let holds = Trajectory::for_mission(&g.scenario.mission).holds();
    assert_eq!(holds.len(), 31);
    let alpha = 0.001 / 62.0;
    let z = normal_two_sided(alpha);
    let model = &g.scenario.sensors.lidar;
    for (h, height) in holds.iter().zip(m.heights_m()) {
        assert_eq!(h.pose.pos[2], height);
        // The samples of the station: [t0, t1), the paper's count.
        let station: Vec<_> =
            g.tracks.lidar.samples().iter().filter(|(t, _)| seconds(*t) >= h.t0_s && seconds(*t) < h.t1_s).collect();
        assert_eq!(station.len(), per_station, "station {height} m");
        let readings: Vec<f64> = station
            .iter()
            .filter(|(_, r)| r.distance_cm != LIDAR_INVALID_CM)
            .map(|(_, r)| f64::from(r.distance_cm))
            .collect();
        let n = readings.len();
        let range_cm = height * 100.0;
        let sigma2 = interpolate(&model.variance_cm2, range_cm) + Q;
        let mu = range_cm + interpolate(&model.bias_cm, range_cm);
        let (mean, var) = mean_var(&readings);
        let (lo, hi) = variance_bounds(n, sigma2, alpha);
        check!(var >= lo && var <= hi, "station {range_cm} cm: variance {var:.3} not in [{lo:.3}, {hi:.3}] (n {n})");
        let half = z * (sigma2 / n as f64).sqrt();
        check!((mean - mu).abs() <= half, "station {range_cm} cm: mean {mean:.3}, expected {mu:.3} ± {half:.3}");
    }
    Ok(())
}

/// The shipped file: 60 samples per station.
fn lidar_variance_and_bias_at_each_station(seed: u64) -> Result<(), String> {
    lidar_stations(&builtin("lidar-static"), seed, 60)
}

/// The paper's length is one edit away: 120 s per station gives its 480
/// samples per station at 4 Hz (14,880 in all), and tighter bounds.
fn lidar_at_the_papers_length(seed: u64) -> Result<(), String> {
    let mut s = builtin("lidar-static");
    if let Mission::StaticLidar(m) = &mut s.mission {
        m.dwell_s = 120.0;
    }
    s.duration_s = None;
    lidar_stations(&s, seed, 480)
}

/// The invalid reading comes with the configured probability (99.9 %
/// normal bound on the proportion), and always beyond the maximum range.
#[test]
fn lidar_invalid_readings() {
    let mut s = builtin("lidar-static");
    s.sensors.lidar.invalid_probability = 0.05;
    let g = generate(&s, 2).expect("generates");
    let n = g.tracks.lidar.len() as f64;
    let k = g.tracks.lidar.samples().iter().filter(|(_, r)| r.distance_cm == LIDAR_INVALID_CM).count() as f64;
    let p = 0.05;
    let half = normal_two_sided(0.001) * (p * (1.0 - p) / n).sqrt();
    assert!((k / n - p).abs() <= half, "{k} invalid of {n}");
    // 45 m up, beyond the 40 m range: every reading is 1 cm; at 39 m none is.
    for (z, invalid) in [(45.0, true), (39.0, false)] {
        let text = format!(
            "name = \"far\"\n[rates]\nlidar_hz = 10.0\n[mission.static]\npos_m = [0.0, 0.0, {z}]\nhold_s = 10.0\n\
             [sensors.lidar]\ninvalid_probability = 0.0\n"
        );
        let g = generate(&Scenario::from_toml_str(&text, "test").expect("valid"), 1).expect("generates");
        let all_invalid = g.tracks.lidar.samples().iter().all(|(_, r)| r.distance_cm == LIDAR_INVALID_CM);
        let none_invalid = g.tracks.lidar.samples().iter().all(|(_, r)| r.distance_cm != LIDAR_INVALID_CM);
        assert!(if invalid { all_invalid } else { none_invalid }, "at {z} m");
        assert_eq!(g.truth[0].range_m.is_none(), invalid);
    }
}

/// Static IMU test: level and still, the mean raw accelerometer counts are
/// diag(s)·A_m⁻¹·[0, 0, 1] + o (Eq. (1) inverted) and their variance the
/// configured noise (+1/12). 6 tests at a 99.9 % family level.
fn accelerometer_offsets_as_set(seed: u64) -> Result<(), String> {
    let s = builtin("static-imu");
    let g = generate(&s, seed).map_err(|e| e.to_string())?;
    let model = &g.scenario.sensors.accel;
    let expect = model.ideal_counts([0.0, 0.0, 1.0]).expect("invertible");
    let alpha = 0.001 / 6.0;
    let z = normal_two_sided(alpha);
    for axis in 0..3 {
        let xs: Vec<f64> = g.tracks.accel.samples().iter().map(|(_, a)| f64::from(a.raw[axis])).collect();
        let n = xs.len();
        let sigma2 = model.noise_counts[axis].powi(2) + Q;
        let (mean, var) = mean_var(&xs);
        let half = z * (sigma2 / n as f64).sqrt();
        check!((mean - expect[axis]).abs() <= half, "axis {axis}: mean {mean}, expected {} ± {half}", expect[axis]);
        let (lo, hi) = variance_bounds(n, sigma2, alpha);
        check!(var >= lo && var <= hi, "axis {axis}: variance {var} not in [{lo}, {hi}]");
    }
    Ok(())
}

/// Six-position calibration: in each position the mean raw counts are
/// diag(s)·A_m⁻¹·a_c + o with a_c the gravity direction in the body frame
/// (18 tests at a 99.9 % family level); and the paper's least-squares
/// calibration, Eq. (3) X = a_c uᵀ (u uᵀ)⁻¹ on the six means, recovers
/// A_m·diag(1/s) and the offsets (tolerance: 6 propagated standard errors).
fn accelerometer_scale_misalignment_and_offsets_from_six_positions(seed: u64) -> Result<(), String> {
    let s = builtin("six-position");
    let g = generate(&s, seed).map_err(|e| e.to_string())?;
    let model = &g.scenario.sensors.accel;
    let holds = Trajectory::for_mission(&g.scenario.mission).holds();
    assert_eq!(holds.len(), 6);
    let alpha = 0.001 / 18.0;
    let z = normal_two_sided(alpha);
    let mut u = Vec::new();
    let mut a_c = Vec::new();
    let mut n_min = usize::MAX;
    for h in &holds {
        let gravity_body = rotate_t(&rotation_matrix(h.pose.att), [0.0, 0.0, 1.0]);
        let expect = model.ideal_counts(gravity_body).expect("invertible");
        let samples = window(g.tracks.accel.samples(), h.t0_s, h.t1_s);
        let n = samples.len();
        n_min = n_min.min(n);
        let mut means = [0.0; 3];
        for axis in 0..3 {
            let xs: Vec<f64> = samples.iter().map(|a| f64::from(a.raw[axis])).collect();
            let (mean, _) = mean_var(&xs);
            let half = z * ((model.noise_counts[axis].powi(2) + Q) / n as f64).sqrt();
            check!((mean - expect[axis]).abs() <= half, "{:?} axis {axis}: {mean} vs {}", h.pose.att, expect[axis]);
            means[axis] = mean;
        }
        u.push([means[0], means[1], means[2], 1.0]);
        a_c.push(gravity_body.map(f64::round));
    }
    // Eq. (3): X (3×4) = Σ a_c uᵀ · (Σ u uᵀ)⁻¹.
    let mut uu = [[0.0; 4]; 4];
    let mut au = [[0.0; 4]; 3];
    for (ui, ai) in u.iter().zip(&a_c) {
        for j in 0..4 {
            for k in 0..4 {
                uu[j][k] += ui[j] * ui[k];
            }
            for i in 0..3 {
                au[i][j] += ai[i] * ui[j];
            }
        }
    }
    let inv = invert4(uu);
    let x: Vec<[f64; 4]> =
        (0..3).map(|i| [0, 1, 2, 3].map(|k| (0..4).map(|j| au[i][j] * inv[j][k]).sum::<f64>())).collect();
    // Truth: a_c = A_m diag(1/s) raw − A_m diag(1/s) o.
    let m = [0, 1, 2].map(|i| [0, 1, 2].map(|j| model.misalignment[i][j] / model.scale_counts_per_g[j]));
    let a_true = [0, 1, 2].map(|i| -(0..3).map(|j| m[i][j] * model.offset_counts[j]).sum::<f64>());
    // Standard error of a position mean, counts; each column of X comes from
    // the difference of two means (÷ 2 of a ±1 g swing of ~256 counts).
    let se = ((model.noise_counts.iter().fold(0.0f64, |a, &b| a.max(b))).powi(2) + Q).sqrt() / (n_min as f64).sqrt();
    let tol_x = 6.0 * se / 2f64.sqrt() / 250.0 / 250.0 * 3f64.sqrt();
    let tol_a = 6.0 * se / 2f64.sqrt() / 250.0 * 3f64.sqrt();
    for i in 0..3 {
        for j in 0..3 {
            check!(
                (x[i][j] - m[i][j]).abs() <= tol_x,
                "X[{i}][{j}] = {:e}, A_m diag(1/s) = {:e} ± {tol_x:e}",
                x[i][j],
                m[i][j]
            );
        }
        check!((x[i][3] - a_true[i]).abs() <= tol_a, "a_{i} = {}, expected {} ± {tol_a}", x[i][3], a_true[i]);
    }
    Ok(())
}

fn invert4(m: [[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut a = [[0.0; 8]; 4];
    for i in 0..4 {
        a[i][..4].copy_from_slice(&m[i]);
        a[i][4 + i] = 1.0;
    }
    for col in 0..4 {
        let piv = (col..4).max_by(|&p, &q| a[p][col].abs().total_cmp(&a[q][col].abs())).expect("rows");
        a.swap(col, piv);
        let d = a[col][col];
        assert!(d.abs() > 1e-12, "singular");
        for v in a[col].iter_mut() {
            *v /= d;
        }
        for r in 0..4 {
            if r != col {
                let f = a[r][col];
                let row = a[col];
                for (v, p) in a[r].iter_mut().zip(row) {
                    *v -= f * p;
                }
            }
        }
    }
    [0, 1, 2, 3].map(|i| [a[i][4], a[i][5], a[i][6], a[i][7]])
}

/// Static IMU test: the mean gyro counts are the configured bias, within
/// bounds that include the bias random walk (the variance of the time
/// average of a random walk over T is σ_w²T/3) and the white noise; the
/// temperature register is (T − 35)·280 − 13200. 3 tests at 99.9 %.
fn gyro_bias_as_set(seed: u64) -> Result<(), String> {
    let s = builtin("static-imu");
    let g = generate(&s, seed).map_err(|e| e.to_string())?;
    let model = &g.scenario.sensors.gyro;
    let length = g.scenario.duration_s.expect("filled in");
    let z = normal_two_sided(0.001 / 3.0);
    for axis in 0..3 {
        let xs: Vec<f64> = g.tracks.gyro.samples().iter().map(|(_, s)| f64::from(s.rate[axis])).collect();
        let n = xs.len() as f64;
        let (mean, _) = mean_var(&xs);
        let walk = (model.drift_dps_per_sqrt_s * GYRO_COUNTS_PER_DPS).powi(2) * length / 3.0;
        let white = ((model.noise_dps * GYRO_COUNTS_PER_DPS).powi(2) + Q) / n;
        let expect = model.bias_dps[axis] * GYRO_COUNTS_PER_DPS;
        let half = z * (walk + white).sqrt();
        check!((mean - expect).abs() <= half, "axis {axis}: mean {mean}, expected {expect} ± {half}");
    }
    assert!(g.tracks.gyro.samples().iter().all(|(_, s)| s.temp == -16_000), "25 °C");
    Ok(())
}

/// The gyro bias drifts as a random walk of the configured size: the
/// differences of the means of consecutive, disjoint pairs of 20 s blocks
/// are N(0, σ_w²·Δt·(2n²+1)/(3n) + 2(σ_n² + 1/12)/n) for n samples of Δt
/// per block; their normalised sum of squares is within the 99.9 %
/// chi-square bounds.
fn gyro_drift_as_set(seed: u64) -> Result<(), String> {
    let text =
        "name = \"long-static\"\n[rates]\naccel_hz = 10.0\ngyro_hz = 10.0\nmag_hz = 1.0\nbaro_period_ms = 1000.0\n\
                lidar_hz = 1.0\ntruth_hz = 1.0\n[mission.static]\nhold_s = 2400.0\n";
    let s = Scenario::from_toml_str(text, "test").expect("valid");
    let g = generate(&s, seed).map_err(|e| e.to_string())?;
    let model = &g.scenario.sensors.gyro;
    let dt = 1.0 / g.scenario.rates.gyro_hz;
    let n = 200usize; // 20 s blocks
    let samples = g.tracks.gyro.samples();
    let w2 = (model.drift_dps_per_sqrt_s * GYRO_COUNTS_PER_DPS).powi(2) * dt;
    let nf = n as f64;
    let var_d =
        w2 * (2.0 * nf * nf + 1.0) / (3.0 * nf) + 2.0 * ((model.noise_dps * GYRO_COUNTS_PER_DPS).powi(2) + Q) / nf;
    let mut sum = 0.0;
    let mut k = 0usize;
    for axis in 0..3 {
        let xs: Vec<f64> = samples.iter().map(|(_, s)| f64::from(s.rate[axis])).collect();
        for pair in xs.chunks_exact(2 * n) {
            let (a, b) = pair.split_at(n);
            let d = b.iter().sum::<f64>() / nf - a.iter().sum::<f64>() / nf;
            sum += d * d / var_d;
            k += 1;
        }
    }
    assert_eq!(k, 3 * 60);
    let (lo, hi) = (common::chi2_quantile(k as f64, 0.0005), common::chi2_quantile(k as f64, 0.9995));
    check!(sum >= lo && sum <= hi, "Σd²/σ² = {sum}, expected in [{lo}, {hi}] (χ² with {k} dof)");
    Ok(())
}

/// Magnetometer and barometer, static: the mean counts are the rotated
/// field through soft and hard iron (× 1090); the compensated pressure has
/// the barometric formula's mean and the configured noise; the temperature
/// is exact. 5 tests at a 99.9 % family level.
fn magnetometer_and_barometer_as_set(seed: u64) -> Result<(), String> {
    let s = builtin("static-imu");
    let g = generate(&s, seed).map_err(|e| e.to_string())?;
    let z = normal_two_sided(0.001 / 5.0);
    let Mission::Static(m) = &g.scenario.mission else { panic!("static") };
    let mag = &g.scenario.sensors.mag;
    let expect = MagSim::ideal_ga(mag, [0.0; 3]).map(|v| v * MAG_COUNTS_PER_GA);
    for axis in 0..3 {
        let xs: Vec<f64> = g.tracks.mag.samples().iter().map(|(_, s)| f64::from(s.raw[axis])).collect();
        let (mean, _) = mean_var(&xs);
        let half = z * (((mag.noise_ga * MAG_COUNTS_PER_GA).powi(2) + Q) / xs.len() as f64).sqrt();
        check!((mean - expect[axis]).abs() <= half, "mag axis {axis}: {mean} vs {} ± {half}", expect[axis]);
    }
    let cal = Calibration::default();
    let baro = &g.scenario.sensors.baro;
    let mut ps = Vec::new();
    for (_, b) in g.tracks.baro.samples() {
        let (t_fine, t) = cal.compensate_t(b.adc_t);
        assert_eq!(t, 2500);
        ps.push(f64::from(cal.compensate_p(b.adc_p, t_fine)));
    }
    let (mean, var) = mean_var(&ps);
    let sigma2 = baro.noise_pa.powi(2) + Q;
    let expect = pressure_at(baro.p0_pa, m.pos_m[2]);
    let half = z * (sigma2 / ps.len() as f64).sqrt();
    check!((mean - expect).abs() <= half, "pressure {mean} vs {expect} ± {half}");
    let (lo, hi) = variance_bounds(ps.len(), sigma2, 0.001 / 5.0);
    check!(var >= lo && var <= hi, "pressure variance {var} not in [{lo}, {hi}]");
    Ok(())
}

/// In flight the accelerometer carries the motor vibration: at the 120 cm
/// hovering station of the 2-min landing the raw x/y variance is Table 1's
/// 0.80 m²/s⁴ (in counts through the scale factors), within 99.9 % chi-square
/// bounds (2 tests).
fn in_flight_accelerometer_variance_is_table_1s(seed: u64) -> Result<(), String> {
    let s = builtin("landing-2min");
    let g = generate(&s, seed).map_err(|e| e.to_string())?;
    let model = &g.scenario.sensors.accel;
    let station = Trajectory::for_mission(&g.scenario.mission)
        .holds()
        .into_iter()
        .find(|h| (h.pose.pos[2] - 1.2).abs() < 1e-9)
        .expect("a 120 cm station");
    let samples = window(g.tracks.accel.samples(), station.t0_s, station.t1_s);
    let gain = model.gain().expect("invertible");
    for axis in 0..2 {
        let xs: Vec<f64> = samples.iter().map(|a| f64::from(a.raw[axis])).collect();
        let (_, var) = mean_var(&xs);
        // Vibration (m/s², body frame) through the gain, plus the output noise.
        let vib = model.vibration.rms_ms2;
        let in_counts: f64 = (0..3).map(|j| (gain[axis][j] / poda_vectors::models::G * vib[j]).powi(2)).sum::<f64>();
        let sigma2 = in_counts + model.noise_counts[axis].powi(2) + Q;
        let (lo, hi) = variance_bounds(xs.len(), sigma2, 0.001 / 2.0);
        check!(var >= lo && var <= hi, "axis {axis}: variance {var} counts², expected [{lo}, {hi}]");
        let ms2 = var * (poda_vectors::models::G / model.scale_counts_per_g[axis]).powi(2);
        check!((ms2 - 0.80).abs() < 0.25, "axis {axis}: {ms2} m²/s⁴");
    }
    Ok(())
}

type Check = fn(u64) -> Result<(), String>;

/// The statistical checks, each over a shipped (or derived) scenario.
const CHECKS: [(&str, Check); 8] = [
    ("lidar variance and bias per station", lidar_variance_and_bias_at_each_station),
    ("lidar per station at the paper's 480 samples", lidar_at_the_papers_length),
    ("accelerometer offsets", accelerometer_offsets_as_set),
    ("accelerometer six positions and Eq. (3)", accelerometer_scale_misalignment_and_offsets_from_six_positions),
    ("gyro bias", gyro_bias_as_set),
    ("gyro drift", gyro_drift_as_set),
    ("magnetometer and barometer", magnetometer_and_barometer_as_set),
    ("in-flight accelerometer variance", in_flight_accelerometer_variance_is_table_1s),
];

#[test]
fn generated_data_match_their_models() {
    for (name, check) in CHECKS {
        if let Err(e) = check(1) {
            panic!("{name}: {e}");
        }
    }
}

/// The bounds are calibrated: over 200 seeds each family (99.9 %) fails
/// about 0.2 times; more than 3 failures of one check (probability about
/// 1e-3 for a correct generator) means a bound or the generator is wrong.
/// Slow in debug builds: `cargo test -p poda-vectors --release -- --ignored`.
#[test]
#[ignore]
fn bounds_are_calibrated_over_many_seeds() {
    for (name, check) in CHECKS {
        let failures: Vec<String> =
            (1..=200u64).filter_map(|seed| check(seed).err().map(|e| format!("seed {seed}: {e}"))).collect();
        println!("{name}: {} failures in 200 seeds {failures:?}", failures.len());
        assert!(failures.len() <= 3, "{name}: {failures:#?}");
    }
}
