//! `hil` at the process boundary: what a user or a script sees.

#![allow(clippy::unwrap_used, clippy::expect_used)]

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
}

/// `hil board --port <path printed by hil sim --pty> --json`: frames, 0 divergences.
#[test]
fn board_checks_a_virtual_board_on_the_pty_that_sim_printed() {
    use std::io::BufRead;
    let mut sim = Command::new(env!("CARGO_BIN_EXE_hil"))
        .args(["sim", "--pty", "--duration", "60", "--speed", "4"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("hil sim");
    let mut line = String::new();
    std::io::BufReader::new(sim.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let path = line.trim().to_string();
    assert!(path.starts_with("/dev/"), "hil sim printed {line:?}");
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
