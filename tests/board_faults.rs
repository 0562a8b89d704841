//! The live board path under faults, without hardware: the virtual board
//! over TCP on loopback (the ESP8266 bridge's transport), a board reset
//! mid-stream, garbage on the line, and a stream that ends.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_hil::rng::TestRng;
use poda_runner::bridge::{serve, BridgeConfig};
use poda_runner::live::{live_loop, LiveError, LiveOptions, LiveOutcome, LiveSession};
use poda_runner::synthetic::Hover;
use poda_runner::{firmware, run, RunConfig};
use std::io::Cursor;
use std::time::Duration;

/// Runs a board-path future on the board path's runtime.
fn block<F: std::future::Future>(f: F) -> F::Output {
    poda_runner::live::runtime().unwrap().block_on(f)
}

/// The live loop over recorded bytes (a stream that ends when they do).
fn replay(bytes: Vec<u8>, name: &str, secs: f64) -> Result<LiveOutcome, LiveError> {
    block(live_loop(&mut Cursor::new(bytes), None, LiveSession::new(), &opts(name, secs), &|| false, &mut |_, _| {}))
}

fn opts(name: &str, secs: f64) -> LiveOptions {
    LiveOptions {
        name: name.into(),
        duration: Some(Duration::from_secs_f64(secs)),
        hello_timeout: Duration::from_secs(10),
        join: true,
        reset: true,
    }
}

#[test]
fn live_check_over_tcp_on_loopback() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let board = std::thread::spawn(move || {
        let (mut sock, _) = listener.accept().unwrap();
        let mut input = sock.try_clone().unwrap();
        input.set_nonblocking(true).unwrap();
        let config =
            BridgeConfig { elf: firmware::default_elf(), duration_ns: Some(8_000_000_000), speed: 0.0, eeprom: None };
        let _ = serve(&config, &Hover { duration_s: 8.0, ..Hover::default() }, &mut sock, Some(&mut input), &|| false);
    });
    let o = block(async {
        let (mut r, mut w) = tokio::net::TcpStream::connect(addr).await.unwrap().into_split();
        live_loop(&mut r, Some(&mut w), LiveSession::new(), &opts("tcp", 30.0), &|| false, &mut |_, _| {}).await
    })
    .unwrap();
    board.join().unwrap();
    let stats = o.session.stats();
    assert!(o.notes.iter().any(|n| n.contains("ended")), "{:?}", o.notes);
    assert!(stats.tick_frames >= 70, "{stats:?}");
    let report = o.session.finish().unwrap();
    assert!(report.clean() && report.ticks_checked >= 70, "{report:?}");
}

/// A simulated stream to replay through a reader.
fn stream(faults: impl FnOnce(&mut RunConfig)) -> Vec<u8> {
    let mut config = RunConfig::new(firmware::default_elf(), 6_000_000_000);
    faults(&mut config);
    run(&config, &Hover { duration_s: 6.0, ..Hover::default() }).unwrap().uart
}

#[test]
fn a_board_reset_mid_stream_is_reported_and_checking_resumes() {
    // Two boots back to back, as a board that resets (the second one's
    // first bytes follow the first one's last).
    let mut bytes = stream(|_| {});
    let first_ticks = 58;
    bytes.truncate(bytes.len() * 2 / 3);
    bytes.extend(stream(|_| {}));
    let o = replay(bytes, "replayed", 30.0).unwrap();
    assert_eq!(o.session.stats().resets, 1);
    assert!(o.notes.iter().any(|n| n.contains("reset")), "{:?}", o.notes);
    let report = o.session.finish().unwrap();
    // The cut frame is lost; every complete tick of both boots is checked, bit-exact.
    assert!(report.clean(), "{:#?}", report.first);
    assert!(report.ticks_checked >= first_ticks, "{}", report.ticks_checked);
}

#[test]
fn garbage_on_the_line_is_counted_and_every_intact_frame_checked() {
    let clean = stream(|_| {});
    let mut noisy = Vec::new();
    let mut rng = TestRng(12345);
    for (i, chunk) in clean.chunks(97).enumerate() {
        noisy.extend_from_slice(chunk);
        if i > 20 && i % 8 == 0 {
            noisy.extend((0..13).map(|_| rng.next_u32() as u8));
        }
    }
    let o = replay(noisy, "noisy", 30.0).unwrap();
    let stats = o.session.stats();
    assert!(stats.corrupt_frames > 10, "{stats:?}");
    let report = o.session.finish().unwrap();
    // Frames hit by noise are lost: the checker reports each gap and
    // resumes from the next State frame; everything it checked agrees.
    assert_eq!(report.divergences, 0, "{:#?}", report.first);
    assert!(report.errors.is_empty(), "{:?}", report.errors);
    assert!(report.gaps.len() >= 5, "{:?}", report.gaps);
    // Every gap but one the stream's end cuts short (noise on its last
    // State frames leaves nothing to resume from) is resumed.
    let (last, before) = report.gaps.split_last().expect("gaps");
    assert!(before.iter().all(|g| g.resumed_from.is_some()), "{:#?}", report.gaps);
    let end = report.ticks_received + report.ticks_lost;
    assert!(last.resumed_from.is_some() || u64::from(last.to) + 10 >= end, "{last:?}, stream ends at {end}");
    assert!(report.states_checked > 0, "State frames in step are checked too: {report:?}");
    // Every received tick is checked or counted unchecked after a gap.
    assert_eq!(report.ticks_checked + report.ticks_unchecked, report.ticks_received, "{report:?}");
    assert_eq!(report.ticks_received, stats.tick_frames);
    assert_eq!(report.ticks_lost, stats.missing_ticks);
    // A burst every 776 bytes hits many State frames (a State and a tick
    // frame are about 450 bytes together): a lossy line, gaps resumed.
    assert!(report.ticks_checked >= 10, "{report:?}");
}

#[test]
fn a_wrong_baud_rate_is_diagnosed() {
    // At a wrong baud rate every byte is garbled: simulate with bytes that
    // never form a frame.
    let garbage: Vec<u8> = (0..20_000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8).collect();
    let o = LiveOptions {
        name: "/dev/ttyX".into(),
        duration: None,
        hello_timeout: Duration::from_millis(800),
        join: true,
        reset: true,
    };
    let err = block(async {
        // A line that trickles 64 bytes every 5 ms and then stays open, silent.
        let (mut line, mut board) = tokio::io::duplex(64);
        let writer = tokio::spawn(async move {
            use tokio::io::AsyncWriteExt;
            for chunk in garbage.chunks(64) {
                board.write_all(chunk).await.unwrap();
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
            tokio::time::sleep(Duration::from_secs(30)).await;
        });
        let r = live_loop(&mut line, None, LiveSession::new(), &o, &|| false, &mut |_, _| {}).await;
        writer.abort();
        r
    })
    .unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("/dev/ttyX") && msg.contains("baud"), "{msg}");
}

#[test]
fn a_protocol_mismatch_names_both_versions() {
    let mut h = poda_proto::Hello { proto_version: poda_proto::PROTO_VERSION + 1, ..Default::default() };
    h.tick_hz = 10;
    let mut bytes = vec![0u8];
    bytes.extend(poda_proto::Frame::Hello(h).to_wire());
    let err = replay(bytes, "old board", 5.0).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains(&format!("version {}", poda_proto::PROTO_VERSION + 1)), "{msg}");
    assert!(msg.contains(&format!("supports version {}", poda_proto::PROTO_VERSION)), "{msg}");
}

/// A board that never says hello (here: ticks without one, and no answer
/// to commands), with `reset` false (`hil board --no-reset`, a board in
/// flight): the host asks for the hello again and again and never sends a
/// Reset, and the session ends with the no-hello error at its timeout.
#[test]
fn a_session_that_may_not_reset_only_asks_for_the_hello() {
    use poda_proto::{Decoder, Event, Frame, Tick};
    let o = LiveOptions {
        name: "/dev/ttyX".into(),
        duration: None,
        hello_timeout: Duration::from_millis(3_200),
        join: true,
        reset: false,
    };
    let (err, sent) = block(async {
        let (mut line, mut board) = tokio::io::duplex(4096);
        let (mut to_board, mut commands) = tokio::io::duplex(4096);
        let writer = tokio::spawn(async move {
            use tokio::io::AsyncWriteExt;
            board.write_all(&[0]).await.unwrap();
            for seq in 0.. {
                let f = Frame::Tick(Tick { seq, ..Tick::default() }).to_wire();
                if board.write_all(&f).await.is_err() {
                    break;
                }
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        });
        let r = live_loop(&mut line, Some(&mut to_board), LiveSession::new(), &o, &|| false, &mut |_, _| {}).await;
        writer.abort();
        drop(to_board);
        let mut sent = Vec::new();
        tokio::io::AsyncReadExt::read_to_end(&mut commands, &mut sent).await.unwrap();
        (r.unwrap_err(), sent)
    });
    assert!(matches!(err, LiveError::NoHello { .. }), "{err}");
    let mut d = Decoder::new();
    d.push(&sent);
    let mut frames = Vec::new();
    while let Some(e) = d.next_event() {
        if let Event::Frame(f) = e {
            frames.push(f);
        }
    }
    // Asked at 1.5 s and 3.0 s, before the 3.2 s timeout; no Reset.
    assert!(frames.len() >= 2, "{frames:?}");
    assert!(frames.iter().all(|f| matches!(f, Frame::GetConfig(g) if g.hello == 1)), "{frames:?}");
}
