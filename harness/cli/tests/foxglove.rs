//! Foxglove-native data (docs/foxglove.md), read as a Foxglove user's tools
//! read it: the official Python `mcap` reader with `mcap-protobuf-support`
//! decodes every `foxglove.*` channel of every committed vector and of a run
//! recording with the schemas the files carry
//! (`tests/support/foxglove_read.py`); the figures decoded are checked
//! against the truth our own reader gives.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::python_read;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p)
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

const FOXGLOVE: [(&str, &str); 4] = [
    ("/foxglove/tf", "foxglove.FrameTransform"),
    ("/foxglove/truth/pose", "foxglove.PoseInFrame"),
    ("/foxglove/lidar", "foxglove.LaserScan"),
    ("/foxglove/scene", "foxglove.SceneUpdate"),
];

/// Checks one vector's (or synthetic recording's) Foxglove channels against
/// its truth and LIDAR track.
fn check_truth_channels(path: &Path, got: &Value) {
    let v = poda_vectors::mcap_format::read_file(path).unwrap_or_else(|e| panic!("{e}"));
    let name = path.display();
    let fx = &got["foxglove"];
    for (topic, schema) in FOXGLOVE {
        assert_eq!(fx[topic]["schema"], schema, "{name} {topic}: {fx}");
        assert_eq!(fx[topic]["count"], fx[topic]["decoded"], "{name} {topic}: every message decodes");
    }
    let n = v.truth.len() as u64;
    assert_eq!(fx["/foxglove/tf"]["count"].as_u64(), Some(n), "{name}: one transform per truth sample");
    assert_eq!(fx["/foxglove/truth/pose"]["count"].as_u64(), Some(n), "{name}");
    assert_eq!(fx["/foxglove/scene"]["count"].as_u64(), Some(1), "{name}");
    let t0 = &v.truth[0];
    let pose = &fx["/foxglove/truth/pose"]["first"];
    assert_eq!(pose["frame_id"], "world", "{name}");
    for i in 0..3 {
        assert!((f(&pose["position"][i]) - t0.pos[i]).abs() < 1e-12, "{name}: pose {pose} vs truth {:?}", t0.pos);
    }
    assert!((f(&pose["t"]) - t0.t_ns as f64 * 1e-9).abs() < 1e-9, "{name}: stamped with the vector's time");
    let tf = &fx["/foxglove/tf"]["first"];
    assert_eq!((tf["parent"].as_str(), tf["child"].as_str()), (Some("world"), Some("base_link")), "{name}");
    assert!((f(&tf["rotation_norm"]) - 1.0).abs() < 1e-12, "{name}: a unit quaternion");
    // the first beam carries the LIDAR's raw reading at the first truth time
    let lidar = v.tracks.lidar.samples();
    let held = lidar.iter().take_while(|s| s.0 <= t0.t_ns).last().expect("a LIDAR sample by the first truth time");
    let scan = &fx["/foxglove/lidar"]["first"];
    assert_eq!(scan["frame_id"], "base_link", "{name}");
    assert!((f(&scan["ranges"][0]) - f64::from(held.1.distance_cm) / 100.0).abs() < 1e-12, "{name}: {scan}");
    // the scene: the floor, and the GVI plate at its height
    let entities = fx["/foxglove/scene"]["first"]["entities"].as_array().expect("entities").clone();
    assert_eq!(entities[0]["id"], "floor", "{name}");
    let gvi = v.meta.name.starts_with("gvi");
    let plate = entities.iter().find(|e| e["id"].as_str().is_some_and(|id| id.contains("plate")));
    assert_eq!(plate.is_some(), gvi, "{name}: the plate is in the scene of a GVI vector only: {entities:?}");
    if let Some(p) = plate {
        assert!((f(&p["top_z"][0]) - 0.4).abs() < 1e-9, "{name}: the plate's top at 400 mm: {p}");
    }
    // our own channels keep their JSON schemas, made from the types
    for (topic, c) in got["json"].as_object().expect("json channels") {
        assert_eq!(c["encoding"], "jsonschema", "{name} {topic}");
        assert!(c["schema"].as_str().unwrap().starts_with("poda."), "{name} {topic}: {c}");
    }
}

#[test]
fn every_committed_vector_opens_in_foxglove_with_the_official_readers() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(repo("vectors"))
        .expect("vectors/")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "{files:?}");
    let got = python_read(&files);
    for p in &files {
        check_truth_channels(p, &got[p.to_str().unwrap()]);
    }
}

/// Every topic the layout file names (3D topics, plot paths, raw messages).
fn layout_topics() -> Vec<String> {
    let text = std::fs::read_to_string(repo("docs/foxglove-layout.json")).expect("docs/foxglove-layout.json");
    let layout: Value = serde_json::from_str(&text).expect("the layout is JSON");
    let mut topics = Vec::new();
    for (id, panel) in layout["configById"].as_object().expect("configById") {
        if let Some(t) = panel["topics"].as_object() {
            topics.extend(t.keys().cloned());
        }
        for p in panel["paths"].as_array().into_iter().flatten() {
            let path = p["value"].as_str().expect("a plot path");
            topics.push(path.split('.').next().unwrap().to_string());
        }
        if let Some(t) = panel["topicPath"].as_str() {
            topics.push(t.to_string());
        }
        assert!(layout["layout"].to_string().contains(id.as_str()), "panel {id} is placed in the layout");
    }
    topics
}

#[test]
fn a_run_recording_carries_the_estimate_and_everything_the_layout_shows() {
    let dir = std::env::temp_dir().join(format!("poda-foxglove-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rec = dir.join("run.mcap");
    let out = Command::new(env!("CARGO_BIN_EXE_hil"))
        .args(["run", repo("vectors/landing-150cm.mcap").to_str().unwrap(), "--record", rec.to_str().unwrap()])
        .output()
        .expect("hil run");
    assert!(out.status.success(), "hil run: {}", String::from_utf8_lossy(&out.stderr));
    let got = python_read(std::slice::from_ref(&rec));
    let r = &got[rec.to_str().unwrap()];
    check_truth_channels(&rec, r);
    let ticks = r["json"]["/telemetry/tick"]["count"].as_u64().expect("ticks recorded");
    assert!(ticks > 100, "{r}");
    for topic in ["/foxglove/estimate/pose", "/foxglove/estimate/tf"] {
        assert_eq!(r["foxglove"][topic]["count"].as_u64(), Some(ticks), "{topic}: one per tick");
        assert_eq!(r["foxglove"][topic]["decoded"].as_u64(), Some(ticks), "{topic}");
    }
    assert_eq!(r["foxglove"]["/foxglove/estimate/tf"]["first"]["child"], "estimate");
    let mut all: Vec<&String> = r["foxglove"].as_object().unwrap().keys().collect();
    all.extend(r["json"].as_object().unwrap().keys());
    for t in layout_topics() {
        assert!(all.contains(&&t), "the layout shows {t}, which the recording lacks ({all:?})");
    }
    for (topic, schema) in [("/check/summary", "poda.CheckReport"), ("/check/accuracy", "poda.AccuracyReport")] {
        assert_eq!(r["json"][topic]["schema"], schema, "{topic}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
