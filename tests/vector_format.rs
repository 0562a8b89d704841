//! The MCAP vector format: round trip, byte-identical writes, the official
//! MCAP reader sees schema-described channels, and every kind of bad input
//! is a clear error naming the file, channel and message index.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_runner::synthetic::Hover;
use poda_runner::SampleSource;
use poda_vectors::mcap_format::{self, Kind, VectorError, VectorMeta, VectorWriter, SENSOR_TOPICS};
use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::{Path, PathBuf};

fn meta() -> VectorMeta {
    VectorMeta {
        format_version: mcap_format::FORMAT_VERSION.into(),
        kind: Kind::Synthetic,
        name: "hover".into(),
        scenario: Some(serde_json::json!({"name": "hover", "height_m": 1.2})),
        seed: Some(1),
        generator: poda_vectors::GENERATOR_VERSION.into(),
        extra: BTreeMap::new(),
    }
}

fn hover_bytes() -> Vec<u8> {
    let tracks = Hover { duration_s: 3.0, ..Hover::default() }.tracks().unwrap();
    let mut w = VectorWriter::new(Cursor::new(Vec::new()), Path::new("mem")).unwrap();
    w.write_meta(&meta()).unwrap();
    w.write_tracks(&tracks).unwrap();
    w.finish().unwrap().into_inner()
}

fn tmp(name: &str, bytes: &[u8]) -> PathBuf {
    let p = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn round_trip_and_byte_identical() {
    let a = hover_bytes();
    let b = hover_bytes();
    assert_eq!(a, b, "same data, same bytes");
    let v = mcap_format::read_bytes(&a, Path::new("mem")).unwrap();
    let tracks = Hover { duration_s: 3.0, ..Hover::default() }.tracks().unwrap();
    assert_eq!(v.tracks, tracks);
    assert_eq!(v.meta, meta());
}

#[test]
fn the_official_reader_sees_json_channels_with_schemas() {
    let bytes = hover_bytes();
    let mut topics = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().expect("every channel has a schema");
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(m.channel.message_encoding, "json");
        let _: serde_json::Value = serde_json::from_slice(&schema.data).expect("schema is JSON");
        let _: serde_json::Value = serde_json::from_slice(&m.data).expect("message is JSON");
        *topics.entry(m.channel.topic.clone()).or_insert(0u32) += 1;
    }
    assert_eq!(topics.keys().map(String::as_str).collect::<Vec<_>>(), {
        let mut t = SENSOR_TOPICS.to_vec();
        t.sort();
        t
    });
    let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
    assert_eq!(summary.metadata_indexes.len(), 1);
}

fn read_err(name: &str, bytes: &[u8]) -> (PathBuf, VectorError) {
    let p = tmp(name, bytes);
    let e = mcap_format::read_file(&p).expect_err("must be rejected");
    (p, e)
}

#[test]
fn truncated_and_corrupt_files_are_rejected_naming_the_file() {
    let good = hover_bytes();
    let (p, e) = read_err("truncated.mcap", &good[..good.len() * 2 / 3]);
    assert!(matches!(e, VectorError::Corrupt { .. }), "{e}");
    assert!(e.to_string().contains(&p.display().to_string()), "{e}");

    let mut flipped = good.clone();
    let i = good.len() / 2;
    flipped[i] ^= 0xFF;
    let (p, e) = read_err("flipped.mcap", &flipped);
    assert!(e.to_string().contains(&p.display().to_string()), "{e}");

    let (_, e) = read_err("empty.mcap", b"");
    assert!(matches!(e, VectorError::Corrupt { .. }), "{e}");
    let missing = mcap_format::read_file(Path::new("/nonexistent/vector.mcap")).unwrap_err();
    assert!(matches!(missing, VectorError::Io { .. }) && missing.to_string().contains("/nonexistent/vector.mcap"));
}

/// A hand-made channel: topic, schema name, messages as (log time, JSON).
type RawChannel = (&'static str, &'static str, Vec<(u64, &'static str)>);

/// Writes an MCAP by hand.
fn custom(channels: &[RawChannel], with_meta: bool) -> Vec<u8> {
    let mut w = mcap::WriteOptions::new().compression(None).create(Cursor::new(Vec::new())).unwrap();
    if with_meta {
        let mut m = BTreeMap::new();
        m.insert("format_version".to_string(), "1".to_string());
        m.insert("kind".to_string(), "recorded".to_string());
        w.write_metadata(&mcap::records::Metadata { name: "poda.vector".into(), metadata: m }).unwrap();
    }
    for (topic, schema, msgs) in channels {
        let sid = w.add_schema(schema, "jsonschema", b"{}").unwrap();
        let cid = w.add_channel(sid, topic, "json", &BTreeMap::new()).unwrap();
        for (seq, (t, json)) in msgs.iter().enumerate() {
            let h =
                mcap::records::MessageHeader { channel_id: cid, sequence: seq as u32, log_time: *t, publish_time: *t };
            w.write_to_known_channel(&h, json.as_bytes()).unwrap();
        }
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

fn good_channels() -> Vec<RawChannel> {
    vec![
        ("/sensor/adxl345", "poda.AccelSample", vec![(0, r#"{"raw":[0,0,256]}"#), (10, r#"{"raw":[1,0,256]}"#)]),
        ("/sensor/itg3205", "poda.GyroSample", vec![(0, r#"{"temp":-16000,"rate":[0,0,0]}"#)]),
        ("/sensor/hmc5883l", "poda.MagSample", vec![(0, r#"{"raw":[272,0,472]}"#)]),
        ("/sensor/bmp280", "poda.BaroSample", vec![(0, r#"{"adc_t":519616,"adc_p":411176}"#)]),
        ("/sensor/lidar_lite_v3", "poda.LidarSample", vec![(0, r#"{"distance_cm":120}"#)]),
    ]
}

#[test]
fn a_hand_written_minimal_vector_reads() {
    let v = mcap_format::read_bytes(&custom(&good_channels(), true), Path::new("min.mcap")).unwrap();
    assert_eq!(v.tracks.accel.len(), 2);
    assert_eq!(v.meta.kind, Kind::Recorded);
}

#[test]
fn a_missing_channel_is_named() {
    let mut ch = good_channels();
    ch.remove(3);
    let (_, e) = read_err("missing.mcap", &custom(&ch, true));
    assert!(matches!(&e, VectorError::MissingChannel { topic, .. } if topic == "/sensor/bmp280"), "{e}");
}

#[test]
fn an_unknown_schema_is_named() {
    let mut ch = good_channels();
    ch[1].1 = "sensor_msgs/Imu";
    let (_, e) = read_err("schema.mcap", &custom(&ch, true));
    assert!(
        matches!(&e, VectorError::UnknownSchema { topic, schema, .. } if topic == "/sensor/itg3205" && schema == "sensor_msgs/Imu"),
        "{e}"
    );
}

#[test]
fn timestamps_going_backwards_name_the_message() {
    let mut ch = good_channels();
    ch[0].2 = vec![(0, r#"{"raw":[0,0,256]}"#), (20, r#"{"raw":[0,0,256]}"#), (15, r#"{"raw":[0,0,256]}"#)];
    let (_, e) = read_err("backwards.mcap", &custom(&ch, true));
    assert!(
        matches!(&e, VectorError::Backwards { topic, index: 2, t_ns: 15, prev_ns: 20, .. } if topic == "/sensor/adxl345"),
        "{e}"
    );
    assert!(e.to_string().contains("message 2"), "{e}");
}

#[test]
fn values_out_of_a_devices_range_are_named() {
    let mut ch = good_channels();
    ch[3].2 = vec![(0, r#"{"adc_t":519616,"adc_p":411176}"#), (5, r#"{"adc_t":2000000,"adc_p":411176}"#)];
    let (_, e) = read_err("range.mcap", &custom(&ch, true));
    assert!(
        matches!(&e, VectorError::OutOfRange { topic, index: 1, field: "adc_t", .. } if topic == "/sensor/bmp280"),
        "{e}"
    );
    let mut ch = good_channels();
    ch[4].2 = vec![(0, r#"{"distance_cm":4500}"#)];
    let (_, e) = read_err("range2.mcap", &custom(&ch, true));
    assert!(matches!(&e, VectorError::OutOfRange { field: "distance_cm", .. }), "{e}");
    // An accelerometer value that does not fit an i16 is a bad message.
    let mut ch = good_channels();
    ch[0].2 = vec![(0, r#"{"raw":[0,0,40000]}"#)];
    let (_, e) = read_err("range3.mcap", &custom(&ch, true));
    assert!(matches!(&e, VectorError::BadMessage { index: 0, .. }), "{e}");
}

#[test]
fn a_garbled_message_and_missing_metadata_are_named() {
    let mut ch = good_channels();
    ch[2].2 = vec![(0, r#"{"raw":[272,0,472]}"#), (3, r#"{"raw":[1,2"#)];
    let (_, e) = read_err("json.mcap", &custom(&ch, true));
    assert!(matches!(&e, VectorError::BadMessage { topic, index: 1, .. } if topic == "/sensor/hmc5883l"), "{e}");
    let (_, e) = read_err("nometa.mcap", &custom(&good_channels(), false));
    assert!(matches!(e, VectorError::NoMetadata { .. }), "{e}");
    let mut empty = good_channels();
    empty[4].2.clear();
    let (_, e) = read_err("emptych.mcap", &custom(&empty, true));
    assert!(matches!(&e, VectorError::EmptyChannel { topic, .. } if topic == "/sensor/lidar_lite_v3"), "{e}");
}
