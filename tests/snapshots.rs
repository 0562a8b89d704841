//! Snapshot tests (insta) of whole runs: for each scenario, a digest a
//! reviewer can read (summary figures, the hash of the whole frame stream,
//! a decimated trace of the estimates). Any change to the firmware, the
//! devices or the sources that changes a single byte of telemetry shows up
//! here as a diff. Regenerate with `INSTA_UPDATE=always cargo test --test snapshots`
//! and review the diff.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_devices::Fault;
use poda_hil::{digest, run_hover};
use poda_runner::vector::VectorSource;
use poda_runner::{firmware, run, RunConfig, SampleSource};

/// Every vector in vectors/ through the firmware and the checker.
#[test]
fn every_vector() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("vectors");
    let mut paths: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    paths.sort();
    assert!(paths.len() >= 10);
    for path in paths {
        let source = VectorSource::open(&path).unwrap();
        // As `hil run` does: the board calibrated as the vector says.
        let mut config = RunConfig::new(firmware::default_elf(), source.duration_ns());
        config.eeprom = source.power_up_eeprom();
        let out = run(&config, &source).unwrap();
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        assert!(out.check.clean(), "{name}: {:#?}", out.check.first);
        assert_eq!(out.served_mismatches(), Vec::<String>::new(), "{name}");
        assert_eq!(out.decoder.corrupt_frames, 0, "{name}");
        let every = (out.ticks.len() / 24).max(1);
        insta::assert_snapshot!(format!("vector__{name}"), digest(&format!("vectors/{name}.mcap"), &out, every));
    }
}

#[test]
fn hover_10hz() {
    let out = run_hover(10, 30.0, &[]);
    assert!(out.check.clean());
    insta::assert_snapshot!(digest("hover at 1.2 m, 10 Hz, 30 s, seed 1", &out, 25));
}

#[test]
fn hover_100hz() {
    let out = run_hover(100, 5.0, &[]);
    assert!(out.check.clean());
    insta::assert_snapshot!(digest("hover at 1.2 m, 100 Hz, 5 s, seed 1", &out, 40));
}

#[test]
fn hover_lidar_silent_after_5s() {
    let out = run_hover(10, 10.0, &[("lidar_lite_v3", Fault::SilentFrom(5_000_000_000))]);
    assert!(out.check.clean());
    insta::assert_snapshot!(digest("hover at 1.2 m, 10 Hz, 10 s, LIDAR silent from 5 s", &out, 10));
}
