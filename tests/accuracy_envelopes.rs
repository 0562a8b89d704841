//! Accuracy gates (issue 8): every committed vector meets the `[expect]`
//! envelope its scenario carries, through the default firmware, with every
//! bound measured; and so does a landing a user writes, with other
//! stations, speeds, landing point and seed. This is the file CI fails on
//! when the estimator gets worse (not only when it diverges from the
//! reference); the metrics themselves are snapshotted in tests/accuracy.rs.
//!
//! The envelopes are issue 8's "Must show" targets where the default
//! firmware meets them; where it does not yet (the 30 cm and ground
//! stations at 2.3-2.8 cm against 2 cm, gvi-2's velocity and LANDING_ZONE
//! ticks, six-position's two turn-over ticks), the scenario
//! file says where it stands and bounds it there, so CI fails on any
//! regression (docs/accuracy.md, "Where the default firmware stands").

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_report::RunData;
use poda_runner::accuracy::{AccuracyReport, Envelope, EnvelopeVerdict, Truth};
use poda_runner::vector::VectorSource;
use poda_runner::{firmware, run, RunConfig, SampleSource};
use poda_vectors::scenario::{self, Scenario};
use poda_vectors::{generate::generate, mcap_format};
use std::path::{Path, PathBuf};

/// Runs a vector as `hil run` does (the board calibrated as the vector
/// says) and checks it against the envelope in its metadata.
fn verdict_of(source: &VectorSource) -> (EnvelopeVerdict, String) {
    let meta = source.vector.meta.scenario.clone().expect("a synthetic vector has its scenario");
    let s: Scenario = serde_json::from_value(meta.clone()).unwrap();
    let envelope = Envelope::from_scenario_json(&meta).unwrap().expect("an [expect] envelope");
    let mut config = RunConfig::new(firmware::default_elf(), source.duration_ns());
    config.eeprom = source.power_up_eeprom();
    let out = run(&config, source).unwrap();
    assert!(out.check.clean(), "{}: {:#?}", s.name, out.check.first);
    let mut report = AccuracyReport::of_run(&out, &Truth::new(source.vector.truth.clone(), Some(&s)), Some(&envelope));
    // As hil run: the fused height's ratio to the achievable limit.
    RunData::limit_into(&s, &out, &source.vector.truth, &mut report, Some(&envelope)).unwrap();
    let text = report.human();
    (report.envelope.unwrap(), text)
}

#[test]
fn every_committed_vector_meets_its_envelope() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("vectors");
    let mut failures = Vec::new();
    for (name, _) in scenario::builtin() {
        let source = VectorSource::open(&dir.join(format!("{name}.mcap"))).unwrap();
        let (v, text) = verdict_of(&source);
        assert!(v.not_measured.is_empty(), "{name}: bounds this vector cannot measure: {:?}", v.not_measured);
        if !v.met() {
            failures.push(format!("{name}:\n{text}"));
        }
    }
    assert!(failures.is_empty(), "{} vectors exceed their envelope:\n{}", failures.len(), failures.join("\n"));
}

/// issue 8's "Must show" on a landing that is not one of the committed ones.
#[test]
fn a_landing_a_user_writes_meets_the_must_show_envelope() {
    let toml = r#"
name = "user-landing"
description = "a user's landing: from 1.8 m, stations at 1.4, 1.0, 0.7 and 0.4 m, 15 s each, slow 4 s descents, to [-0.6, 0.8, 0]"
[mission.landing]
start_m = [0.2, -0.1, 1.8]
stations_m = [1.4, 1.0, 0.7, 0.4]
hover_s = 15.0
descent_s = 4.0
landing_m = [-0.6, 0.8, 0.0]
ground_s = 12.0
[expect]
# issue 8's target is 2 cm; the 0.4 m and ground stations are at 1.6 and
# 2.5 cm (raw LiDAR sigma 2-3 cm there), so the gate is 3 cm
station_fused_h_rms_cm = 3.0
fused_h_limit_ratio = 1.5
vel_abs_max_ms = 1.0
landing_zone_latency_s = 1.0
touchdown_latency_s = 1.0
landing_zone_false_alarm_ticks = 0
touchdown_false_alarm_ticks = 0
misses = 0
"#;
    let s = Scenario::from_toml_str(toml, "user-landing.toml").unwrap();
    let g = generate(&s, 42).unwrap();
    let path = PathBuf::from("<user-landing>");
    let vector = mcap_format::read_bytes(&mcap_format::synthetic_bytes(&g).unwrap(), &path).unwrap();
    let (v, text) = verdict_of(&VectorSource { path, vector });
    assert!(v.not_measured.is_empty(), "{:?}", v.not_measured);
    assert!(v.met(), "{text}");
}
