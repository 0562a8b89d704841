//! `hil report` at the process boundary: on committed vectors and on a run
//! recording, every figure is written (PNG and SVG that parse), and the
//! Markdown tables carry the accuracy metrics of the same runs.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

fn hil(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hil")).args(args).output().expect("run hil")
}

fn vector(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../vectors").join(name).display().to_string()
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("poda-report-test-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The number a table cell shows for a metric (the report's precision).
fn shown(v: &serde_json::Value) -> Option<f64> {
    v.as_f64().map(|x| format!("{x:.3}").parse().unwrap())
}

fn cells(line: &str) -> Vec<String> {
    line.trim().trim_matches('|').split('|').map(|c| c.trim().to_string()).collect()
}

#[test]
fn report_on_vectors_and_a_recording_writes_every_figure_and_the_runs_metrics() {
    let dir = temp_dir("full");
    // A run recording (hil run --record) is read as it is.
    let rec = dir.join("takeoff-run.mcap");
    let out = hil(&["run", &vector("takeoff-climb.mcap"), "--record", rec.to_str().unwrap(), "--json"]);
    assert!(rec.exists(), "{}", String::from_utf8_lossy(&out.stderr));
    let report_dir = dir.join("report");
    let out = hil(&[
        "report",
        &vector("landing-2min.mcap"),
        &vector("gvi-1.mcap"),
        rec.to_str().unwrap(),
        "-o",
        report_dir.to_str().unwrap(),
        "--json",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    // Progress on stderr: each input and each figure.
    assert!(stderr.contains("[1/3] landing-2min: running the firmware"), "{stderr}");
    assert!(stderr.contains("[3/3] takeoff-run: reading the recorded run"), "{stderr}");
    assert!(stderr.contains("figure 1/"), "{stderr}");
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let runs = json["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 3);

    // Every figure of the paper the runs call for, as PNG and SVG that parse.
    let stems: Vec<String> = runs
        .iter()
        .flat_map(|r| r["figures"].as_array().unwrap().iter().map(|s| s.as_str().unwrap().to_string()))
        .collect();
    for want in [
        "fig10a-landing-2min",
        "fig10b-landing-2min",
        "fig11a-landing-2min",
        "fig11b-landing-2min",
        "fig12-landing-2min",
        "height-landing-2min",
        "map-gvi-1",
        "fig13-takeoff-run",
    ] {
        assert!(stems.iter().any(|s| s == want), "{want} missing from {stems:?}");
    }
    check_figure_files(&report_dir, &stems);
    let md = check_documents(&report_dir, &stems);

    check_table1_and_limit_rows(&md, &runs[0]);
    // The limit: the smoother (offline) is no worse than the causal filter,
    // and both are far below the raw LiDAR's error on these runs.
    for r in runs {
        let l = &r["limit"];
        let (f, s) = (l["limit_filter_rms_m"].as_f64().unwrap(), l["limit_smoother_rms_m"].as_f64().unwrap());
        assert!(s <= f && f < 0.06, "{}: filter {f} smoother {s}", r["run"]);
    }
    // The GVI map from an external position: the plate's height within
    // 1 cm and the edges it crossed within 5 cm of the world file.
    let ext = runs[1]["maps"].as_array().unwrap().iter().find(|m| m["source"] == "external").unwrap();
    assert!(ext["plate_height_error_m"].as_f64().unwrap().abs() < 0.01, "{ext}");
    let found: Vec<&serde_json::Value> =
        ext["edges"].as_array().unwrap().iter().filter(|e| !e["error_m"].is_null()).collect();
    assert!(found.len() >= 2, "{ext}");
    assert!(found.iter().all(|e| e["error_m"].as_f64().unwrap().abs() < 0.05), "{ext}");
    check_foxglove_map(&runs[1], ext["plate_height_true_m"].as_f64().unwrap());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The GVI maps as a Foxglove file, read with the official Python `mcap`
/// reader: a `foxglove.Grid` per position source over the scene, the
/// external map's floor cells at 0 and its plate cells at the plate's height.
fn check_foxglove_map(gvi: &serde_json::Value, plate_m: f64) {
    let path = PathBuf::from(gvi["map_mcap"].as_str().expect("the GVI run's map_mcap"));
    let got = common::python_read(std::slice::from_ref(&path));
    let fx = &got[path.to_str().unwrap()]["foxglove"];
    assert_eq!(fx["/foxglove/scene"]["schema"], "foxglove.SceneUpdate", "{fx}");
    for topic in ["/foxglove/map/external", "/foxglove/map/on_board"] {
        assert_eq!(fx[topic]["schema"], "foxglove.Grid", "{topic}: {fx}");
        assert_eq!(fx[topic]["decoded"], 1, "{topic}");
    }
    let g = &fx["/foxglove/map/external"]["first"];
    assert_eq!(g["frame_id"], "world");
    assert_eq!(g["cell_size"], serde_json::json!([0.05, 0.05]));
    let filled = g["cells_filled"].as_u64().unwrap();
    assert!(filled > 50 && filled < g["columns"].as_u64().unwrap() * g["rows"].as_u64().unwrap(), "{g}");
    let (q10, q90) = (g["elevation_q10"].as_f64().unwrap(), g["elevation_q90"].as_f64().unwrap());
    assert!(q10.abs() < 0.02, "floor cells at 0: {g}");
    assert!((q90 - plate_m).abs() < 0.02, "plate cells at {plate_m} m: {g}");
}

/// Each figure as PNG (its size in the IHDR) and SVG (an svg root, labels).
fn check_figure_files(report_dir: &Path, stems: &[String]) {
    for stem in stems {
        let png = std::fs::read(report_dir.join(format!("{stem}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png");
        // IHDR: the image's size.
        assert_eq!(&png[12..16], b"IHDR", "{stem}.png");
        let w = u32::from_be_bytes(png[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(png[20..24].try_into().unwrap());
        assert!(w >= 500 && h >= 300, "{stem}.png is {w}x{h}");
        let svg = std::fs::read_to_string(report_dir.join(format!("{stem}.svg"))).unwrap();
        let root = svg.trim_start().trim_start_matches(|c| c != '<');
        assert!(
            root.starts_with("<svg") || root.starts_with("<?xml"),
            "{stem}.svg root: {}",
            &root[..40.min(root.len())]
        );
        assert!(svg.contains("<svg") && svg.trim_end().ends_with("</svg>"), "{stem}.svg");
        assert!(svg.matches("<text").count() >= 5, "{stem}.svg has no labels");
    }
}

/// report.md shows every figure; report.html holds them inline and loads
/// nothing. Returns report.md.
fn check_documents(report_dir: &Path, stems: &[String]) -> String {
    let md = std::fs::read_to_string(report_dir.join("report.md")).unwrap();
    let html = std::fs::read_to_string(report_dir.join("report.html")).unwrap();
    for stem in stems {
        assert!(md.contains(&format!("({stem}.png)")), "report.md does not show {stem}");
    }
    // Self-contained: every figure inline, nothing fetched.
    assert_eq!(html.matches("<figure><svg").count(), stems.len());
    assert!(!html.contains("src=\"http") && !html.contains("<script"), "report.html loads something");
    md
}

/// Table 1's rows and the limit table's firmware RMS of landing-2min (the
/// report's run `landing`) are its accuracy metrics.
fn check_table1_and_limit_rows(md: &str, landing: &serde_json::Value) {
    // Table 1's numbers are the accuracy metrics of the same runs: those of
    // `hil run --json` when it has them, and in any case the ones the
    // report printed in its own --json (the same poda_runner::accuracy).
    let run_json: serde_json::Value =
        serde_json::from_slice(&hil(&["run", &vector("landing-2min.mcap"), "--json"]).stdout).unwrap();
    let mut sources = vec![landing["accuracy"].clone()];
    if run_json.get("accuracy").is_some() {
        sources.push(run_json["accuracy"].clone());
    }
    let rows: Vec<Vec<String>> =
        md.lines().filter(|l| l.starts_with("| ") && l.contains("| landing-2min (")).map(cells).collect();
    assert_eq!(rows.len(), 3, "one row per station (120, 90, 30 cm): {md}");
    for acc in &sources {
        for row in &rows {
            let station: f64 = row[0].parse().unwrap();
            let st = acc["stations"]
                .as_array()
                .unwrap()
                .iter()
                .find(|s| (s["height_m"].as_f64().unwrap() * 100.0 - station).abs() <= 5.0)
                .unwrap_or_else(|| panic!("no station near {station} cm in {acc}"));
            let num = |i: usize| row[i].parse::<f64>().ok();
            assert_eq!(num(2), shown(&st["lidar_raw_var_cm2"]), "{station} cm σ²_L,raw: {row:?}");
            assert_eq!(num(3), shown(&st["range_f_var_cm2"]), "{station} cm σ²_L,f");
            assert_eq!(num(5), shown(&st["fused_h_var_cm2"]), "{station} cm σ²_fused,f");
            assert_eq!(num(6), shown(&st["acc_raw_var_ms4"][0]), "{station} cm σ²_a,raw x");
            assert_eq!(num(7), shown(&st["acc_raw_var_ms4"][1]), "{station} cm σ²_a,raw y");
            assert_eq!(num(8), shown(&st["acc_f_var_ms4"][0]), "{station} cm σ²_a,f x");
            assert_eq!(num(9), shown(&st["acc_f_var_ms4"][1]), "{station} cm σ²_a,f y");
            assert_eq!(num(10), shown(&st["fused_h_rms_cm"]), "{station} cm fused_h RMS");
        }
        // The limit table's firmware RMS is the accuracy's fused_h RMS.
        let limit_row = md
            .split_once("## Achievable limit")
            .expect("limit section")
            .1
            .lines()
            .find(|l| l.starts_with("| landing-2min |"))
            .map(cells)
            .expect("limit row of landing-2min");
        let rms_cm = acc["fused_h"]["rms"].as_f64().unwrap() * 100.0;
        assert_eq!(limit_row[3].parse::<f64>().ok(), shown(&serde_json::json!(rms_cm)), "{limit_row:?}");
    }
}

#[test]
fn report_bad_inputs_are_clear_errors() {
    let dir = temp_dir("bad");
    let out = hil(&["report", "/nonexistent/x.mcap", "-o", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("/nonexistent/x.mcap"), "{e}");
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"not an mcap").unwrap();
    let out = hil(&["report", junk.to_str().unwrap(), "-o", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("junk.mcap"));
    // No input at all: a usage error.
    let out = hil(&["report", "-o", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn report_puts_both_profiles_side_by_side() {
    let dir = temp_dir("profiles");
    let out = hil(&[
        "report",
        &vector("landing-150cm.mcap"),
        "--profile",
        "paper",
        "--profile",
        "flight",
        "-o",
        dir.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let labels: Vec<&str> = json["runs"].as_array().unwrap().iter().map(|r| r["run"].as_str().unwrap()).collect();
    assert_eq!(labels, ["landing-150cm-paper", "landing-150cm-flight"]);
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let limit = md.split_once("## Achievable limit").unwrap().1;
    assert!(limit.contains("| landing-150cm-paper | paper |"), "{limit}");
    assert!(limit.contains("| landing-150cm-flight | flight |"), "{limit}");
    for stem in ["fig15-landing-150cm-paper", "fig15-landing-150cm-flight"] {
        assert!(dir.join(format!("{stem}.png")).exists() && dir.join(format!("{stem}.svg")).exists(), "{stem}");
    }
    // The two runs went side by side (every core); one thread writes the same report.
    let one = temp_dir("profiles-1-thread");
    let v = vector("landing-150cm.mcap");
    let args =
        ["report", &v, "--profile", "paper", "--profile", "flight", "--threads", "1", "-o", one.to_str().unwrap()];
    let out = hil(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::read_to_string(one.join("report.md")).unwrap() == md, "the same report.md on 1 thread");
    assert_eq!(hil(&["report", &v, "--threads", "0", "-o", one.to_str().unwrap()]).status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&one);
}
