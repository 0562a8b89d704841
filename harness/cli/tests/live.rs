//! The live view (`--live`, docs/foxglove.md): a client speaking the
//! official SDK's `foxglove.sdk.v1` (the Foxglove WebSocket protocol's
//! current name for what was `foxglove.websocket.v1`: serverInfo,
//! advertise, subscribe, MessageData), as Foxglove does, connects to `hil sim --live`
//! and to `hil board --live`, gets serverInfo and the advertised channels
//! (Foxglove's well-known schemas among them), subscribes, and receives
//! the tick frames at the board's tick rate (by the board's own clock).
//! Each twice: with a Rust client (tungstenite) and with a Python one
//! (`support/foxglove_live.py`, the `websockets` package, written from the
//! protocol's specification as a user's script would be).

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

/// Reads `child`'s stderr on a thread and returns the live view's URL.
fn live_url(child: &mut Child) -> String {
    let stderr = child.stderr.take().expect("piped stderr");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(rest) = line.strip_prefix("live view: ") {
                let _ = tx.send(rest.split_whitespace().next().unwrap_or("").to_string());
            }
        }
    });
    rx.recv_timeout(Duration::from_secs(120)).expect("the live view's URL on stderr")
}

type Ws = WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>;

fn connect(url: &str) -> Ws {
    let mut req = url.into_client_request().expect("a ws:// URL");
    req.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (ws, resp) = tungstenite::connect(req).expect("the live view accepts a connection");
    assert_eq!(
        resp.headers().get("Sec-WebSocket-Protocol").and_then(|v| v.to_str().ok()),
        Some("foxglove.sdk.v1"),
        "the server speaks foxglove.sdk.v1"
    );
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    }
    ws
}

/// What the client saw: the server's info, the channels, and the ticks
/// (seq, timestamp ns) received on its subscription.
struct Seen {
    server_info: Value,
    channels: Vec<Value>,
    ticks: Vec<(u64, u64)>,
    poses: usize,
    /// Messages on `/foxglove/truth/pose` (subscribed when advertised).
    truth_poses: usize,
    /// Their heights (z, m), decoded as protobuf (the Rust client only).
    truth_z: Vec<f64>,
}

/// Talks the protocol until `want` ticks arrived (bounded: 180 s).
fn watch(url: &str, want: usize) -> Seen {
    let mut ws = connect(url);
    let deadline = Instant::now() + Duration::from_secs(180);
    let (mut server_info, mut channels) = (Value::Null, Vec::new());
    let (mut ticks, mut poses, mut truth_poses, mut truth_z) = (Vec::new(), 0, 0, Vec::new());
    let mut subscribed = false;
    while ticks.len() < want {
        assert!(Instant::now() < deadline, "{} ticks of {want} in 180 s; channels {channels:?}", ticks.len());
        let msg = match ws.read() {
            Ok(m) => m,
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) =>
            {
                continue
            }
            Err(e) => panic!("the live view's connection: {e}"),
        };
        match msg {
            Message::Text(t) => {
                let v: Value = serde_json::from_str(&t).expect("JSON control message");
                match v["op"].as_str() {
                    Some("serverInfo") => server_info = v,
                    Some("advertise") => channels.extend(v["channels"].as_array().cloned().unwrap_or_default()),
                    _ => {}
                }
            }
            Message::Binary(b) => {
                // MessageData: op 0x01, subscription id u32, timestamp u64, payload
                assert!(b.len() > 13 && b[0] == 0x01, "a MessageData frame");
                let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                let ts = u64::from_le_bytes(b[5..13].try_into().unwrap());
                if sub == 1 {
                    let tick: Value = serde_json::from_slice(&b[13..]).expect("a tick frame as JSON");
                    ticks.push((tick["seq"].as_u64().expect("seq"), ts));
                } else if sub == 2 {
                    poses += 1;
                } else if sub == 3 {
                    use foxglove::Decode;
                    let p = foxglove::messages::PoseInFrame::decode(&b[13..]).expect("a foxglove.PoseInFrame");
                    assert_eq!(p.frame_id, "world");
                    truth_z.push(p.pose.and_then(|p| p.position).expect("a position").z);
                    truth_poses += 1;
                }
            }
            _ => {}
        }
        let id_of = |topic: &str| channels.iter().find(|c| c["topic"] == topic).map(|c| c["id"].clone());
        if !subscribed {
            if let (Some(tick), Some(pose)) = (id_of("/telemetry/tick"), id_of("/foxglove/estimate/pose")) {
                let mut subs = vec![
                    serde_json::json!({"id": 1, "channelId": tick}),
                    serde_json::json!({"id": 2, "channelId": pose}),
                ];
                if let Some(truth) = id_of("/foxglove/truth/pose") {
                    subs.push(serde_json::json!({"id": 3, "channelId": truth}));
                }
                let sub = serde_json::json!({"op": "subscribe", "subscriptions": subs});
                ws.send(Message::Text(sub.to_string().into())).expect("subscribe");
                subscribed = true;
            }
        }
    }
    let _ = ws.close(None);
    Seen { server_info, channels, ticks, poses, truth_poses, truth_z }
}

/// The same, through the Python client (the `websockets` package, from ci/setup).
fn watch_python(url: &str, want: usize) -> Seen {
    let want = want.to_string();
    let v = common::python_json("foxglove_live.py", &[url.as_ref(), want.as_ref()], "`websockets`");
    let ticks = v["ticks"]
        .as_array()
        .expect("ticks")
        .iter()
        .map(|t| (t[0].as_u64().expect("seq"), t[1].as_u64().expect("timestamp")))
        .collect();
    Seen {
        server_info: v["server_info"].clone(),
        channels: v["channels"].as_array().cloned().unwrap_or_default(),
        ticks,
        poses: v["poses"].as_u64().unwrap_or(0) as usize,
        truth_poses: v["truth_poses"].as_u64().unwrap_or(0) as usize,
        truth_z: Vec::new(),
    }
}

/// What a live view streams: `truth` for a simulated board (`hil sim`),
/// whose vector has one; a board's has none.
fn check(seen: &Seen, tick_hz: u64, truth: bool) {
    assert_eq!(seen.server_info["op"], "serverInfo");
    assert!(seen.server_info["name"].as_str().is_some_and(|n| n.starts_with("poda-hil")), "{}", seen.server_info);
    let schema = |topic: &str| {
        seen.channels.iter().find(|c| c["topic"] == topic).map(|c| c["schemaName"].as_str().unwrap_or("").to_string())
    };
    assert_eq!(schema("/telemetry/tick").as_deref(), Some("poda.Tick"), "{:?}", seen.channels);
    assert_eq!(schema("/foxglove/estimate/pose").as_deref(), Some("foxglove.PoseInFrame"));
    assert_eq!(schema("/foxglove/estimate/tf").as_deref(), Some("foxglove.FrameTransform"));
    assert_eq!(schema("/check/summary").as_deref(), Some("poda.CheckReport"));
    // the ticks come in order, one board period apart by the board's clock
    let period = 1_000_000_000 / tick_hz;
    for w in seen.ticks.windows(2) {
        assert_eq!(w[1].0, w[0].0 + 1, "consecutive ticks: {:?}", seen.ticks);
        assert_eq!(w[1].1 - w[0].1, period, "one tick period apart: {:?}", seen.ticks);
    }
    assert!(seen.poses >= seen.ticks.len() / 2, "{} poses for {} ticks", seen.poses, seen.ticks.len());
    if truth {
        assert_eq!(schema("/foxglove/truth/pose").as_deref(), Some("foxglove.PoseInFrame"), "{:?}", seen.channels);
        assert_eq!(schema("/foxglove/tf").as_deref(), Some("foxglove.FrameTransform"));
        assert_eq!(schema("/foxglove/scene").as_deref(), Some("foxglove.SceneUpdate"));
        assert!(
            seen.truth_poses >= seen.ticks.len() / 2,
            "{} truth poses for {} ticks",
            seen.truth_poses,
            seen.ticks.len()
        );
        // The built-in hover holds 1.2 m: the truth, not the estimate (the
        // Rust client decodes the protobuf; the Python one counts).
        assert!(seen.truth_z.iter().all(|z| (z - 1.2).abs() < 0.05), "truth heights {:?}", seen.truth_z);
    } else {
        assert_eq!(schema("/foxglove/truth/pose"), None, "a board has no truth");
        assert_eq!(seen.truth_poses, 0);
    }
}

/// `hil sim --live`, watched by `client` (Rust or Python).
fn sim_live(client: fn(&str, usize) -> Seen) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_hil"))
        .args(["sim", "--pty", "--live", "127.0.0.1:0", "--duration", "120"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("hil sim");
    let url = live_url(&mut child);
    assert!(url.starts_with("ws://127.0.0.1:"), "{url}");
    let seen = client(&url, 20);
    let _ = child.kill();
    let _ = child.wait();
    check(&seen, 10, true);
}

/// `hil board --live` (tokio-serial on the pty of a `hil sim --pty`),
/// watched by `client`.
fn board_live(client: fn(&str, usize) -> Seen) {
    let (mut sim, pty) = common::sim_pty(&["--pty", "--duration", "120"]);
    let mut board = Command::new(env!("CARGO_BIN_EXE_hil"))
        .args(["board", "--port", &pty, "--live", "127.0.0.1:0", "--duration", "100"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("hil board");
    let url = live_url(&mut board);
    let seen = client(&url, 20);
    let _ = board.kill();
    let _ = board.wait();
    let _ = sim.kill();
    let _ = sim.wait();
    check(&seen, 10, false);
}

#[test]
fn hil_sim_live_streams_the_ticks_to_a_foxglove_client() {
    sim_live(watch);
}

#[test]
fn hil_board_live_streams_a_bench_run_to_a_foxglove_client() {
    board_live(watch);
}

#[test]
fn a_python_foxglove_client_watches_hil_sim_live() {
    sim_live(watch_python);
}

#[test]
fn a_python_foxglove_client_watches_hil_board_live() {
    board_live(watch_python);
}
