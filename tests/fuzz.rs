//! Mutation fuzzing (stable toolchain: no cargo-fuzz) of the three parsers
//! that take untrusted bytes: the telemetry frame decoder, the MCAP vector
//! reader and the scenario parser. Each input is a seed (real frames, small
//! real vectors, the shipped scenarios) put through random byte and token
//! mutations, spliced with other seeds; a panic is a crash, saved under
//! `target/fuzz-crashes/` and failing the test (then it becomes a
//! regression test below). Every input must end in a value or an error.
//!
//! `cargo test --test fuzz` runs a bounded smoke run of each target;
//! `PODA_FUZZ_EXECS=1000000 cargo test --test fuzz -- --nocapture` the long
//! one (the figures are printed).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_hil::rng::TestRng;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

/// Values that break parsers: boundaries, signs, NaN spellings, huge numbers.
const TOKENS: &[&[u8]] = &[
    b"0",
    b"-1",
    b"1e30",
    b"-1e30",
    b"nan",
    b"inf",
    b"-inf",
    b"1e309",
    b"18446744073709551615",
    b"9223372036854775808",
    b"-0",
    b"0.0",
    b"\"\"",
    b"[]",
    b"{}",
    b"true",
    b"\x00",
    b"\xff\xff\xff\xff",
    b"=",
    b"[mission.static]",
    b"[[objects]]",
    b"\n",
    b"#",
];

/// One mutation of `input` (`other` for splicing).
fn mutate(rng: &mut TestRng, input: &mut Vec<u8>, other: &[u8]) {
    let n = input.len();
    match rng.below(9) {
        0 if n > 0 => {
            let i = rng.below(n);
            input[i] ^= 1 << rng.below(8);
        }
        1 if n > 0 => {
            let i = rng.below(n);
            input[i] = rng.next_u32() as u8;
        }
        2 if n > 0 => {
            let i = rng.below(n);
            input[i] = [0x00, 0xFF, 0x7F, 0x80, 0x01][rng.below(5)];
        }
        3 => {
            let i = rng.below(n + 1);
            let len = 1 + rng.below(8);
            for k in 0..len {
                input.insert(i + k, rng.next_u32() as u8);
            }
        }
        4 if n > 0 => {
            let i = rng.below(n);
            let len = (1 + rng.below(16)).min(n - i);
            input.drain(i..i + len);
        }
        5 => {
            let t = TOKENS[rng.below(TOKENS.len())];
            let i = rng.below(n + 1);
            input.splice(i..i, t.iter().copied());
        }
        6 if n > 0 => {
            // Replace a run of digits (a number) by a token.
            let i = rng.below(n);
            if let Some(s) = input[i..].iter().position(|c| c.is_ascii_digit()) {
                let s = i + s;
                let e = s + input[s..].iter().take_while(|c| c.is_ascii_digit() || **c == b'.').count();
                let t = TOKENS[rng.below(10)];
                input.splice(s..e, t.iter().copied());
            }
        }
        7 if !other.is_empty() => {
            let a = rng.below(n + 1);
            let b = rng.below(other.len());
            let len = rng.below(other.len() - b + 1).min(256);
            input.splice(a..a, other[b..b + len].iter().copied());
        }
        8 if n > 0 => {
            input.truncate(rng.below(n));
        }
        _ => input.push(rng.next_u32() as u8),
    }
}

/// Runs `target` on `execs` mutated inputs; returns (execs, crashes).
fn fuzz(name: &str, seeds: &[Vec<u8>], execs: u64, seed: u64, target: impl Fn(&[u8])) -> (u64, usize) {
    let prev_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut rng = TestRng(seed);
    let mut crashes = Vec::new();
    for i in 0..execs {
        let s = &seeds[rng.below(seeds.len())];
        let other = &seeds[rng.below(seeds.len())];
        let mut input = s.clone();
        for _ in 0..1 + rng.below(6) {
            mutate(&mut rng, &mut input, other);
        }
        // Now and then, the seeds themselves (they must parse).
        if i < seeds.len() as u64 {
            input = seeds[i as usize].clone();
        }
        if catch_unwind(AssertUnwindSafe(|| target(&input))).is_err() {
            crashes.push(input);
        }
    }
    std::panic::set_hook(prev_hook);
    if !crashes.is_empty() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/fuzz-crashes");
        std::fs::create_dir_all(&dir).unwrap();
        for (k, c) in crashes.iter().enumerate().take(20) {
            std::fs::write(dir.join(format!("{name}-{k}.bin")), c).unwrap();
        }
    }
    println!("fuzz {name}: {execs} executions, {} crashes", crashes.len());
    (execs, crashes.len())
}

fn execs(smoke: u64) -> u64 {
    std::env::var("PODA_FUZZ_EXECS").ok().and_then(|s| s.parse().ok()).unwrap_or(smoke)
}

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

// ---- the frame decoder ----------------------------------------------------

fn frame_seeds() -> Vec<Vec<u8>> {
    use poda_proto::*;
    let hello = Hello { proto_version: PROTO_VERSION, tick_hz: 10, ..Default::default() };
    let tick = Tick { seq: 7, health: dev::ALL, ..Default::default() };
    let frames = [
        Frame::Hello(hello),
        Frame::Tick(tick),
        Frame::Config(Config::default()),
        Frame::CalResult(CalResult::default()),
        Frame::Inject(Inject::default()),
        Frame::Reset(Reset { magic: RESET_MAGIC }),
    ];
    let mut seeds: Vec<Vec<u8>> = frames.iter().map(|f| f.to_wire()).collect();
    seeds.push(frames.iter().flat_map(|f| f.to_wire()).collect());
    seeds
}

fn decode_all(bytes: &[u8]) {
    let mut d = poda_proto::Decoder::mid_stream();
    // In two pieces, as a port delivers them.
    let cut = bytes.len() / 3;
    d.push(&bytes[..cut]);
    while d.next_event().is_some() {}
    d.push(&bytes[cut..]);
    while d.next_event().is_some() {}
    let _ = d.stats();
    let mut raw = bytes.to_vec();
    if let Some(p) = raw.iter().position(|&b| b == 0) {
        raw.truncate(p);
    }
    let mut decoded = Vec::new();
    if poda_proto::cobs::decode(&raw, &mut decoded).is_ok() {
        let _ = poda_proto::Frame::from_raw(&decoded);
    }
    // Live-session bookkeeping on the same bytes (sequence numbers, the checker).
    let mut s = poda_runner::live::LiveSession::new();
    s.push(bytes, 0);
    let _ = s.stats();
}

#[test]
fn fuzz_the_frame_decoder() {
    let (n, crashes) = fuzz("frame-decoder", &frame_seeds(), execs(20_000), 0xF0, decode_all);
    assert_eq!(crashes, 0, "{crashes} crashes in {n} executions (saved in target/fuzz-crashes)");
}

// ---- the MCAP vector reader -----------------------------------------------

/// A small real vector (the first samples of a shipped one), zstd as the
/// writer makes it, and the same messages in uncompressed chunks (so
/// mutations reach the records and the JSON, not only the compressor).
fn mcap_seeds() -> Vec<Vec<u8>> {
    use poda_devices::Track;
    use poda_vectors::mcap_format::{read_file, VectorWriter};
    let v = read_file(&repo("vectors/takeoff-climb.mcap")).unwrap();
    fn first<S: Clone>(t: &Track<S>, n: usize) -> Track<S> {
        Track::new(t.samples().iter().take(n).cloned().collect()).unwrap()
    }
    let t = &v.tracks;
    let small = poda_runner::Tracks {
        accel: first(&t.accel, 4),
        gyro: first(&t.gyro, 4),
        mag: first(&t.mag, 3),
        baro: first(&t.baro, 3),
        lidar: first(&t.lidar, 3),
    };
    let mut w = VectorWriter::new(std::io::Cursor::new(Vec::new()), Path::new("seed.mcap")).unwrap();
    w.write_meta(&v.meta).unwrap();
    w.write_tracks(&small).unwrap();
    w.write_truth(&v.truth[..2]).unwrap();
    let zstd = w.finish().unwrap().into_inner();
    let plain = uncompressed(&zstd);
    poda_vectors::mcap_format::read_bytes(&plain, Path::new("plain.mcap")).expect("the uncompressed seed reads");
    vec![zstd, plain]
}

/// The same MCAP rewritten with uncompressed chunks.
fn uncompressed(bytes: &[u8]) -> Vec<u8> {
    use std::collections::BTreeMap;
    let mut w = mcap::WriteOptions::new()
        .compression(None)
        .profile("")
        .chunk_size(Some(4096))
        .create(std::io::Cursor::new(Vec::new()))
        .unwrap();
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    let mut ids = BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        let id = *ids.entry(m.channel.id).or_insert_with(|| {
            let sid = match &m.channel.schema {
                Some(s) => w.add_schema(&s.name, &s.encoding, &s.data).unwrap(),
                None => 0,
            };
            w.add_channel(sid, &m.channel.topic, &m.channel.message_encoding, &BTreeMap::new()).unwrap()
        });
        let h = mcap::records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&h, &m.data).unwrap();
    }
    for idx in &summary.metadata_indexes {
        let meta = mcap::read::metadata(bytes, idx).unwrap();
        w.write_metadata(&meta).unwrap();
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

#[test]
fn fuzz_the_mcap_vector_reader() {
    let seeds = mcap_seeds();
    let (n, crashes) = fuzz("mcap-reader", &seeds, execs(3_000), 0x3C, |b| {
        let _ = poda_vectors::mcap_format::read_bytes(b, Path::new("fuzz.mcap"));
    });
    assert_eq!(crashes, 0, "{crashes} crashes in {n} executions (saved in target/fuzz-crashes)");
}

// ---- the scenario parser --------------------------------------------------

#[test]
fn fuzz_the_scenario_parser() {
    let mut seeds = Vec::new();
    for e in std::fs::read_dir(repo("vectors/scenarios")).unwrap() {
        seeds.push(std::fs::read(e.unwrap().path()).unwrap());
    }
    seeds.sort();
    let (n, crashes) = fuzz("scenario-parser", &seeds, execs(5_000), 0x5C, |b| {
        let text = String::from_utf8_lossy(b);
        if let Ok(s) = poda_vectors::scenario::Scenario::from_toml_str(&text, "fuzz.toml") {
            let _ = s.length_s();
            let _ = s.to_toml();
        }
    });
    assert_eq!(crashes, 0, "{crashes} crashes in {n} executions (saved in target/fuzz-crashes)");
}

// ---- regressions found by the fuzzer ---------------------------------------

/// Found by `fuzz_the_mcap_vector_reader`: a damaged record in the summary
/// section (its length past the end of the file) made the chunk pre-scan
/// spin forever, the reader yielding the same error again and again.
#[test]
fn regression_a_damaged_summary_record_is_an_error_not_a_hang() {
    let plain = mcap_seeds().remove(1);
    let footer = mcap::read::footer(&plain).unwrap();
    let mut bytes = plain.clone();
    let at = footer.summary_start as usize;
    assert!(at > 0 && at + 9 < bytes.len());
    bytes[at + 1..at + 9].copy_from_slice(&(u64::MAX / 2).to_le_bytes());
    let r = poda_vectors::mcap_format::read_bytes(&bytes, Path::new("damaged-summary.mcap"));
    assert!(r.is_err(), "{r:?}");
}
