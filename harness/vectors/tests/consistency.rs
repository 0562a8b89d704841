//! Physical consistency of the generated trajectories, for every shipped
//! scenario: velocity is the derivative of position and acceleration that
//! of velocity (analytic values against central differences); the
//! attitude rates are the derivative of the attitude, and the body rates
//! satisfy Ṙ = R·[ω]×; the generated truth track's acceleration is the
//! numerical derivative of its velocity; in flight the tilt makes the
//! thrust carry the horizontal acceleration; the gyro integrates to the
//! rotations of the six-position calibration; the LIDAR sees the floor and
//! the GVI plate where the world puts them.

mod common;

use common::builtin;
use poda_vectors::generate::generate;
use poda_vectors::models::{G, GYRO_COUNTS_PER_DPS};
use poda_vectors::scenario::{self, Mission};
use poda_vectors::trajectory::{rotate_t, rotation_matrix, Mat3, State, Trajectory};

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn max_abs(v: [f64; 3]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

fn central(f: impl Fn(f64) -> [f64; 3], t: f64, h: f64) -> [f64; 3] {
    let (a, b) = (f(t - h), f(t + h));
    [0, 1, 2].map(|i| (b[i] - a[i]) / (2.0 * h))
}

fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

/// Times to test at: a fine grid with an irrational step, plus every
/// segment boundary region (holds start and end).
fn test_times(tr: &Trajectory) -> Vec<f64> {
    let end = tr.end_s();
    let mut ts: Vec<f64> = (0..).map(|k| 1e-3 + k as f64 * 0.0731).take_while(|&t| t < end).collect();
    for h in tr.holds() {
        for t in [h.t0_s, h.t1_s] {
            ts.extend([t - 0.01, t - 1e-3, t + 1e-3, t + 0.01].into_iter().filter(|&x| x > 1e-3 && x < end - 1e-3));
        }
    }
    ts
}

#[test]
fn derivatives_are_consistent_in_every_scenario() {
    for (name, _) in scenario::builtin() {
        let s = builtin(name);
        let tr = Trajectory::for_mission(&s.mission);
        assert_eq!(tr.coordinated(), s.mission.motors_on(), "{name}: flights tilt with the acceleration");
        let st = |t: f64| tr.state(t);
        let (mut e_vel, mut e_acc, mut e_att, mut e_rot) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for t in test_times(&tr) {
            let x = st(t);
            let h = 1e-5;
            e_vel = e_vel.max(max_abs(sub(central(|t| st(t).pos, t, h), x.vel)));
            e_acc = e_acc.max(max_abs(sub(central(|t| st(t).vel, t, h), x.acc)));
            e_att = e_att.max(max_abs(sub(central(|t| st(t).att, t, h), x.att_rate)));
            // Ṙ = R [ω]×, with ω the body rates the gyro measures.
            let (ra, rb) = (rotation_matrix(st(t - h).att), rotation_matrix(st(t + h).att));
            let r_dot: Mat3 = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (rb[i][j] - ra[i][j]) / (2.0 * h)));
            let [p, q, r] = x.body_rate;
            let skew = [[0.0, -r, q], [r, 0.0, -p], [-q, p, 0.0]];
            let rw = mat_mul(&rotation_matrix(x.att), &skew);
            for i in 0..3 {
                e_rot = e_rot.max(max_abs(sub(r_dot[i], rw[i])));
            }
        }
        // Central differences at h = 1e-5 s: truncation h²/6·(third
        // derivative) and, at segment ends where the snap jumps, h·jump/4.
        assert!(e_vel < 1e-8, "{name}: d(pos)/dt vs vel: {e_vel:e}");
        assert!(e_acc < 1e-7, "{name}: d(vel)/dt vs acc: {e_acc:e}");
        assert!(e_att < 1e-4, "{name}: d(att)/dt vs att_rate: {e_att:e}");
        assert!(e_rot < 1e-4, "{name}: Ṙ vs R[ω]×: {e_rot:e}");
    }
}

/// The generated truth: acceleration is the numerical derivative of the
/// velocity and velocity that of position, at a 1 kHz truth rate (central
/// differences at 1 ms: error below dt²/6 × the largest snap, ~1e-4).
#[test]
fn truth_track_acceleration_is_the_derivative_of_its_velocity() {
    for name in ["landing-2min", "takeoff-climb", "random-flight-3min", "gvi-2", "six-position"] {
        let mut s = builtin(name);
        s.rates.truth_hz = 1000.0;
        s.duration_s = Some(s.duration_s.expect("filled in").min(60.0));
        let g = generate(&s, 1).expect("generates");
        let (mut e_acc, mut e_vel, mut max_acc) = (0.0f64, 0.0f64, 0.0f64);
        for w in g.truth.windows(3) {
            let dt = (w[2].t_ns - w[0].t_ns) as f64 * 1e-9;
            for i in 0..3 {
                e_acc = e_acc.max(((w[2].vel[i] - w[0].vel[i]) / dt - w[1].acc[i]).abs());
                e_vel = e_vel.max(((w[2].pos[i] - w[0].pos[i]) / dt - w[1].vel[i]).abs());
                max_acc = max_acc.max(w[1].acc[i].abs());
            }
        }
        assert!(e_acc < 1e-3, "{name}: {e_acc:e} m/s²");
        assert!(e_vel < 1e-4, "{name}: {e_vel:e} m/s");
        if s.mission.motors_on() {
            assert!(max_acc > 0.01, "{name}: it moves ({max_acc} m/s²)");
        }
    }
}

/// In flight roll and pitch are the tilt that points the thrust along the
/// needed force: the specific force in the body frame is (nearly) along
/// body z, the small-angle residual being ~a³/(3g²).
#[test]
fn flights_tilt_into_their_acceleration() {
    for (name, _) in scenario::builtin() {
        let s = builtin(name);
        if !s.mission.motors_on() {
            continue;
        }
        let tr = Trajectory::for_mission(&s.mission);
        let (mut worst, mut max_tilt) = (0.0f64, 0.0f64);
        for t in test_times(&tr) {
            let x: State = tr.state(t);
            let f = rotate_t(&rotation_matrix(x.att), [x.acc[0], x.acc[1], x.acc[2] + G]);
            let a = max_abs([x.acc[0], x.acc[1], 0.0]);
            worst = worst.max(f[0].abs().max(f[1].abs()) - a * a * a / (G * G));
            max_tilt = max_tilt.max(x.att[0].abs().max(x.att[1].abs()));
        }
        assert!(worst < 1e-3, "{name}: horizontal specific force {worst} m/s² in the body frame");
        assert!(max_tilt < 0.35, "{name}: tilt up to {max_tilt} rad: near hover");
    }
}

/// The gyro integrates to the six-position rotations: the first turn is a
/// roll of 180° about body x, so ∫p dt = π (trapezoid over the gyro track,
/// less the configured bias; 1 %).
#[test]
fn gyro_integrates_to_the_six_position_rotations() {
    let s = builtin("six-position");
    let g = generate(&s, 1).expect("generates");
    let holds = Trajectory::for_mission(&g.scenario.mission).holds();
    let (t0, t1) = (holds[0].t1_s, holds[1].t0_s);
    let bias = g.scenario.sensors.gyro.bias_dps;
    let samples: Vec<(f64, [f64; 3])> = g
        .tracks
        .gyro
        .samples()
        .iter()
        .map(|(t, s)| (*t as f64 * 1e-9, [0, 1, 2].map(|i| f64::from(s.rate[i]) / GYRO_COUNTS_PER_DPS - bias[i])))
        .filter(|(t, _)| *t >= t0 - 1e-9 && *t <= t1 + 1e-9)
        .collect();
    let mut angle = [0.0; 3];
    for w in samples.windows(2) {
        for (i, a) in angle.iter_mut().enumerate() {
            *a += 0.5 * (w[0].1[i] + w[1].1[i]) * (w[1].0 - w[0].0);
        }
    }
    assert!((angle[0] - 180.0).abs() < 1.8, "roll {angle:?} deg");
    assert!(angle[1].abs() < 1.8 && angle[2].abs() < 1.8, "{angle:?}");
}

/// The LIDAR's truth range: the height over the floor, the height over the
/// plate's top when above it; the GVI flights see both.
#[test]
fn lidar_sees_the_floor_and_the_plate() {
    for (name, over_floor, over_plate) in [("gvi-1", 1.0, 0.6), ("gvi-2", 0.7, 0.3), ("gvi-3", 1.5, 1.1)] {
        let s = builtin(name);
        let g = generate(&s, 1).expect("generates");
        let Mission::Gvi(m) = &g.scenario.mission else { panic!("gvi") };
        let plate = m.plate.to_box();
        let (mut floor_hits, mut plate_hits) = (0, 0);
        for t in &g.truth {
            let r = t.range_m.expect("the floor is always below");
            let level = t.att[0].abs() < 1e-9 && t.att[1].abs() < 1e-9;
            let above_plate = (0..2).all(|i| t.pos[i] > plate.min_m[i] && t.pos[i] < plate.max_m[i]);
            // Well inside the plate's outline, a tilted ray still hits it.
            let well_above_plate = (0..2).all(|i| t.pos[i] > plate.min_m[i] + 0.1 && t.pos[i] < plate.max_m[i] - 0.1);
            if level && (t.pos[2] - m.altitude_m).abs() < 1e-9 {
                let want = if above_plate { over_plate } else { over_floor };
                assert!((r - want).abs() < 1e-9, "{name} at {:?}: range {r}, want {want}", t.pos);
            }
            if (t.pos[2] - m.altitude_m).abs() < 1e-6 {
                if well_above_plate {
                    plate_hits += 1;
                    assert!(r < over_plate + 0.05, "{name}: {r} over the plate");
                } else if (0..2).any(|i| t.pos[i] < plate.min_m[i] - 0.3 || t.pos[i] > plate.max_m[i] + 0.3) {
                    floor_hits += 1;
                    assert!(r >= t.pos[2] - 1e-12 && r < over_floor + 0.05, "{name}: {r} over the floor");
                }
            }
        }
        assert!(
            plate_hits > 20 && floor_hits > 20,
            "{name}: {plate_hits} samples over the plate, {floor_hits} over the floor"
        );
        // The readings follow: some within a few cm of the plate distance.
        let near_plate = g
            .tracks
            .lidar
            .samples()
            .iter()
            .filter(|(_, r)| (f64::from(r.distance_cm) - over_plate * 100.0).abs() < 12.0)
            .count();
        assert!(near_plate > 20, "{name}: {near_plate} readings near {over_plate} m");
    }
    // The landing ends on the floor: the range is the sensor's height, 0.
    let g = generate(&builtin("landing-2min"), 1).expect("generates");
    let last = g.truth.last().expect("samples");
    assert_eq!(last.pos, [1.0, 0.5, 0.0]);
    assert_eq!(last.range_m, Some(0.0));
}

/// The hovering stations of the 2-min landing are where the paper puts
/// them, 20 s each, and the path ends at the landing point.
#[test]
fn landing_stations_are_the_papers() {
    let s = builtin("landing-2min");
    let tr = Trajectory::for_mission(&s.mission);
    let holds = tr.holds();
    let heights: Vec<f64> = holds.iter().map(|h| h.pose.pos[2]).collect();
    assert_eq!(heights, vec![1.5, 1.2, 0.9, 0.6, 0.3, 0.0]);
    for h in &holds[..5] {
        assert!((h.t1_s - h.t0_s - 20.0).abs() < 1e-9);
    }
    for w in holds.windows(2) {
        assert!((w[1].t0_s - w[0].t1_s - 2.0).abs() < 1e-9, "2 s descents");
    }
    assert_eq!(holds[5].pose.pos, [1.0, 0.5, 0.0]);
    assert!((tr.end_s() - 120.0).abs() < 1e-9);
}
