//! `hil` at the process boundary: what a user or a script sees.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::process::Command;

fn hil(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hil")).args(args).output().expect("run hil")
}

#[test]
fn run_json_reports_frames_devices_and_real_time_factor() {
    let out = hil(&["run", "--json", "--duration", "5"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    assert!(v["frames"].as_u64().unwrap() >= 45);
    assert_eq!(v["corrupt_frames"], 0);
    assert!((v["virtual_seconds"].as_f64().unwrap() - 5.0).abs() < 0.01);
    assert!(v["wall_seconds"].as_f64().unwrap() > 0.0);
    assert!(v["real_time_factor"].as_f64().unwrap() > 0.0);
    let devices = v["devices"].as_array().unwrap();
    let names: Vec<_> = devices.iter().map(|d| d["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["adxl345", "itg3205", "hmc5883l", "bmp280", "lidar_lite_v3"]);
    let addresses: Vec<_> = devices.iter().map(|d| d["address"].as_u64().unwrap()).collect();
    assert_eq!(addresses, [0x53, 0x68, 0x1E, 0x77, 0x62]);
    assert!(devices.iter().all(|d| d["present"] == true));
}

#[test]
fn run_human_summary_names_a_detached_device_missing() {
    let out = hil(&["run", "--duration", "2", "--detach", "itg3205"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().find(|l| l.contains("itg3205")).expect("itg3205 line");
    assert!(line.contains("MISSING"), "{text}");
    assert!(text.contains("real time"), "{text}");
}

#[test]
fn bad_arguments_are_clear_errors_not_panics() {
    let out = hil(&["run", "--detach", "nosuchdevice", "--duration", "1"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("nosuchdevice") && !err.contains("panicked"), "{err}");

    let out = hil(&["run", "--elf", "/nonexistent.elf"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent.elf"));

    let out = hil(&["run", "--silent-from", "bmp280"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("DEVICE=SECONDS"));

    let out = hil(&["run", "--tick-hz", "50"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("50 Hz"));

    let out = hil(&["run", "--crystal-ppm", "-20000"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--crystal-ppm") && err.contains("-20000") && err.contains("10000"), "{err}");
}

/// `hil board --port <path printed by hil sim --pty> --json`: frames, 0 divergences.
#[test]
fn board_checks_a_virtual_board_on_the_pty_that_sim_printed() {
    let (mut sim, path) = common::sim_pty(&["--pty", "--duration", "60", "--speed", "4"]);
    let out = hil(&["board", "--port", &path, "--duration", "3", "--json"]);
    let _ = sim.kill();
    let _ = sim.wait();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["tick_frames"].as_u64().unwrap() >= 20, "{v}");
    assert!(v["ticks_checked"].as_u64().unwrap() >= 20, "{v}");
    assert_eq!(v["divergences"], 0);
    assert_eq!(v["protocol_version"], poda_proto::PROTO_VERSION);
}

#[test]
fn board_names_a_port_that_does_not_exist() {
    let out = hil(&["board", "--port", "/dev/nonexistent-tty", "--duration", "1"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/dev/nonexistent-tty") && !err.contains("panicked"), "{err}");
}

#[test]
fn flash_without_avrdude_says_how_to_get_it() {
    let out = Command::new(env!("CARGO_BIN_EXE_hil"))
        .args(["flash", "--port", "/dev/ttyACM0"])
        .env("PATH", "/nonexistent")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("avrdude is not installed") && err.contains("apt-get install avrdude"), "{err}");
    let dry = hil(&["flash", "--port", "/dev/ttyACM0", "--dry-run"]);
    let cmd = String::from_utf8_lossy(&dry.stdout);
    assert!(cmd.contains("atmega2560") && cmd.contains("poda.hex") && cmd.contains("/dev/ttyACM0"), "{cmd}");
}

#[test]
fn run_exits_1_and_names_the_field_when_the_firmware_diverges() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let elf = poda_runner::firmware::build_patched(
        dir,
        "cli-ulp-attitude",
        10,
        &[poda_runner::firmware::Patch {
            file: "src/estimator/attitude.c",
            from: "        s->att[i] = s->att[i] + ((float)raw[i] - s->gyro_bias[i]) * k_dt;",
            to: "    {\n        s->att[i] = s->att[i] + ((float)raw[i] - s->gyro_bias[i]) * k_dt;\n        { union { float f; uint32_t u; } v_; v_.f = s->att[i]; v_.u += 1u; s->att[i] = v_.f; }\n    }",
        }],
    )
    .unwrap();
    let out = hil(&["run", "--elf", elf.to_str().unwrap(), "--duration", "8", "--json"]);
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["divergences"].as_u64().unwrap() > 0);
    let field = v["first_divergences"][0]["field"].as_str().unwrap();
    assert!(field.starts_with("att["), "{field}");
}

#[test]
fn bad_vectors_and_scenarios_are_errors_naming_the_file() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let good = std::fs::read(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../vectors/takeoff-climb.mcap"))
        .unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &good[..good.len() / 2]).unwrap();
    let out = hil(&["run", cut.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cut.mcap") && !err.contains("panicked"), "{err}");

    let toml = dir.join("typo.toml");
    std::fs::write(&toml, "name = \"x\"\nduraton_s = 5\n[mission.static]\n").unwrap();
    let out = hil(&["gen", toml.to_str().unwrap(), "-o", dir.join("x.mcap").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("typo.toml") && err.contains("duraton_s"), "{err}");

    let out = hil(&["gen", "no-such-mission"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("landing-2min"), "lists the built-ins");
}

/// A landing a user writes (not one of the committed ones: other stations,
/// speeds, landing point), with an `[expect]` table given by the caller.
fn user_landing(dir: &std::path::Path, name: &str, expect: &str) -> std::path::PathBuf {
    let toml = dir.join(format!("{name}.toml"));
    let text = format!(
        "name = \"{name}\"\n\
         [mission.landing]\n\
         start_m = [0.0, 0.0, 1.1]\n\
         stations_m = [0.8, 0.45]\n\
         hover_s = 10.0\n\
         descent_s = 3.0\n\
         landing_m = [0.4, -0.3, 0.0]\n\
         ground_s = 6.0\n\
         {expect}"
    );
    std::fs::write(&toml, text).unwrap();
    let path = dir.join(format!("{name}.mcap"));
    let out = hil(&["gen", toml.to_str().unwrap(), "--seed", "7", "-o", path.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    path
}

#[test]
fn gen_writes_a_vector_that_run_checks_clean() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let path = user_landing(dir, "landing-no-envelope", "");
    let rec = dir.join("landing-run.mcap");
    let out = hil(&["run", path.to_str().unwrap(), "--json", "--record", rec.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["divergences"], 0);
    assert!(v["tick_frames"].as_u64().unwrap() >= 400);
    // The truth was there: the accuracy is computed; no envelope to check.
    assert!(v["accuracy"]["ticks_compared"].as_u64().unwrap() >= 400, "{v}");
    assert_eq!(v["accuracy"]["stations"].as_array().unwrap().len(), 3, "1.1, 0.8, 0.45 m (the ground is too short)");
    assert_eq!(v["envelope"], serde_json::Value::Null);
    // The recording holds the telemetry, the check, the truth, the accuracy and the scenario.
    let r = poda_vectors::mcap_format::read_file(&rec).unwrap();
    assert!(!r.truth.is_empty());
    assert!(r.other_channels["/telemetry/tick"] >= 400);
    assert_eq!(r.other_channels["/check/accuracy"], 1);
    assert_eq!(r.meta.scenario.as_ref().and_then(|s| s["name"].as_str()), Some("landing-no-envelope"));
    // Running the recording replays it and compares with what was recorded.
    let out = hil(&["run", rec.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let w: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(w["replay"]["mismatch_count"], 0, "{w}");
    assert!(w["replay"]["compared"].as_u64().unwrap() >= 400);
    assert_eq!(w["accuracy"], v["accuracy"], "the replay has the same truth, world and estimates");
}

/// `hil run` compares the fused height with the achievable limit (the
/// causal f64 filter of `hil report` that knows the generator's noise
/// model): in the summary, in `--json` (`limit`, and the ratio in
/// `accuracy`), per station, and as an `[expect]` bound that fails the run
/// (here one no filter can meet: 0.2 of the limit).
#[test]
fn run_compares_the_fused_height_with_the_achievable_limit() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let path =
        user_landing(dir, "landing-limit", "[expect]\nfused_h_limit_ratio = 0.2\nstation_fused_h_limit_ratio = 0.2\n");
    let p = path.to_str().unwrap();
    let out = hil(&["run", p, "--json"]);
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["divergences"], 0);
    let l = &v["limit"];
    let ratio = l["ratio_to_filter"].as_f64().unwrap();
    let (fw, lim) = (l["firmware_fused_h_rms_m"].as_f64().unwrap(), l["limit_filter_rms_m"].as_f64().unwrap());
    assert!(fw > 0.0 && lim > 0.0 && (ratio - fw / lim).abs() < 1e-12, "{l}");
    // A working filter lands within a few times the limit; the smoother (offline) is below the filter.
    assert!(ratio > 0.2 && ratio < 3.0, "{l}");
    assert!(l["limit_smoother_rms_m"].as_f64().unwrap() < lim, "{l}");
    assert_eq!(v["accuracy"]["fused_h_limit_ratio"].as_f64(), Some(ratio));
    assert_eq!(l["stations"].as_array().unwrap().len(), 3, "1.1, 0.8, 0.45 m: {l}");
    // The worst station's own ratio to the filter at that station.
    let worst = l["stations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["firmware_fused_h_rms_m"].as_f64().unwrap() / s["limit_filter_rms_m"].as_f64().unwrap())
        .fold(0.0, f64::max);
    assert_eq!(v["accuracy"]["station_fused_h_limit_ratio"].as_f64(), Some(worst));
    let exceeded: Vec<&str> =
        v["envelope"]["exceeded"].as_array().unwrap().iter().map(|e| e["metric"].as_str().unwrap()).collect();
    assert_eq!(exceeded, ["fused_h_limit_ratio", "station_fused_h_limit_ratio"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("accuracy envelope exceeded: fused_h_limit_ratio = ") && err.contains("exceeds its bound 0.2"),
        "{err}"
    );
    let human = hil(&["run", p]);
    let text = String::from_utf8_lossy(&human.stdout);
    assert!(text.contains("achievable limit: fused_h ") && text.contains("x the causal limit filter's"), "{text}");
    assert!(text.contains("at the stations (cm: height firmware/limit filter): 110 "), "{text}");
    assert!(text.contains(&format!("; worst {worst:.2}x")), "{text}");
}

/// The hole issue 8 closes: a deliberately wrong estimator configuration
/// (the accelerometer's z gain doubled, so one g stays in the vertical
/// acceleration after gravity is subtracted), sent with SetConfig, is
/// bit-exact against the reference running the same configuration, and
/// `hil run` exits 1 on the envelope, naming metric, value and bound.
#[test]
fn a_wrong_but_bit_exact_configuration_exits_1_on_the_envelope() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let path = user_landing(dir, "landing-envelope", "[expect]\nvel_abs_max_ms = 20.0\nfused_h_rms_cm = 100.0\n");
    let p = path.to_str().unwrap();
    let good = hil(&["run", p, "--json"]);
    assert!(good.status.success(), "{}", String::from_utf8_lossy(&good.stderr));
    let v: serde_json::Value = serde_json::from_slice(&good.stdout).unwrap();
    assert_eq!(v["envelope"]["exceeded"], serde_json::json!([]), "{}", v["envelope"]);
    let z_gain = 2.0 * 3.9e-3;
    let wrong = hil(&["run", p, "--json", "--set", &format!("x[10]={z_gain}")]);
    assert_eq!(wrong.status.code(), Some(1), "{}", String::from_utf8_lossy(&wrong.stderr));
    let w: serde_json::Value = serde_json::from_slice(&wrong.stdout).unwrap();
    assert_eq!(w["divergences"], 0, "bit-exact against the equally wrong reference");
    assert!(w["ticks_checked"].as_u64().unwrap() >= 400);
    let exceeded: Vec<&str> =
        w["envelope"]["exceeded"].as_array().unwrap().iter().map(|e| e["metric"].as_str().unwrap()).collect();
    assert_eq!(exceeded, ["fused_h_rms_cm", "vel_abs_max_ms"]);
    let err = String::from_utf8_lossy(&wrong.stderr);
    assert!(
        err.contains("accuracy envelope exceeded: vel_abs_max_ms = ") && err.contains("exceeds its bound 20"),
        "{err}"
    );
    // The human summary says it too.
    let human = hil(&["run", p, "--set", &format!("x[10]={z_gain}")]);
    assert_eq!(human.status.code(), Some(1));
    let text = String::from_utf8_lossy(&human.stdout);
    assert!(text.contains("envelope: 2 of 2 bounds EXCEEDED"), "{text}");
    assert!(text.contains("checker: ") && text.contains("bit-exact"), "{text}");
}

#[test]
fn bad_envelopes_and_set_fields_are_errors_naming_the_key() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let toml = dir.join("typo.toml");
    std::fs::write(&toml, "name = \"typo\"\n[mission.static]\nhold_s = 2.0\n[expect]\nfused_h_rms = 2.0\n").unwrap();
    let out = hil(&["gen", toml.to_str().unwrap(), "-o", dir.join("typo.mcap").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("fused_h_rms") && err.contains("typo.toml"), "{err}");
    std::fs::write(&toml, "name = \"typo\"\n[mission.static]\nhold_s = 2.0\n[expect]\nmisses = -1\n").unwrap();
    let out = hil(&["gen", toml.to_str().unwrap(), "-o", dir.join("typo.mcap").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("expect.misses"));
    for (spec, needle) in [
        ("no_such=1", "no_such"),
        ("x[12]=1", "no element 12"),
        ("g", "FIELD=VALUE"),
        ("gyro_bias_n=1.5", "not an integer"),
        ("fl_reinit_n=-3", "fl_reinit_n"),
    ] {
        let out = hil(&["run", "--duration", "1", "--set", spec]);
        assert_eq!(out.status.code(), Some(2), "{spec}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle) && !err.contains("panicked"), "{spec}: {err}");
    }
    // An integer field takes an integer, and the firmware runs with it.
    let out = hil(&["run", "--duration", "1", "--json", "--set", "fl_reinit_n=3"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn a_recording_interrupted_by_ctrl_c_is_a_valid_mcap() {
    let (mut sim, pty) = common::sim_pty(&["--pty", "--duration", "60", "--speed", "2"]);
    let rec = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("ctrl-c.mcap");
    // A file left by an earlier run would pass the first wait at once and
    // set the second's mark beyond anything this recording writes.
    let _ = std::fs::remove_file(&rec);
    let mut record = Command::new(env!("CARGO_BIN_EXE_hil"))
        .args(["record", "--port", &pty, "-o", rec.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Interrupt once ticks are being recorded (the recorder flushes every
    // ten ticks, about 1 kB each), waiting on the file with a generous bound
    // rather than a fixed sleep: first the header and schemas, then 20 kB more.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let size = || std::fs::metadata(&rec).map_or(0, |m| m.len());
    let wait_for = |done: &dyn Fn(u64) -> bool| {
        while !done(size()) {
            assert!(std::time::Instant::now() < deadline, "hil record wrote {} bytes in 120 s", size());
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
    };
    wait_for(&|n| n > 0);
    let start = size();
    wait_for(&|n| n >= start + 20_000);
    let _ = Command::new("kill").args(["-INT", &record.id().to_string()]).status();
    let status = record.wait().unwrap();
    let _ = sim.kill();
    let _ = sim.wait();
    assert!(status.code().is_some(), "ended by its own handler, not killed: {status:?}");
    let v = poda_vectors::mcap_format::read_file(&rec).expect("a valid MCAP after Ctrl-C");
    assert!(v.tracks.accel.len() >= 10, "{} samples", v.tracks.accel.len());
}

/// `--eeprom FILE`: a new board's file is created at the end of the run and
/// loaded by the next one; a wrong-size or unreadable file is a clear error.
#[test]
fn eeprom_file_is_kept_across_runs_and_bad_files_are_errors() {
    let dir = std::env::temp_dir().join(format!("poda-cli-eeprom-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ee = dir.join("board.eep");
    let _ = std::fs::remove_file(&ee);
    let out = hil(&["run", "--duration", "1", "--eeprom", ee.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("saved the board's EEPROM"));
    let image = std::fs::read(&ee).unwrap();
    assert_eq!(image.len(), 4096);
    // A board whose EEPROM holds an X record boots with it.
    let mut x = poda_reference::calib::calib_default();
    x[3] = 0.002;
    let stored = poda_runner::eeprom::Stored { x: Some(x), lidar_bias: None };
    poda_runner::eeprom::write_file(&ee, &poda_runner::eeprom::image(&stored)).unwrap();
    let out = hil(&["run", "--duration", "1", "--json", "--eeprom", ee.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(poda_runner::eeprom::decode(&std::fs::read(&ee).unwrap()).x, Some(x));

    std::fs::write(&ee, [0u8; 1000]).unwrap();
    for cmd in [&["run", "--duration", "1"][..], &["sim", "--uart-out", "-", "--duration", "1"][..]] {
        let mut args = cmd.to_vec();
        args.extend(["--eeprom", ee.to_str().unwrap()]);
        let out = hil(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("board.eep") && err.contains("1000 bytes") && err.contains("4096"), "{err}");
    }
    let out = hil(&["run", "--duration", "1", "--eeprom", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read"));
    std::fs::remove_dir_all(&dir).ok();
}

/// `hil bench --profile HZ --vector V`: the awake profile over a vector's
/// whole length (its board booted calibrated), the estimator's functions
/// in it; a vector that is not there is an error naming it.
#[test]
fn bench_profile_over_a_vector_charges_the_estimator_and_names_a_missing_file() {
    let v = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../vectors/landing-150cm.mcap");
    let out = hil(&["bench", "--profile", "10", "--vector", v.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let p: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let ticks = p["ticks"].as_u64().unwrap();
    assert!((245..=251).contains(&ticks), "25 s at 10 Hz: {ticks} ticks");
    assert_eq!(p["overruns"], 0);
    let functions = p["functions"].as_array().unwrap();
    let cycles = |name: &str| {
        functions.iter().find(|f| f[0] == name).and_then(|f| f[1].as_f64()).unwrap_or_else(|| panic!("{name} in {p}"))
    };
    // the flight filter and the LiDAR correction run on this vector (a hover
    // does not read a table: its board is uncalibrated)
    assert!(cycles("flight_step") > 100.0 && cycles("lidar_correct") > 50.0, "{p}");
    let total: f64 = functions.iter().map(|f| f[1].as_f64().unwrap()).sum();
    assert!((30_000.0..160_000.0).contains(&total), "awake cycles a tick: {total}");

    let out = hil(&["bench", "--profile", "10", "--vector", "no-such-vector.mcap"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no-such-vector.mcap"), "{err}");
}
