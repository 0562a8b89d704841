//! The calibration a vector carries is what the bench procedures find on
//! its sensor models: X recovers the accelerometer's misalignment, scale
//! and offsets (Eq. (1)), the table the LiDAR's bias — for the default
//! models and for a user's own — and it is computed from generated
//! readings, so other models give another calibration.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::needless_range_loop)]

mod common;

use common::builtin;
use poda_vectors::calibration::{interp, of_models, Calibration};
use poda_vectors::scenario::Sensors;

/// Checks X against A_m diag(1/s) and −A_m diag(1/s) o (in g), and the
/// table against the model's bias at the implied true range.
fn check(sensors: &Sensors, c: &Calibration) {
    let a = &sensors.accel;
    let m = [0, 1, 2].map(|i| [0, 1, 2].map(|j| a.misalignment[i][j] / a.scale_counts_per_g[j]));
    for i in 0..3 {
        for j in 0..3 {
            let x = f64::from(c.x[4 * i + j]);
            // 3e-3 of 1 g over a ~256-count swing.
            assert!((x - m[i][j]).abs() < 3e-3 / 256.0, "X[{i}][{j}] = {x:e}, model {:e}", m[i][j]);
        }
        let off = -(0..3).map(|j| m[i][j] * a.offset_counts[j]).sum::<f64>();
        let x = f64::from(c.x[4 * i + 3]);
        assert!((x - off).abs() < 3e-3, "X[{i}][3] = {x}, model {off} g");
    }
    let model: Vec<(f64, f64)> = sensors.lidar.bias_cm.iter().map(|p| (p[0] / 100.0, p[1] / 100.0)).collect();
    assert_eq!(c.lidar_bias.len(), 16);
    for [r, b] in &c.lidar_bias {
        let (r, b) = (f64::from(*r), f64::from(*b));
        let d = r - b;
        let want = interp(&model, d);
        // A station mean of ~56 independent readings: σ ≤ 3.2 cm at 30 cm,
        // standard error ≤ 0.43 cm; 1.5 cm is 3.5 of those.
        assert!((b - want).abs() < 0.015, "bias {b} m at reading {r} m (true {d} m), model {want} m");
    }
}

#[test]
fn the_default_models_calibration_recovers_them() {
    let s = builtin("landing-2min");
    let c = of_models(&s.sensors, 1).unwrap();
    check(&s.sensors, &c);
    assert!(c.how.contains("six-position") && c.how.contains("31 stations"), "{}", c.how);
}

#[test]
fn a_users_models_get_their_own_calibration() {
    let mut s = builtin("landing-2min");
    s.sensors.accel.offset_counts = [-14.0, 21.0, 5.0];
    s.sensors.accel.misalignment[0][1] = 0.02;
    s.sensors.lidar.bias_cm = vec![[30.0, 3.0], [100.0, 6.0], [200.0, 1.0]];
    let c = of_models(&s.sensors, 7).unwrap();
    check(&s.sensors, &c);
    let default = of_models(&builtin("landing-2min").sensors, 7).unwrap();
    assert_ne!(c.x, default.x);
    assert_ne!(c.lidar_bias, default.lidar_bias);
    // Another seed is another bench session: close, not identical.
    let again = of_models(&s.sensors, 8).unwrap();
    assert_ne!(again.x, c.x);
    check(&s.sensors, &again);
}
