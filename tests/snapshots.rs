//! Snapshot tests (insta) of whole runs from the generator (the committed
//! vectors' are in tests/committed_vectors.rs): for each, a digest a
//! reviewer can read (summary figures, the hash of the whole frame stream,
//! a decimated trace of the estimates). Any change to the firmware, the
//! devices or the sources that changes a single byte of telemetry shows up
//! here as a diff. Regenerate with `INSTA_UPDATE=always cargo test --test snapshots`
//! and review the diff.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_devices::Fault;
use poda_hil::{digest, run_hover};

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
