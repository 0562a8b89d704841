//! One stream of frames from the firmware, whatever carries it: the
//! simulated USART ([`crate::run`]), a serial port, a TCP bridge or a
//! pseudo-terminal ([`crate::live`]). A [`Session`] decodes the bytes,
//! stamps each frame with its time of arrival, does the hello, reset,
//! protocol-version and sequence bookkeeping in one place, and feeds the
//! frames to the checker, the recorder (if any) and the counters a summary
//! or a verdict reads.
//!
//! It is push-style: feed it bytes with [`Session::push`]; it reports what
//! its owner must act on (a hello, a reset, a protocol mismatch) as
//! [`SessionEvent`]s. A simulated run treats a reset or a mismatch as fatal;
//! a live session notes a reset and checks on from the new boot.

use crate::checker::{CheckReport, Checker};
use crate::run::Received;
use crate::vector::TickRecorder;
use poda_devices::Nanos;
use poda_proto::{dev, Decoder, DecoderStats, Event, Frame, FrameError, Hello, Tick};
use poda_vectors::mcap_format::VectorError;

/// Where a tick's sequence number stands against the one before.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqStep {
    /// The first tick (of the session or since a hello).
    First,
    /// The one after the previous.
    Next,
    /// `missing` ticks were lost after `prev`.
    Gap { prev: u32, missing: u32 },
    /// Repeated or going back (not a reset: that is a hello).
    OutOfOrder { prev: u32 },
}

/// A tick sequence: classifies each sequence number against the last one.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Sequence {
    last: Option<u32>,
}

impl Sequence {
    /// A new boot: the firmware counts from 0 again.
    pub fn restart(&mut self) {
        self.last = None;
    }

    /// Goes on after `seq` (a State frame's tick: the checker resumed from it).
    pub fn resume_at(&mut self, seq: u32) {
        self.last = Some(seq);
    }

    /// The last sequence number seen.
    pub fn last(&self) -> Option<u32> {
        self.last
    }

    /// Takes the next tick's sequence number.
    pub fn step(&mut self, seq: u32) -> SeqStep {
        let step = match self.last {
            None => SeqStep::First,
            Some(prev) if seq == prev.wrapping_add(1) => SeqStep::Next,
            Some(prev) if seq > prev => SeqStep::Gap { prev, missing: seq - prev - 1 },
            Some(prev) => SeqStep::OutOfOrder { prev },
        };
        self.last = Some(seq);
        step
    }
}

/// What a session noticed that its owner must act on.
#[derive(Debug, Clone, PartialEq)]
pub enum SessionEvent {
    /// The board said hello (at boot; or, `hello.next_seq` > 0, sent again
    /// to a session that joined the running board, never a reset); `reset`
    /// if it had already said hello once.
    Hello { hello: Hello, reset: bool },
    /// The firmware speaks another protocol version: nothing can be checked.
    VersionMismatch(FrameError),
}

/// Counters of a session.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct SessionStats {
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
    /// Of those, the ones lost before the first hello (a stream joined
    /// mid-way: not checked anyway, so not the checker's gaps).
    pub missing_before_hello: u64,
    /// Frames received before the first hello (joined mid-stream; not checked).
    pub before_hello: u64,
    /// Ticks whose sequence number repeated or went back (not a reset).
    pub out_of_order_ticks: u64,
    /// Ticks the firmware flagged late (a step overran its period).
    pub late_ticks: u64,
    /// Time of the first hello, ns.
    pub hello_ns: Option<Nanos>,
    /// Time of the last frame, ns.
    pub last_frame_ns: Option<Nanos>,
    /// The longest silence after the first hello so far: (start, length), ns.
    pub longest_silence: (Nanos, u64),
    /// Tick period the board announced, ns.
    pub period_ns: u64,
    /// Time of the latest hello (the current boot), ns.
    pub boot_ns: Option<Nanos>,
    /// Tick frames since the latest hello.
    pub boot_ticks: u64,
    /// The session joined a running board, whose hello came sent again
    /// (GetConfig, no reset): the `next_seq` it said, the first tick after it.
    pub joined_at: Option<u32>,
}

/// Where a session joins the stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Join {
    /// At reset (a simulated run): every frame is the firmware's from its
    /// boot on, and goes to the checker.
    Boot,
    /// Anywhere (a port opened on a running board): the decoder syncs on
    /// the first delimiter, and nothing before a hello is checked (the
    /// reference starts at boot).
    MidStream,
}

/// Every frame (with its time) and corrupt block of a session, when kept.
#[derive(Debug, Default)]
pub struct Log {
    pub frames: Vec<Received<Frame>>,
    /// Corrupt blocks: the error, stream offset and length (version
    /// mismatches are [`SessionEvent::VersionMismatch`] instead).
    pub corrupt: Vec<(FrameError, u64, usize)>,
}

/// Where a session also sends each frame it takes (after the checker has
/// seen it): the live view ([`crate::live_view::LiveView`]).
pub trait FrameSink: Send {
    fn frame(&mut self, f: &Frame, t_ns: Nanos, check: &CheckReport);
}

/// The session. See the module docs.
pub struct Session {
    decoder: Decoder,
    join: Join,
    checker: Checker,
    /// The latest hello.
    hello: Option<Hello>,
    stats: SessionStats,
    seq: Sequence,
    last_health: Option<u8>,
    recorder: Option<TickRecorder>,
    sink: Option<Box<dyn FrameSink>>,
    log: Option<Log>,
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session").field("hello", &self.hello).field("stats", &self.stats).finish()
    }
}

impl Default for Session {
    fn default() -> Self {
        Self::new()
    }
}

impl Session {
    /// A session that joins a running stream (a board on a port).
    pub fn new() -> Self {
        Self::joining(Decoder::mid_stream(), Join::MidStream)
    }

    /// A session that starts with the firmware (a simulated run from
    /// reset): everything it sends is kept and checked.
    pub fn at_boot() -> Self {
        let mut s = Self::joining(Decoder::new(), Join::Boot);
        s.log = Some(Log::default());
        s
    }

    fn joining(decoder: Decoder, join: Join) -> Self {
        Self {
            decoder,
            join,
            checker: Checker::new(),
            hello: None,
            stats: SessionStats::default(),
            seq: Sequence::default(),
            last_health: None,
            recorder: None,
            sink: None,
            log: None,
        }
    }

    /// Keeps every frame from now on (for tests and short sessions).
    pub fn keep_ticks(&mut self) {
        self.log.get_or_insert_with(Log::default);
    }

    /// The kept tick frames.
    pub fn ticks(&self) -> Vec<Tick> {
        self.frames()
            .iter()
            .filter_map(|f| match f.frame {
                Frame::Tick(t) => Some(t),
                _ => None,
            })
            .collect()
    }

    /// The kept frames, in order, with their times.
    pub fn frames(&self) -> &[Received<Frame>] {
        self.log.as_ref().map_or(&[], |l| &l.frames)
    }

    /// Records every tick's raw values (and the frames) from now on.
    pub fn record_to(&mut self, recorder: TickRecorder) {
        self.recorder = Some(recorder);
    }

    /// Sends every frame from now on to `sink` too (the live view).
    pub fn publish_to(&mut self, sink: Box<dyn FrameSink>) {
        self.sink = Some(sink);
    }

    /// A command this host sent to the firmware (the checker follows it).
    pub fn command_sent(&mut self, f: &Frame) {
        self.checker.command(f);
    }

    /// Feeds bytes; `t_ns` is their time of arrival (virtual time in a
    /// simulation, the host's clock live): each frame completed by them is
    /// stamped with it.
    pub fn push(&mut self, bytes: &[u8], t_ns: Nanos) -> Vec<SessionEvent> {
        let mut events = Vec::new();
        self.stats.bytes += bytes.len() as u64;
        self.decoder.push(bytes);
        while let Some(e) = self.decoder.next_event() {
            match e {
                Event::Frame(f) => self.frame(f, t_ns, &mut events),
                Event::Corrupt { error: e @ FrameError::Version { .. }, .. } => {
                    self.stats.corrupt_frames += 1;
                    events.push(SessionEvent::VersionMismatch(e));
                }
                Event::Corrupt { error, offset, len } => {
                    self.stats.corrupt_frames += 1;
                    if let Some(log) = self.log.as_mut() {
                        log.corrupt.push((error, offset, len));
                    }
                }
            }
        }
        events
    }

    fn frame(&mut self, f: Frame, t_ns: Nanos, events: &mut Vec<SessionEvent>) {
        self.stats.frames += 1;
        if self.hello.is_some() || matches!(f, Frame::Hello(_)) {
            self.silence(t_ns);
        }
        match &f {
            Frame::Hello(h) => events.extend(self.hello_frame(h, t_ns)),
            Frame::Tick(t) => self.tick(t),
            Frame::State(w) => self.state(w.seq),
            _ => {}
        }
        if let Some(log) = self.log.as_mut() {
            log.frames.push(Received { t_ns, frame: f.clone() });
        }
        if self.hello.is_none() {
            self.stats.before_hello += 1;
            if self.join == Join::MidStream {
                // Joined mid-stream: nothing before a hello can be
                // checked (the reference starts at boot).
                return;
            }
        }
        self.checker.frame(&f, t_ns);
        if let Some(r) = self.recorder.as_mut() {
            r.frame(&f, t_ns);
        }
        if let Some(s) = self.sink.as_mut() {
            s.frame(&f, t_ns, self.checker.report());
        }
    }

    /// The longest silence between frames since the first hello.
    fn silence(&mut self, t_ns: Nanos) {
        let prev = self.stats.last_frame_ns.or(self.stats.hello_ns).unwrap_or(t_ns);
        let gap = t_ns.saturating_sub(prev);
        if gap > self.stats.longest_silence.1 {
            self.stats.longest_silence = (prev, gap);
        }
        self.stats.last_frame_ns = Some(t_ns);
    }

    /// A hello: a boot, the first or a reset; or one sent again
    /// (`next_seq` > 0, GetConfig), which is no reset: a session that
    /// joined the running board takes it as its hello (and goes on at
    /// its `next_seq`), one that has a hello ignores it.
    fn hello_frame(&mut self, h: &Hello, t_ns: Nanos) -> Option<SessionEvent> {
        let again = h.sent_again();
        if again && self.hello.is_some() {
            return None;
        }
        let reset = !again && self.hello.is_some();
        if reset {
            self.stats.resets += 1;
        }
        self.hello = Some(*h);
        self.stats.hello_ns.get_or_insert(t_ns);
        self.stats.boot_ns = Some(t_ns);
        self.stats.boot_ticks = 0;
        self.stats.period_ns = 1_000_000_000 / u64::from(h.tick_hz.max(1));
        if again {
            self.stats.joined_at = Some(h.next_seq);
            self.seq.resume_at(h.next_seq.wrapping_sub(1));
        } else {
            self.seq.restart();
        }
        Some(SessionEvent::Hello { hello: *h, reset })
    }

    fn tick(&mut self, t: &Tick) {
        self.stats.tick_frames += 1;
        self.stats.boot_ticks += 1;
        for (i, n) in self.stats.healthy_ticks.iter_mut().enumerate() {
            if t.health & (1 << i) != 0 {
                *n += 1;
            }
        }
        match self.seq.step(t.seq) {
            SeqStep::Gap { missing, .. } => {
                self.stats.missing_ticks += u64::from(missing);
                if self.hello.is_none() {
                    self.stats.missing_before_hello += u64::from(missing);
                }
            }
            // Before the first hello a sequence that goes back is a boot
            // whose hello was lost (a reset asked for mid-stream): nothing
            // there is checked, so nothing repeated.
            SeqStep::OutOfOrder { .. } if self.hello.is_none() => {}
            SeqStep::OutOfOrder { .. } => self.stats.out_of_order_ticks += 1,
            // After a hello the firmware counts from 0: the first ticks were lost.
            SeqStep::First if self.hello.is_some() => self.stats.missing_ticks += u64::from(t.seq),
            SeqStep::First | SeqStep::Next => {}
        }
        if t.status & poda_proto::status::OVERRUN != 0 {
            self.stats.late_ticks += 1;
        }
        // Per device, its last read's (a part slower than the tick is not read every tick).
        let read: u8 = (0..poda_proto::dev::NAMES.len()).filter(|&i| t.read(i)).map(|i| 1u8 << i).sum();
        self.last_health = Some((self.last_health.unwrap_or(0) & !read) | (t.health & read));
    }

    /// A State frame goes right after its tick's frame: one whose tick was
    /// not received says that tick, and any since the last one received,
    /// were lost, before the next tick frame would (so a session that ends
    /// in between counts them, as the checker's gaps do).
    fn state(&mut self, seq: u32) {
        let next = match self.seq.last() {
            Some(last) => last.wrapping_add(1),
            None if self.hello.is_some() => 0,
            None => return,
        };
        if seq >= next {
            let missing = seq - next + 1;
            self.stats.missing_ticks += u64::from(missing);
            if self.hello.is_none() {
                self.stats.missing_before_hello += u64::from(missing);
            }
            self.seq.resume_at(seq);
        }
    }

    /// The latest hello.
    pub fn hello(&self) -> Option<&Hello> {
        self.hello.as_ref()
    }

    pub fn stats(&self) -> SessionStats {
        let mut s = self.stats.clone();
        s.corrupt_frames = self.decoder.stats().corrupt_frames;
        s
    }

    pub fn decoder_stats(&self) -> DecoderStats {
        self.decoder.stats()
    }

    pub fn check(&self) -> &CheckReport {
        self.checker.report()
    }

    /// The current boot's ticks come without its Config frame
    /// ([`crate::checker::Checker::config_missing`]).
    pub fn config_missing(&self) -> bool {
        self.checker.config_missing()
    }

    /// Ends the session: finishes the recording, returns the checker's report.
    pub fn finish(self) -> Result<CheckReport, VectorError> {
        if let Some(r) = self.recorder {
            r.finish()?;
        }
        Ok(self.checker.into_report())
    }

    /// Ends a session without a recorder: the checker's report, the kept
    /// frames and corrupt blocks, the counters and the decoder's.
    pub fn into_parts(self) -> (CheckReport, Log, SessionStats, DecoderStats) {
        let stats = self.stats();
        (self.checker.into_report(), self.log.unwrap_or_default(), stats, self.decoder.stats())
    }

    /// A one-line status for a progress display.
    pub fn status_line(&self, elapsed_s: f64) -> String {
        let s = self.stats();
        let fps = if elapsed_s > 0.0 { s.tick_frames as f64 / elapsed_s } else { 0.0 };
        let health: String = (0..5)
            .map(|i| {
                let ok = self.last_health.is_some_and(|h| h & (1 << i) != 0);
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sequence_tells_next_gaps_and_repeats() {
        let mut s = Sequence::default();
        assert_eq!(s.step(5), SeqStep::First);
        assert_eq!(s.step(6), SeqStep::Next);
        assert_eq!(s.step(9), SeqStep::Gap { prev: 6, missing: 2 });
        assert_eq!(s.step(9), SeqStep::OutOfOrder { prev: 9 });
        assert_eq!(s.step(3), SeqStep::OutOfOrder { prev: 9 });
        s.restart();
        assert_eq!(s.step(0), SeqStep::First);
    }

    #[test]
    fn a_mid_stream_session_checks_nothing_before_the_hello() {
        let tick = |seq| Frame::Tick(Tick { seq, ..Tick::default() }).to_wire();
        let hello = Frame::Hello(Hello { proto_version: poda_proto::PROTO_VERSION, ..Hello::default() }).to_wire();
        let mut s = Session::new();
        s.keep_ticks();
        let mut wire = vec![0u8];
        wire.extend(tick(7));
        assert!(s.push(&wire, 1).is_empty());
        let e = s.push(&hello, 2);
        assert!(matches!(e[..], [SessionEvent::Hello { reset: false, .. }]), "{e:?}");
        s.push(&tick(0), 3);
        s.push(&tick(2), 4);
        let st = s.stats();
        assert_eq!((st.before_hello, st.tick_frames, st.missing_ticks), (1, 3, 1));
        assert_eq!(s.ticks().len(), 3, "kept, though not checked");
        assert_eq!(s.check().ticks_checked, 0, "no config frame: nothing to check against");
        let e = s.push(&hello, 5);
        assert!(matches!(e[..], [SessionEvent::Hello { reset: true, .. }]), "{e:?}");
        assert_eq!(s.stats().resets, 1);
    }

    /// A hello sent again (GetConfig, `next_seq` > 0) is the hello of a
    /// session that joined the running board, not a boot: the ticks go on
    /// from its `next_seq` (none missing); to a session that has a hello it
    /// is nothing, not a reset.
    #[test]
    fn a_hello_sent_again_joins_the_running_board_and_is_no_reset() {
        let tick = |seq| Frame::Tick(Tick { seq, ..Tick::default() }).to_wire();
        let again = |next_seq| {
            Frame::Hello(Hello { proto_version: poda_proto::PROTO_VERSION, next_seq, ..Hello::default() }).to_wire()
        };
        let mut s = Session::new();
        let mut wire = vec![0u8];
        wire.extend(tick(40));
        wire.extend(tick(41));
        s.push(&wire, 1);
        let e = s.push(&again(42), 2);
        assert!(matches!(e[..], [SessionEvent::Hello { reset: false, .. }]), "{e:?}");
        s.push(&tick(42), 3);
        s.push(&tick(43), 4);
        let st = s.stats();
        assert_eq!((st.joined_at, st.missing_ticks, st.resets, st.boot_ticks), (Some(42), 0, 0, 2), "{st:?}");
        assert!(s.push(&again(44), 5).is_empty(), "the board's hello again, to a session that has it");
        s.push(&tick(44), 6);
        assert_eq!((s.stats().resets, s.stats().missing_ticks, s.stats().out_of_order_ticks), (0, 0, 0));
        // A boot's hello after it is a reset, as ever.
        let boot = Frame::Hello(Hello { proto_version: poda_proto::PROTO_VERSION, ..Hello::default() }).to_wire();
        assert!(matches!(s.push(&boot, 7)[..], [SessionEvent::Hello { reset: true, .. }]));
    }

    /// Joined mid-stream, a reset whose hello the line lost: the new boot's
    /// ticks start again from 0 before any hello, which is no repeat.
    #[test]
    fn a_boot_before_the_first_hello_is_not_out_of_order() {
        let tick = |seq| Frame::Tick(Tick { seq, ..Tick::default() }).to_wire();
        let mut s = Session::new();
        let mut wire = vec![0u8];
        for seq in [40, 41, 0, 1] {
            wire.extend(tick(seq));
        }
        s.push(&wire, 1);
        assert_eq!((s.stats().before_hello, s.stats().out_of_order_ticks), (4, 0));
        let hello = Frame::Hello(Hello { proto_version: poda_proto::PROTO_VERSION, ..Hello::default() }).to_wire();
        s.push(&hello, 2);
        s.push(&tick(0), 3);
        s.push(&tick(0), 4);
        assert_eq!(s.stats().out_of_order_ticks, 1, "after the hello a repeat is one");
    }

    /// A State frame whose tick frame was lost counts that tick missing at
    /// once, as the checker's gap does (harness/cli/tests/resume.rs checks
    /// the two agree), whether or not a tick follows.
    #[test]
    fn a_state_frame_of_a_lost_tick_counts_it_missing() {
        let tick = |seq| Frame::Tick(Tick { seq, ..Tick::default() }).to_wire();
        let state = |seq| Frame::State(poda_proto::State { seq, ..poda_proto::State::default() }).to_wire();
        let hello = Frame::Hello(Hello { proto_version: poda_proto::PROTO_VERSION, ..Hello::default() }).to_wire();
        let mut s = Session::new();
        let mut wire = vec![0u8];
        wire.extend(hello);
        for f in [tick(0), tick(1), state(1), tick(3), state(3), tick(4)] {
            wire.extend(f);
        }
        s.push(&wire, 1);
        assert_eq!(s.stats().missing_ticks, 1, "tick 2, seen at tick 3");
        s.push(&state(5), 2);
        assert_eq!(s.stats().missing_ticks, 2, "tick 5, seen at its State frame, no tick after it");
        s.push(&tick(6), 3);
        assert_eq!(s.stats().missing_ticks, 2, "not counted again");
    }
}
