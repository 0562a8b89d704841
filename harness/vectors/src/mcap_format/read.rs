//! Reading a vector: the file's integrity (footer, data and chunk CRCs,
//! chunk sizes), then every record, each message checked (declared
//! channel, time order, range, schema) and decoded into its track, then
//! the metadata.

use super::*;
use poda_devices::{AccelSample, BaroSample, GyroSample, LidarSample, MagSample, Track};
use serde::de::DeserializeOwned;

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

    /// The world the vector was generated in, with the mission's objects
    /// (the GVI plate), or the default world (the ground) when the vector
    /// carries no scenario (a board recording).
    pub fn world(&self) -> crate::world::World {
        crate::scenario::world_of_json(self.scenario.as_ref())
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
