//! `hil` fails loudly (issue 9): every exit code means what it says, at the
//! process boundary. 0 = checked and clean, 1 = findings (the rule named),
//! 2 = could not run.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{BufRead, Read, Write};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn hil(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hil")).args(args).output().expect("run hil")
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn tmp() -> &'static Path {
    Path::new(env!("CARGO_TARGET_TMPDIR"))
}

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(rel)
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {}", text(o)))
}

fn rules(v: &serde_json::Value) -> Vec<String> {
    v["verdict"]["rules"].as_array().unwrap().iter().map(|r| r.as_str().unwrap().to_string()).collect()
}

/// The PODA firmware with a patch in main.c.
fn patched(name: &str, from: &str, to: &str) -> PathBuf {
    poda_runner::firmware::build_patched(
        tmp(),
        name,
        10,
        &[poda_runner::firmware::Patch { file: "src/main.c", from, to }],
    )
    .unwrap()
}

#[test]
fn a_clean_run_says_so_and_names_no_rule() {
    let out = hil(&["run", "--json", "--duration", "3"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let v = json(&out);
    assert_eq!(v["verdict"]["status"], "clean");
    assert!(v["verdict"]["checked"].as_u64().unwrap() >= 25, "{v}");
    assert!(rules(&v).is_empty());
}

#[test]
fn a_firmware_that_hangs_after_20_ticks_is_a_stall_with_its_pc() {
    let elf = patched(
        "hang-after-20",
        "        seq++;\n",
        // The watchdog off: a hang it cannot see (the stall detector's case).
        "        seq++;\n        if (seq == 20) {\n            wdt_disable();\n            for (;;)\n                __asm__ volatile(\"\");\n        }\n",
    );
    let out = hil(&["run", "--elf", elf.to_str().unwrap(), "--duration", "10", "--json"]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let v = json(&out);
    assert_eq!(v["tick_frames"], 20);
    assert_eq!(rules(&v), ["stall"], "{v}");
    let f = &v["verdict"]["findings"][0];
    assert!(f["data"]["pc"].as_u64().unwrap() > 0);
    assert!(f["message"].as_str().unwrap().contains("PC 0x"), "{f}");
    // Stopped at the stall, not run to the end.
    assert!(v["virtual_seconds"].as_f64().unwrap() < 4.0, "{v}");
    // The human form names the rule too.
    let out = hil(&["run", "--elf", elf.to_str().unwrap(), "--duration", "10"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out).contains("verdict: FINDINGS (stall)"), "{}", text(&out));
}

#[test]
fn hello_then_an_endless_loop_checks_nothing_and_says_so() {
    // The watchdog off, as for a hang it cannot see.
    let elf = patched(
        "hello-then-loop",
        "    tick_start();\n",
        "    wdt_disable();\n    for (;;)\n        __asm__ volatile(\"\");\n",
    );
    let out = hil(&["run", "--elf", elf.to_str().unwrap(), "--duration", "5", "--json"]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let v = json(&out);
    assert_eq!(v["tick_frames"], 0);
    let r = rules(&v);
    assert!(r.contains(&"stall".to_string()) && r.contains(&"nothing_checked".to_string()), "{r:?}");
}

#[test]
fn a_run_too_short_for_one_tick_is_not_a_pass() {
    let out = hil(&["run", "--duration", "1e-9", "--json"]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert_eq!(rules(&json(&out)), ["nothing_checked"]);
}

#[test]
fn a_stack_overflow_is_reported_with_pc_sp_and_time_not_a_signal() {
    // Recurse without end once 20 ticks have gone out.
    let elf2 = poda_runner::firmware::build_patched(
        tmp(),
        "stack-overflow-20",
        10,
        &[
            poda_runner::firmware::Patch {
                file: "src/main.c",
                from: "int main(void)\n{",
                to: "static int __attribute__((noinline)) deep(int n)\n{\n    volatile char pad[32];\n    pad[0] = (char)n;\n    return n > 30000 ? 0 : deep(n + 1) + pad[0];\n}\n\nint main(void)\n{",
            },
            poda_runner::firmware::Patch {
                file: "src/main.c",
                from: "        seq++;\n",
                to: "        seq++;\n        if (seq == 20)\n            seq += (uint32_t)deep(0);\n",
            },
        ],
    )
    .unwrap();
    let out = hil(&["run", "--elf", elf2.to_str().unwrap(), "--duration", "10"]);
    assert_eq!(out.status.code(), Some(2), "{:?} {}", out.status, text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("stack overflow") && err.contains("SP 0x") && err.contains("PC 0x"), "{err}");
    assert!(err.contains(" s (cycle"), "virtual time: {err}");
    assert!(err.contains("the end of .data/.bss"), "caught at the data, not the I/O space: {err}");
    let out =
        hil(&["sim", "--elf", elf2.to_str().unwrap(), "--uart-out", "/dev/null", "--speed", "0", "--duration", "10"]);
    assert_eq!(out.status.code(), Some(2), "{:?} {}", out.status, text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("stack overflow"), "{}", text(&out));
}

#[test]
fn truncated_and_foreign_elfs_are_clear_errors() {
    let good = std::fs::read(poda_runner::firmware::default_elf()).unwrap();
    for (name, bytes) in [
        ("half.elf", good[..good.len() / 2].to_vec()),
        ("header.elf", good[..40].to_vec()),
        ("cut-late.elf", good[..good.len() - 100].to_vec()),
        ("text.elf", b"#!/bin/sh\necho not firmware\n".to_vec()),
    ] {
        let p = tmp().join(name);
        std::fs::write(&p, &bytes).unwrap();
        let out = hil(&["run", "--elf", p.to_str().unwrap(), "--duration", "1"]);
        assert_eq!(out.status.code(), Some(2), "{name}: {}", text(&out));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(name) && err.contains("cannot load firmware"), "{name}: {err}");
    }
}

#[test]
fn bad_numbers_are_usage_errors_not_panics() {
    for args in [
        &["board", "--tcp", "127.0.0.1:9", "--duration", "-1"][..],
        &["board", "--tcp", "127.0.0.1:9", "--duration", "NaN"],
        &["board", "--tcp", "127.0.0.1:9", "--hello-timeout", "-5"],
        &["board", "--tcp", "127.0.0.1:9", "--hello-timeout", "inf"],
        &["record", "--tcp", "127.0.0.1:9", "-o", "x.mcap", "--duration", "nan"],
        &["run", "--duration", "-3"],
        &["run", "--silent-from", "bmp280=nan"],
        &["run", "--silent-from", "bmp280=-5"],
        &["sim", "--uart-out", "-", "--speed", "1e-9"],
        &["sim", "--uart-out", "-", "--speed", "-2"],
        &["sim", "--uart-out", "-", "--duration", "0"],
    ] {
        let out = hil(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
        let t = text(&out);
        assert!(!t.contains("panicked") && (t.contains("must be") || t.contains("seconds")), "{args:?}: {t}");
    }
}

#[test]
fn recording_onto_the_input_or_an_unwritable_path_fails_before_the_run() {
    let v = tmp().join("input-vector.mcap");
    std::fs::copy(repo("vectors/takeoff-climb.mcap"), &v).unwrap();
    let before = std::fs::read(&v).unwrap();
    let out = hil(&["run", v.to_str().unwrap(), "--record", v.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("refusing to record onto the input"), "{}", text(&out));
    assert_eq!(std::fs::read(&v).unwrap(), before, "the input is untouched");
    let out = hil(&["run", "--record", "/nonexistent-dir/run.mcap", "--duration", "1000"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out).contains("/nonexistent-dir"), "{}", text(&out));
}

/// A fake board on loopback TCP: `serve` gets the accepted socket; the
/// listener's address is returned with the thread.
fn peer(serve: impl FnOnce(std::net::TcpStream) + Send + 'static) -> (String, std::thread::JoinHandle<()>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let h = std::thread::spawn(move || {
        let (sock, _) = listener.accept().unwrap();
        serve(sock);
    });
    (addr, h)
}

/// Waits for the other side to close (the hil process ending).
fn until_closed(mut sock: std::net::TcpStream) {
    let mut buf = [0u8; 256];
    while matches!(sock.read(&mut buf), Ok(n) if n > 0) {}
}

fn hello() -> Vec<u8> {
    let h = poda_proto::Hello { proto_version: poda_proto::PROTO_VERSION, tick_hz: 10, ..Default::default() };
    // A delimiter first, as the firmware sends: the host decoder joins mid-stream.
    [vec![0u8], poda_proto::Frame::Hello(h).to_wire()].concat()
}

#[test]
fn board_with_only_corrupt_frames_exits_1_and_says_why() {
    let (addr, h) = peer(|mut s| {
        for k in 0..61u8 {
            s.write_all(&[0x05, 0x11, k, 0x22, 0x33, 0x00]).unwrap();
        }
        until_closed(s);
    });
    let out = hil(&["board", "--tcp", &addr, "--hello-timeout", "2", "--json"]);
    h.join().unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let r = rules(&json(&out));
    assert!(r.contains(&"no_hello".into()) && r.contains(&"corrupt_frames".into()), "{r:?}");
    assert!(text(&out).contains("baud rate"), "the likeliest reason: {}", text(&out));
}

#[test]
fn board_whose_peer_closes_at_once_could_not_run() {
    let (addr, h) = peer(drop);
    let out = hil(&["board", "--tcp", &addr, "--duration", "5", "--json"]);
    h.join().unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let r = rules(&json(&out));
    assert!(r.contains(&"stream_lost".into()) && r.contains(&"no_hello".into()), "{r:?}");
}

#[test]
fn board_closed_after_its_hello_is_the_same_as_a_vanished_port() {
    let (addr, h) = peer(|mut s| {
        s.write_all(&hello()).unwrap();
    });
    let out = hil(&["board", "--tcp", &addr, "--duration", "5", "--json"]);
    h.join().unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(rules(&json(&out)).contains(&"stream_lost".into()));
}

#[test]
fn board_quiet_after_its_hello_is_a_stall() {
    let (addr, h) = peer(|mut s| {
        s.write_all(&hello()).unwrap();
        until_closed(s);
    });
    let out = hil(&["board", "--tcp", &addr, "--duration", "3", "--json"]);
    h.join().unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let v = json(&out);
    let r = rules(&v);
    assert!(r.contains(&"stall".into()) && r.contains(&"nothing_checked".into()), "{r:?}");
    assert_eq!(v["protocol_version"], poda_proto::PROTO_VERSION);
}

#[test]
fn board_stopped_by_ctrl_c_before_any_hello_is_not_a_pass() {
    let (accepted_tx, accepted_rx) = std::sync::mpsc::channel();
    let (addr, h) = peer(move |s| {
        accepted_tx.send(()).unwrap();
        until_closed(s);
    });
    let child = Command::new(env!("CARGO_BIN_EXE_hil"))
        .args(["board", "--tcp", &addr, "--hello-timeout", "600", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The handler is installed before connecting: once connected, Ctrl-C is handled.
    accepted_rx.recv().unwrap();
    let _ = Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    let out = child.wait_with_output().unwrap();
    h.join().unwrap();
    assert_eq!(out.status.code(), Some(1), "{:?} {}", out.status, text(&out));
    let r = rules(&json(&out));
    assert!(r.contains(&"no_hello".into()) && r.contains(&"nothing_checked".into()), "{r:?}");
}

/// `hil sim --pty` of the injection build, and `hil board --inject` on it:
/// every injected tick answered and checked. Were `--inject` ignored, the
/// injection build would send no tick at all.
#[test]
fn board_inject_drives_the_injection_build_through_a_pty() {
    let inject_elf = poda_runner::firmware::inject_elf();
    let mut sim = Command::new(env!("CARGO_BIN_EXE_hil"))
        .args(["sim", "--pty", "--elf", inject_elf.to_str().unwrap(), "--duration", "600", "--speed", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufReader::new(sim.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let path = line.trim().to_string();
    let vector = repo("vectors/takeoff-climb.mcap");
    let out = hil(&[
        "board",
        "--port",
        &path,
        "--inject",
        vector.to_str().unwrap(),
        "--duration",
        "4",
        "--hello-timeout",
        "20",
        "--json",
    ]);
    let _ = sim.kill();
    let _ = sim.wait();
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let v = json(&out);
    assert_eq!(v["injected"], 40, "{v}");
    assert_eq!(v["tick_frames"], 40, "{v}");
    assert_eq!(v["ticks_checked"], 40, "{v}");
    assert_eq!(v["divergences"], 0);
    assert_eq!(v["verdict"]["status"], "clean");

    let out = hil(&["board", "--port", &path, "--inject", "/nonexistent/v.mcap"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out).contains("/nonexistent/v.mcap"), "{}", text(&out));
}

/// The records of an MCAP file: (opcode, offset of the record, body length).
fn records(bytes: &[u8]) -> Vec<(u8, usize, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        out.push((bytes[at], at, len));
        if bytes[at] == 0x02 {
            break; // footer
        }
        at += 9 + len;
    }
    out
}

#[test]
fn a_chunk_claiming_gigabytes_is_refused_before_decompression() {
    let mut bytes = std::fs::read(repo("vectors/takeoff-climb.mcap")).unwrap();
    let (_, at, _) = *records(&bytes).iter().find(|r| r.0 == 0x06).expect("a chunk");
    // Chunk body: start, end, uncompressed_size, ...: claim 3 GiB.
    bytes[at + 9 + 16..at + 9 + 24].copy_from_slice(&(3u64 << 30).to_le_bytes());
    // The data section CRC (DataEnd) off: legal MCAP, and the size check must not rely on it.
    let (_, de, _) = *records(&bytes).iter().find(|r| r.0 == 0x0F).expect("data end");
    bytes[de + 9..de + 13].copy_from_slice(&[0; 4]);
    let p = tmp().join("bomb.mcap");
    std::fs::write(&p, &bytes).unwrap();
    let out = hil(&["run", p.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bomb.mcap") && err.contains("3221225472 bytes uncompressed"), "{err}");
}

#[test]
fn a_timestamp_centuries_away_is_refused_not_run() {
    use poda_vectors::mcap_format::{read_file, VectorWriter, SENSOR_TOPICS};
    let v = read_file(&repo("vectors/takeoff-climb.mcap")).unwrap();
    let p = tmp().join("far-future.mcap");
    let mut w = VectorWriter::new(std::io::Cursor::new(Vec::new()), &p).unwrap();
    w.write_meta(&v.meta).unwrap();
    w.write_tracks(&v.tracks).unwrap();
    let last = v.tracks.accel.samples().last().unwrap().1;
    w.write_json(SENSOR_TOPICS[0], 1 << 63, &last).unwrap();
    std::fs::write(&p, w.finish().unwrap().into_inner()).unwrap();
    let out = hil(&["run", p.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("far-future.mcap") && err.contains("limited to 24 h"), "{err}");
}

/// Tick messages a streaming reader gets from a (possibly unfinished) MCAP.
fn streamed_ticks(path: &Path) -> usize {
    let Ok(bytes) = std::fs::read(path) else { return 0 };
    let Ok(stream) = mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into()) else {
        return 0;
    };
    stream.map_while(Result::ok).filter(|m| m.channel.topic == "/telemetry/tick").count()
}

/// `hil run --record` on a run far longer than the test: started, waited
/// on until the recording holds 30 ticks, then signalled.
fn recording_run(name: &str) -> (std::process::Child, PathBuf) {
    let rec = tmp().join(name);
    let _ = std::fs::remove_file(&rec);
    let mut child = Command::new(env!("CARGO_BIN_EXE_hil"))
        .args(["run", repo("vectors/takeoff-climb.mcap").to_str().unwrap(), "--duration", "100000", "--json"])
        .arg("--record")
        .arg(&rec)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Bounded by the run's 100000 virtual seconds; 30 ticks come after 3.
    while streamed_ticks(&rec) < 30 {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("hil run ended ({status}) before recording 30 ticks");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    (child, rec)
}

#[test]
fn run_record_streams_and_stays_valid_after_ctrl_c() {
    let (child, rec) = recording_run("run-ctrl-c.mcap");
    let _ = Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(2), "interrupted: could not run to the end; {}", text(&out));
    assert!(rules(&json(&out)).contains(&"interrupted".into()));
    let v = poda_vectors::mcap_format::read_file(&rec).expect("a valid MCAP after Ctrl-C");
    assert!(v.other_channels["/telemetry/tick"] >= 30, "{:?}", v.other_channels);
    assert!(!v.tracks.accel.is_empty());
}

#[test]
fn run_record_is_readable_by_a_streaming_reader_after_sigkill() {
    let (mut child, rec) = recording_run("run-kill.mcap");
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(status.code().is_none(), "killed: {status:?}");
    assert!(streamed_ticks(&rec) >= 30);
}

#[test]
fn an_os_error_is_printed_once() {
    let out = hil(&["run", "/nonexistent-vector.mcap"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
}

#[test]
fn a_crc_less_vector_gets_a_warning() {
    let mut bytes = std::fs::read(repo("vectors/takeoff-climb.mcap")).unwrap();
    for (op, at, _) in records(&bytes) {
        match op {
            0x06 => bytes[at + 9 + 24..at + 9 + 28].copy_from_slice(&[0; 4]), // chunk: uncompressed_crc
            0x0F => bytes[at + 9..at + 13].copy_from_slice(&[0; 4]),          // data end: data_section_crc
            _ => {}
        }
    }
    let p = tmp().join("crc-less.mcap");
    std::fs::write(&p, &bytes).unwrap();
    let out = hil(&["run", p.to_str().unwrap(), "--duration", "1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("warning") && err.contains("crc-less.mcap") && err.contains("no CRCs"), "{err}");
    // The shipped file, with its CRCs, gets none.
    let out = hil(&["run", repo("vectors/takeoff-climb.mcap").to_str().unwrap(), "--duration", "1"]);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("no CRCs"));
}

#[test]
fn a_scenario_attitude_of_1e30_degrees_is_refused() {
    let toml = tmp().join("tilted.toml");
    std::fs::write(&toml, "name = \"tilted\"\n[mission.static]\natt_deg = [1e30, 0.0, 0.0]\nhold_s = 2.0\n").unwrap();
    let out = hil(&["gen", toml.to_str().unwrap(), "-o", tmp().join("tilted.mcap").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("tilted.toml") && err.contains("att_deg[0]"), "{err}");
}

/// A recording replayed on a firmware that hangs after 20 ticks: the stall
/// and the recorded ticks not reached are both findings (was: exit 0).
#[test]
fn replaying_a_recording_on_a_hanging_firmware_is_not_a_pass() {
    let rec = tmp().join("replay-source.mcap");
    let out = hil(&["run", "--duration", "5", "--record", rec.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let elf = patched(
        "hang-after-20-replay",
        "        seq++;\n",
        // The watchdog off: a hang it cannot see (the stall detector's case).
        "        seq++;\n        if (seq == 20) {\n            wdt_disable();\n            for (;;)\n                __asm__ volatile(\"\");\n        }\n",
    );
    let out = hil(&["run", rec.to_str().unwrap(), "--elf", elf.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let r = rules(&json(&out));
    assert!(r.contains(&"stall".into()) && r.contains(&"replay_mismatch".into()), "{r:?}");
}
