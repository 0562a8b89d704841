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
//!   vector and plots any field. Chunks are zstd-compressed.
//!
//! Writing is deterministic: the same data gives the same bytes. Reading
//! checks everything a corrupt or hand-edited file can get wrong and names
//! the file, the channel and the message index in its errors.

use crate::{Tracks, TruthSample, GENERATOR_VERSION};
use poda_devices::{AccelSample, BaroSample, GyroSample, LidarSample, MagSample, Nanos, Track};
use serde::{de::DeserializeOwned, Serialize};
use std::collections::BTreeMap;
use std::io::{Cursor, Seek, Write};
use std::path::{Path, PathBuf};

/// Version of this layout, in the metadata record.
pub const FORMAT_VERSION: &str = "1";
/// Name of the metadata record.
pub const METADATA_NAME: &str = "poda.vector";

/// Metadata key of the calibration a vector carries (JSON, [`crate::calibration::Calibration`]).
pub const CALIBRATION_KEY: &str = "calibration";

use crate::topics::{SENSOR_CHANNELS, TRUTH_CHANNEL, UNITS};
pub use crate::topics::{SENSOR_TOPICS, TRUTH_TOPIC};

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
        for c in SENSOR_CHANNELS {
            me.add_channel(c.topic, c.schema_name, c.schema)?;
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

    /// Writes one JSON message on a channel added before.
    pub fn write_json<T: Serialize>(&mut self, topic: &str, t_ns: Nanos, value: &T) -> Result<(), VectorError> {
        let Some((cid, seq)) = self.channels.get_mut(topic) else {
            return Err(werr(&self.path, format!("channel {topic} was not added")));
        };
        let data = serde_json::to_vec(value).map_err(|e| werr(&self.path, e))?;
        let header =
            mcap::records::MessageHeader { channel_id: *cid, sequence: *seq, log_time: t_ns, publish_time: t_ns };
        *seq += 1;
        self.w.write_to_known_channel(&header, &data).map_err(|e| werr(&self.path, e))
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
        self.add_channel(TRUTH_CHANNEL.topic, TRUTH_CHANNEL.schema_name, TRUTH_CHANNEL.schema)?;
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
    Ok(w.finish()?.into_inner())
}

/// Writes a synthetic vector to a file.
pub fn write_synthetic(path: &Path, generated: &crate::Generated) -> Result<(), VectorError> {
    let bytes = synthetic_bytes(generated)?;
    std::fs::write(path, bytes).map_err(|source| VectorError::Io { path: path.to_path_buf(), source })
}

/// Reads a vector file.
pub fn read_file(path: &Path) -> Result<Vector, VectorError> {
    let bytes = std::fs::read(path).map_err(|source| VectorError::Io { path: path.to_path_buf(), source })?;
    read_bytes(&bytes, path)
}

struct ChannelInfo {
    topic: String,
    schema: String,
    encoding: String,
    count: u64,
    last_t: Option<Nanos>,
}

/// Per-sensor samples while reading.
#[derive(Default)]
struct Collect {
    accel: Vec<(Nanos, AccelSample)>,
    gyro: Vec<(Nanos, GyroSample)>,
    mag: Vec<(Nanos, MagSample)>,
    baro: Vec<(Nanos, BaroSample)>,
    lidar: Vec<(Nanos, LidarSample)>,
    truth: Vec<TruthSample>,
}

/// Reads a vector from its bytes (`path` names it in errors): the file's
/// integrity first, then every record in order, then the tracks.
pub fn read_bytes(bytes: &[u8], path: &Path) -> Result<Vector, VectorError> {
    let unchecked = check_integrity(bytes, path)?;
    let records = mcap::read::ChunkFlattener::new_with_options(bytes, mcap::read::Options::ValidateChunkCrcs.into())
        .map_err(|e| VectorError::Corrupt { path: path.to_path_buf(), reason: e.to_string() })?;
    let mut reader = Reader::new(path);
    for record in records {
        let record = record.map_err(|e| VectorError::CorruptAt {
            path: path.to_path_buf(),
            index: reader.messages,
            reason: e.to_string(),
        })?;
        reader.record(record)?;
    }
    reader.finish(unchecked)
}

/// The summary, footer, data and chunk checks before anything is read:
/// Ok(true) when the file carries no CRC at all (legal, but unchecked).
fn check_integrity(bytes: &[u8], path: &Path) -> Result<bool, VectorError> {
    let corrupt = |reason: String| VectorError::Corrupt { path: path.to_path_buf(), reason };
    // The summary and footer must be there: a truncated file is corrupt
    // (a recording cut by an unplug is finished by its writer).
    let footer = mcap::read::footer(bytes).map_err(|e| corrupt(format!("{e} (truncated?)")))?;
    let data_crc = check_data_crc(bytes, footer.summary_start).map_err(corrupt)?;
    let chunks_crc = check_chunks(bytes).map_err(corrupt)?;
    Ok(!data_crc && !chunks_crc)
}

/// What [`read_bytes`] has read so far.
struct Reader<'a> {
    path: &'a Path,
    schemas: BTreeMap<u16, (String, String)>,
    channels: BTreeMap<u16, ChannelInfo>,
    meta: Option<BTreeMap<String, String>>,
    collect: Collect,
    /// Messages read, on every channel.
    messages: u64,
    other: BTreeMap<String, u64>,
    telemetry: BTreeMap<String, Vec<(Nanos, serde_json::Value)>>,
}

impl<'a> Reader<'a> {
    fn new(path: &'a Path) -> Self {
        Reader {
            path,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            meta: None,
            collect: Collect::default(),
            messages: 0,
            other: BTreeMap::new(),
            telemetry: BTreeMap::new(),
        }
    }

    fn record(&mut self, record: mcap::records::Record<'_>) -> Result<(), VectorError> {
        match record {
            mcap::records::Record::Schema { header, .. } => {
                self.schemas.insert(header.id, (header.name.clone(), header.encoding.clone()));
            }
            mcap::records::Record::Channel(ch) => {
                // The summary section repeats channel records: keep the first.
                let (schema, encoding) = self.schemas.get(&ch.schema_id).cloned().unwrap_or_default();
                self.channels.entry(ch.id).or_insert(ChannelInfo {
                    topic: ch.topic.clone(),
                    schema,
                    encoding,
                    count: 0,
                    last_t: None,
                });
            }
            mcap::records::Record::Metadata(m) if m.name == METADATA_NAME => self.meta = Some(m.metadata),
            mcap::records::Record::Message { header, data } => self.message(&header, &data)?,
            _ => {}
        }
        Ok(())
    }

    /// A message: on a declared channel, stamped in order and in range,
    /// then decoded into its track (or kept as telemetry, or counted).
    fn message(&mut self, header: &mcap::records::MessageHeader, data: &[u8]) -> Result<(), VectorError> {
        let path = self.path;
        let Some(ch) = self.channels.get_mut(&header.channel_id) else {
            return Err(VectorError::CorruptAt {
                path: path.to_path_buf(),
                index: self.messages,
                reason: format!("message on channel id {} that was never declared", header.channel_id),
            });
        };
        self.messages += 1;
        let index = ch.count;
        ch.count += 1;
        check_time(path, ch, index, self.messages - 1, header.log_time)?;
        ch.last_t = Some(header.log_time);
        if crate::topics::is_telemetry(&ch.topic) {
            let v: serde_json::Value = parse_json(path, ch, index, data)?;
            self.telemetry.entry(ch.topic.clone()).or_default().push((header.log_time, v));
        }
        decode_message(path, ch, index, header.log_time, data, &mut self.collect, &mut self.other)
    }

    /// The metadata and the five sensor tracks, each present and not empty.
    fn finish(self, unchecked: bool) -> Result<Vector, VectorError> {
        let path = self.path;
        let p = || path.to_path_buf();
        let meta = parse_meta(path, self.meta.ok_or_else(|| VectorError::NoMetadata { path: p() })?)?;
        for topic in SENSOR_TOPICS {
            let Some(ch) = self.channels.values().find(|ch| ch.topic == topic) else {
                return Err(VectorError::MissingChannel { path: p(), topic: topic.into() });
            };
            if ch.count == 0 {
                return Err(VectorError::EmptyChannel { path: p(), topic: topic.into() });
            }
        }
        let mk = |topic: &str, e: poda_devices::TrackError| VectorError::BadMessage {
            path: p(),
            topic: topic.into(),
            index: 0,
            reason: e.to_string(),
        };
        let c = self.collect;
        let tracks = Tracks {
            accel: Track::new(c.accel).map_err(|e| mk(SENSOR_TOPICS[0], e))?,
            gyro: Track::new(c.gyro).map_err(|e| mk(SENSOR_TOPICS[1], e))?,
            mag: Track::new(c.mag).map_err(|e| mk(SENSOR_TOPICS[2], e))?,
            baro: Track::new(c.baro).map_err(|e| mk(SENSOR_TOPICS[3], e))?,
            lidar: Track::new(c.lidar).map_err(|e| mk(SENSOR_TOPICS[4], e))?,
        };
        Ok(Vector { meta, tracks, truth: c.truth, other_channels: self.other, telemetry: self.telemetry, unchecked })
    }
}

/// A message's log time: not before the channel's previous one, and within
/// [`MAX_TIME_NS`]. `index` counts on the channel, `message` in the file.
fn check_time(path: &Path, ch: &ChannelInfo, index: u64, message: u64, t: Nanos) -> Result<(), VectorError> {
    if let Some(prev) = ch.last_t {
        if t < prev {
            return Err(VectorError::Backwards {
                path: path.to_path_buf(),
                topic: ch.topic.clone(),
                index,
                t_ns: t,
                prev_ns: prev,
            });
        }
    }
    if t > MAX_TIME_NS {
        return Err(VectorError::CorruptAt {
            path: path.to_path_buf(),
            index: message,
            reason: format!(
                "{} message {index} is stamped {} ns ({:.0} h): vectors are limited to {} h",
                ch.topic,
                t,
                t as f64 / 3.6e12,
                MAX_TIME_NS / 3_600_000_000_000
            ),
        });
    }
    Ok(())
}

/// No message may be stamped later than this (24 h): a vector's length
/// sets how long a run lasts.
pub const MAX_TIME_NS: Nanos = 24 * 3_600_000_000_000;

/// No chunk may decompress to more than this (64 MiB; this project's
/// writer makes 256 KiB chunks), so a small file cannot claim gigabytes.
pub const MAX_CHUNK_BYTES: u64 = 64 << 20;

/// Checks every chunk's header before anything is decompressed: a known
/// compression (lz4 is legal MCAP but not built in) and a bounded size.
/// Returns whether every chunk carries a CRC.
fn check_chunks(bytes: &[u8]) -> Result<bool, String> {
    let mut all_crc = true;
    let reader = mcap::read::LinearReader::new(bytes).map_err(|e| e.to_string())?;
    for (k, record) in reader.enumerate() {
        // A damaged record ends the scan (the reader would yield its error
        // again and again); the full read below reports it.
        let Ok(record) = record else { break };
        let mcap::records::Record::Chunk { header, .. } = record else { continue };
        all_crc &= header.uncompressed_crc != 0;
        match header.compression.as_str() {
            "" | "zstd" => {}
            "lz4" => return Err(format!("chunk {k} is lz4-compressed: this build reads zstd or uncompressed chunks (re-save the file with zstd)")),
            other => return Err(format!("chunk {k} has an unknown compression {other:?}")),
        }
        if header.uncompressed_size > MAX_CHUNK_BYTES {
            return Err(format!(
                "chunk {k} claims {} bytes uncompressed ({} compressed): more than the {} MiB a chunk may hold",
                header.uncompressed_size,
                header.compressed_size,
                MAX_CHUNK_BYTES >> 20
            ));
        }
    }
    Ok(all_crc)
}

/// Checks the data section CRC in the DataEnd record (the 13 bytes before
/// the summary section), so damage anywhere in the data section is caught,
/// message indexes included.
fn check_data_crc(bytes: &[u8], summary_start: u64) -> Result<bool, String> {
    const MAGIC_AND_FOOTER: usize = 8 + 1 + 8 + 20;
    let end = if summary_start == 0 { bytes.len().saturating_sub(MAGIC_AND_FOOTER) } else { summary_start as usize };
    if end < 13 + 8 || end > bytes.len() {
        return Err(format!("summary offset {summary_start} is outside the file"));
    }
    let rec = &bytes[end - 13..end];
    if rec[0] != 0x0F || u64::from_le_bytes(rec[1..9].try_into().unwrap_or_default()) != 4 {
        return Err("no data-end record before the summary section".into());
    }
    let saved = u32::from_le_bytes(rec[9..13].try_into().unwrap_or_default());
    if saved != 0 {
        let calculated = crc32fast::hash(&bytes[..end - 13]);
        if saved != calculated {
            return Err(format!("data section CRC mismatch (file says {saved:08X}, bytes give {calculated:08X})"));
        }
    }
    Ok(saved != 0)
}

fn parse_json<T: DeserializeOwned>(path: &Path, ch: &ChannelInfo, index: u64, data: &[u8]) -> Result<T, VectorError> {
    serde_json::from_slice(data).map_err(|e| VectorError::BadMessage {
        path: path.to_path_buf(),
        topic: ch.topic.clone(),
        index,
        reason: format!("not a valid {} message: {e}", ch.schema),
    })
}

fn check_schema(path: &Path, ch: &ChannelInfo, expected: &str) -> Result<(), VectorError> {
    if ch.schema != expected || ch.encoding != "jsonschema" {
        return Err(VectorError::UnknownSchema {
            path: path.to_path_buf(),
            topic: ch.topic.clone(),
            schema: ch.schema.clone(),
            encoding: ch.encoding.clone(),
            expected: expected.into(),
        });
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn decode_message(
    path: &Path,
    ch: &ChannelInfo,
    index: u64,
    t: Nanos,
    data: &[u8],
    c: &mut Collect,
    other: &mut BTreeMap<String, u64>,
) -> Result<(), VectorError> {
    let range = |field: &'static str, value: i64, lo: i64, hi: i64, text: &'static str| {
        if value < lo || value > hi {
            Err(VectorError::OutOfRange {
                path: path.to_path_buf(),
                topic: ch.topic.clone(),
                index,
                field,
                value,
                range: text,
            })
        } else {
            Ok(())
        }
    };
    match ch.topic.as_str() {
        "/sensor/adxl345" => {
            check_schema(path, ch, "poda.AccelSample")?;
            c.accel.push((t, parse_json(path, ch, index, data)?));
        }
        "/sensor/itg3205" => {
            check_schema(path, ch, "poda.GyroSample")?;
            c.gyro.push((t, parse_json(path, ch, index, data)?));
        }
        "/sensor/hmc5883l" => {
            check_schema(path, ch, "poda.MagSample")?;
            let s: MagSample = parse_json(path, ch, index, data)?;
            for v in s.raw {
                range("raw", v as i64, -4096, 2047, "-4096..=2047 (-4096 = overflow)")?;
            }
            c.mag.push((t, s));
        }
        "/sensor/bmp280" => {
            check_schema(path, ch, "poda.BaroSample")?;
            let s: BaroSample = parse_json(path, ch, index, data)?;
            range("adc_t", s.adc_t as i64, 0, 0xFFFFF, "0..=0xFFFFF (20 bits)")?;
            range("adc_p", s.adc_p as i64, 0, 0xFFFFF, "0..=0xFFFFF (20 bits)")?;
            c.baro.push((t, s));
        }
        "/sensor/lidar_lite_v3" => {
            check_schema(path, ch, "poda.LidarSample")?;
            let s: LidarSample = parse_json(path, ch, index, data)?;
            range("distance_cm", s.distance_cm as i64, 0, 4000, "0..=4000 cm (40 m)")?;
            c.lidar.push((t, s));
        }
        "/truth" => {
            check_schema(path, ch, "poda.Truth")?;
            c.truth.push(parse_json(path, ch, index, data)?);
        }
        other_topic => *other.entry(other_topic.to_string()).or_insert(0) += 1,
    }
    Ok(())
}

/// Parses and checks a `calibration` metadata value.
fn parse_calibration(text: &str) -> Result<crate::calibration::Calibration, String> {
    let c: crate::calibration::Calibration =
        serde_json::from_str(text).map_err(|e| format!("{CALIBRATION_KEY}: {e}"))?;
    if let Some(v) = c.x.iter().find(|v| !v.is_finite()) {
        return Err(format!("{CALIBRATION_KEY}: x holds {v}"));
    }
    if c.lidar_bias.len() > crate::calibration::MAX_POINTS {
        return Err(format!(
            "{CALIBRATION_KEY}: lidar_bias has {} points; the firmware's table holds {}",
            c.lidar_bias.len(),
            crate::calibration::MAX_POINTS
        ));
    }
    if let Some(p) = c.lidar_bias.iter().find(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return Err(format!("{CALIBRATION_KEY}: lidar_bias point {p:?} is not finite"));
    }
    if let Some(w) = c.lidar_bias.windows(2).find(|w| w[1][0] <= w[0][0]) {
        return Err(format!(
            "{CALIBRATION_KEY}: lidar_bias readings must increase strictly ({} m then {} m)",
            w[0][0], w[1][0]
        ));
    }
    Ok(c)
}

impl VectorMeta {
    /// The calibration the vector carries (checked when it was read), if any.
    pub fn calibration(&self) -> Option<crate::calibration::Calibration> {
        self.extra.get(CALIBRATION_KEY).and_then(|c| parse_calibration(c).ok())
    }
}

fn parse_meta(path: &Path, mut m: BTreeMap<String, String>) -> Result<VectorMeta, VectorError> {
    let bad = |reason: String| VectorError::BadMetadata { path: path.to_path_buf(), reason };
    let format_version = m.remove("format_version").ok_or_else(|| bad("no format_version".into()))?;
    if format_version != FORMAT_VERSION {
        return Err(bad(format!("format version {format_version}; this tool reads version {FORMAT_VERSION}")));
    }
    let kind = match m.remove("kind").as_deref() {
        Some("synthetic") => Kind::Synthetic,
        Some("recorded") => Kind::Recorded,
        other => return Err(bad(format!("kind {other:?}; expected \"synthetic\" or \"recorded\""))),
    };
    let scenario = match m.remove("scenario") {
        Some(s) => Some(serde_json::from_str(&s).map_err(|e| bad(format!("scenario is not JSON: {e}")))?),
        None => None,
    };
    let seed = match m.remove("seed") {
        Some(s) => Some(s.parse().map_err(|_| bad(format!("seed {s:?} is not a number")))?),
        None => None,
    };
    m.remove("units");
    if let Some(c) = m.get(CALIBRATION_KEY) {
        parse_calibration(c).map_err(bad)?;
    }
    Ok(VectorMeta {
        format_version,
        kind,
        name: m.remove("name").unwrap_or_default(),
        scenario,
        seed,
        generator: m.remove("generator").unwrap_or_default(),
        extra: m,
    })
}
