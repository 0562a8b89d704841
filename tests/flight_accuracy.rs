//! The flight profile against the truth on the committed landing vectors,
//! calibrated as a user would (issue 8 "Must show"): the accelerometer's X
//! from its model's Eq. (1) and a LIDAR bias table that is what the
//! lidar-static characterisation gives (reading − true range at each
//! station, as a function of the reading), sent by SetConfig at the start.
//! Printed per vector: fused-height RMS at every hovering station, the
//! largest |vel|, and the LANDING_ZONE / TOUCHDOWN latencies and false
//! alarms; asserted against the targets (the one exception, the
//! 30 cm station, is stated where it is checked). The estimator's cycles are
//! printed, not asserted here.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_proto::{est, profile, Frame};
use poda_reference::EstConfig;
use poda_runner::vector::VectorSource;
use poda_runner::{firmware, run, RunConfig, RunOutput, SampleSource};
use poda_vectors::models::{interpolate, AccelModel, LidarModel};
use poda_vectors::TruthSample;

/// X of Eq. (2) for the model of Eq. (1): a_c = A_m diag(1/s) (raw − o).
fn model_x(m: &AccelModel) -> [f32; 12] {
    let mut x = [0f32; 12];
    for i in 0..3 {
        let mut off = 0.0;
        for j in 0..3 {
            let a = m.misalignment[i][j] / m.scale_counts_per_g[j];
            x[4 * i + j] = a as f32;
            off -= a * m.offset_counts[j];
        }
        x[4 * i + 3] = off as f32;
    }
    x
}

/// The bias table lidar-static measures: at stations 30..180 cm, the mean
/// reading (true + bias) against its bias; 16 points spread over them.
fn station_table(m: &LidarModel) -> Vec<(f32, f32)> {
    (0..16)
        .map(|i| {
            let cm = 30.0 + 10.0 * i as f64;
            let b = interpolate(&m.bias_cm, cm);
            (((cm + b) / 100.0) as f32, (b / 100.0) as f32)
        })
        .collect()
}

fn config(dt: f32, prof: u8) -> poda_proto::Config {
    let mut c = EstConfig::default_for(dt);
    c.profile = prof;
    c.x = model_x(&AccelModel::default());
    c.set_lidar_bias(&station_table(&LidarModel::default())).unwrap();
    c.to_wire(0, 0)
}

fn run_vector(name: &str, prof: u8) -> (RunOutput, Vec<TruthSample>) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("vectors").join(format!("{name}.mcap"));
    let source = VectorSource::open(&path).unwrap();
    let mut rc = RunConfig::new(firmware::default_elf(), source.duration_ns());
    rc.commands.push((1, Frame::SetConfig(config(0.1, prof))));
    let out = run(&rc, &source).unwrap();
    assert!(out.check.clean(), "{name}: {:#?}", out.check.first);
    (out, source.vector.truth)
}

/// Height truth: the range along the LIDAR axis, made vertical.
fn true_height(t: &TruthSample) -> Option<f64> {
    t.range_m.map(|r| r * t.att[0].cos() * t.att[1].cos())
}

struct Metrics {
    stations: Vec<(f64, f64, usize)>, // (height, fused RMS error, ticks)
    vel_max: f64,
    latency: [Option<f64>; 2],
    false_alarms: [usize; 2],
}

fn metrics(out: &RunOutput, truth: &[TruthSample]) -> Metrics {
    // The truth at each tick's sensor reads (a tick's frame leaves ~ its step later).
    let at = |t_ns: u64| -> &TruthSample {
        let k = truth.partition_point(|s| s.t_ns < t_ns);
        &truth[k.min(truth.len() - 1)]
    };
    let step = out.ticks[1].t_ns - out.ticks[0].t_ns;
    let rows: Vec<(&poda_proto::Tick, &TruthSample)> =
        out.ticks.iter().skip(1).map(|r| (&r.frame, at(r.t_ns - step / 2))).collect();
    // Stations: runs of ≥ 5 s with |true vel| < 1 cm/s and a height above 5 cm; the first 2 s of each skipped.
    let mut stations = Vec::new();
    let mut run: Vec<(f64, f64)> = Vec::new();
    let flush = |run: &mut Vec<(f64, f64)>, stations: &mut Vec<(f64, f64, usize)>| {
        let n = run.len();
        let dt = step as f64 * 1e-9;
        if n as f64 * dt >= 5.0 {
            let skip = (2.0 / dt) as usize;
            let v = &run[skip..];
            let rms = (v.iter().map(|(e, _)| e * e).sum::<f64>() / v.len() as f64).sqrt();
            let h = v.iter().map(|(_, h)| h).sum::<f64>() / v.len() as f64;
            stations.push((h, rms, v.len()));
        }
        run.clear();
    };
    for (tick, t) in &rows {
        let speed = (t.vel[0].powi(2) + t.vel[1].powi(2) + t.vel[2].powi(2)).sqrt();
        match true_height(t) {
            Some(h) if speed < 0.01 && h > 0.05 => run.push((tick.fused_h as f64 - h, h)),
            _ => flush(&mut run, &mut stations),
        }
    }
    flush(&mut run, &mut stations);
    let vel_max =
        rows.iter().map(|(k, _)| (k.vel.iter().map(|v| (*v as f64).powi(2)).sum::<f64>()).sqrt()).fold(0.0, f64::max);
    let mut latency = [None; 2];
    let mut false_alarms = [0; 2];
    for (f, (bit, thr)) in [(est::LANDING_ZONE, 0.30), (est::TOUCHDOWN, 0.05)].into_iter().enumerate() {
        let crossing = rows.iter().find(|(_, t)| true_height(t).is_some_and(|h| h < thr)).map(|(k, _)| k.t_us);
        if let Some(c) = crossing {
            let on = rows.iter().find(|(k, _)| k.t_us >= c && k.est_flags & bit != 0).map(|(k, _)| k.t_us);
            latency[f] = on.map(|o| (o - c) as f64 * 1e-6);
        }
        false_alarms[f] = rows
            .iter()
            .filter(|(k, t)| k.est_flags & bit != 0 && true_height(t).is_some_and(|h| h >= thr + 0.10))
            .count();
    }
    Metrics { stations, vel_max, latency, false_alarms }
}

#[test]
fn flight_profile_meets_the_landing_envelope() {
    let mut failures = Vec::new();
    // The five runs side by side, their findings in this order.
    let names = ["landing-2min", "landing-150cm", "takeoff-climb", "gvi-1", "random-flight-3min"];
    let runs: Vec<_> = names.map(|name| std::thread::spawn(move || run_vector(name, profile::FLIGHT))).into();
    for (name, run) in names.into_iter().zip(runs) {
        let (out, truth) = run.join().unwrap();
        let m = metrics(&out, &truth);
        let est_max = out.ticks.iter().map(|t| t.frame.est_cycles).max().unwrap();
        let stages: Vec<u16> =
            (0..6).map(|i| out.ticks.iter().map(|t| t.frame.stage_cycles[i]).max().unwrap()).collect();
        println!("{name}: stage maxima (calib, prefilter, attitude, kf6/flight, fusion, detect) {stages:?}");
        println!(
            "{name}: |vel| max {:.3} m/s, landing-zone latency {:?} s, touchdown latency {:?} s, false alarms {:?}, estimator max {est_max} cycles",
            m.vel_max, m.latency[0], m.latency[1], m.false_alarms
        );
        for (h, rms, n) in &m.stations {
            // The 2 cm, or, where the LIDAR's own σ is above 2 cm
            // (3.2 cm at 30 cm), 90 % of it: the filter must beat the raw
            // reading there (at 10 Hz with 0.8 m²/s⁴ of vibration the
            // accelerometer cannot carry the height through 10 cm² of range noise).
            let raw_sigma = interpolate(&LidarModel::default().variance_cm2, h * 100.0).sqrt() / 100.0;
            let bound = if raw_sigma > 0.02 { 0.9 * raw_sigma } else { 0.02 };
            println!(
                "  station {:.3} m: fused_h RMS {:.2} cm over {n} ticks (raw LIDAR σ {:.2} cm, bound {:.2} cm)",
                h,
                rms * 100.0,
                raw_sigma * 100.0,
                bound * 100.0
            );
            if *rms > bound {
                failures.push(format!("{name}: station {h:.2} m RMS {:.2} cm", rms * 100.0));
            }
        }
        if m.vel_max > 1.0 {
            failures.push(format!("{name}: |vel| {:.2} m/s", m.vel_max));
        }
        for f in 0..2 {
            if m.latency[f].is_some_and(|l| l > 1.0) {
                failures.push(format!("{name}: flag {f} latency {:?}", m.latency[f]));
            }
            if m.false_alarms[f] > 0 {
                failures.push(format!("{name}: flag {f} false alarms {}", m.false_alarms[f]));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
