//! The board path without a board: the simulated firmware's USART is
//! bridged to a pseudo-terminal (poda_runner::bridge), and the real serial
//! code reads the other end, exactly as it would a USB port: serialport
//! for the session on its own, tokio-serial for the board path's live loop.
//! Live check, recording, and the recording replayed under simavr.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_runner::bridge::{serve, BridgeConfig};
use poda_runner::live::{LiveSession, TickRecorder};
use poda_runner::synthetic::Hover;
use poda_runner::vector::VectorSource;
use poda_runner::{firmware, run, RunConfig};
use serialport::SerialPort;
use std::io::Read;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Runs a board-path future (tokio-serial on the pty) on the board path's runtime.
fn block<F: std::future::Future>(f: F) -> F::Output {
    poda_runner::live::runtime().unwrap().block_on(f)
}

/// Starts a virtual board on a pty; returns the slave's path, the stop
/// flag, the thread, and the pty's slave end (kept open so no byte is lost
/// before the test opens the path).
fn virtual_board(seconds: f64) -> (String, Arc<AtomicBool>, std::thread::JoinHandle<()>, serialport::TTYPort) {
    virtual_board_with(firmware::default_elf(), seconds)
}

fn virtual_board_with(
    elf: std::path::PathBuf,
    seconds: f64,
) -> (String, Arc<AtomicBool>, std::thread::JoinHandle<()>, serialport::TTYPort) {
    let (mut master, slave) = serialport::TTYPort::pair().expect("pty pair");
    let path = slave.name().expect("slave path");
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = stop.clone();
    let handle = std::thread::spawn(move || {
        let mut input = master.try_clone_native().expect("clone");
        input.set_timeout(Duration::from_millis(0)).ok();
        let config = BridgeConfig { elf, duration_ns: Some((seconds * 1e9) as u64), speed: 0.0, eeprom: None };
        let source = Hover { duration_s: seconds, ..Hover::default() };
        let _ = serve(&config, &source, &mut master, Some(&mut input), &|| stop2.load(Ordering::Relaxed));
    });
    (path, stop, handle, slave)
}

#[test]
fn live_check_record_and_replay_through_a_pseudo_terminal() {
    let (path, stop, handle, _slave) = virtual_board(12.0);
    let mut port = serialport::new(&path, 1_000_000).timeout(Duration::from_millis(200)).open().expect("open the pty");
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let rec = dir.join("pty-recording.mcap");
    let mut live = LiveSession::new();
    live.record_to(TickRecorder::create(&rec, &format!("virtual board on {path}")).unwrap());
    let started = Instant::now();
    let mut buf = [0u8; 1024];
    let mut mirror = poda_proto::Decoder::mid_stream();
    let mut live_ticks = Vec::new();
    while live.stats().tick_frames < 100 && started.elapsed() < Duration::from_secs(60) {
        match port.read(&mut buf) {
            Ok(n) => {
                live.push(&buf[..n], started.elapsed().as_nanos() as u64);
                mirror.push(&buf[..n]);
                for e in mirror.by_ref() {
                    if let poda_proto::Event::Frame(poda_proto::Frame::Tick(t)) = e {
                        live_ticks.push(t);
                    }
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(e) => panic!("read: {e}"),
        }
    }
    stop.store(true, Ordering::Relaxed);
    drop(port);
    handle.join().unwrap();
    let stats = live.stats();
    assert!(stats.tick_frames >= 100, "{stats:?}");
    assert_eq!(stats.corrupt_frames, 0);
    assert_eq!(live.hello().unwrap().present, poda_proto::dev::ALL);
    let report = live.finish().unwrap();
    assert!(report.clean(), "{:#?}", report.first);
    assert!(report.ticks_checked >= 100);

    // The recording replays under simavr: the simulated firmware computes
    // the board's estimates bit for bit (the checker, fed the replayed
    // frames, finds nothing; and the recorded ticks equal the replayed ones).
    let source = VectorSource::open(&rec).expect("the recording is a valid vector");
    let config = RunConfig::new(firmware::default_elf(), source.vector.duration_ns() + 500_000_000);
    let replay = run(&config, &source).expect("replay");
    assert!(replay.check.clean(), "{:#?}", replay.check.first);
    assert!(replay.ticks.len() + 1 >= live_ticks.len(), "{} replayed, {} live", replay.ticks.len(), live_ticks.len());
    // The recording carries the board's tick frames: the comparison `hil run rec.mcap` makes.
    let recorded = source.recorded_ticks().unwrap();
    assert_eq!(recorded, live_ticks);
    let cmp = poda_runner::vector::compare_replay(&recorded, &replay.ticks);
    assert_eq!((cmp.mismatch_count, cmp.missing), (0, 0), "{:?}", cmp.mismatches);
    for (k, (a, b)) in live_ticks.iter().zip(&replay.ticks).enumerate() {
        assert_eq!(
            poda_reference::estimator::Outputs::of_tick(a),
            poda_reference::estimator::Outputs::of_tick(&b.frame),
            "tick {k} estimates"
        );
        assert_eq!(
            (a.accel, a.gyro, a.mag, a.baro_adc_p, a.lidar_cm),
            (b.frame.accel, b.frame.gyro, b.frame.mag, b.frame.baro_adc_p, b.frame.lidar_cm),
            "tick {k} raw"
        );
    }
}

#[test]
fn the_port_vanishing_mid_run_is_reported_and_the_recording_stays_valid() {
    let (path, stop, handle, slave) = virtual_board(600.0);
    let rec = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("vanished.mcap");
    let mut live = LiveSession::new();
    live.record_to(TickRecorder::create(&rec, "vanishing pty").unwrap());
    // Unplug after a second: the board side of the pty goes away.
    let unplug = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(1000));
        stop.store(true, Ordering::Relaxed);
        handle.join().unwrap();
        drop(slave);
    });
    let opts = poda_runner::live::LiveOptions {
        name: path.clone(),
        duration: Some(Duration::from_secs(20)),
        hello_timeout: Duration::from_secs(10),
        join: true,
        reset: true,
    };
    let o = block(async {
        let mut port = poda_runner::live::open_serial(&path, 1_000_000).unwrap();
        poda_runner::live::live_loop(&mut port, None, live, &opts, &|| false, &mut |_, _| {}).await
    })
    .unwrap();
    unplug.join().unwrap();
    let msg = o.stream_error.clone().or_else(|| o.notes.last().cloned()).expect("the end is reported");
    assert!(msg.contains(&path), "{msg}");
    assert!(o.elapsed < Duration::from_secs(15), "no hang: {:?}", o.elapsed);
    let ticks = o.session.stats().tick_frames;
    assert!(ticks > 5, "{ticks}");
    o.session.finish().unwrap();
    // The recording is a valid vector up to the last frame.
    let v = VectorSource::open(&rec).expect("valid MCAP after the unplug");
    assert!(v.vector.tracks.accel.len() as u64 + 1 >= ticks, "{} samples, {ticks} ticks", v.vector.tracks.accel.len());
}

/// Against a real board: ignored (not passed) unless asked for, with
/// PODA_BOARD_PORT naming its port.
#[test]
#[ignore = "needs a real board: PODA_BOARD_PORT=/dev/ttyACM0 cargo test --test board_pty -- --ignored"]
fn real_board_if_one_is_attached() {
    let port = std::env::var("PODA_BOARD_PORT")
        .expect("set PODA_BOARD_PORT=/dev/ttyACM0 (a Mega flashed with `hil flash`) to run the real-board test");
    let opts = poda_runner::live::LiveOptions {
        name: port.clone(),
        duration: Some(Duration::from_secs(10)),
        hello_timeout: Duration::from_secs(5),
        join: true,
        reset: true,
    };
    let o = block(async {
        let p = poda_runner::live::open_serial(&port, 1_000_000).expect("open the board");
        let (mut r, mut w) = tokio::io::split(p);
        poda_runner::live::live_loop(&mut r, Some(&mut w), LiveSession::new(), &opts, &|| false, &mut |_, _| {}).await
    })
    .expect("a hello from the board");
    assert!(o.session.stats().tick_frames >= 50);
    let report = o.session.finish().unwrap();
    assert!(report.clean(), "{:#?}", report.first);
}

#[test]
fn a_100_hz_recording_replays_bit_for_bit() {
    let elf = firmware::prebuilt(100).unwrap();
    let (path, stop, handle, _slave) = virtual_board_with(elf.clone(), 600.0);
    let rec = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("pty-100hz.mcap");
    let mut live = LiveSession::new();
    live.record_to(TickRecorder::create(&rec, "virtual board at 100 Hz").unwrap());
    let opts = poda_runner::live::LiveOptions {
        name: path.clone(),
        duration: Some(Duration::from_secs(30)),
        hello_timeout: Duration::from_secs(10),
        join: true,
        reset: true,
    };
    let enough = Arc::new(AtomicBool::new(false));
    let e2 = enough.clone();
    let o = block(async {
        let mut port = poda_runner::live::open_serial(&path, 1_000_000).unwrap();
        poda_runner::live::live_loop(&mut port, None, live, &opts, &|| enough.load(Ordering::Relaxed), &mut |s, _| {
            if s.stats().tick_frames >= 400 {
                e2.store(true, Ordering::Relaxed);
            }
        })
        .await
    })
    .unwrap();
    stop.store(true, Ordering::Relaxed);
    handle.join().unwrap();
    let report = o.session.finish().unwrap();
    assert!(report.clean() && report.ticks_checked >= 300, "{report:?}");
    let source = VectorSource::open(&rec).unwrap();
    let recorded = source.recorded_ticks().unwrap();
    let replay = run(&RunConfig::new(elf, source.vector.duration_ns() + 1_000_000_000), &source).unwrap();
    let cmp = poda_runner::vector::compare_replay(&recorded, &replay.ticks);
    assert_eq!((cmp.mismatch_count, cmp.missing), (0, 0), "{:?}", cmp.mismatches);
    assert!(cmp.compared >= 300);
}
