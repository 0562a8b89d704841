//! Lost frames on the line (docs/architecture.md, "Resuming after lost
//! frames"): a virtual board whose line drops every 50th frame
//! (`hil sim --drop-every 50`), checked by `hil board` over a pty and over
//! TCP. The check resumes from the firmware's State frames after each gap:
//! at least 95 % of the received ticks checked, bit for bit, every gap
//! reported, and the exit code says whether gaps were allowed.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::io::{Read, Write};
use std::process::{Command, Stdio};

/// The tests here run their virtual boards one test at a time: each needs
/// its simulations at 16x real time for its sessions' tick counts, and side
/// by side on two loaded cores they fell behind (136 ticks in 2 s where 150
/// are needed, in a CI run).
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

fn hil(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hil")).args(args).output().expect("run hil")
}

/// `hil board --json`'s ticks received, checked and unchecked.
fn tick_counts(v: &serde_json::Value) -> (u64, u64, u64) {
    let n = |k: &str| v[k].as_u64().unwrap_or_else(|| panic!("no {k}: {v}"));
    (n("ticks_received"), n("ticks_checked"), n("ticks_unchecked"))
}

/// The `hil board --json` object, after the checks every lossy session must pass.
fn lossy_session_checked(out: &std::process::Output) -> serde_json::Value {
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!("{e}: {}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
    });
    let received = v["ticks_received"].as_u64().unwrap();
    let checked = v["ticks_checked"].as_u64().unwrap();
    assert!(received >= 150, "{v}");
    assert_eq!(v["divergences"], 0, "{v}");
    assert_eq!(v["check_errors"].as_array().unwrap().len(), 0, "{v}");
    assert!(checked * 100 >= received * 95, "{checked} of {received} ticks checked: {v}");
    // Every 50th frame dropped, 50 frames being about 33 ticks and 17 State
    // frames (one every 2 ticks): a gap per 50 ticks or so (a dropped State
    // frame loses no tick), each reported with what it cost, and resumed.
    let gaps = v["gaps"].as_array().unwrap();
    assert!(gaps.len() >= 2 && gaps.len() as u64 * 100 >= received, "{} gaps over {received} ticks: {v}", gaps.len());
    assert!(gaps.len() as u64 * 25 <= received + 50, "{} gaps over {received} ticks: {v}", gaps.len());
    let lost: u64 = gaps.iter().map(|g| g["lost"].as_u64().unwrap()).sum();
    let missing = v["missing_ticks"].as_u64().unwrap() - v["missing_before_hello"].as_u64().unwrap();
    assert_eq!(lost, missing, "every tick missing since the hello is in a gap: {v}");
    assert_eq!(lost, v["ticks_lost"].as_u64().unwrap());
    for g in gaps {
        // from is null when the first ticks after a boot were lost.
        let (from, to) = (g["from"].as_i64().unwrap_or(-1), g["to"].as_i64().unwrap());
        assert!(to > from && g["lost"].as_u64().unwrap() >= 1, "{g}");
        assert!(g["unchecked"].as_u64().unwrap() <= 2, "one frame lost costs at most the State period: {g}");
    }
    let unchecked: u64 = gaps.iter().map(|g| g["unchecked"].as_u64().unwrap()).sum();
    assert_eq!(checked + unchecked, received, "{v}");
    assert!(v["states_checked"].as_u64().unwrap() > 0, "in step, State frames are checked too: {v}");
    v
}

#[test]
fn board_resumes_after_every_gap_on_a_lossy_pty() {
    let _line = one_at_a_time();
    // Sessions on two virtual boards side by side (they wait on the line,
    // not on the CPU); the second session on the first board joins it
    // mid-stream, as a ground station plugged into a flying board does.
    let board = |sessions: &'static [(&'static str, &'static [&'static str])]| {
        std::thread::spawn(move || {
            let (mut sim, path) =
                common::sim_pty(&["--pty", "--duration", "120", "--speed", "16", "--drop-every", "50"]);
            let outs: Vec<_> = sessions
                .iter()
                .map(|(seconds, extra)| {
                    let mut args = vec!["board", "--port", &path, "--duration", seconds, "--hello-timeout", "60"];
                    args.extend(*extra);
                    hil(&args)
                })
                .collect();
            let _ = sim.kill();
            let _ = sim.wait();
            outs
        })
    };
    // 2 s at 16x real time: about 320 ticks (150 are needed). The session
    // that joins mid-stream waits 1.5 s for a hello, then resets the board,
    // and again 1.5 s later if the line lost the new hello (or resets at
    // once if it lost the Config frame after it): 4.5 s leaves 1 s of
    // ticks after a second reset.
    let first = board(&[("2", &["--json"]), ("4.5", &["--allow-gaps"])]);
    let second = board(&[("2", &["--json", "--allow-gaps"])]);
    let (mut first, mut second) = (first.join().unwrap(), second.join().unwrap());
    let (human, strict, allowed) = (first.pop().unwrap(), first.pop().unwrap(), second.pop().unwrap());

    // Without --allow-gaps a lost tick is a finding, though everything was resumed.
    let v = lossy_session_checked(&strict);
    assert_eq!(strict.status.code(), Some(1), "{v}");
    let rules: Vec<&str> = v["verdict"]["rules"].as_array().unwrap().iter().map(|r| r.as_str().unwrap()).collect();
    assert_eq!(rules, ["missing_ticks"], "{v}");

    // With it, a session whose every gap was resumed from is clean.
    let v = lossy_session_checked(&allowed);
    assert!(allowed.status.success(), "{v}\n{}", String::from_utf8_lossy(&allowed.stderr));
    assert_eq!(v["verdict"]["status"], "clean", "{v}");

    let text = String::from_utf8_lossy(&human.stdout);
    assert!(human.status.success(), "{text}");
    assert!(text.contains("gaps: ") && text.contains("resumed from the State frame of tick"), "{text}");
}

#[test]
fn a_boot_whose_config_frame_was_lost_is_asked_for_it_and_then_checked() {
    let _line = one_at_a_time();
    // The line loses frame 2, the boot's Config frame (after the hello):
    // the reference cannot start, so hil board asks the board for it
    // (GetConfig; no reset: a board in flight goes on), and the check
    // resumes from the next State frame; checking having started again,
    // the session is clean with --allow-gaps (without it the unchecked
    // ticks are a finding: verdict's unit test `a_lost_config_is_uncheckable`).
    let (mut sim, path) = common::sim_pty(&["--pty", "--duration", "120", "--speed", "16", "--drop-frame", "2"]);
    let out = hil(&["board", "--port", &path, "--duration", "2", "--hello-timeout", "60", "--json", "--allow-gaps"]);
    let _ = sim.kill();
    let _ = sim.wait();
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stderr)));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("came without its Config frame") && stderr.contains("asked the board for it (GetConfig)"),
        "{stderr}"
    );
    assert!(!stderr.contains("asked the board to reset"), "{stderr}");
    assert_eq!(v["resets"], 0, "{v}");
    let lost = v["lost_configs"].as_array().unwrap();
    assert_eq!(lost.len(), 1, "{v}");
    assert_eq!((&lost[0]["seq"], &lost[0]["recovered"]), (&serde_json::json!(0), &serde_json::json!(true)), "{v}");
    let (received, checked, unchecked) = tick_counts(&v);
    // Unchecked: the ticks before the answer, and those until its State frame.
    let before = lost[0]["ticks"].as_u64().unwrap();
    assert!(before >= 1 && unchecked >= before && unchecked <= before + 2, "{v}");
    assert!(checked >= 150 && checked + unchecked == received && v["divergences"] == 0, "{v}");
    assert!(out.status.success() && v["verdict"]["rules"].as_array().unwrap().is_empty(), "{v}");
}

#[test]
fn a_session_that_joins_a_running_board_checks_it_without_a_reset() {
    let _line = one_at_a_time();
    // The first session sees the boot; the second opens the port on the
    // board as it runs (a ground station plugged into a flying board): no
    // hello on the line, so hil board asks for it (GetConfig with hello),
    // the board sends it again with its next tick's seq and its Config
    // frame, and goes on; the check starts from the next State frame.
    let (mut sim, path) = common::sim_pty(&["--pty", "--duration", "120", "--speed", "16"]);
    // 1.5 s before the ask, then 1 s of ticks (about 160 at 16x; fewer on
    // a loaded machine, where the simulation falls behind).
    let first = hil(&["board", "--port", &path, "--duration", "0.5", "--hello-timeout", "60", "--json"]);
    let joined = hil(&["board", "--port", &path, "--duration", "2.5", "--hello-timeout", "60", "--json", "--no-reset"]);
    // A recording must start at a boot (its replay boots the firmware): for
    // it the running board is reset, and the replay reproduces it.
    let rec = std::env::temp_dir().join(format!("poda-join-{}.mcap", std::process::id()));
    let recorded =
        hil(&["record", "--port", &path, "-o", rec.to_str().unwrap(), "--duration", "2.5", "--hello-timeout", "60"]);
    let _ = sim.kill();
    let _ = sim.wait();
    let parse = |o: &std::process::Output| -> serde_json::Value {
        serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stderr)))
    };
    let (a, v) = (parse(&first), parse(&joined));
    assert!(first.status.success() && a["joined_at"].is_null(), "{a}");
    let stderr = String::from_utf8_lossy(&joined.stderr);
    assert!(
        stderr.contains("asked the board for it (GetConfig") && stderr.contains("joined the running board at tick"),
        "{stderr}"
    );
    assert!(!stderr.contains("asked the board to reset"), "{stderr}");
    assert_eq!(v["resets"], 0, "{v}");
    let at = v["joined_at"].as_u64().unwrap_or_else(|| panic!("{v}"));
    assert!(at > 20, "the board had run the first session's ticks: {v}");
    let (received, checked, unchecked) = tick_counts(&v);
    // Unchecked: the tick before the first State frame after the hello.
    assert!(unchecked <= 2 && checked >= 50 && checked + unchecked == received, "{v}");
    assert!(v["states_checked"].as_u64().unwrap() >= 20 && v["divergences"] == 0, "{v}");
    assert!(v["lost_configs"].as_array().unwrap().is_empty() && v["gaps"].as_array().unwrap().is_empty(), "{v}");
    assert!(joined.status.success() && v["verdict"]["rules"].as_array().unwrap().is_empty(), "{v}");

    let stderr = String::from_utf8_lossy(&recorded.stderr);
    assert!(recorded.status.success(), "{stderr}");
    assert!(stderr.contains("asked the board to reset") && !stderr.contains("GetConfig"), "{stderr}");
    let replay = hil(&["run", rec.to_str().unwrap(), "--json"]);
    let r: serde_json::Value = serde_json::from_slice(&replay.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&replay.stderr)));
    assert!(replay.status.success() && r["divergences"] == 0, "{r}");
    std::fs::remove_file(&rec).ok();
}

#[test]
fn board_resumes_after_every_gap_over_tcp() {
    let _line = one_at_a_time();
    // The ESP8266 bridge's transport: the virtual board's bytes, one frame
    // in 50 dropped, relayed to a TCP client (hil board --tcp).
    let mut sim = Command::new(env!("CARGO_BIN_EXE_hil"))
        .args(["sim", "--uart-out", "-", "--duration", "120", "--speed", "16", "--drop-every", "50"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("hil sim");
    let mut board_out = sim.stdout.take().unwrap();
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let relay = std::thread::spawn(move || {
        let (mut sock, _) = listener.accept().unwrap();
        let mut buf = [0u8; 4096];
        loop {
            match board_out.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => {
                    if sock.write_all(&buf[..n]).is_err() {
                        break; // hil board is done
                    }
                }
            }
        }
    });
    let out = hil(&["board", "--tcp", &addr, "--duration", "2", "--hello-timeout", "60", "--json", "--allow-gaps"]);
    let _ = sim.kill();
    let _ = sim.wait();
    relay.join().unwrap();
    let v = lossy_session_checked(&out);
    assert!(out.status.success(), "{v}\n{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn drop_every_takes_no_nonsense() {
    let out = hil(&["sim", "--uart-out", "/dev/null", "--drop-every", "1", "--duration", "1"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--drop-every") && !err.contains("panicked"), "{err}");
}
