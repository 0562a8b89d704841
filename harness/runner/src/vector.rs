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
    /// The EEPROM the vector's board powers up with, as `hil run` boots it:
    /// the vector's calibration (see [`VectorSource::calibration`]) in the
    /// firmware's records, or None for a fresh board.
    pub fn power_up_eeprom(&self) -> Option<Vec<u8>> {
        self.calibration().map(|c| crate::eeprom::calibration_image(&c))
    }

    /// Reads and checks a vector file.
    pub fn open(path: &Path) -> Result<Self, VectorError> {
        Ok(Self { path: path.to_path_buf(), vector: mcap_format::read_file(path)? })
    }
}

impl VectorSource {
    /// The calibration the vector carries (metadata key `calibration`), if
    /// any; for a board recording without one, what the board's first
    /// configuration frame says it booted with (X and the LiDAR table), so
    /// its replay boots the same (None if that was the default: a fresh board).
    pub fn calibration(&self) -> Option<poda_vectors::calibration::Calibration> {
        if let Some(c) = self.vector.meta.calibration() {
            return Some(c);
        }
        let (_, first) = self.vector.telemetry.get(TELEMETRY_TOPICS[1])?.first()?;
        let c: poda_proto::Config = serde_json::from_value(first.clone()).ok()?;
        let n = usize::from(c.lidar_bias_n).min(poda_proto::LIDAR_BIAS_MAX);
        if c.source == poda_proto::config_source::DEFAULT && n == 0 {
            return None;
        }
        Some(poda_vectors::calibration::Calibration {
            x: c.x,
            lidar_bias: (0..n).map(|i| [c.lidar_bias_at_m[i], c.lidar_bias_m[i]]).collect(),
            how: "the recorded board's configuration at boot".into(),
        })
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
/// decoded frame on a telemetry channel, and the checker's results; with
/// the calibration the board booted with (so the replay boots the same).
pub fn record_run(
    path: &Path,
    source_name: &str,
    tracks: &Tracks,
    truth: &[TruthSample],
    out: &RunOutput,
    calibration: Option<&poda_vectors::calibration::Calibration>,
) -> Result<(), VectorError> {
    let extra = RecordExtra { scenario: None, calibration };
    record_run_with(path, source_name, tracks, truth, out, &extra, None)
}

/// What a recording carries beyond the run itself.
#[derive(Debug, Clone, Copy, Default)]
pub struct RecordExtra<'a> {
    /// The source vector's scenario (metadata `scenario`), so a replay of
    /// the recording has its world and envelope.
    pub scenario: Option<&'a serde_json::Value>,
    /// The calibration the run's board booted with (metadata
    /// `calibration`), so a replay of the recording boots the same board.
    pub calibration: Option<&'a poda_vectors::calibration::Calibration>,
}

/// [`record_run`], with a scenario, a calibration and the accuracy (on
/// [`ACCURACY_TOPIC`]).
pub fn record_run_with(
    path: &Path,
    source_name: &str,
    tracks: &Tracks,
    truth: &[TruthSample],
    out: &RunOutput,
    with: &RecordExtra,
    accuracy: Option<&AccuracyReport>,
) -> Result<(), VectorError> {
    let mut r = RunRecorder::create(path, source_name, tracks, truth, with)?;
    for f in &out.frames {
        r.frame(f)?;
    }
    r.finish(out, accuracy)
}

/// A run recording written as the run goes ([`record_run`]'s format): the
/// tracks and truth first, then each frame as it arrives, flushed every
/// ten ticks (a run killed mid-way leaves whole chunks a streaming reader
/// reads), the metadata at the hello, the check at [`RunRecorder::finish`].
pub struct RunRecorder {
    w: VectorWriter<std::io::BufWriter<std::fs::File>>,
    source_name: String,
    /// The calibration the run's board booted with (kept in the metadata,
    /// so a replay of the recording boots the same board).
    calibration: Option<String>,
    /// The source vector's scenario (kept in the metadata).
    scenario: Option<serde_json::Value>,
    meta_written: bool,
    ticks: u64,
}

impl RunRecorder {
    /// Creates the file and writes the tracks and truth.
    pub fn create(
        path: &Path,
        source_name: &str,
        tracks: &Tracks,
        truth: &[TruthSample],
        with: &RecordExtra,
    ) -> Result<Self, VectorError> {
        let calibration = with
            .calibration
            .map(|c| {
                serde_json::to_string(c)
                    .map_err(|e| VectorError::Write { path: path.to_path_buf(), reason: e.to_string() })
            })
            .transpose()?;
        let file =
            std::fs::File::create(path).map_err(|source| VectorError::Io { path: path.to_path_buf(), source })?;
        let mut w = VectorWriter::new(std::io::BufWriter::new(file), path)?;
        w.write_tracks(tracks)?;
        if !truth.is_empty() {
            w.write_truth(truth)?;
        }
        use poda_proto::{json_schema, CalResult, Config, Hello, Tick};
        for (topic, layout) in
            TELEMETRY_TOPICS.iter().zip([Hello::LAYOUT, Config::LAYOUT, Tick::LAYOUT, CalResult::LAYOUT])
        {
            w.add_channel(topic, &format!("poda.{}", layout.name), &json_schema(&layout))?;
        }
        w.flush()?;
        Ok(Self {
            w,
            source_name: source_name.to_string(),
            calibration,
            scenario: with.scenario.cloned(),
            meta_written: false,
            ticks: 0,
        })
    }

    fn meta(&mut self, hello: Option<&poda_proto::Hello>) -> Result<(), VectorError> {
        if self.meta_written {
            return Ok(());
        }
        self.meta_written = true;
        let mut extra = BTreeMap::new();
        extra.insert("source".into(), format!("simulated run of {}", self.source_name));
        if let Some(h) = hello {
            extra.insert("firmware".into(), h.fw_version_string());
            extra.insert("protocol".into(), h.proto_version.to_string());
            extra.insert("tick_hz".into(), h.tick_hz.to_string());
        }
        if let Some(c) = &self.calibration {
            extra.insert(mcap_format::CALIBRATION_KEY.into(), c.clone());
        }
        self.w.write_meta(&VectorMeta {
            format_version: mcap_format::FORMAT_VERSION.into(),
            kind: Kind::Recorded,
            name: format!("run of {}", self.source_name),
            scenario: self.scenario.clone(),
            seed: None,
            generator: poda_vectors::GENERATOR_VERSION.into(),
            extra,
        })
    }

    /// Writes one frame.
    pub fn frame(&mut self, f: &crate::Received<Frame>) -> Result<(), VectorError> {
        match &f.frame {
            Frame::Hello(h) => {
                self.meta(Some(h))?;
                self.w.write_json(TELEMETRY_TOPICS[0], f.t_ns, h)?;
                self.w.flush()?;
            }
            Frame::Config(c) => self.w.write_json(TELEMETRY_TOPICS[1], f.t_ns, c)?,
            Frame::Tick(t) => {
                self.w.write_json(TELEMETRY_TOPICS[2], f.t_ns, t)?;
                self.ticks += 1;
                if self.ticks.is_multiple_of(10) {
                    self.w.flush()?;
                }
            }
            Frame::CalResult(r) => self.w.write_json(TELEMETRY_TOPICS[3], f.t_ns, r)?,
            Frame::SetConfig(_) | Frame::StartCalibration(_) | Frame::Reset(_) | Frame::Inject(_) => {}
        }
        Ok(())
    }

    /// Writes the checker's results (and the accuracy against the truth,
    /// when there is one) and ends the file (summary, footer).
    pub fn finish(mut self, out: &RunOutput, accuracy: Option<&AccuracyReport>) -> Result<(), VectorError> {
        self.meta(Some(&out.hello.frame))?;
        let w = &mut self.w;
        w.add_channel(DIVERGENCE_TOPIC, "poda.Divergence", DIVERGENCE_SCHEMA)?;
        for d in &out.check.first {
            w.write_json(DIVERGENCE_TOPIC, d.t_ns, d)?;
        }
        w.add_channel(CHECK_SUMMARY_TOPIC, "poda.CheckReport", CHECK_SCHEMA)?;
        w.write_json(CHECK_SUMMARY_TOPIC, out.virtual_ns, &out.check)?;
        if let Some(a) = accuracy {
            w.add_channel(ACCURACY_TOPIC, "poda.AccuracyReport", ACCURACY_SCHEMA)?;
            w.write_json(ACCURACY_TOPIC, out.virtual_ns, a)?;
        }
        self.w.finish()?;
        Ok(())
    }

    /// Ends the file when the run failed (no output): valid up to the last frame.
    pub fn abandon(mut self) -> Result<(), VectorError> {
        self.meta(None)?;
        self.w.finish().map(|_| ())
    }
}
