//! The vector file format (docs/vectors.md): one MCAP file per vector.
//!
//! - One channel per sensor, carrying the raw values exactly as the device
//!   will serve them, each message stamped (log time, ns) with the time
//!   from which the sample is valid: `/sensor/adxl345`, `/sensor/itg3205`,
//!   `/sensor/hmc5883l`, `/sensor/bmp280`, `/sensor/lidar_lite_v3`.
//! - `/truth` for synthetic vectors (position, velocity, attitude,
//!   acceleration, range to the surface under the LIDAR).
//! - A metadata record `poda.vector`: format version, kind (synthetic or
//!   recorded), scenario (all its parameters, as JSON), seed, generator
//!   version, units.
//! - Messages are JSON with a JSON schema per channel, so Foxglove opens a
//!   vector and plots any field; beside them, `/foxglove/...` channels in
//!   Foxglove's own protobuf schemas (truth transform and pose, the LIDAR
//!   beam, the world's scene: [`crate::foxglove_data`]) for its 3D panel.
//!   Chunks are zstd-compressed.
//!
//! Writing is deterministic: the same data gives the same bytes. Reading
//! checks everything a corrupt or hand-edited file can get wrong and names
//! the file, the channel and the message index in its errors.

use crate::foxglove_data::{self, Encode};
use crate::{Tracks, TruthSample, GENERATOR_VERSION};
use poda_devices::Nanos;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::{Cursor, Seek, Write};
use std::path::{Path, PathBuf};

/// Version of this layout, in the metadata record.
pub const FORMAT_VERSION: &str = "1";
/// Name of the metadata record.
pub const METADATA_NAME: &str = "poda.vector";

/// Metadata key of the calibration a vector carries (JSON, [`crate::calibration::Calibration`]).
pub const CALIBRATION_KEY: &str = "calibration";

use crate::topics::{sensor_channels, truth_channel, UNITS};
pub use crate::topics::{SENSOR_TOPICS, TRUTH_TOPIC};

mod read;
pub use read::{read_bytes, read_file, MAX_CHUNK_BYTES, MAX_TIME_NS};

/// Whether a vector was generated or recorded from a board.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    Synthetic,
    Recorded,
}

/// The metadata record of a vector.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct VectorMeta {
    pub format_version: String,
    pub kind: Kind,
    pub name: String,
    /// The scenario with all its parameters (synthetic vectors).
    pub scenario: Option<serde_json::Value>,
    pub seed: Option<u64>,
    pub generator: String,
    /// Anything else the writer recorded (e.g. the board and date of a recording).
    pub extra: BTreeMap<String, String>,
}

/// A vector read back from a file.
#[derive(Debug, Clone, PartialEq)]
pub struct Vector {
    pub meta: VectorMeta,
    pub tracks: Tracks,
    pub truth: Vec<TruthSample>,
    /// Messages on channels this format does not define (kept as counts: a
    /// recording's telemetry channels, say).
    pub other_channels: BTreeMap<String, u64>,
    /// The messages of a recording's `/telemetry/...` channels, as JSON with
    /// their log times (the frames the board or the simulation sent).
    pub telemetry: BTreeMap<String, Vec<(Nanos, serde_json::Value)>>,
    /// The file has no data-section CRC and some chunk has none either
    /// (legal MCAP): damage to it cannot be detected; tools warn.
    pub unchecked: bool,
}

impl Vector {
    /// Time of the last sample on any sensor channel.
    pub fn duration_ns(&self) -> Nanos {
        let last = |ts: &[Nanos]| ts.iter().copied().max().unwrap_or(0);
        [
            last(&self.tracks.accel.samples().iter().map(|s| s.0).collect::<Vec<_>>()),
            last(&self.tracks.gyro.samples().iter().map(|s| s.0).collect::<Vec<_>>()),
            last(&self.tracks.mag.samples().iter().map(|s| s.0).collect::<Vec<_>>()),
            last(&self.tracks.baro.samples().iter().map(|s| s.0).collect::<Vec<_>>()),
            last(&self.tracks.lidar.samples().iter().map(|s| s.0).collect::<Vec<_>>()),
        ]
        .into_iter()
        .max()
        .unwrap_or(0)
    }
}

/// Why a vector file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum VectorError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: not a valid MCAP file: {reason}")]
    Corrupt { path: PathBuf, reason: String },
    #[error("{path}: corrupt after message {index} (counting from 0): {reason}")]
    CorruptAt { path: PathBuf, index: u64, reason: String },
    #[error("{path}: no `{METADATA_NAME}` metadata record: not a poda-hil vector")]
    NoMetadata { path: PathBuf },
    #[error("{path}: metadata: {reason}")]
    BadMetadata { path: PathBuf, reason: String },
    #[error("{path}: channel {topic} is missing (a vector needs {topics})", topics = SENSOR_TOPICS.join(", "))]
    MissingChannel { path: PathBuf, topic: String },
    #[error("{path}: channel {topic} has no messages")]
    EmptyChannel { path: PathBuf, topic: String },
    #[error(
        "{path}: channel {topic} has schema {schema:?} (encoding {encoding:?}); expected {expected:?} (jsonschema)"
    )]
    UnknownSchema { path: PathBuf, topic: String, schema: String, encoding: String, expected: String },
    #[error("{path}: channel {topic} message {index}: {reason}")]
    BadMessage { path: PathBuf, topic: String, index: u64, reason: String },
    #[error(
        "{path}: channel {topic} message {index}: time {t_ns} ns goes backwards (previous message at {prev_ns} ns)"
    )]
    Backwards { path: PathBuf, topic: String, index: u64, t_ns: Nanos, prev_ns: Nanos },
    #[error("{path}: channel {topic} message {index}: {field} = {value} is outside the device's range {range}")]
    OutOfRange { path: PathBuf, topic: String, index: u64, field: &'static str, value: i64, range: &'static str },
    #[error("writing {path}: {reason}")]
    Write { path: PathBuf, reason: String },
}

/// Writes vectors and recordings: the standard channels, plus any extra
/// JSON channels a recording adds.
pub struct VectorWriter<W: Write + Seek> {
    w: mcap::Writer<W>,
    channels: BTreeMap<String, (u16, u32)>,
    path: PathBuf,
}

fn werr(path: &Path, e: impl std::fmt::Display) -> VectorError {
    VectorError::Write { path: path.to_path_buf(), reason: e.to_string() }
}

impl<W: Write + Seek> VectorWriter<W> {
    /// Starts a vector on `out` (`path` is for messages only).
    pub fn new(out: W, path: &Path) -> Result<Self, VectorError> {
        let opts = mcap::WriteOptions::new()
            .library(GENERATOR_VERSION)
            .profile("")
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .chunk_size(Some(256 * 1024));
        let w = opts.create(out).map_err(|e| werr(path, e))?;
        let mut me = Self { w, channels: BTreeMap::new(), path: path.to_path_buf() };
        for c in sensor_channels() {
            me.add_channel(c.topic, &c.schema_name, &c.schema)?;
        }
        Ok(me)
    }

    /// Adds a JSON channel with a JSON schema (idempotent per topic).
    pub fn add_channel(&mut self, topic: &str, schema_name: &str, schema: &str) -> Result<(), VectorError> {
        if self.channels.contains_key(topic) {
            return Ok(());
        }
        let sid = self.w.add_schema(schema_name, "jsonschema", schema.as_bytes()).map_err(|e| werr(&self.path, e))?;
        let cid = self.w.add_channel(sid, topic, "json", &BTreeMap::new()).map_err(|e| werr(&self.path, e))?;
        self.channels.insert(topic.to_string(), (cid, 0));
        Ok(())
    }

    /// Adds a channel of one of Foxglove's well-known schemas (protobuf,
    /// [`crate::foxglove_data`]; idempotent per topic).
    pub fn add_foxglove_channel<T: Encode>(&mut self, topic: &str) -> Result<(), VectorError> {
        if self.channels.contains_key(topic) {
            return Ok(());
        }
        let Some(schema) = T::get_schema() else {
            return Err(werr(&self.path, format!("channel {topic}: the message type has no schema")));
        };
        let sid = self.w.add_schema(&schema.name, &schema.encoding, &schema.data).map_err(|e| werr(&self.path, e))?;
        let cid = self
            .w
            .add_channel(sid, topic, &T::get_message_encoding(), &BTreeMap::new())
            .map_err(|e| werr(&self.path, e))?;
        self.channels.insert(topic.to_string(), (cid, 0));
        Ok(())
    }

    /// Writes one Foxglove message on a channel added before.
    pub fn write_foxglove<T: Encode>(&mut self, topic: &str, t_ns: Nanos, msg: &T) -> Result<(), VectorError> {
        let data = foxglove_data::encode(msg).map_err(|e| werr(&self.path, format!("channel {topic}: {e}")))?;
        self.write_raw(topic, t_ns, &data)
    }

    /// Writes the Foxglove channels of a synthetic vector: the truth's
    /// transform and pose, the LIDAR's beam at each truth time (its latest
    /// raw reading), and the world's scene ([`crate::foxglove_data`]).
    pub fn write_foxglove_truth(
        &mut self,
        truth: &[TruthSample],
        tracks: &Tracks,
        world: &crate::world::World,
    ) -> Result<(), VectorError> {
        use foxglove::messages::{FrameTransform, LaserScan, PoseInFrame, SceneUpdate};
        self.add_foxglove_channel::<SceneUpdate>(foxglove_data::SCENE_TOPIC)?;
        self.add_foxglove_channel::<FrameTransform>(foxglove_data::TF_TOPIC)?;
        self.add_foxglove_channel::<PoseInFrame>(foxglove_data::TRUTH_POSE_TOPIC)?;
        self.add_foxglove_channel::<LaserScan>(foxglove_data::LIDAR_TOPIC)?;
        self.write_foxglove(foxglove_data::SCENE_TOPIC, 0, &foxglove_data::scene(world))?;
        let lidar = tracks.lidar.samples();
        let mut next = 0;
        for s in truth {
            let (tf, pose) = foxglove_data::truth_messages(s);
            self.write_foxglove(foxglove_data::TF_TOPIC, s.t_ns, &tf)?;
            self.write_foxglove(foxglove_data::TRUTH_POSE_TOPIC, s.t_ns, &pose)?;
            while next < lidar.len() && lidar[next].0 <= s.t_ns {
                next += 1;
            }
            if next > 0 {
                let cm = lidar[next - 1].1.distance_cm;
                let scan = foxglove_data::lidar_scan(s.t_ns, f64::from(cm) / 100.0);
                self.write_foxglove(foxglove_data::LIDAR_TOPIC, s.t_ns, &scan)?;
            }
        }
        Ok(())
    }

    /// Writes one JSON message on a channel added before.
    pub fn write_json<T: Serialize>(&mut self, topic: &str, t_ns: Nanos, value: &T) -> Result<(), VectorError> {
        let data = serde_json::to_vec(value).map_err(|e| werr(&self.path, e))?;
        self.write_raw(topic, t_ns, &data)
    }

    fn write_raw(&mut self, topic: &str, t_ns: Nanos, data: &[u8]) -> Result<(), VectorError> {
        let Some((cid, seq)) = self.channels.get_mut(topic) else {
            return Err(werr(&self.path, format!("channel {topic} was not added")));
        };
        let header =
            mcap::records::MessageHeader { channel_id: *cid, sequence: *seq, log_time: t_ns, publish_time: t_ns };
        *seq += 1;
        self.w.write_to_known_channel(&header, data).map_err(|e| werr(&self.path, e))
    }

    /// Writes every sample of every track.
    pub fn write_tracks(&mut self, tracks: &Tracks) -> Result<(), VectorError> {
        for (t, s) in tracks.accel.samples() {
            self.write_json(SENSOR_TOPICS[0], *t, s)?;
        }
        for (t, s) in tracks.gyro.samples() {
            self.write_json(SENSOR_TOPICS[1], *t, s)?;
        }
        for (t, s) in tracks.mag.samples() {
            self.write_json(SENSOR_TOPICS[2], *t, s)?;
        }
        for (t, s) in tracks.baro.samples() {
            self.write_json(SENSOR_TOPICS[3], *t, s)?;
        }
        for (t, s) in tracks.lidar.samples() {
            self.write_json(SENSOR_TOPICS[4], *t, s)?;
        }
        Ok(())
    }

    /// Writes the truth channel.
    pub fn write_truth(&mut self, truth: &[TruthSample]) -> Result<(), VectorError> {
        let c = truth_channel();
        self.add_channel(c.topic, &c.schema_name, &c.schema)?;
        for s in truth {
            self.write_json(TRUTH_TOPIC, s.t_ns, s)?;
        }
        Ok(())
    }

    /// Writes the metadata record.
    pub fn write_meta(&mut self, meta: &VectorMeta) -> Result<(), VectorError> {
        let mut m = meta.extra.clone();
        m.insert("format_version".into(), meta.format_version.clone());
        m.insert(
            "kind".into(),
            serde_json::to_value(meta.kind).map_err(|e| werr(&self.path, e))?.as_str().unwrap_or("").into(),
        );
        m.insert("name".into(), meta.name.clone());
        if let Some(s) = &meta.scenario {
            m.insert("scenario".into(), serde_json::to_string(s).map_err(|e| werr(&self.path, e))?);
        }
        if let Some(seed) = meta.seed {
            m.insert("seed".into(), seed.to_string());
        }
        m.insert("generator".into(), meta.generator.clone());
        m.insert("units".into(), UNITS.into());
        self.w
            .write_metadata(&mcap::records::Metadata { name: METADATA_NAME.into(), metadata: m })
            .map_err(|e| werr(&self.path, e))
    }

    /// Flushes what has been written so far (a recording stays readable up to here).
    pub fn flush(&mut self) -> Result<(), VectorError> {
        self.w.flush().map_err(|e| werr(&self.path, e))
    }

    /// Ends the file (summary, footer).
    pub fn finish(mut self) -> Result<W, VectorError> {
        self.w.finish().map_err(|e| werr(&self.path, e))?;
        Ok(self.w.into_inner())
    }
}

/// The bytes of a synthetic vector.
pub fn synthetic_bytes(generated: &crate::Generated) -> Result<Vec<u8>, VectorError> {
    let path = Path::new("<memory>");
    let mut w = VectorWriter::new(Cursor::new(Vec::new()), path)?;
    w.write_meta(&VectorMeta {
        format_version: FORMAT_VERSION.into(),
        kind: Kind::Synthetic,
        name: generated.scenario.name.clone(),
        scenario: Some(serde_json::to_value(&generated.scenario).map_err(|e| werr(path, e))?),
        seed: Some(generated.seed),
        generator: GENERATOR_VERSION.into(),
        extra: match &generated.calibration {
            Some(c) => {
                BTreeMap::from([(CALIBRATION_KEY.to_string(), serde_json::to_string(c).map_err(|e| werr(path, e))?)])
            }
            None => BTreeMap::new(),
        },
    })?;
    w.write_tracks(&generated.tracks)?;
    w.write_truth(&generated.truth)?;
    w.write_foxglove_truth(&generated.truth, &generated.tracks, &generated.scenario.world_with_objects())?;
    Ok(w.finish()?.into_inner())
}

/// Writes a synthetic vector to a file.
pub fn write_synthetic(path: &Path, generated: &crate::Generated) -> Result<(), VectorError> {
    let bytes = synthetic_bytes(generated)?;
    std::fs::write(path, bytes).map_err(|source| VectorError::Io { path: path.to_path_buf(), source })
}
