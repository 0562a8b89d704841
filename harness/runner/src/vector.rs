//! Vectors as sample sources, and runs recorded as MCAP.

use crate::accuracy::AccuracyReport;
use crate::run::RunOutput;
use crate::source::{SampleSource, SourceError, Tracks};
use poda_devices::Nanos;
use poda_proto::Frame;
use poda_vectors::mcap_format::{self, Kind, Vector, VectorError, VectorMeta, VectorWriter};
use poda_vectors::TruthSample;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A vector file, read and checked, ready to serve.
#[derive(Debug, Clone)]
pub struct VectorSource {
    pub path: PathBuf,
    pub vector: Vector,
}

impl VectorSource {
    /// Reads and checks a vector file.
    pub fn open(path: &Path) -> Result<Self, VectorError> {
        Ok(Self { path: path.to_path_buf(), vector: mcap_format::read_file(path)? })
    }
}

impl SampleSource for VectorSource {
    fn time_origin(&self) -> crate::source::TimeOrigin {
        match self.vector.meta.extra.get("time_origin").map(String::as_str) {
            Some("hello") => crate::source::TimeOrigin::Hello,
            _ => crate::source::TimeOrigin::Reset,
        }
    }
    fn name(&self) -> String {
        format!("{} ({})", self.path.display(), self.vector.meta.name)
    }
    fn duration_ns(&self) -> Nanos {
        self.vector.duration_ns()
    }
    fn tracks(&self) -> Result<Tracks, SourceError> {
        Ok(self.vector.tracks.clone())
    }
}

/// How a replay compares with the run it was recorded from.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct ReplayReport {
    /// Ticks compared (raw values, health, every estimate, flags).
    pub compared: u64,
    /// Recorded ticks the replay did not reach.
    pub missing: u64,
    /// The first differences, as sentences.
    pub mismatches: Vec<String>,
    pub mismatch_count: u64,
}

impl VectorSource {
    /// The tick frames recorded with this vector (a recording), if any.
    pub fn recorded_ticks(&self) -> Result<Vec<poda_proto::Tick>, VectorError> {
        let Some(msgs) = self.vector.telemetry.get(TELEMETRY_TOPICS[2]) else { return Ok(Vec::new()) };
        msgs.iter()
            .enumerate()
            .map(|(index, (_, v))| {
                serde_json::from_value(v.clone()).map_err(|e| VectorError::BadMessage {
                    path: self.path.clone(),
                    topic: TELEMETRY_TOPICS[2].into(),
                    index: index as u64,
                    reason: format!("not a tick frame: {e}"),
                })
            })
            .collect()
    }
}

/// Compares a replay's ticks with the recorded ones, bit for bit: the raw
/// values, health, every estimate and the flags (not the cycle counts,
/// which a real board's I²C timing changes).
pub fn compare_replay(recorded: &[poda_proto::Tick], replay: &[crate::Received<poda_proto::Tick>]) -> ReplayReport {
    use poda_reference::estimator::Outputs;
    let mut r = ReplayReport::default();
    for (k, rec) in recorded.iter().enumerate() {
        let Some(rep) = replay.get(k).map(|t| &t.frame) else {
            r.missing = (recorded.len() - k) as u64;
            break;
        };
        r.compared += 1;
        let raw = |t: &poda_proto::Tick| {
            (t.accel, t.gyro_temp, t.gyro, t.mag, t.baro_adc_t, t.baro_adc_p, t.lidar_cm, t.health)
        };
        let mut why = Vec::new();
        if raw(rec) != raw(rep) {
            why.push("raw values".to_string());
        }
        let (a, b) = (Outputs::of_tick(rec), Outputs::of_tick(rep));
        for ((name, i, x), (_, _, y)) in a.floats().zip(b.floats()) {
            if !crate::checker::same_bits(x, y) {
                why.push(format!(
                    "{name}[{i}] recorded {x:e} ({:#010x}) replayed {y:e} ({:#010x})",
                    x.to_bits(),
                    y.to_bits()
                ));
            }
        }
        if a.est_flags != b.est_flags {
            why.push(format!("est_flags {:#04x} vs {:#04x}", a.est_flags, b.est_flags));
        }
        if !why.is_empty() {
            r.mismatch_count += 1;
            if r.mismatches.len() < 10 {
                r.mismatches.push(format!("tick {} (seq {}): {}", k, rec.seq, why.join("; ")));
            }
        }
    }
    r
}

/// Topics a run recording adds to the vector channels.
pub const TELEMETRY_TOPICS: [&str; 4] =
    ["/telemetry/hello", "/telemetry/config", "/telemetry/tick", "/telemetry/cal_result"];
pub const DIVERGENCE_TOPIC: &str = "/check/divergence";
pub const CHECK_SUMMARY_TOPIC: &str = "/check/summary";
/// The estimates against the truth and the envelope's verdict (docs/accuracy.md).
pub const ACCURACY_TOPIC: &str = "/check/accuracy";

const DIVERGENCE_SCHEMA: &str = r#"{"title":"poda.Divergence","description":"An estimate field where firmware and reference differ","type":"object","properties":{"seq":{"type":"integer"},"t_ns":{"type":"integer"},"field":{"type":"string"},"firmware":{"type":"number"},"reference":{"type":"number"},"firmware_bits":{"type":"integer"},"reference_bits":{"type":"integer"},"ulps":{"type":"integer"}}}"#;
const CHECK_SCHEMA: &str = r#"{"title":"poda.CheckReport","description":"The checker's counters at the end of the run","type":"object","properties":{"ticks_checked":{"type":"integer"},"divergent_ticks":{"type":"integer"},"divergences":{"type":"integer"}}}"#;

const ACCURACY_SCHEMA: &str = r#"{"title":"poda.AccuracyReport","description":"The estimates against the truth at the end of the run (docs/accuracy.md): per-estimate RMS/bias/max error, hovering stations (Table 1 rows), detection flags; and the [expect] envelope's verdict","type":"object","properties":{"accuracy":{"type":"object","properties":{"ticks_compared":{"type":"integer"},"pos":{"type":"object"},"vel":{"type":"object"},"att":{"type":"object"},"range_f":{"type":["object","null"]},"fused_h":{"type":["object","null"]},"stations":{"type":"array"},"flags":{"type":"array"}}},"envelope":{"type":["object","null"],"properties":{"bounds":{"type":"object"},"exceeded":{"type":"array"},"not_measured":{"type":"array"}}}},"required":["accuracy"]}"#;

/// Writes a run as one MCAP: the input tracks (so the file is itself a
/// vector that replays the run), the truth when there is one, every
/// decoded frame on a telemetry channel, and the checker's results.
pub fn record_run(
    path: &Path,
    source_name: &str,
    tracks: &Tracks,
    truth: &[TruthSample],
    out: &RunOutput,
) -> Result<(), VectorError> {
    record_run_with(path, source_name, tracks, truth, out, &RecordExtra::default())
}

/// What a recording carries beyond the run itself.
#[derive(Debug, Clone, Copy, Default)]
pub struct RecordExtra<'a> {
    /// The source vector's scenario (metadata `scenario`), so a replay of
    /// the recording has its world and envelope.
    pub scenario: Option<&'a serde_json::Value>,
    /// The accuracy against the truth and the envelope's verdict, on
    /// [`ACCURACY_TOPIC`].
    pub accuracy: Option<&'a AccuracyReport>,
}

/// [`record_run`], with a scenario and the accuracy.
pub fn record_run_with(
    path: &Path,
    source_name: &str,
    tracks: &Tracks,
    truth: &[TruthSample],
    out: &RunOutput,
    with: &RecordExtra,
) -> Result<(), VectorError> {
    let file = std::fs::File::create(path).map_err(|source| VectorError::Io { path: path.to_path_buf(), source })?;
    let mut w = VectorWriter::new(std::io::BufWriter::new(file), path)?;
    let mut extra = BTreeMap::new();
    extra.insert("source".into(), format!("simulated run of {source_name}"));
    extra.insert("firmware".into(), out.hello.frame.fw_version_string());
    extra.insert("protocol".into(), out.hello.frame.proto_version.to_string());
    extra.insert("tick_hz".into(), out.hello.frame.tick_hz.to_string());
    w.write_meta(&VectorMeta {
        format_version: mcap_format::FORMAT_VERSION.into(),
        kind: Kind::Recorded,
        name: format!("run of {source_name}"),
        scenario: with.scenario.cloned(),
        seed: None,
        generator: poda_vectors::GENERATOR_VERSION.into(),
        extra,
    })?;
    w.write_tracks(tracks)?;
    if !truth.is_empty() {
        w.write_truth(truth)?;
    }
    use poda_proto::{json_schema, CalResult, Config, Hello, Tick};
    for (topic, layout) in TELEMETRY_TOPICS.iter().zip([Hello::LAYOUT, Config::LAYOUT, Tick::LAYOUT, CalResult::LAYOUT])
    {
        w.add_channel(topic, &format!("poda.{}", layout.name), &json_schema(&layout))?;
    }
    for f in &out.frames {
        match &f.frame {
            Frame::Hello(h) => w.write_json(TELEMETRY_TOPICS[0], f.t_ns, h)?,
            Frame::Config(c) => w.write_json(TELEMETRY_TOPICS[1], f.t_ns, c)?,
            Frame::Tick(t) => w.write_json(TELEMETRY_TOPICS[2], f.t_ns, t)?,
            Frame::CalResult(r) => w.write_json(TELEMETRY_TOPICS[3], f.t_ns, r)?,
            Frame::SetConfig(_) | Frame::StartCalibration(_) | Frame::Reset(_) | Frame::Inject(_) => {}
        }
    }
    w.add_channel(DIVERGENCE_TOPIC, "poda.Divergence", DIVERGENCE_SCHEMA)?;
    for d in &out.check.first {
        w.write_json(DIVERGENCE_TOPIC, d.t_ns, d)?;
    }
    w.add_channel(CHECK_SUMMARY_TOPIC, "poda.CheckReport", CHECK_SCHEMA)?;
    w.write_json(CHECK_SUMMARY_TOPIC, out.virtual_ns, &out.check)?;
    if let Some(a) = with.accuracy {
        w.add_channel(ACCURACY_TOPIC, "poda.AccuracyReport", ACCURACY_SCHEMA)?;
        w.write_json(ACCURACY_TOPIC, out.virtual_ns, a)?;
    }
    w.finish()?;
    Ok(())
}
