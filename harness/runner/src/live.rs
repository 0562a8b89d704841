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
    /// Frames received before the first hello (joined mid-stream; not checked).
    pub before_hello: u64,
    /// Ticks whose sequence number repeated or went back (not a reset).
    pub out_of_order_ticks: u64,
    /// Ticks the firmware flagged late (a step overran its period).
    pub late_ticks: u64,
    /// Host time of the first hello, ns.
    pub hello_ns: Option<Nanos>,
    /// Host time of the last frame, ns.
    pub last_frame_ns: Option<Nanos>,
    /// The longest silence after the first hello so far: (start, length), ns.
    pub longest_silence: (Nanos, u64),
    /// Tick period the board announced, ns.
    pub period_ns: u64,
    /// Host time of the latest hello (the current boot), ns.
    pub boot_ns: Option<Nanos>,
    /// Tick frames since the latest hello.
    pub boot_ticks: u64,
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
    kept: Option<Vec<Tick>>,
}

impl std::fmt::Debug for LiveSession {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveSession").field("hello", &self.hello).field("stats", &self.stats).finish()
    }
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
            kept: None,
        }
    }

    /// Keeps every tick frame from now on (for tests and short sessions).
    pub fn keep_ticks(&mut self) {
        self.kept.get_or_insert_with(Vec::new);
    }

    /// The kept tick frames.
    pub fn ticks(&self) -> &[Tick] {
        self.kept.as_deref().unwrap_or(&[])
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
                    if self.hello.is_some() || matches!(f, Frame::Hello(_)) {
                        let prev = self.stats.last_frame_ns.or(self.stats.hello_ns).unwrap_or(t_ns);
                        let gap = t_ns.saturating_sub(prev);
                        if gap > self.stats.longest_silence.1 {
                            self.stats.longest_silence = (prev, gap);
                        }
                        self.stats.last_frame_ns = Some(t_ns);
                    }
                    match &f {
                        Frame::Hello(h) => {
                            let reset = self.hello.is_some();
                            if reset {
                                self.stats.resets += 1;
                            }
                            self.hello = Some(*h);
                            self.stats.hello_ns.get_or_insert(t_ns);
                            self.stats.boot_ns = Some(t_ns);
                            self.stats.boot_ticks = 0;
                            self.stats.period_ns = 1_000_000_000 / u64::from(h.tick_hz.max(1));
                            self.last_seq = None;
                            events.push(LiveEvent::Hello { hello: *h, reset });
                        }
                        Frame::Tick(t) => self.tick(t),
                        _ => {}
                    }
                    if self.hello.is_none() {
                        // Joined mid-stream: nothing before a hello can be
                        // checked (the reference starts at boot).
                        self.stats.before_hello += 1;
                        continue;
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
        self.stats.boot_ticks += 1;
        for (i, n) in self.stats.healthy_ticks.iter_mut().enumerate() {
            if t.health & (1 << i) != 0 {
                *n += 1;
            }
        }
        if let Some(prev) = self.last_seq {
            if t.seq > prev.saturating_add(1) {
                self.stats.missing_ticks += u64::from(t.seq - prev - 1);
            } else if t.seq <= prev {
                self.stats.out_of_order_ticks += 1;
            }
        }
        if t.status & poda_proto::status::OVERRUN != 0 {
            self.stats.late_ticks += 1;
        }
        self.last_seq = Some(t.seq);
        self.last_health = Some(t.health);
        if let Some(k) = self.kept.as_mut() {
            k.push(*t);
        }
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
    /// The first write error (the live check goes on; finish reports it).
    error: Option<VectorError>,
}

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
        Ok(Self { writer, hello_t: None, period_ns: 100_000_000, last: None, ticks: 0, frozen: false, error: None })
    }

    fn frame(&mut self, f: &Frame, t_ns: Nanos) {
        // Errors while recording are kept for finish(); a full disk must
        // not stop the live check.
        if let Err(e) = self.try_frame(f, t_ns) {
            self.error.get_or_insert(e);
        }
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
            Frame::SetConfig(_) | Frame::StartCalibration(_) | Frame::Reset(_) | Frame::Inject(_) => Ok(()),
        }
    }

    /// Tick k's values, stamped k periods (the replay moves each track onto
    /// the simulated firmware's own read times: `run::aligned_tracks`).
    fn sensors(&mut self, t: &Tick) -> Result<(), VectorError> {
        let stamp = u64::from(t.seq) * self.period_ns;
        let prev = self.last.unwrap_or(*t);
        let pick = |bit: u8| if t.health & bit != 0 { t } else { &prev };
        let a = pick(dev::ACCEL);
        self.writer.write_json(SENSOR_TOPICS[0], stamp, &AccelSample { raw: a.accel })?;
        let g = pick(dev::GYRO);
        self.writer.write_json(SENSOR_TOPICS[1], stamp, &GyroSample { temp: g.gyro_temp, rate: g.gyro })?;
        let m = pick(dev::MAG);
        self.writer.write_json(SENSOR_TOPICS[2], stamp, &MagSample { raw: m.mag })?;
        let b = pick(dev::BARO);
        self.writer.write_json(SENSOR_TOPICS[3], stamp, &BaroSample { adc_t: b.baro_adc_t, adc_p: b.baro_adc_p })?;
        let l = pick(dev::LIDAR);
        self.writer.write_json(SENSOR_TOPICS[4], stamp, &LidarSample { distance_cm: l.lidar_cm })?;
        self.last = Some(*t);
        Ok(())
    }

    /// Finishes the file (summary and footer), valid up to the last frame.
    pub fn finish(self) -> Result<(), VectorError> {
        let end = self.writer.finish().map(|_| ());
        match self.error {
            Some(e) => Err(e),
            None => end,
        }
    }
}

/// Options of a live loop over a byte stream.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// What the stream is ("/dev/ttyACM0", "tcp 192.168.4.1:2323"), for messages.
    pub name: String,
    /// Stop after this long (None: until the stream ends or `stop`).
    pub duration: Option<std::time::Duration>,
    /// Give up if no hello frame has come by then.
    pub hello_timeout: std::time::Duration,
}

/// How a live loop ended.
#[derive(Debug)]
pub struct LiveOutcome {
    pub session: LiveSession,
    pub elapsed: std::time::Duration,
    /// Messages for the user, in order (resets, the end of the stream).
    pub notes: Vec<String>,
    /// The stream failed (unplugged, connection lost), after this much.
    pub stream_error: Option<String>,
    /// The stream ended (end of file, the TCP peer closed the connection).
    pub closed: bool,
    /// What the stream was (LiveOptions::name).
    pub name: String,
}

/// Why a live loop could not go on at all.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("{name}: {error}")]
    Version { name: String, error: FrameError },
    #[error(
        "{name}: no hello frame in {secs:.1} s ({bytes} bytes, {corrupt} corrupt blocks, {ticks} tick frames){hint}"
    )]
    NoHello { name: String, secs: f64, bytes: u64, corrupt: u64, ticks: u64, hint: String },
    #[error("{name}: the board runs the sensor build (hello mode {mode}), not the injection build: flash it with `hil flash --inject`")]
    NotInjectBuild { name: String, mode: u8 },
}

/// The error for a stream that sent no hello in time, with the likeliest
/// reason given what did arrive (`extra` adds a hint of the caller's).
pub fn no_hello(session: &LiveSession, opts: &LiveOptions, elapsed: std::time::Duration, extra: &str) -> LiveError {
    let s = session.stats();
    let hint = if s.corrupt_frames > 0 && s.frames == 0 {
        "; only garbage arrived: is the baud rate right? (the PODA firmware talks at 1000000 baud)"
    } else if s.tick_frames > 0 {
        "; the board is running but its hello was missed: reset it (opening the port usually does)"
    } else if s.bytes == 0 {
        "; nothing arrived: is the board powered, flashed and on this port?"
    } else {
        ""
    };
    LiveError::NoHello {
        name: opts.name.clone(),
        secs: elapsed.as_secs_f64(),
        bytes: s.bytes,
        corrupt: s.corrupt_frames,
        ticks: s.tick_frames,
        hint: format!("{hint}{extra}"),
    }
}

/// Sends the reset command (true if it could be written).
pub fn send_reset(out: &mut dyn std::io::Write) -> bool {
    let cmd = Frame::Reset(poda_proto::Reset { magic: poda_proto::RESET_MAGIC });
    out.write_all(&cmd.to_wire()).and_then(|_| out.flush()).is_ok()
}

/// When no hello has come this long after opening, the host asks the board
/// to reset (a board already running when the port opened, a virtual board).
pub const RESET_AFTER: std::time::Duration = std::time::Duration::from_millis(1500);

/// Reads `input` (a serial port or a TCP stream with a short read timeout)
/// into a live session until the duration is up, the stream ends or fails,
/// or `stop` says so. If no hello has come after [`RESET_AFTER`] and
/// `output` is given, a reset command is sent on it (a real Arduino resets
/// when the port opens; a board that did not, or a virtual one, needs it).
/// `progress` is called about twice a second.
pub fn live_loop(
    input: &mut dyn std::io::Read,
    mut output: Option<&mut dyn std::io::Write>,
    mut session: LiveSession,
    opts: &LiveOptions,
    stop: &dyn Fn() -> bool,
    progress: &mut dyn FnMut(&LiveSession, f64),
) -> Result<LiveOutcome, LiveError> {
    use std::io::ErrorKind;
    let started = std::time::Instant::now();
    let mut buf = [0u8; 4096];
    let mut notes = Vec::new();
    let mut stream_error = None;
    let mut last_progress = 0.0f64;
    let mut reset_sent = false;
    let mut closed = false;
    loop {
        let elapsed = started.elapsed();
        if session.hello().is_none() && !reset_sent && elapsed >= RESET_AFTER {
            reset_sent = true;
            if let Some(out) = output.as_deref_mut() {
                if send_reset(out) {
                    notes.push(format!(
                        "{}: no hello after {:.1} s: asked the board to reset",
                        opts.name,
                        elapsed.as_secs_f64()
                    ));
                }
            }
        }
        if stop() || opts.duration.is_some_and(|d| elapsed >= d) {
            break;
        }
        if session.hello().is_none() && elapsed >= opts.hello_timeout {
            return Err(no_hello(&session, opts, elapsed, ""));
        }
        match input.read(&mut buf) {
            Ok(0) => {
                notes.push(format!("{}: the stream ended after {:.1} s", opts.name, elapsed.as_secs_f64()));
                closed = true;
                break;
            }
            Ok(n) => {
                for e in session.push(&buf[..n], elapsed.as_nanos() as u64) {
                    match e {
                        LiveEvent::Hello { hello, reset: true } => notes.push(format!(
                            "{}: the board reset at {:.1} s (a new hello: firmware {}, reset cause {:#04x}); checking resumed from it",
                            opts.name,
                            elapsed.as_secs_f64(),
                            hello.fw_version_string(),
                            hello.reset_cause
                        )),
                        LiveEvent::Hello { .. } => {}
                        LiveEvent::VersionMismatch(error) => {
                            return Err(LiveError::Version { name: opts.name.clone(), error });
                        }
                    }
                }
            }
            Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted) => {}
            Err(e) => {
                stream_error = Some(format!(
                    "{}: the port went away after {:.1} s ({e}); the recording is kept up to the last frame",
                    opts.name,
                    elapsed.as_secs_f64()
                ));
                break;
            }
        }
        let t = started.elapsed().as_secs_f64();
        if t - last_progress >= 0.5 {
            last_progress = t;
            progress(&session, t);
        }
    }
    Ok(LiveOutcome { session, elapsed: started.elapsed(), notes, stream_error, closed, name: opts.name.clone() })
}
