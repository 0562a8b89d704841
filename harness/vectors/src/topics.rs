//! Every channel a vector or a run recording carries: its topic, schema
//! name and JSON schema, defined here once for the writer, the reader and
//! the recorders (docs/vectors.md). The JSON schemas come from the message
//! types (`schemars`), never from hand-written strings; the `/check/...`
//! channels' types live in the runner, which builds them with
//! [`Channel::of`]. Foxglove's own schemas: [`crate::foxglove_data`].
//!
//! - `/sensor/...`: the five devices' raw values (what the emulated devices serve);
//! - `/truth`: the true state of a synthetic vector;
//! - `/telemetry/...`: the frames the firmware sent (a recording);
//! - `/check/...`: the checker's and the accuracy's results (a run recording).

use poda_proto::{json_schema, CalResult, Config, Frame, Hello, Tick};

/// A JSON channel: topic, schema name and JSON schema.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Channel {
    pub topic: &'static str,
    pub schema_name: String,
    pub schema: String,
}

impl Channel {
    /// The channel of messages of type `T` on `topic`: its schema from the
    /// type, named by the schema's title (`poda.…`).
    pub fn of<T: schemars::JsonSchema>(topic: &'static str) -> Self {
        let schema = schemars::schema_for!(T);
        let schema_name =
            schema.get("title").and_then(|t| t.as_str()).map_or_else(|| T::schema_name().into_owned(), str::to_string);
        Self { topic, schema_name, schema: serde_json::to_string(&schema).expect("a schema serialises") }
    }
}

/// The five sensor topics, in `poda_proto::dev` order.
pub const SENSOR_TOPICS: [&str; 5] =
    ["/sensor/adxl345", "/sensor/itg3205", "/sensor/hmc5883l", "/sensor/bmp280", "/sensor/lidar_lite_v3"];
pub const TRUTH_TOPIC: &str = "/truth";

/// The five sensor channels every vector has, in `poda_proto::dev` order.
pub fn sensor_channels() -> [Channel; 5] {
    use poda_devices::{AccelSample, BaroSample, GyroSample, LidarSample, MagSample};
    [
        Channel::of::<AccelSample>(SENSOR_TOPICS[0]),
        Channel::of::<GyroSample>(SENSOR_TOPICS[1]),
        Channel::of::<MagSample>(SENSOR_TOPICS[2]),
        Channel::of::<BaroSample>(SENSOR_TOPICS[3]),
        Channel::of::<LidarSample>(SENSOR_TOPICS[4]),
    ]
}

/// The truth channel of a synthetic vector.
pub fn truth_channel() -> Channel {
    Channel::of::<crate::TruthSample>(TRUTH_TOPIC)
}

/// Units of every channel, recorded in the metadata.
pub const UNITS: &str = r#"{"/sensor/adxl345":"counts (3.9 mg/LSB)","/sensor/itg3205":"temp counts; rate counts (14.375 LSB per deg/s)","/sensor/hmc5883l":"counts (1090 LSB/Ga)","/sensor/bmp280":"20-bit raw","/sensor/lidar_lite_v3":"cm","/truth":"m, m/s, rad, m/s^2, m","log_time":"ns from the start of the vector"}"#;

/// What every telemetry topic starts with.
pub const TELEMETRY_PREFIX: &str = "/telemetry/";
/// The telemetry topics a recording carries: the hello, config, tick and
/// calibration-result frames, in that order.
pub const TELEMETRY_TOPICS: [&str; 4] =
    ["/telemetry/hello", "/telemetry/config", "/telemetry/tick", "/telemetry/cal_result"];
pub const HELLO_TOPIC: &str = TELEMETRY_TOPICS[0];
pub const CONFIG_TOPIC: &str = TELEMETRY_TOPICS[1];
pub const TICK_TOPIC: &str = TELEMETRY_TOPICS[2];
pub const CAL_RESULT_TOPIC: &str = TELEMETRY_TOPICS[3];

/// Whether a channel carries the firmware's frames (kept by the reader as
/// JSON, [`crate::mcap_format::Vector::telemetry`]).
pub fn is_telemetry(topic: &str) -> bool {
    topic.starts_with(TELEMETRY_PREFIX)
}

/// The telemetry channels: topic, schema name and the JSON schema of the
/// frame's wire layout (`poda_proto`).
pub fn telemetry_channels() -> [(&'static str, String, String); 4] {
    let layouts = [Hello::LAYOUT, Config::LAYOUT, Tick::LAYOUT, CalResult::LAYOUT];
    std::array::from_fn(|i| (TELEMETRY_TOPICS[i], format!("poda.{}", layouts[i].name), json_schema(&layouts[i])))
}

/// The telemetry topic a frame from the firmware is recorded on (None for
/// the host's commands, which are not recorded, and for State frames: the
/// firmware's state, which a replay computes again).
pub fn telemetry_topic(frame: &Frame) -> Option<&'static str> {
    match frame {
        Frame::Hello(_) => Some(HELLO_TOPIC),
        Frame::Config(_) => Some(CONFIG_TOPIC),
        Frame::Tick(_) => Some(TICK_TOPIC),
        Frame::CalResult(_) => Some(CAL_RESULT_TOPIC),
        Frame::State(_)
        | Frame::SetConfig(_)
        | Frame::StartCalibration(_)
        | Frame::Reset(_)
        | Frame::Inject(_)
        | Frame::GetConfig(_) => None,
    }
}

/// The checker's divergences, its summary and the accuracy (a run recording).
pub const DIVERGENCE_TOPIC: &str = "/check/divergence";
pub const CHECK_SUMMARY_TOPIC: &str = "/check/summary";
/// The estimates against the truth and the envelope's verdict (docs/accuracy.md).
pub const ACCURACY_TOPIC: &str = "/check/accuracy";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_telemetry_topic_is_telemetry_and_no_other_is() {
        for t in TELEMETRY_TOPICS {
            assert!(is_telemetry(t), "{t}");
        }
        for t in SENSOR_TOPICS.iter().chain([&TRUTH_TOPIC, &DIVERGENCE_TOPIC, &CHECK_SUMMARY_TOPIC, &ACCURACY_TOPIC]) {
            assert!(!is_telemetry(t), "{t}");
        }
    }

    #[test]
    fn each_schema_is_json_titled_with_its_name() {
        for c in sensor_channels().into_iter().chain([truth_channel()]) {
            let v: serde_json::Value = serde_json::from_str(&c.schema).unwrap();
            assert_eq!(v["title"], c.schema_name.as_str(), "{}", c.topic);
            assert!(c.schema_name.starts_with("poda."), "{}", c.topic);
        }
        for (topic, name, schema) in telemetry_channels() {
            let v: serde_json::Value = serde_json::from_str(&schema).unwrap();
            assert_eq!(v["title"], name, "{topic}");
        }
    }
}
