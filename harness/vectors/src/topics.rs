//! Every channel a vector or a run recording carries: its topic, schema
//! name and JSON schema, defined here once for the writer, the reader and
//! the recorders (docs/vectors.md).
//!
//! - `/sensor/...`: the five devices' raw values (what the emulated devices serve);
//! - `/truth`: the true state of a synthetic vector;
//! - `/telemetry/...`: the frames the firmware sent (a recording);
//! - `/check/...`: the checker's and the accuracy's results (a run recording).

use poda_proto::{json_schema, CalResult, Config, Frame, Hello, Tick};

/// A JSON channel: topic, schema name and JSON schema.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Channel {
    pub topic: &'static str,
    pub schema_name: &'static str,
    pub schema: &'static str,
}

/// The five sensor topics, in `poda_proto::dev` order.
pub const SENSOR_TOPICS: [&str; 5] =
    ["/sensor/adxl345", "/sensor/itg3205", "/sensor/hmc5883l", "/sensor/bmp280", "/sensor/lidar_lite_v3"];
pub const TRUTH_TOPIC: &str = "/truth";

pub const ACCEL_SCHEMA: &str = r#"{"title":"poda.AccelSample","description":"ADXL345 x/y/z counts, full resolution (3.9 mg/LSB)","type":"object","properties":{"raw":{"type":"array","items":{"type":"integer","minimum":-32768,"maximum":32767},"minItems":3,"maxItems":3}},"required":["raw"]}"#;
pub const GYRO_SCHEMA: &str = r#"{"title":"poda.GyroSample","description":"ITG-3205 temperature counts (T = 35 + (temp + 13200) / 280 degC) and x/y/z rate counts (14.375 LSB per deg/s)","type":"object","properties":{"temp":{"type":"integer","minimum":-32768,"maximum":32767},"rate":{"type":"array","items":{"type":"integer","minimum":-32768,"maximum":32767},"minItems":3,"maxItems":3}},"required":["temp","rate"]}"#;
pub const MAG_SCHEMA: &str = r#"{"title":"poda.MagSample","description":"HMC5883L x/y/z counts at 1090 LSB/Ga (-4096 = overflow)","type":"object","properties":{"raw":{"type":"array","items":{"type":"integer","minimum":-4096,"maximum":2047},"minItems":3,"maxItems":3}},"required":["raw"]}"#;
pub const BARO_SCHEMA: &str = r#"{"title":"poda.BaroSample","description":"BMP280 20-bit uncompensated temperature and pressure","type":"object","properties":{"adc_t":{"type":"integer","minimum":0,"maximum":1048575},"adc_p":{"type":"integer","minimum":0,"maximum":1048575}},"required":["adc_t","adc_p"]}"#;
pub const LIDAR_SCHEMA: &str = r#"{"title":"poda.LidarSample","description":"LIDAR-Lite v3 distance in cm (1 = invalid measurement)","type":"object","properties":{"distance_cm":{"type":"integer","minimum":0,"maximum":4000}},"required":["distance_cm"]}"#;
pub const TRUTH_SCHEMA: &str = r#"{"title":"poda.Truth","description":"True state: world frame x forward, y left, z up (m); roll/pitch/yaw (rad); acceleration in the world frame (m/s^2); range along the LIDAR axis to the first surface (m, null if none within 40 m)","type":"object","properties":{"t_ns":{"type":"integer"},"pos":{"type":"array","items":{"type":"number"}},"vel":{"type":"array","items":{"type":"number"}},"att":{"type":"array","items":{"type":"number"}},"acc":{"type":"array","items":{"type":"number"}},"range_m":{"type":["number","null"]}},"required":["t_ns","pos","vel","att","acc"]}"#;

/// The five sensor channels every vector has, in `poda_proto::dev` order.
pub const SENSOR_CHANNELS: [Channel; 5] = [
    Channel { topic: SENSOR_TOPICS[0], schema_name: "poda.AccelSample", schema: ACCEL_SCHEMA },
    Channel { topic: SENSOR_TOPICS[1], schema_name: "poda.GyroSample", schema: GYRO_SCHEMA },
    Channel { topic: SENSOR_TOPICS[2], schema_name: "poda.MagSample", schema: MAG_SCHEMA },
    Channel { topic: SENSOR_TOPICS[3], schema_name: "poda.BaroSample", schema: BARO_SCHEMA },
    Channel { topic: SENSOR_TOPICS[4], schema_name: "poda.LidarSample", schema: LIDAR_SCHEMA },
];
/// The truth channel of a synthetic vector.
pub const TRUTH_CHANNEL: Channel = Channel { topic: TRUTH_TOPIC, schema_name: "poda.Truth", schema: TRUTH_SCHEMA };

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
        Frame::State(_) | Frame::SetConfig(_) | Frame::StartCalibration(_) | Frame::Reset(_) | Frame::Inject(_) => None,
    }
}

/// The checker's divergences, its summary and the accuracy (a run recording).
pub const DIVERGENCE_TOPIC: &str = "/check/divergence";
pub const CHECK_SUMMARY_TOPIC: &str = "/check/summary";
/// The estimates against the truth and the envelope's verdict (docs/accuracy.md).
pub const ACCURACY_TOPIC: &str = "/check/accuracy";

pub const DIVERGENCE_CHANNEL: Channel = Channel {
    topic: DIVERGENCE_TOPIC,
    schema_name: "poda.Divergence",
    schema: r#"{"title":"poda.Divergence","description":"An estimate field where firmware and reference differ","type":"object","properties":{"seq":{"type":"integer"},"t_ns":{"type":"integer"},"field":{"type":"string"},"firmware":{"type":"number"},"reference":{"type":"number"},"firmware_bits":{"type":"integer"},"reference_bits":{"type":"integer"},"ulps":{"type":"integer"}}}"#,
};
pub const CHECK_SUMMARY_CHANNEL: Channel = Channel {
    topic: CHECK_SUMMARY_TOPIC,
    schema_name: "poda.CheckReport",
    schema: r#"{"title":"poda.CheckReport","description":"The checker's counters at the end of the run","type":"object","properties":{"ticks_checked":{"type":"integer"},"divergent_ticks":{"type":"integer"},"divergences":{"type":"integer"}}}"#,
};
pub const ACCURACY_CHANNEL: Channel = Channel {
    topic: ACCURACY_TOPIC,
    schema_name: "poda.AccuracyReport",
    schema: r#"{"title":"poda.AccuracyReport","description":"The estimates against the truth at the end of the run (docs/accuracy.md): per-estimate RMS/bias/max error, hovering stations (Table 1 rows), detection flags; and the [expect] envelope's verdict","type":"object","properties":{"accuracy":{"type":"object","properties":{"ticks_compared":{"type":"integer"},"pos":{"type":"object"},"vel":{"type":"object"},"att":{"type":"object"},"range_f":{"type":["object","null"]},"fused_h":{"type":["object","null"]},"stations":{"type":"array"},"flags":{"type":"array"}}},"envelope":{"type":["object","null"],"properties":{"bounds":{"type":"object"},"exceeded":{"type":"array"},"not_measured":{"type":"array"}}}},"required":["accuracy"]}"#,
};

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
        let all = SENSOR_CHANNELS.into_iter().chain([
            TRUTH_CHANNEL,
            DIVERGENCE_CHANNEL,
            CHECK_SUMMARY_CHANNEL,
            ACCURACY_CHANNEL,
        ]);
        for c in all {
            let v: serde_json::Value = serde_json::from_str(c.schema).unwrap();
            assert_eq!(v["title"], c.schema_name, "{}", c.topic);
        }
        for (topic, name, schema) in telemetry_channels() {
            let v: serde_json::Value = serde_json::from_str(&schema).unwrap();
            assert_eq!(v["title"], name, "{topic}");
        }
    }
}
