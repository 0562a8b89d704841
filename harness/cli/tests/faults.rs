//! `hil run --fault` and a scenario's `[[faults]]` at the process boundary.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn hil(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hil")).args(args).output().expect("run hil")
}

fn vector(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../vectors").join(format!("{name}.mcap"))
}

fn json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: stdout is not JSON; stderr: {}", String::from_utf8_lossy(&out.stderr)))
}

/// The run was checked clean: exit 0, or 1 only for the accuracy envelope
/// (how the estimate degrades during a fault is issue 10 item 3, and what
/// the envelope allows then item 5).
fn assert_checked_clean(out: &Output, v: &serde_json::Value) {
    let rules: Vec<&str> = v["verdict"]["rules"].as_array().unwrap().iter().map(|r| r.as_str().unwrap()).collect();
    assert!(rules.iter().all(|r| r.starts_with("accuracy.")), "{rules:?}");
    assert_eq!(out.status.code(), Some(if rules.is_empty() { 0 } else { 1 }));
    assert_eq!(v["divergences"], 0);
    assert_eq!(v["served_mismatches"], 0);
    assert_eq!(v["check_errors"].as_array().map(Vec::len), Some(0));
    assert_eq!(v["ticks_checked"], v["tick_frames"]);
}

#[test]
fn lidar_busy_on_the_landing_runs_to_the_end_checked() {
    let path = vector("landing-2min");
    let out = hil(&["run", path.to_str().unwrap(), "--fault", "lidar_lite_v3:busy@30..40", "--json"]);
    let v = json(&out);
    assert_checked_clean(&out, &v);
    // Issue 10's "Must show": exit 0. The envelope judges the estimates
    // outside the fault and its 5 s of recovery (the flight height holds
    // after 1 s without a range); inside, they are reported on their own.
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let d = &v["accuracy"]["during_faults"];
    assert_eq!(d["windows_s"], serde_json::json!([[30.000000000000004, 45.0]]), "{d}");
    assert!(d["ticks"].as_u64().unwrap() >= 148, "{d}");
    let max = d["fused_h"]["max_abs"].as_f64().unwrap();
    assert!(max > 0.02 && max < 0.5, "the height held within 0.5 m through 10 s without the LiDAR: {d}");
    assert!(v["virtual_seconds"].as_f64().unwrap() >= 120.0, "to the end of the vector");
    assert_eq!(
        v["faults"],
        serde_json::json!([{"device": "lidar_lite_v3", "kind": "busy", "start_s": 30.0, "end_s": 40.0}])
    );
    let lidar = v["devices"].as_array().unwrap().iter().find(|d| d["name"] == "lidar_lite_v3").unwrap();
    let missed = v["tick_frames"].as_u64().unwrap() - lidar["healthy_ticks"].as_u64().unwrap();
    assert!((98..=102).contains(&missed), "the LiDAR unhealthy for the 10 s window at 10 Hz: {missed} ticks");
    // The firmware's own flag: TIMEOUT (the busy poll's bound) in one run
    // of ticks from the window's start to its end, ± one tick; recovered
    // after (any other LiDAR flag is outside the window: the landing's own
    // no-return reading near the ground).
    let flags = lidar["flagged"].as_array().unwrap();
    let timeout = flags.iter().find(|f| f["flag"] == "timeout").unwrap_or_else(|| panic!("{flags:?}"));
    let ticks = timeout["ticks"].as_u64().unwrap();
    assert!((98..=102).contains(&ticks), "{timeout}");
    let spans = timeout["spans"].as_array().unwrap();
    assert_eq!(spans.len(), 1, "one run of ticks: {timeout}");
    let (first, last) = (spans[0][0].as_f64().unwrap(), spans[0][1].as_f64().unwrap());
    assert!((29.9..30.2).contains(&first) && (39.8..40.1).contains(&last), "{timeout}");
    for f in flags.iter().filter(|f| f["flag"] != "timeout") {
        for span in f["spans"].as_array().unwrap() {
            let at = span[0].as_f64().unwrap();
            assert!(!(29.9..40.2).contains(&at), "another LiDAR flag in the window: {f}");
        }
    }
    let usable = lidar["usable_ticks"].as_u64().unwrap();
    assert!(
        lidar["healthy_ticks"].as_u64().unwrap() - usable <= 2,
        "usable whenever read, but for the odd no-return reading: {lidar}"
    );
}

#[test]
fn the_human_summary_lists_the_faults() {
    let out = hil(&["run", "--duration", "3", "--fault", "adxl345:noise@1..2,sigma=2.0", "--detach", "bmp280"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("faults applied: adxl345:noise@1..2,sigma=2,seed=1, bmp280:absent@0"),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The accelerometer's window and its 5 s of recovery are judged on their
    // own; the barometer, which the estimator does not read, excludes nothing.
    assert!(text.contains("    during the faults (1.0-7.0 s; with 5 s of recovery;"), "{text}");
}

#[test]
fn bad_fault_specs_exit_2_naming_the_bad_part() {
    let cases = [
        ("lidar:busy@30..40", "unknown device \"lidar\""),
        ("adxl345:busy@30..40", "unknown fault kind \"busy\" for adxl345"),
        ("lidar_lite_v3:busy@3x..40", "start: \"3x\" is not a number of seconds"),
        ("lidar_lite_v3:busy@40..30", "end: the end, 30 s, is not after the start, 40 s"),
        ("adxl345:noise@10..12", "a noise fault needs sigma"),
        ("adxl345:noise@10..12,sigma=2.0,sigmaa=1", "unknown parameter \"sigmaa\" for a noise fault"),
        ("adxl345:noise@10..12,sigma=-1", "sigma: -1"),
        ("lidar_lite_v3", "no ':' after the device"),
    ];
    for (spec, says) in cases {
        let out = hil(&["run", "--duration", "1", "--fault", spec]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{spec}: {err}");
        assert!(err.contains(says), "{spec}: {err}");
        assert!(out.stdout.is_empty(), "{spec}: nothing run");
    }
}

const SCENARIO: &str = r#"
name = "faulty-landing"
duration_s = 8.0
[mission.landing]
stations_m = [1.0]

[[faults]]
device = "lidar_lite_v3"
kind = "busy"
start_s = 3.0
end_s = 4.0

[[faults]]
device = "adxl345"
kind = "bias"
start_s = 5.0
step = 0.5
axis = "x"
"#;

#[test]
fn a_vector_replays_with_its_scenarios_faults_and_the_command_lines() {
    let dir = std::env::temp_dir().join(format!("poda-faults-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let toml = dir.join("faulty.toml");
    std::fs::write(&toml, SCENARIO).unwrap();
    let mcap = dir.join("faulty.mcap");
    let out = hil(&["gen", toml.to_str().unwrap(), "-o", mcap.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = hil(&["run", mcap.to_str().unwrap(), "--json", "--fault", "bmp280:skipped@6..7"]);
    let v = json(&out);
    assert_checked_clean(&out, &v);
    let listed: Vec<(String, String)> = v["faults"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| (f["device"].as_str().unwrap().to_string(), f["kind"].as_str().unwrap().to_string()))
        .collect();
    let want = [("adxl345", "bias"), ("bmp280", "skipped"), ("lidar_lite_v3", "busy")];
    assert_eq!(listed, want.map(|(d, k)| (d.to_string(), k.to_string())), "the vector's two and the command line's");
    let lidar = v["devices"].as_array().unwrap().iter().find(|d| d["name"] == "lidar_lite_v3").unwrap();
    let missed = v["tick_frames"].as_u64().unwrap() - lidar["healthy_ticks"].as_u64().unwrap();
    assert!((8..=12).contains(&missed), "the vector's 1 s busy fault at 10 Hz: {missed} ticks");

    // A recording of the run keeps every fault applied, and replays with them bit for bit.
    let rec = dir.join("rec.mcap");
    let out =
        hil(&["run", mcap.to_str().unwrap(), "--fault", "bmp280:skipped@6..7", "--record", rec.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = hil(&["run", rec.to_str().unwrap(), "--json"]);
    let replay = json(&out);
    assert_checked_clean(&out, &replay);
    assert_eq!(replay["faults"], v["faults"]);
    assert_eq!(replay["replay"]["mismatch_count"], 0, "{}", replay["replay"]);
    assert!(replay["replay"]["compared"].as_u64().unwrap() >= 70);

    // A bad entry: the file, the entry and the field are named.
    let bad = SCENARIO.replace("end_s = 4.0", "end_s = 2.5");
    std::fs::write(&toml, bad).unwrap();
    let out = hil(&["gen", toml.to_str().unwrap(), "-o", mcap.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains(&format!("{}: faults[0].end_s: the end, 2.5 s, is not after the start, 3 s", toml.display())),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
