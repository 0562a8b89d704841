//! Vectors through the simulated firmware: a vector file runs like the
//! built-in source it was written from, and a run recorded with
//! `record_run` is itself a vector that replays the run byte for byte.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_runner::synthetic::Hover;
use poda_runner::vector::{record_run, VectorSource};
use poda_runner::{firmware, run, RunConfig, SampleSource};
use poda_vectors::mcap_format::{self, Kind, VectorMeta, VectorWriter};
use std::collections::BTreeMap;
use std::path::Path;

#[test]
fn a_vector_file_runs_like_its_source_and_a_recording_replays_it_exactly() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let hover = Hover { duration_s: 5.0, ..Hover::default() };
    let tracks = hover.tracks().unwrap();
    let path = dir.join("hover.mcap");
    let mut w = VectorWriter::new(std::fs::File::create(&path).unwrap(), &path).unwrap();
    w.write_meta(&VectorMeta {
        format_version: mcap_format::FORMAT_VERSION.into(),
        kind: Kind::Synthetic,
        name: "hover".into(),
        scenario: None,
        seed: Some(1),
        generator: poda_vectors::GENERATOR_VERSION.into(),
        extra: BTreeMap::new(),
    })
    .unwrap();
    w.write_tracks(&tracks).unwrap();
    w.finish().unwrap();

    let config = RunConfig::new(firmware::default_elf(), 5_000_000_000);
    let direct = run(&config, &hover).unwrap();
    let source = VectorSource::open(&path).unwrap();
    let from_file = run(&config, &source).unwrap();
    assert_eq!(direct.uart, from_file.uart, "same tracks, same telemetry");
    assert!(from_file.check.clean());

    let rec = dir.join("hover-run.mcap");
    record_run(&rec, "hover", &tracks, &[], &from_file, None).unwrap();
    let recorded = VectorSource::open(&rec).unwrap();
    assert_eq!(recorded.vector.meta.kind, Kind::Recorded);
    assert_eq!(recorded.vector.other_channels["/telemetry/tick"], from_file.ticks.len() as u64);
    assert_eq!(recorded.vector.other_channels["/check/summary"], 1);
    let replay = run(&config, &recorded).unwrap();
    assert_eq!(replay.uart, from_file.uart, "the recording replays the run byte for byte");
}

#[test]
fn compare_replay_flags_a_single_changed_estimate_and_missing_ticks() {
    let config = RunConfig::new(firmware::default_elf(), 3_000_000_000);
    let out = run(&config, &Hover { duration_s: 3.0, ..Hover::default() }).unwrap();
    let mut recorded: Vec<_> = out.ticks.iter().map(|t| t.frame).collect();
    assert_eq!(poda_runner::vector::compare_replay(&recorded, &out.ticks).mismatch_count, 0);
    recorded[7].vel[1] = f32::from_bits(recorded[7].vel[1].to_bits() ^ 1);
    let r = poda_runner::vector::compare_replay(&recorded, &out.ticks);
    assert_eq!(r.mismatch_count, 1);
    assert!(r.mismatches[0].starts_with("tick 7") && r.mismatches[0].contains("vel[1]"), "{:?}", r.mismatches);
    let r = poda_runner::vector::compare_replay(&recorded, &out.ticks[..10]);
    assert_eq!(r.missing as usize, recorded.len() - 10);
}
