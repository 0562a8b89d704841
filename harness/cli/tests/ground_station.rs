//! The reference ground station of docs/ (Python, pyserial, written from
//! docs/protocol.md alone) against a virtual board on a pty: it decodes
//! hello, config and ticks, sends Reset and SetConfig, and sees the answers
//! the document promises.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use poda_proto::{config_source, reset_cause, status};
use serde_json::Value;
use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn repo(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p)
}

/// Fails, naming what is missing, when python3 or pyserial is not there.
fn require_python_with_pyserial() {
    let out = Command::new("python3").args(["-c", "import serial"]).output().unwrap_or_else(|e| {
        panic!("python3 is needed to run docs/ground_station.py and could not be started ({e}): install Python 3, then run ci/setup")
    });
    assert!(
        out.status.success(),
        "the Python module `serial` (pyserial) is missing, docs/ground_station.py needs it: run ci/setup or `python3 -m pip install pyserial`\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn is(v: &Value, dir: &str, ty: &str) -> bool {
    v["dir"] == dir && v["type"] == ty
}

/// Index of the first line at or after `from` that satisfies `pred`.
fn find(lines: &[Value], from: usize, what: &str, pred: impl Fn(&Value) -> bool) -> usize {
    lines[from..].iter().position(pred).map(|i| from + i).unwrap_or_else(|| panic!("no {what} after line {from}"))
}

fn u(v: &Value, k: &str) -> u64 {
    v[k].as_u64().unwrap_or_else(|| panic!("{k} is not an integer in {v}"))
}

#[test]
fn the_docs_ground_station_talks_to_a_virtual_board() {
    require_python_with_pyserial();
    let (mut sim, path) = common::sim_pty(&["--pty", "--duration", "600", "--speed", "2"]);

    let mut gs = Command::new("python3")
        .arg(repo("docs/ground_station.py"))
        .args([path.as_str(), "--exercise"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3 docs/ground_station.py");
    let mut stdout = gs.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        stdout.read_to_string(&mut s).map(|_| s)
    });
    // A generous bound: the script itself gives up after 10 s of silence.
    let deadline = Instant::now() + Duration::from_secs(300);
    let status = loop {
        if let Some(st) = gs.try_wait().unwrap() {
            break Some(st);
        }
        if Instant::now() > deadline {
            let _ = gs.kill();
            let _ = gs.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let _ = sim.kill();
    let _ = sim.wait();
    let out = reader.join().unwrap().unwrap();
    let mut err = String::new();
    gs.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    let status = status.unwrap_or_else(|| panic!("docs/ground_station.py did not finish within 300 s\n{out}\n{err}"));
    assert!(status.success(), "docs/ground_station.py failed ({status}):\n{err}\n{out}");

    let lines: Vec<Value> =
        out.lines().map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not a JSON line ({e}): {l}"))).collect();
    assert_eq!(lines.last(), Some(&serde_json::json!({"done": true})), "{out}");
    assert!(lines.iter().all(|l| l["type"] != "corrupt" || l["dir"] == "tx"), "a corrupt block from the board:\n{out}");
    let ticks = lines.iter().filter(|l| is(l, "rx", "tick")).count();
    assert!(ticks >= 6, "{ticks} ticks\n{out}");

    // GetConfig with hello = 1: the hello again (next_seq the next tick),
    // the config from that tick, then that tick: no reset, the ticks go on.
    let ask = find(&lines, 0, "GetConfig sent", |l| is(l, "tx", "get_config") && l["hello"] == 1);
    let again = find(&lines, ask, "hello sent again", |l| is(l, "rx", "hello"));
    let (h, next) = (&lines[again], u(&lines[again], "next_seq"));
    assert!(next > 0, "{h}");
    let before = lines[..again].iter().rev().find(|l| is(l, "rx", "tick")).expect("a tick before it");
    assert!(u(before, "seq") < next, "{before}");
    let (c, t) = (&lines[again + 1], &lines[again + 2]);
    assert!(is(c, "rx", "config") && u(c, "effective_seq") == next, "after the hello sent again: {c}");
    assert!(is(t, "rx", "tick") && u(t, "seq") == next, "{t}");

    // Reset (magic 0xA5): a new hello from a watchdog reset, the config, ticks from 0.
    let reset = find(&lines, again, "Reset sent", |l| is(l, "tx", "reset") && l["magic"] == 0xA5);
    assert!(lines[..reset].iter().any(|l| is(l, "rx", "tick")), "ticks before the first command\n{out}");
    let hello = find(&lines, reset, "hello after Reset", |l| is(l, "rx", "hello"));
    let h = &lines[hello];
    assert_eq!(u(h, "proto_version"), u64::from(poda_proto::PROTO_VERSION));
    assert_ne!(u(h, "reset_cause") & u64::from(reset_cause::WDRF), 0, "{h}");
    assert_eq!(h["reset_cause_names"], serde_json::json!(["WDRF"]));
    // Fields at every offset of the layout, decoded from the document's table.
    assert_eq!((u(h, "f_cpu"), u(h, "baud"), u(h, "tick_hz")), (16_000_000, 1_000_000, 10), "{h}");
    assert_eq!((u(h, "adxl_devid"), u(h, "itg_whoami"), u(h, "bmp_id")), (0xE5, 0x68, 0x58), "{h}");
    assert_eq!(h["hmc_id"], serde_json::json!([b'H', b'4', b'3']));
    assert_eq!(u(h, "present"), u64::from(poda_proto::dev::ALL));
    assert_eq!(h["present_names"], serde_json::json!(poda_proto::dev::NAMES));
    assert_eq!(u(h, "mode"), 0);
    let config = &lines[hello + 1];
    assert!(is(config, "rx", "config") && u(config, "effective_seq") == 0, "after the hello: {config}");
    let first_tick = &lines[hello + 2];
    assert!(is(first_tick, "rx", "tick") && u(first_tick, "seq") == 0, "{first_tick}");

    // A Reset with the wrong magic, then SetConfig: the Config that answers
    // shows the Reset was handled, and it was ignored silently.
    let bad = find(&lines, hello, "Reset with the wrong magic", |l| is(l, "tx", "reset") && l["magic"] != 0xA5);
    let set = find(&lines, bad, "SetConfig sent", |l| is(l, "tx", "set_config"));
    let answer = find(&lines, set, "Config answering SetConfig", |l| is(l, "rx", "config"));
    let a = &lines[answer];
    assert_eq!(u(a, "source"), u64::from(config_source::HOST), "{a}");
    assert_eq!(a["landing_m"], lines[set]["landing_m"], "the SetConfig is reflected in the next Config");
    assert_ne!(a["landing_m"], config["landing_m"], "the SetConfig changed landing_m");
    for (k, v) in lines[set].as_object().unwrap() {
        if !["dir", "type", "effective_seq", "source", "lidar_bias_source"].contains(&k.as_str()) {
            assert_eq!(&a[k], v, "Config field {k} after SetConfig");
        }
    }
    let next = &lines[answer + 1];
    assert!(is(next, "rx", "tick"), "after the Config: {next}");
    assert_eq!(u(a, "effective_seq"), u(next, "seq"), "effective from the next tick");
    let rejected = |l: &Value| is(l, "rx", "tick") && u(l, "status") & u64::from(status::CMD_REJECTED) != 0;
    for l in &lines[bad..=answer + 1] {
        assert!(!is(l, "rx", "hello") && !rejected(l), "the wrong-magic Reset was not ignored silently: {l}");
    }

    // A malformed frame: CMD_REJECTED in a following tick, no reset.
    let garbage = find(&lines, answer, "malformed frame sent", |l| is(l, "tx", "corrupt"));
    let rej = find(&lines, garbage, "tick with CMD_REJECTED", rejected);
    assert_eq!(lines[rej]["status_names"], serde_json::json!(["CMD_REJECTED"]));
    assert!(!lines[garbage..rej].iter().any(|l| is(l, "rx", "hello")), "{out}");

    // Another Reset: SetConfig stored X in EEPROM, the rest is back to the default.
    let reset2 = find(&lines, rej, "second Reset", |l| is(l, "tx", "reset") && l["magic"] == 0xA5);
    let hello2 = find(&lines, reset2, "second hello", |l| is(l, "rx", "hello"));
    assert_eq!(u(&lines[hello2], "calib_source"), u64::from(config_source::EEPROM), "{}", lines[hello2]);
    let config2 = &lines[hello2 + 1];
    assert!(is(config2, "rx", "config"), "{config2}");
    assert_eq!(u(config2, "source"), u64::from(config_source::EEPROM));
    assert_eq!(config2["x"], a["x"]);
    assert_eq!(config2["landing_m"], config["landing_m"]);
    // Tick times are seq × period, decoded from the document's offsets.
    for t in lines[hello2..].iter().filter(|l| is(l, "rx", "tick")) {
        assert_eq!(u(t, "t_us"), u(t, "seq") * 100_000, "{t}");
        assert_eq!(t["health_names"], serde_json::json!(poda_proto::dev::NAMES), "{t}");
    }
}
