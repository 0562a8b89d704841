//! Live checking of a board's telemetry (DESIGN.md §7): bytes from a
//! serial port, a TCP bridge or a pseudo-terminal go through the same
//! decoder and checker as a simulated run, and can be recorded as a vector
//! that the simulated firmware replays bit for bit.
//!
//! [`LiveSession`] is transport-agnostic and push-style: feed it bytes with
//! [`LiveSession::push`]; it reports what a user must hear about (a reset, a
//! protocol mismatch) as [`LiveEvent`]s.

use crate::checker::{CheckReport, Checker};
use poda_devices::{AccelSample, BaroSample, GyroSample, LidarSample, MagSample, Nanos};
use poda_proto::{dev, Decoder, Event, Frame, FrameError, Hello, Tick};
use poda_vectors::mcap_format::{self, Kind, VectorError, VectorMeta, VectorWriter, SENSOR_TOPICS};
use std::collections::BTreeMap;
use std::path::Path;

/// What a live session noticed.
#[derive(Debug, Clone, PartialEq)]
pub enum LiveEvent {
    /// The board said hello (at boot); `reset` if it had already said hello once.
    Hello { hello: Hello, reset: bool },
    /// The board runs firmware with another protocol version: nothing can be checked.
    VersionMismatch(FrameError),
}

/// Counters of a live session.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct LiveStats {
    pub bytes: u64,
    pub frames: u64,
    pub tick_frames: u64,
    pub corrupt_frames: u64,
    /// Hello frames after the first: the board reset mid-stream.
    pub resets: u64,
    /// Ticks in which each device (dev:: order) was healthy.
    pub healthy_ticks: [u64; 5],
    /// Ticks lost between two received ones (sequence gaps).
    pub missing_ticks: u64,
}

/// The live session.
pub struct LiveSession {
    decoder: Decoder,
    checker: Checker,
    hello: Option<Hello>,
    stats: LiveStats,
    last_seq: Option<u32>,
    last_health: Option<u8>,
    recorder: Option<TickRecorder>,
}

impl Default for LiveSession {
    fn default() -> Self {
        Self::new()
    }
}

impl LiveSession {
    pub fn new() -> Self {
        Self {
            decoder: Decoder::mid_stream(),
            checker: Checker::new(),
            hello: None,
            stats: LiveStats::default(),
            last_seq: None,
            last_health: None,
            recorder: None,
        }
    }

    /// Records every tick's raw values (and the frames) from now on.
    pub fn record_to(&mut self, recorder: TickRecorder) {
        self.recorder = Some(recorder);
    }

    /// A command this host sent to the board (the checker follows it).
    pub fn command_sent(&mut self, f: &Frame) {
        self.checker.command(f);
    }

    /// Feeds bytes; `t_ns` is the host's time of arrival (for the recording).
    pub fn push(&mut self, bytes: &[u8], t_ns: Nanos) -> Vec<LiveEvent> {
        let mut events = Vec::new();
        self.stats.bytes += bytes.len() as u64;
        self.decoder.push(bytes);
        while let Some(e) = self.decoder.next_event() {
            match e {
                Event::Frame(f) => {
                    self.stats.frames += 1;
                    match &f {
                        Frame::Hello(h) => {
                            let reset = self.hello.is_some();
                            if reset {
                                self.stats.resets += 1;
                            }
                            self.hello = Some(*h);
                            self.last_seq = None;
                            events.push(LiveEvent::Hello { hello: *h, reset });
                        }
                        Frame::Tick(t) => self.tick(t),
                        _ => {}
                    }
                    self.checker.frame(&f, t_ns);
                    if let Some(r) = self.recorder.as_mut() {
                        r.frame(&f, t_ns);
                    }
                }
                Event::Corrupt { error: e @ FrameError::Version { .. }, .. } => {
                    self.stats.corrupt_frames += 1;
                    events.push(LiveEvent::VersionMismatch(e));
                }
                Event::Corrupt { .. } => self.stats.corrupt_frames += 1,
            }
        }
        events
    }

    fn tick(&mut self, t: &Tick) {
        self.stats.tick_frames += 1;
        for (i, n) in self.stats.healthy_ticks.iter_mut().enumerate() {
            if t.health & (1 << i) != 0 {
                *n += 1;
            }
        }
        if let Some(prev) = self.last_seq {
            if t.seq > prev + 1 {
                self.stats.missing_ticks += (t.seq - prev - 1) as u64;
            }
        }
        self.last_seq = Some(t.seq);
        self.last_health = Some(t.health);
    }

    pub fn hello(&self) -> Option<&Hello> {
        self.hello.as_ref()
    }

    pub fn stats(&self) -> LiveStats {
        let mut s = self.stats.clone();
        s.corrupt_frames = self.decoder.stats().corrupt_frames;
        s
    }

    pub fn check(&self) -> &CheckReport {
        self.checker.report()
    }

    /// Ends the session: finishes the recording, returns the checker's report.
    pub fn finish(self) -> Result<CheckReport, VectorError> {
        if let Some(r) = self.recorder {
            r.finish()?;
        }
        Ok(self.checker.into_report())
    }

    /// A one-line status for a progress display.
    pub fn status_line(&self, elapsed_s: f64) -> String {
        let s = self.stats();
        let fps = if elapsed_s > 0.0 { s.tick_frames as f64 / elapsed_s } else { 0.0 };
        let health: String = (0..5)
            .map(|i| {
                let ok = self.last_health().is_some_and(|h| h & (1 << i) != 0);
                format!("{}{}", dev::NAMES[i], if ok { "✓" } else { "✗" })
            })
            .collect::<Vec<_>>()
            .join(" ");
        format!(
            "{:>7.1} s  {:>6} ticks  {:>5.1} fps  {} divergences  {} corrupt  {} resets  {}",
            elapsed_s,
            s.tick_frames,
            fps,
            self.check().divergences,
            s.corrupt_frames,
            s.resets,
            health
        )
    }

    fn last_health(&self) -> Option<u8> {
        self.last_health
    }
}

/// Writes a board's stream as a recorded vector: each tick's raw values on
/// the sensor channels, timed from the hello frame so a simulated replay
/// lines them up with its own ticks (`time_origin = hello`), plus every
/// frame on the telemetry channels. Flushed as it goes, so a recording cut
/// by Ctrl-C or an unplug is finished up to the last frame by
/// [`TickRecorder::finish`].
pub struct TickRecorder {
    writer: VectorWriter<std::io::BufWriter<std::fs::File>>,
    hello_t: Option<Nanos>,
    period_ns: u64,
    /// Last raw values per device (held through unhealthy ticks).
    last: Option<Tick>,
    ticks: u64,
    /// The board reset: its tick times start again, so the sensor channels
    /// (a replayable vector of one boot) stop; telemetry goes on.
    frozen: bool,
}

/// Where, relative to tick k's nominal time after the hello (k + 1 periods),
/// each recorded sample starts being valid, in periods. Tick k's I²C reads
/// happen just after its tick; the LIDAR value it reads was measured from a
/// trigger at the end of tick k − 1, a few ms later.
const SENSOR_LEAD: f64 = 0.5;
const LIDAR_LEAD: f64 = 1.2;

impl TickRecorder {
    /// Starts a recording at `path`; `source` says what was recorded (the
    /// port and date, say).
    pub fn create(path: &Path, source: &str) -> Result<Self, VectorError> {
        let file = std::fs::File::create(path).map_err(|e| VectorError::Io { path: path.to_path_buf(), source: e })?;
        let mut writer = VectorWriter::new(std::io::BufWriter::new(file), path)?;
        let mut extra = BTreeMap::new();
        extra.insert("source".into(), source.to_string());
        extra.insert("time_origin".into(), "hello".into());
        writer.write_meta(&VectorMeta {
            format_version: mcap_format::FORMAT_VERSION.into(),
            kind: Kind::Recorded,
            name: format!("recording of {source}"),
            scenario: None,
            seed: None,
            generator: poda_vectors::GENERATOR_VERSION.into(),
            extra,
        })?;
        use poda_proto::{json_schema, CalResult, Config, Hello, Tick};
        for (topic, layout) in
            crate::vector::TELEMETRY_TOPICS.iter().zip([Hello::LAYOUT, Config::LAYOUT, Tick::LAYOUT, CalResult::LAYOUT])
        {
            writer.add_channel(topic, &format!("poda.{}", layout.name), &json_schema(&layout))?;
        }
        Ok(Self { writer, hello_t: None, period_ns: 100_000_000, last: None, ticks: 0, frozen: false })
    }

    fn frame(&mut self, f: &Frame, t_ns: Nanos) {
        // Errors while recording are kept for finish(); a full disk must
        // not stop the live check.
        let _ = self.try_frame(f, t_ns);
    }

    fn try_frame(&mut self, f: &Frame, t_ns: Nanos) -> Result<(), VectorError> {
        let topics = crate::vector::TELEMETRY_TOPICS;
        match f {
            Frame::Hello(h) => {
                if self.hello_t.is_none() {
                    self.hello_t = Some(t_ns);
                    self.period_ns = 1_000_000_000 / u64::from(h.tick_hz.max(1));
                } else {
                    self.frozen = true;
                }
                self.writer.write_json(topics[0], t_ns, h)
            }
            Frame::Config(c) => self.writer.write_json(topics[1], t_ns, c),
            Frame::CalResult(r) => self.writer.write_json(topics[3], t_ns, r),
            Frame::Tick(t) => {
                self.writer.write_json(topics[2], t_ns, t)?;
                if self.hello_t.is_some() && !self.frozen {
                    self.sensors(t)?;
                }
                self.ticks += 1;
                if self.ticks.is_multiple_of(10) {
                    self.writer.flush()?;
                }
                Ok(())
            }
            Frame::SetConfig(_) | Frame::StartCalibration(_) => Ok(()),
        }
    }

    fn sensors(&mut self, t: &Tick) -> Result<(), VectorError> {
        let p = self.period_ns as f64;
        let k = t.seq as f64 + 1.0;
        let at = |lead: f64| ((k - lead) * p).max(0.0) as Nanos;
        let prev = self.last.unwrap_or(*t);
        let pick = |bit: u8| if t.health & bit != 0 { t } else { &prev };
        let a = pick(dev::ACCEL);
        self.writer.write_json(SENSOR_TOPICS[0], at(SENSOR_LEAD), &AccelSample { raw: a.accel })?;
        let g = pick(dev::GYRO);
        self.writer.write_json(SENSOR_TOPICS[1], at(SENSOR_LEAD), &GyroSample { temp: g.gyro_temp, rate: g.gyro })?;
        let m = pick(dev::MAG);
        self.writer.write_json(SENSOR_TOPICS[2], at(SENSOR_LEAD), &MagSample { raw: m.mag })?;
        let b = pick(dev::BARO);
        self.writer.write_json(
            SENSOR_TOPICS[3],
            at(SENSOR_LEAD),
            &BaroSample { adc_t: b.baro_adc_t, adc_p: b.baro_adc_p },
        )?;
        let l = pick(dev::LIDAR);
        self.writer.write_json(SENSOR_TOPICS[4], at(LIDAR_LEAD), &LidarSample { distance_cm: l.lidar_cm })?;
        self.last = Some(*t);
        Ok(())
    }

    /// Finishes the file (summary and footer), valid up to the last frame.
    pub fn finish(self) -> Result<(), VectorError> {
        self.writer.finish().map(|_| ())
    }
}
