//! Every committed vector through the default firmware, once, and
//! everything that run must show (a test per vector, so they run side by
//! side and a failure names its vector):
//! - bit-exact against the reference, every served sample the firmware's,
//!   no corrupt frame;
//! - the telemetry stream, digested and snapshotted (insta): any change to
//!   the firmware, the devices or the sources that changes one byte of it
//!   shows up as a diff;
//! - its accuracy against the vector's truth, snapshotted at a stable
//!   precision, so a change to the estimator shows up as a diff in what it
//!   gets right;
//! - the `[expect]` envelope its scenario carries, every bound measured
//!   (issue 8's accuracy gates: CI fails here when the estimator gets
//!   worse, not only when it diverges from the reference).
//!
//! The envelopes are issue 8's "Must show" targets where the default
//! firmware meets them; where it does not yet, the scenario file says where
//! it stands and bounds it there (docs/accuracy.md, "Where the default
//! firmware stands"). Regenerate the snapshots with
//! `INSTA_UPDATE=always cargo test --test committed_vectors` and review the diff.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_hil::{digest, run_against_envelope};
use poda_runner::accuracy::{self, AccuracyReport};
use poda_runner::vector::VectorSource;
use poda_vectors::scenario;
use std::fmt::Write;
use std::path::Path;

fn vectors_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("vectors")
}

/// Runs `vectors/<name>.mcap` as `hil run` does (the board calibrated as
/// the vector says) and checks all of the above.
fn check(name: &str) {
    let source = VectorSource::open(&vectors_dir().join(format!("{name}.mcap"))).unwrap();
    let (s, out, report) = run_against_envelope(&source);
    assert_eq!(s.name, name);
    assert_eq!(out.served_mismatches(), Vec::<String>::new(), "{name}");
    assert_eq!(out.decoder.corrupt_frames, 0, "{name}");

    let every = (out.ticks.len() / 24).max(1);
    insta::assert_snapshot!(format!("vector__{name}"), digest(&format!("vectors/{name}.mcap"), &out, every));

    insta::assert_snapshot!(format!("accuracy__{name}"), metrics(name, &report));

    let verdict = report.envelope.as_ref().unwrap();
    assert!(verdict.not_measured.is_empty(), "{name}: bounds this vector cannot measure: {:?}", verdict.not_measured);
    assert!(verdict.met(), "{name} exceeds its envelope:\n{}", report.human());
}

macro_rules! committed_vectors {
    ($($test:ident => $name:literal),* $(,)?) => {
        $(
            #[test]
            fn $test() {
                check($name);
            }
        )*

        /// The tests above are every committed vector: each scenario
        /// `hil gen` knows, and each file in vectors/.
        #[test]
        fn the_tests_cover_every_committed_vector() {
            let mut tested = vec![$($name),*];
            tested.sort_unstable();
            let mut builtin: Vec<&str> = scenario::builtin().iter().map(|(n, _)| *n).collect();
            builtin.sort_unstable();
            assert_eq!(tested, builtin, "a test per built-in scenario");
            let mut files: Vec<String> = std::fs::read_dir(vectors_dir())
                .unwrap()
                .map(|e| e.unwrap().path())
                .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
                .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
                .collect();
            files.sort_unstable();
            assert_eq!(tested, files, "a test per file in vectors/");
        }
    };
}

committed_vectors! {
    gvi_1 => "gvi-1",
    gvi_2 => "gvi-2",
    gvi_3 => "gvi-3",
    landing_150cm => "landing-150cm",
    landing_2min => "landing-2min",
    lidar_static => "lidar-static",
    random_flight_3min => "random-flight-3min",
    six_position => "six-position",
    static_imu => "static-imu",
    takeoff_climb => "takeoff-climb",
}

fn f(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{:.digits$}", x * scale))
}

/// The metrics at a stable precision (0.01 cm, 1 mm, 1 mm/s, 0.01°).
fn metrics(name: &str, r: &AccuracyReport) -> String {
    let a = &r.accuracy;
    let mut s = String::new();
    let _ = writeln!(s, "vector: {name}\nticks compared {} of {}", a.ticks_compared, a.ticks_total);
    let mut row = |label: &str, e: Option<accuracy::ErrorStats>, scale: f64, digits: usize| {
        let _ = match e {
            Some(e) => writeln!(
                s,
                "{label:<8} rms {} bias {} max {}",
                f(Some(e.rms), scale, digits),
                f(Some(e.bias), scale, digits),
                f(Some(e.max_abs), scale, digits)
            ),
            None => writeln!(s, "{label:<8} -"),
        };
    };
    row("fused_h", a.fused_h, 100.0, 2);
    row("range_f", a.range_f, 100.0, 2);
    row("pos.x", a.pos.x, 1.0, 3);
    row("pos.y", a.pos.y, 1.0, 3);
    row("pos.z", a.pos.z, 1.0, 3);
    row("vel.x", a.vel.x, 1.0, 3);
    row("vel.y", a.vel.y, 1.0, 3);
    row("vel.z", a.vel.z, 1.0, 3);
    let deg = 180.0 / std::f64::consts::PI;
    row("roll", a.att.roll, deg, 2);
    row("pitch", a.att.pitch, deg, 2);
    row("yaw", a.att.yaw, deg, 2);
    let _ = writeln!(s, "|vel| max {:.3} m/s, horizontal error max {:.3} m", a.vel_abs_max_ms, a.pos_xy_abs_max_m);
    if let Some(r) = a.fused_h_limit_ratio {
        let _ = writeln!(s, "fused_h / limit filter RMS {r:.2}");
    }
    let _ = writeln!(s, "stations: h_m, L_raw, L_f, fused (cm2), a_raw x/y, a_f x/y (m2/s4), h rms/bias (cm)");
    for st in &a.stations {
        let _ = writeln!(
            s,
            "  {:>6.1}-{:<6.1} {} {} {} {} {}/{} {}/{} {}/{}",
            st.from_s,
            st.to_s,
            f(st.height_m, 1.0, 3),
            f(st.lidar_raw_var_cm2, 1.0, 2),
            f(st.range_f_var_cm2, 1.0, 2),
            f(st.fused_h_var_cm2, 1.0, 2),
            f(st.acc_raw_var_ms4[0], 1.0, 3),
            f(st.acc_raw_var_ms4[1], 1.0, 3),
            f(st.acc_f_var_ms4[0], 1.0, 3),
            f(st.acc_f_var_ms4[1], 1.0, 3),
            f(st.fused_h_rms_cm, 1.0, 2),
            f(st.fused_h_bias_cm, 1.0, 2),
        );
    }
    for fl in &a.flags {
        let _ = writeln!(
            s,
            "{}: crossings {} latency max {} missed {} false alarms {} on {}",
            fl.flag,
            fl.crossings,
            f(fl.latency_max_s, 1.0, 2),
            fl.misses,
            fl.false_alarm_ticks,
            fl.on_ticks
        );
    }
    if let Some(v) = &r.envelope {
        let _ = writeln!(s, "envelope: {} bounds, {} exceeded", v.bounds.bounds().len(), v.exceeded.len());
        for e in &v.exceeded {
            let _ = writeln!(s, "  {}", e.metric);
        }
    }
    s
}
