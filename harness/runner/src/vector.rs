//! Vectors as sample sources, and runs recorded as MCAP.

use crate::accuracy::AccuracyReport;
use crate::run::RunOutput;
use crate::source::{SampleSource, SourceError, Tracks};
use poda_devices::Nanos;
use poda_proto::Frame;
use poda_vectors::mcap_format::{self, Kind, Vector, VectorError, VectorMeta, VectorWriter};
use poda_vectors::topics::{self, Channel};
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
        let (_, first) = self.vector.telemetry.get(topics::CONFIG_TOPIC)?.first()?;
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
        let Some(msgs) = self.vector.telemetry.get(topics::TICK_TOPIC) else { return Ok(Vec::new()) };
        msgs.iter()
            .enumerate()
            .map(|(index, (_, v))| {
                serde_json::from_value(v.clone()).map_err(|e| VectorError::BadMessage {
                    path: self.path.clone(),
                    topic: topics::TICK_TOPIC.into(),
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
        let mut why = Vec::new();
        let mut differs = |what: &str, same: bool| {
            if !same {
                why.push(format!("raw {what}"));
            }
        };
        differs("accel", rec.accel == rep.accel);
        differs("gyro", (rec.gyro_temp, rec.gyro) == (rep.gyro_temp, rep.gyro));
        differs("mag", rec.mag == rep.mag);
        differs("baro", (rec.baro_adc_t, rec.baro_adc_p) == (rep.baro_adc_t, rep.baro_adc_p));
        differs("lidar", rec.lidar_cm == rep.lidar_cm);
        differs("health", rec.health == rep.health);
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

/// The channels a recording adds (defined with every other channel in
/// `poda_vectors::topics`).
use poda_vectors::foxglove_data as fx;
pub use poda_vectors::topics::{ACCURACY_TOPIC, CHECK_SUMMARY_TOPIC, DIVERGENCE_TOPIC, TELEMETRY_TOPICS};

/// A recording being written, run or board: the file, the telemetry
/// channels, each frame on its channel, a flush every ten ticks (a
/// recording cut short keeps whole chunks a streaming reader reads).
pub(crate) struct Recording {
    pub w: VectorWriter<std::io::BufWriter<std::fs::File>>,
    ticks: u64,
    /// Where the estimate's origin is in the world frame (the truth's first
    /// x, y; 0 without a truth), for its Foxglove pose.
    origin: [f64; 3],
}

impl Recording {
    /// Creates the file (its sensor channels declared, nothing written yet).
    pub fn create(path: &Path) -> Result<Self, VectorError> {
        let file =
            std::fs::File::create(path).map_err(|source| VectorError::Io { path: path.to_path_buf(), source })?;
        Ok(Self { w: VectorWriter::new(std::io::BufWriter::new(file), path)?, ticks: 0, origin: [0.0; 3] })
    }

    /// Declares the telemetry channels, and the estimate's Foxglove pose
    /// and transform (`poda_vectors::foxglove_data`).
    pub fn add_telemetry_channels(&mut self) -> Result<(), VectorError> {
        for (topic, name, schema) in topics::telemetry_channels() {
            self.w.add_channel(topic, &name, &schema)?;
        }
        self.w.add_foxglove_channel::<fx::messages::PoseInFrame>(fx::ESTIMATE_POSE_TOPIC)?;
        self.w.add_foxglove_channel::<fx::messages::FrameTransform>(fx::ESTIMATE_TF_TOPIC)
    }

    /// The estimate's pose in the world frame of a tick (its x, y moved to
    /// the truth's start, z the height the estimator keeps).
    fn estimate(&mut self, t: &poda_proto::Tick, t_ns: Nanos) -> Result<(), VectorError> {
        let (pose, tf) = fx::estimate_pose(t_ns, t.pos, t.att, self.origin);
        self.w.write_foxglove(fx::ESTIMATE_POSE_TOPIC, t_ns, &pose)?;
        self.w.write_foxglove(fx::ESTIMATE_TF_TOPIC, t_ns, &tf)
    }

    /// Declares a channel of `poda_vectors::topics`.
    pub fn add(&mut self, c: &Channel) -> Result<(), VectorError> {
        self.w.add_channel(c.topic, &c.schema_name, &c.schema)
    }

    /// Writes a frame from the firmware on its telemetry channel (the
    /// host's commands are not recorded).
    pub fn telemetry(&mut self, f: &Frame, t_ns: Nanos) -> Result<(), VectorError> {
        match f {
            Frame::Hello(h) => self.w.write_json(topics::HELLO_TOPIC, t_ns, h),
            Frame::Config(c) => self.w.write_json(topics::CONFIG_TOPIC, t_ns, c),
            Frame::Tick(t) => {
                self.w.write_json(topics::TICK_TOPIC, t_ns, t)?;
                self.estimate(t, t_ns)
            }
            Frame::CalResult(r) => self.w.write_json(topics::CAL_RESULT_TOPIC, t_ns, r),
            Frame::State(_)
            | Frame::SetConfig(_)
            | Frame::StartCalibration(_)
            | Frame::Reset(_)
            | Frame::Inject(_)
            | Frame::GetConfig(_) => Ok(()),
        }
    }

    /// Counts a tick written; flushes after every tenth.
    pub fn tick_done(&mut self) -> Result<(), VectorError> {
        self.ticks += 1;
        if self.ticks.is_multiple_of(10) {
            self.w.flush()?;
        }
        Ok(())
    }
}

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
    rec: Recording,
    source_name: String,
    /// The calibration the run's board booted with (kept in the metadata,
    /// so a replay of the recording boots the same board).
    calibration: Option<String>,
    /// The source vector's scenario (kept in the metadata).
    scenario: Option<serde_json::Value>,
    meta_written: bool,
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
        let mut rec = Recording::create(path)?;
        rec.w.write_tracks(tracks)?;
        if !truth.is_empty() {
            rec.w.write_truth(truth)?;
            let world = poda_vectors::scenario::world_of_json(with.scenario);
            rec.w.write_foxglove_truth(truth, tracks, &world)?;
            rec.origin = fx::estimate_origin(truth);
        }
        rec.add_telemetry_channels()?;
        rec.w.flush()?;
        Ok(Self {
            rec,
            source_name: source_name.to_string(),
            calibration,
            scenario: with.scenario.cloned(),
            meta_written: false,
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
        self.rec.w.write_meta(&VectorMeta {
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
        if let Frame::Hello(h) = &f.frame {
            self.meta(Some(h))?;
        }
        self.rec.telemetry(&f.frame, f.t_ns)?;
        match &f.frame {
            Frame::Hello(_) => self.rec.w.flush(),
            Frame::Tick(_) => self.rec.tick_done(),
            _ => Ok(()),
        }
    }

    /// Writes the checker's results (and the accuracy against the truth,
    /// when there is one) and ends the file (summary, footer).
    pub fn finish(mut self, out: &RunOutput, accuracy: Option<&AccuracyReport>) -> Result<(), VectorError> {
        self.meta(Some(&out.hello.frame))?;
        let rec = &mut self.rec;
        rec.add(&Channel::of::<crate::checker::Divergence>(DIVERGENCE_TOPIC))?;
        for d in &out.check.first {
            rec.w.write_json(DIVERGENCE_TOPIC, d.t_ns, d)?;
        }
        rec.add(&Channel::of::<crate::checker::CheckReport>(CHECK_SUMMARY_TOPIC))?;
        rec.w.write_json(CHECK_SUMMARY_TOPIC, out.virtual_ns, &out.check)?;
        if let Some(a) = accuracy {
            rec.add(&Channel::of::<AccuracyReport>(ACCURACY_TOPIC))?;
            rec.w.write_json(ACCURACY_TOPIC, out.virtual_ns, a)?;
        }
        self.rec.w.finish()?;
        Ok(())
    }

    /// Ends the file when the run failed (no output): valid up to the last frame.
    pub fn abandon(mut self) -> Result<(), VectorError> {
        self.meta(None)?;
        self.rec.w.finish().map(|_| ())
    }
}

/// Writes a board's stream as a recorded vector: each tick's raw values on
/// the sensor channels, timed from the hello frame so a simulated replay
/// lines them up with its own ticks (`time_origin = hello`), plus every
/// frame on the telemetry channels. Flushed as it goes, so a recording cut
/// by Ctrl-C or an unplug is finished up to the last frame by
/// [`TickRecorder::finish`].
pub struct TickRecorder {
    rec: Recording,
    hello_t: Option<Nanos>,
    period_ns: u64,
    /// Last raw values per device (held through unhealthy ticks).
    last: Option<poda_proto::Tick>,
    /// Per device, the seq of the last tick that read it (a part slower
    /// than the tick is not read every tick: `Tick::read`).
    last_read: [Option<u32>; 5],
    /// The board reset: its tick times start again, so the sensor channels
    /// (a replayable vector of one boot) stop; telemetry goes on.
    frozen: bool,
    /// The first write error (the live check goes on; finish reports it).
    error: Option<VectorError>,
}

impl TickRecorder {
    /// Starts a recording at `path`; `source` says what was recorded (the
    /// port and date, say).
    pub fn create(path: &Path, source: &str) -> Result<Self, VectorError> {
        let mut rec = Recording::create(path)?;
        let mut extra = BTreeMap::new();
        extra.insert("source".into(), source.to_string());
        extra.insert("time_origin".into(), "hello".into());
        rec.w.write_meta(&VectorMeta {
            format_version: mcap_format::FORMAT_VERSION.into(),
            kind: Kind::Recorded,
            name: format!("recording of {source}"),
            scenario: None,
            seed: None,
            generator: poda_vectors::GENERATOR_VERSION.into(),
            extra,
        })?;
        rec.add_telemetry_channels()?;
        Ok(Self {
            rec,
            hello_t: None,
            period_ns: 100_000_000,
            last: None,
            last_read: [None; 5],
            frozen: false,
            error: None,
        })
    }

    /// Records one frame (after the board's first hello).
    pub(crate) fn frame(&mut self, f: &Frame, t_ns: Nanos) {
        // Errors while recording are kept for finish(); a full disk must
        // not stop the live check.
        if let Err(e) = self.try_frame(f, t_ns) {
            self.error.get_or_insert(e);
        }
    }

    fn try_frame(&mut self, f: &Frame, t_ns: Nanos) -> Result<(), VectorError> {
        if let Frame::Hello(h) = f {
            if self.hello_t.is_none() {
                self.hello_t = Some(t_ns);
                self.period_ns = 1_000_000_000 / u64::from(h.tick_hz.max(1));
            } else if !h.sent_again() {
                // A reset (a hello sent again, GetConfig, is the same boot).
                self.frozen = true;
            }
        }
        self.rec.telemetry(f, t_ns)?;
        if let Frame::Tick(t) = f {
            if self.hello_t.is_some() && !self.frozen {
                self.sensors(t)?;
            }
            self.rec.tick_done()?;
        }
        Ok(())
    }

    /// Tick k's values, stamped k periods (the replay moves each track onto
    /// the simulated firmware's own read times: `run::aligned_tracks`). A
    /// device the tick did not read (a part slower than the tick) gets no
    /// sample; the next read's is stamped one period after the read before
    /// it, so on the replay it is what the device measures over the whole
    /// span between those two reads, as on the board.
    fn sensors(&mut self, t: &poda_proto::Tick) -> Result<(), VectorError> {
        use poda_devices::{AccelSample, BaroSample, GyroSample, LidarSample, MagSample};
        use poda_vectors::topics::SENSOR_TOPICS;
        let prev = self.last.unwrap_or(*t);
        let mut stamps = [None; 5];
        for (i, stamp) in stamps.iter_mut().enumerate() {
            if t.read(i) {
                let from = self.last_read[i].map_or(t.seq, |r| r.saturating_add(1).min(t.seq));
                *stamp = Some(u64::from(from) * self.period_ns);
                self.last_read[i] = Some(t.seq);
            }
        }
        let pick = |i: usize| if t.health & (1 << i) != 0 { t } else { &prev };
        let w = &mut self.rec.w;
        if let Some(at) = stamps[0] {
            w.write_json(SENSOR_TOPICS[0], at, &AccelSample { raw: pick(0).accel })?;
        }
        if let Some(at) = stamps[1] {
            let g = pick(1);
            w.write_json(SENSOR_TOPICS[1], at, &GyroSample { temp: g.gyro_temp, rate: g.gyro })?;
        }
        if let Some(at) = stamps[2] {
            w.write_json(SENSOR_TOPICS[2], at, &MagSample { raw: pick(2).mag })?;
        }
        if let Some(at) = stamps[3] {
            let b = pick(3);
            w.write_json(SENSOR_TOPICS[3], at, &BaroSample { adc_t: b.baro_adc_t, adc_p: b.baro_adc_p })?;
        }
        if let Some(at) = stamps[4] {
            w.write_json(SENSOR_TOPICS[4], at, &LidarSample { distance_cm: pick(4).lidar_cm })?;
        }
        self.last = Some(*t);
        Ok(())
    }

    /// Finishes the file (summary and footer), valid up to the last frame.
    pub fn finish(self) -> Result<(), VectorError> {
        let end = self.rec.w.finish().map(|_| ());
        match self.error {
            Some(e) => Err(e),
            None => end,
        }
    }
}

#[cfg(test)]
mod schema_tests {
    use super::*;

    /// Every field a `/check/summary` message carries is in its schema
    /// (the hand-written schema listed 3 of 7).
    #[test]
    fn the_check_schemas_list_every_field_they_serialise() {
        let c = Channel::of::<crate::checker::CheckReport>(CHECK_SUMMARY_TOPIC);
        assert_eq!(c.schema_name, "poda.CheckReport");
        let schema: serde_json::Value = serde_json::from_str(&c.schema).unwrap();
        let msg = serde_json::to_value(crate::checker::CheckReport::default()).unwrap();
        let props = schema["properties"].as_object().expect("properties");
        for key in msg.as_object().unwrap().keys() {
            assert!(props.contains_key(key), "{key} missing from {}", c.schema);
        }
        assert!(props.len() >= 7, "{}", c.schema);
        let a = Channel::of::<AccuracyReport>(ACCURACY_TOPIC);
        assert_eq!(a.schema_name, "poda.AccuracyReport");
        assert!(a.schema.contains("fused_h") && a.schema.contains("stations"), "{}", a.schema);
    }
}
