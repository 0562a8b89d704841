//! The push-style decoder over clean and damaged streams.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_proto::{Decoder, Event, Frame, FrameError, Hello, Tick, PROTO_VERSION};

fn tick(seq: u32) -> Frame {
    Frame::Tick(Tick {
        seq,
        t_us: seq * 100_000,
        accel: [seq as i16, -(seq as i16), 256],
        gyro_temp: -16000,
        gyro: [0, 1, -1],
        mag: [272, 0, 472],
        baro_adc_t: 519_888,
        baro_adc_p: 415_148,
        baro_t_centi: 2508,
        baro_p_pa: 100_656,
        lidar_cm: 120,
        lidar_status: 0x20,
        health: 0x1F,
        status: 0,
        step_cycles: 12345 + seq,
        pos: [seq as f32 * 0.25, -1.5, 1.2],
        p_diag: [1e-3; 6],
        est_flags: 0x18,
        stage_cycles: [2800, 4500, 1800, 10000, 1450, 490],
        est_cycles: 21000,
        ..Default::default()
    })
}

fn hello() -> Frame {
    Frame::Hello(Hello {
        proto_version: PROTO_VERSION,
        fw_version: [0, 1, 0],
        tick_hz: 10,
        present: 0x1F,
        ..Default::default()
    })
}

fn frames(dec: &mut Decoder) -> (Vec<Frame>, Vec<FrameError>) {
    let (mut f, mut c) = (Vec::new(), Vec::new());
    for e in dec.by_ref() {
        match e {
            Event::Frame(x) => f.push(x),
            Event::Corrupt { error, .. } => c.push(error),
        }
    }
    (f, c)
}

/// The tests' deterministic generator, for the damage.
#[allow(dead_code)]
#[path = "../../../tests/support/rng.rs"]
mod rng;
use rng::TestRng;

#[test]
fn round_trip_byte_by_byte() {
    let sent: Vec<Frame> = std::iter::once(hello()).chain((0..50).map(tick)).collect();
    let wire: Vec<u8> = sent.iter().flat_map(|f| f.to_wire()).collect();
    let mut dec = Decoder::new();
    for b in &wire {
        dec.push(std::slice::from_ref(b));
    }
    let (got, corrupt) = frames(&mut dec);
    assert_eq!(got, sent);
    assert!(corrupt.is_empty());
    assert_eq!(dec.stats().frames, 51);
    assert_eq!(dec.stats().bytes, wire.len() as u64);
}

/// Damages some frames of a stream in one way; every undamaged frame must
/// come out, every damaged one must be counted as corrupt (never decoded
/// into a wrong frame).
fn check_damage(name: &str, damage: impl Fn(&mut Vec<u8>, &mut TestRng)) {
    let mut rng = TestRng(42);
    let mut wire = Vec::new();
    let mut intact = Vec::new();
    let mut damaged = 0;
    for seq in 0..400 {
        let f = tick(seq);
        let mut bytes = f.to_wire();
        if rng.next_u32().is_multiple_of(4) {
            let before = bytes.clone();
            damage(&mut bytes, &mut rng);
            if bytes != before {
                damaged += 1;
                wire.extend_from_slice(&bytes);
                continue;
            }
        }
        intact.push(f);
        wire.extend_from_slice(&bytes);
    }
    let mut dec = Decoder::new();
    for chunk in wire.chunks(7) {
        dec.push(chunk);
    }
    let (got, corrupt) = frames(&mut dec);
    assert_eq!(got, intact, "{name}: intact frames lost or wrong");
    assert!(damaged > 50, "{name}: only {damaged} frames damaged");
    assert!(!corrupt.is_empty(), "{name}: damage not reported");
    assert_eq!(dec.stats().frames as usize, intact.len(), "{name}");
}

#[test]
fn flipped_bits() {
    check_damage("flipped bits", |b, rng| {
        // Flip one bit of a byte before the delimiter.
        let i = (rng.next_u32() as usize) % (b.len() - 1);
        b[i] ^= 1 << (rng.next_u32() % 8);
    });
}

#[test]
fn dropped_bytes() {
    check_damage("dropped bytes", |b, rng| {
        let i = (rng.next_u32() as usize) % (b.len() - 1);
        b.remove(i);
    });
}

#[test]
fn dropped_delimiter_loses_only_the_two_frames_it_joined() {
    // Two frames run together when a delimiter is lost: both are lost, the
    // next is fine.
    let wire: Vec<u8> = [tick(1).to_wire(), tick(2).to_wire(), tick(3).to_wire()].concat();
    let cut = tick(1).to_wire().len() - 1;
    let mut damaged = wire.clone();
    damaged.remove(cut);
    let mut dec = Decoder::new();
    dec.push(&damaged);
    let (got, corrupt) = frames(&mut dec);
    assert_eq!(got, vec![tick(3)]);
    assert_eq!(corrupt.len(), 1);
}

#[test]
fn garbage_between_frames() {
    let mut rng = TestRng(7);
    let mut wire = Vec::new();
    let sent: Vec<Frame> = (0..200).map(tick).collect();
    for f in &sent {
        wire.extend_from_slice(&f.to_wire());
        let n = rng.next_u32() % 40;
        wire.extend((0..n).map(|_| rng.next_u32() as u8 | 1)); // no zeros inside the garbage...
        wire.push(0); // ...then a zero, as line noise ends
    }
    let mut dec = Decoder::new();
    dec.push(&wire);
    let (got, corrupt) = frames(&mut dec);
    assert_eq!(got, sent);
    assert!(corrupt.len() > 150, "{} garbage blocks reported", corrupt.len());
}

#[test]
fn overlong_garbage_resyncs() {
    let mut wire = vec![0x55u8; 5000];
    wire.push(0);
    wire.extend_from_slice(&tick(9).to_wire());
    let mut dec = Decoder::new();
    dec.push(&wire);
    let (got, corrupt) = frames(&mut dec);
    assert_eq!(got, vec![tick(9)]);
    assert!(matches!(corrupt[..], [FrameError::Overlong { .. }]));
}

#[test]
fn joining_mid_stream_skips_the_partial_frame_silently() {
    let wire: Vec<u8> = [tick(1).to_wire(), tick(2).to_wire()].concat();
    let mut dec = Decoder::mid_stream();
    dec.push(&wire[5..]);
    let (got, corrupt) = frames(&mut dec);
    assert_eq!(got, vec![tick(2)]);
    assert!(corrupt.is_empty());
    assert_eq!(dec.stats().skipped_bytes as usize, tick(1).to_wire().len() - 6);
}

#[test]
fn version_mismatch_names_both_versions() {
    let Frame::Hello(mut h) = hello() else { unreachable!() };
    h.proto_version = PROTO_VERSION + 7;
    let mut dec = Decoder::new();
    dec.push(&Frame::Hello(h).to_wire());
    let Some(Event::Corrupt { error, .. }) = dec.next_event() else { panic!("expected an error") };
    assert_eq!(error, FrameError::Version { firmware: PROTO_VERSION + 7, supported: PROTO_VERSION });
    let msg = error.to_string();
    assert!(
        msg.contains(&format!("version {}", PROTO_VERSION + 7)) && msg.contains(&format!("version {PROTO_VERSION}")),
        "{msg}"
    );
}

#[test]
fn unknown_type_and_bad_length_are_corrupt() {
    let mut raw = vec![0x7Fu8, 1, 2, 3];
    let crc = poda_proto::crc::crc16(&raw);
    raw.extend_from_slice(&crc.to_le_bytes());
    let mut wire = poda_proto::cobs::encode(&raw);
    wire.push(0);
    let mut raw2 = vec![Tick::TYPE, 1, 2, 3];
    let crc2 = poda_proto::crc::crc16(&raw2);
    raw2.extend_from_slice(&crc2.to_le_bytes());
    wire.extend(poda_proto::cobs::encode(&raw2));
    wire.push(0);
    let mut dec = Decoder::new();
    dec.push(&wire);
    let (_, corrupt) = frames(&mut dec);
    assert_eq!(
        corrupt,
        vec![
            FrameError::UnknownType { type_byte: 0x7F },
            FrameError::BadLength { frame: "Tick", expected: Tick::SIZE, got: 3 }
        ]
    );
}

/// Noise that passes the CRC as a type-0x01 block of the wrong length is a
/// corrupt block, not a hello of "protocol version 64284".
#[test]
fn a_wrong_length_hello_block_with_an_implausible_version_is_corrupt() {
    let mut raw = vec![0x01u8, 0x1C, 0xFB, 9, 9, 9];
    let crc = poda_proto::crc::crc16(&raw);
    raw.extend_from_slice(&crc.to_le_bytes());
    let mut wire = poda_proto::cobs::encode(&raw);
    wire.push(0);
    let mut dec = Decoder::new();
    dec.push(&wire);
    let (_, corrupt) = frames(&mut dec);
    assert!(matches!(corrupt[..], [FrameError::BadLength { frame: "Hello", got: 5, .. }]), "{corrupt:?}");
}
