//! Calibrate, then fly, on one board (paper Sections 2.2–2.3): `hil
//! calibrate accel` on the six-position vector and `hil calibrate lidar` on
//! the lidar-static vector, with one EEPROM file, then the same board on
//! other vectors against a fresh one (default X, no LiDAR table,
//! `--uncalibrated`). The calibrated board's level acceleration offsets and
//! its range_f error at the hovering stations must be clearly smaller.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use poda_proto::config_source;
use poda_runner::vector::VectorSource;
use poda_runner::{eeprom, firmware, run, RunConfig, RunOutput, SampleSource};
use std::path::{Path, PathBuf};
use std::process::Command;

fn hil(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hil")).args(args).output().expect("run hil")
}

fn vector(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../vectors").join(format!("{name}.mcap"))
}

fn fly(name: &str, ee: Option<Vec<u8>>) -> (VectorSource, RunOutput) {
    let source = VectorSource::open(&vector(name)).unwrap();
    let mut config = RunConfig::new(firmware::default_elf(), source.duration_ns());
    config.eeprom = ee;
    let out = run(&config, &source).unwrap();
    assert!(out.check.clean(), "{name}: {:#?}", out.check.first);
    (source, out)
}

/// Mean calibrated acceleration minus what a level, still board reads
/// ([0, 0, g] in m/s²), per axis, over a still vector.
fn level_offsets(out: &RunOutput) -> [f64; 3] {
    let g = 9.80665;
    let ticks: Vec<_> = out.ticks.iter().skip(10).collect();
    let mut m = [0.0; 3];
    for t in &ticks {
        for (i, v) in m.iter_mut().enumerate() {
            *v += f64::from(t.frame.acc_cal[i]);
        }
    }
    [0, 1, 2].map(|i| m[i] / ticks.len() as f64 - if i == 2 { g } else { 0.0 })
}

/// range_f − true range at each hovering station of the vector's truth
/// (mean over the station after 5 s of settling), m.
fn station_errors(source: &VectorSource, out: &RunOutput) -> Vec<(f64, f64)> {
    let stations = poda_vectors::calibration::stations_from_truth(&source.vector.truth);
    assert!(stations.len() >= 4, "{} stations", stations.len());
    stations
        .iter()
        .filter(|s| s.distance_m > 0.2)
        .map(|s| {
            let e: Vec<f64> = out
                .ticks
                .iter()
                .filter(|t| t.t_ns >= s.t0_ns + 5_000_000_000 && t.t_ns <= s.t1_ns)
                .map(|t| f64::from(t.frame.range_f) - s.distance_m)
                .collect();
            assert!(e.len() > 50);
            (s.distance_m, e.iter().sum::<f64>() / e.len() as f64)
        })
        .collect()
}

#[test]
fn a_board_calibrated_on_the_bench_flies_closer_to_the_truth_than_a_fresh_one() {
    let dir = std::env::temp_dir().join(format!("poda-calibrate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ee = dir.join("board.eep");
    let ee_s = ee.to_str().unwrap();
    // The fresh board flies while the bench calibrates the other.
    let fresh_imu = std::thread::spawn(|| fly("static-imu", None));
    let fresh_land = std::thread::spawn(|| fly("landing-2min", None));

    let out = hil(&["calibrate", "accel", vector("six-position").to_str().unwrap(), "--eeprom", ee_s, "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let accel: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let x: Vec<f32> = serde_json::from_value(accel["x"].clone()).unwrap();
    assert_eq!(accel["checked_bit_exact"], 1);
    let out = hil(&["calibrate", "lidar", vector("lidar-static").to_str().unwrap(), "--eeprom", ee_s, "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lidar: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let table: Vec<[f32; 2]> = serde_json::from_value(lidar["lidar_bias"].clone()).unwrap();
    assert_eq!(table.len(), 16);
    assert_eq!(lidar["stations"].as_array().unwrap().len(), 31);

    // One EEPROM holds both, and the board boots from it saying so.
    let image = std::fs::read(&ee).unwrap();
    let stored = eeprom::decode(&image);
    assert_eq!(stored.x.unwrap().map(f32::to_bits).to_vec(), x.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
    let stored_table: Vec<[f32; 2]> = stored.lidar_bias.unwrap().points().into_iter().map(|(a, b)| [a, b]).collect();
    assert_eq!(stored_table, table);

    let cal_land = {
        let image = image.clone();
        std::thread::spawn(move || fly("landing-2min", Some(image)))
    };
    let (_, fresh_imu) = fresh_imu.join().unwrap();
    let (_, cal_imu) = fly("static-imu", Some(image));
    assert_eq!(fresh_imu.hello.frame.calib_source, config_source::DEFAULT);
    assert_eq!(fresh_imu.hello.frame.lidar_bias_source, config_source::DEFAULT);
    assert_eq!(cal_imu.hello.frame.calib_source, config_source::EEPROM);
    assert_eq!(cal_imu.hello.frame.lidar_bias_source, config_source::EEPROM);
    let (fresh, cal) = (level_offsets(&fresh_imu), level_offsets(&cal_imu));
    println!("level acceleration offsets, m/s^2 (x, y, z): fresh {fresh:+.4?}, calibrated {cal:+.4?}");
    let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    println!("  |offset|: fresh {:.4}, calibrated {:.4}", norm(fresh), norm(cal));
    assert!(norm(fresh) > 0.1, "the generator's accelerometer has offsets: {fresh:?}");
    assert!(norm(cal) < norm(fresh) / 4.0, "fresh {fresh:?}, calibrated {cal:?}");

    let (src, fresh_land) = fresh_land.join().unwrap();
    let (_, cal_land) = cal_land.join().unwrap();
    let (fresh, cal) = (station_errors(&src, &fresh_land), station_errors(&src, &cal_land));
    println!("range_f - true range at the landing-2min stations (cm):");
    for ((d, f), (_, c)) in fresh.iter().zip(&cal) {
        println!("  {:>5.1} cm: fresh {:+6.2}, calibrated {:+6.2}", d * 100.0, f * 100.0, c * 100.0);
    }
    let worst = |v: &[(f64, f64)]| v.iter().map(|(_, e)| e.abs()).fold(0.0, f64::max);
    assert!(worst(&fresh) > 0.02, "the generator's LiDAR has a bias: {fresh:?}");
    assert!(worst(&cal) < worst(&fresh) / 3.0, "fresh {fresh:?}, calibrated {cal:?}");

    std::fs::remove_dir_all(&dir).ok();
}

/// The same procedure through `hil run`: a vector's board runs with the
/// vector's calibration unless `--uncalibrated`, and `--eeprom` is the board's own.
#[test]
fn hil_run_boots_a_vectors_board_calibrated_unless_told_otherwise() {
    let v = vector("landing-150cm");
    let json = |extra: &[&str], code: i32| -> serde_json::Value {
        let mut args = vec!["run", v.to_str().unwrap(), "--json"];
        args.extend(extra);
        let out = hil(&args);
        assert_eq!(out.status.code(), Some(code), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let cal = json(&[], 0);
    assert_eq!(cal["calibration"]["x_source"], "EEPROM");
    assert_eq!(cal["calibration"]["lidar_bias_source"], "EEPROM");
    assert_eq!(cal["envelope"]["exceeded"], serde_json::json!([]), "calibrated, the landing meets its envelope");
    // A fresh board misses the landing's accuracy envelope (issue 8): exit 1, checker clean.
    let fresh = json(&["--uncalibrated"], 1);
    assert_eq!(fresh["calibration"]["x_source"], "default (none)");
    assert_eq!(fresh["calibration"]["lidar_bias_source"], "default (none)");
    assert_eq!(fresh["divergences"], 0);
    assert!(!fresh["envelope"]["exceeded"].as_array().unwrap().is_empty(), "{}", fresh["envelope"]);
    // The calibration is the vector's own metadata, computed from its models.
    let c = VectorSource::open(&v).unwrap().calibration().unwrap();
    assert_eq!(c.lidar_bias.len(), 16);
    assert!(c.how.contains("six-position") && c.how.contains("lidar-static"), "{}", c.how);
    assert!(VectorSource::open(&v).unwrap().duration_ns() > 0);
}

/// What cannot calibrate says why, naming the file: a vector without the
/// six orientations, a station file that does not fit, a bad station file.
#[test]
fn calibration_errors_name_what_and_where() {
    let out = hil(&["calibrate", "accel", vector("static-imu").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("static-imu.mcap") && err.contains("incomplete") && err.contains("50 needed"), "{err}");

    let dir = std::env::temp_dir().join(format!("poda-calibrate-err-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let st = dir.join("stations.toml");
    std::fs::write(&st, "[[station]]\ndistance_cm = 30\n[[station]]\ndistance_cm = 60\n").unwrap();
    let out =
        hil(&["calibrate", "lidar", vector("lidar-static").to_str().unwrap(), "--stations", st.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("31 static stations") && err.contains("the station file 2"), "{err}");

    std::fs::write(&st, "[[station]]\ndistance_m = -1\n").unwrap();
    let out =
        hil(&["calibrate", "lidar", vector("lidar-static").to_str().unwrap(), "--stations", st.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("stations.toml: station 1") && err.contains("-1"), "{err}");

    std::fs::write(&st, "[[station]]\ndistance = 1\n").unwrap();
    let out = hil(&["calibrate", "lidar", "--port", "/dev/null", "--stations", st.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a station file"));

    let out = hil(&["calibrate", "lidar", "--port", "/nonexistent-port"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--stations"));
    std::fs::remove_dir_all(&dir).ok();
}

/// A virtual board on a pty (`hil sim --pty --eeprom`), started and stopped
/// with Ctrl-C (which saves its EEPROM).
struct VirtualBoard {
    child: std::process::Child,
    path: String,
}

impl VirtualBoard {
    fn start(args: &[&str]) -> Self {
        let (child, path) = common::sim_pty(args);
        Self { child, path }
    }

    fn stop(mut self) {
        let _ = Command::new("kill").args(["-INT", &self.child.id().to_string()]).status();
        let status = self.child.wait().unwrap();
        assert!(status.success(), "hil sim ended with {status}");
    }
}

/// `--port`: the same procedures over a serial line, here to a virtual
/// board whose EEPROM `hil sim --eeprom` keeps: X and the table end up in it.
#[test]
fn calibrate_over_a_serial_port_stores_in_the_boards_eeprom() {
    let dir = std::env::temp_dir().join(format!("poda-calibrate-port-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ee = dir.join("board.eep");
    let ee_s = ee.to_str().unwrap();

    let six = vector("six-position");
    let board =
        VirtualBoard::start(&[six.to_str().unwrap(), "--pty", "--speed", "0", "--eeprom", ee_s, "--uncalibrated"]);
    let out = hil(&["calibrate", "accel", "--port", &board.path, "--json"]);
    board.stop();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let x: Vec<f32> = serde_json::from_value(v["x"].clone()).unwrap();
    let res: Vec<f64> = serde_json::from_value(v["residual_mg"].clone()).unwrap();
    println!("over the port: X {x:?}, |X u| - 1 g {res:?} mg");
    assert!(res.iter().all(|r| r.abs() < 2.0), "{res:?}");
    let stored = eeprom::decode(&std::fs::read(&ee).unwrap());
    assert_eq!(stored.x.unwrap().to_vec(), x);
    assert_eq!(stored.lidar_bias, None);

    // One station by tape, on the hover at 1.2 m at a real board's pace.
    let st = dir.join("stations.toml");
    std::fs::write(&st, "[[station]]\ndistance_cm = 120.0\n").unwrap();
    let board = VirtualBoard::start(&["--pty", "--speed", "1", "--duration", "120", "--eeprom", ee_s]);
    let mut child = Command::new(env!("CARGO_BIN_EXE_hil"))
        .args([
            "calibrate",
            "lidar",
            "--port",
            &board.path,
            "--stations",
            st.to_str().unwrap(),
            "--dwell",
            "2",
            "--json",
        ])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    {
        use std::io::Write;
        child.stdin.take().unwrap().write_all(b"\n").unwrap();
    }
    let out = child.wait_with_output().unwrap();
    board.stop();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let table: Vec<[f32; 2]> = serde_json::from_value(v["lidar_bias"].clone()).unwrap();
    assert_eq!(table.len(), 1);
    let n = v["stations"][0]["readings"].as_u64().unwrap();
    assert!((10..=25).contains(&n), "{n} readings in 2 s at 10 Hz");
    let stored = eeprom::decode(&std::fs::read(&ee).unwrap());
    assert_eq!(stored.x.unwrap().to_vec(), x, "X kept");
    assert_eq!(stored.lidar_bias.unwrap().points(), vec![(table[0][0], table[0][1])]);
    std::fs::remove_dir_all(&dir).ok();
}

/// A recording of a calibrated board replays bit for bit: the replay boots
/// with what the board's first configuration frame says it had.
#[test]
fn a_calibrated_boards_recording_replays_with_its_calibration() {
    let dir = std::env::temp_dir().join(format!("poda-calibrate-rec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ee = dir.join("board.eep");
    let landing = vector("landing-150cm");
    let c = VectorSource::open(&landing).unwrap().calibration().unwrap();
    eeprom::write_file(&ee, &eeprom::calibration_image(&c)).unwrap();
    let board =
        VirtualBoard::start(&[landing.to_str().unwrap(), "--pty", "--speed", "4", "--eeprom", ee.to_str().unwrap()]);
    let rec = dir.join("rec.mcap");
    let out = hil(&["record", "--port", &board.path, "-o", rec.to_str().unwrap(), "--duration", "4"]);
    board.stop();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r = VectorSource::open(&rec).unwrap().calibration().expect("the recording says the board was calibrated");
    assert_eq!(r.x, c.x);
    assert_eq!(r.lidar_bias, c.lidar_bias);
    let out = hil(&["run", rec.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["replay"]["mismatch_count"], 0, "{v}");
    assert!(v["replay"]["compared"].as_u64().unwrap() >= 30, "{v}");
    assert_eq!(v["calibration"]["lidar_bias_source"], "EEPROM");
    // Replayed as a fresh board, it differs: the calibration matters.
    let out = hil(&["run", rec.to_str().unwrap(), "--json", "--uncalibrated"]);
    assert_eq!(out.status.code(), Some(1));
    std::fs::remove_dir_all(&dir).ok();
}

/// `--profile` sends the profile's defaults with the board's own
/// calibration: choosing a profile does not uncalibrate the board.
#[test]
fn choosing_a_profile_keeps_the_boards_calibration() {
    let dir = std::env::temp_dir().join(format!("poda-calibrate-profile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let v = vector("landing-150cm");
    let rec = dir.join("paper.mcap");
    let out =
        hil(&["run", v.to_str().unwrap(), "--profile", "paper", "--duration", "3", "--record", rec.to_str().unwrap()]);
    // The paper profile misses the landing's accuracy envelope (exit 1 for
    // that alone); the checker is clean either way.
    let err = String::from_utf8_lossy(&out.stderr);
    let only_envelope = err.lines().filter(|l| l.starts_with("error:")).all(|l| {
        l.contains("accuracy envelope exceeded")
            || l.trim_start_matches("error: ").split(", ").all(|r| r.starts_with("accuracy."))
    });
    assert!(out.status.success() || (out.status.code() == Some(1) && only_envelope), "{err}");
    let c = VectorSource::open(&v).unwrap().calibration().unwrap();
    let r = VectorSource::open(&rec).unwrap();
    let configs = &r.vector.telemetry["/telemetry/config"];
    assert_eq!(configs.len(), 2, "boot config and the profile's");
    let set: poda_proto::Config = serde_json::from_value(configs[1].1.clone()).unwrap();
    assert_eq!(set.profile, poda_proto::profile::PAPER);
    assert_eq!(set.x, c.x);
    assert_eq!(usize::from(set.lidar_bias_n), c.lidar_bias.len());
    assert_eq!(set.lidar_bias_source, config_source::HOST);
    for (i, p) in c.lidar_bias.iter().enumerate() {
        assert_eq!([set.lidar_bias_at_m[i], set.lidar_bias_m[i]], *p);
    }
    std::fs::remove_dir_all(&dir).ok();
}
