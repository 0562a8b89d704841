//! The frame-by-frame checker: runs the bit-exact reference
//! (`poda-reference`) on each tick frame's raw inputs and compares every
//! estimate field bit for bit (DESIGN.md §1, STYLE.md "the checker reports
//! the first divergence exactly").
//!
//! It is push-style, like the decoder, so the same code checks a simulated
//! run, a serial port or a TCP stream: feed it the commands the host sent
//! ([`Checker::command`]) and the frames that came back
//! ([`Checker::frame`]), in order.
//!
//! Lost frames (docs/architecture.md, "Resuming after lost frames"): a
//! sequence gap suspends the check; the firmware's next State frame (every
//! few ticks, `firmware/src/state_frame.c`) loads the reference
//! (`poda_reference::state_frame`) and the check goes on, bit for bit, from
//! the tick after it. Each gap is reported ([`Gap`]): where, how many ticks
//! were lost, how many received ticks went unchecked until the resume.
//! While in step, every State frame is itself checked field for field
//! against the reference's state.

use crate::session::{SeqStep, Sequence};
use poda_proto::{est, CalResult, Config, Frame, State, Tick};
use poda_reference::estimator::Outputs;
use poda_reference::main_calib::CalSequence;
use poda_reference::state_frame::{config_crc, state_frame_fill, state_from_frame};
use poda_reference::{EstConfig, EstInput, Estimator};
use serde::Serialize;
use std::collections::VecDeque;

/// One field of one frame on which firmware and reference disagree.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
#[schemars(title = "poda.Divergence")]
pub struct Divergence {
    /// Tick sequence number (or the CalResult that followed it).
    pub seq: u32,
    /// Virtual (or arrival) time of the frame, ns.
    pub t_ns: u64,
    /// The field, e.g. "pos[2]" or "cal.x[5]".
    pub field: String,
    pub firmware: f32,
    pub reference: f32,
    pub firmware_bits: u32,
    pub reference_bits: u32,
    /// Distance in units in the last place (u64::MAX across a sign or NaN).
    pub ulps: u64,
    /// The frame's raw inputs.
    pub inputs: EstInput,
}

impl Divergence {
    fn new(seq: u32, t_ns: u64, field: String, firmware: f32, reference: f32, inputs: EstInput) -> Self {
        Divergence {
            seq,
            t_ns,
            field,
            firmware,
            reference,
            firmware_bits: firmware.to_bits(),
            reference_bits: reference.to_bits(),
            ulps: ulp_distance(firmware, reference),
            inputs,
        }
    }
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ulps = if self.ulps == u64::MAX { "∞".to_string() } else { self.ulps.to_string() };
        write!(
            f,
            "tick {} at {:.6} s: {} firmware {:e} ({:#010x}) reference {:e} ({:#010x}), {} ulp; inputs accel {:?} gyro {:?} lidar {} cm health {:#04x}",
            self.seq,
            self.t_ns as f64 / 1e9,
            self.field,
            self.firmware,
            self.firmware_bits,
            self.reference,
            self.reference_bits,
            ulps,
            self.inputs.accel,
            self.inputs.gyro,
            self.inputs.lidar_cm,
            self.inputs.health
        )
    }
}

/// What cannot be checked at all (as opposed to a divergence).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, schemars::JsonSchema, thiserror::Error)]
pub enum CheckError {
    #[error("tick {seq} follows tick {prev}: a repeated or out-of-order sequence number; checking stops until the next State frame or boot")]
    OutOfOrder { seq: u32, prev: u32 },
    #[error("the State frame of tick {seq} goes on with a configuration this host did not receive (CRC {firmware:#06x}, the last Config frame here gives {host:#06x}): a Config frame was lost; checking stays suspended")]
    ResumeConfig { seq: u32, firmware: u16, host: u16 },
    #[error("a calibration result arrived but no calibration was started by this host")]
    UnexpectedCalResult,
}

/// One element of a frame field as a float (its C type's little-endian bytes).
fn field_value(c_type: &str, b: &[u8]) -> f32 {
    let mut a = [0u8; 4];
    a[..b.len()].copy_from_slice(b);
    match c_type {
        "float" => f32::from_le_bytes(a),
        "int8_t" => b[0] as i8 as f32,
        "int16_t" => i16::from_le_bytes([a[0], a[1]]) as f32,
        "int32_t" => i32::from_le_bytes(a) as f32,
        _ => u32::from_le_bytes(a) as f32,
    }
}

/// Distance between two floats in units in the last place.
pub fn ulp_distance(a: f32, b: f32) -> u64 {
    if a.is_nan() || b.is_nan() {
        return if a.is_nan() && b.is_nan() { 0 } else { u64::MAX };
    }
    let key = |x: f32| {
        let i = x.to_bits() as i32;
        if i < 0 {
            i64::from(i32::MIN) - i64::from(i)
        } else {
            i64::from(i)
        }
    };
    (key(a) - key(b)).unsigned_abs()
}

/// Bitwise equality, with any NaN equal to any NaN (avr-libc NaN payloads differ; DESIGN.md §4).
pub fn same_bits(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// A sequence gap: ticks lost on the line, and what it cost the check.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub struct Gap {
    /// The last tick received before the gap (None: the first ticks after
    /// a boot were lost).
    pub from: Option<u32>,
    /// The first tick (or State frame) received after it.
    pub to: u32,
    /// Ticks lost in it: a gap is one suspension of the check, so ticks
    /// lost again before it resumed count here too.
    pub lost: u32,
    /// Ticks received after it and not checked: until the State frame the
    /// check resumed from, or the end of the session.
    pub unchecked: u64,
    /// The State frame's tick the check resumed from (checking went on from
    /// the tick after it); None: not resumed.
    pub resumed_from: Option<u32>,
}

impl std::fmt::Display for Gap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.from {
            Some(from) => write!(f, "gap after tick {from}: ")?,
            None => write!(f, "gap after the boot: ")?,
        }
        write!(
            f,
            "{} ticks lost (next received: {}), {} received ticks unchecked, ",
            self.lost, self.to, self.unchecked
        )?;
        match self.resumed_from {
            Some(s) => write!(f, "resumed from the State frame of tick {s}"),
            None => write!(f, "NOT resumed (no State frame came after it)"),
        }
    }
}

/// A boot whose ticks came without its Config frame (sent right after the
/// hello, lost on the line): the reference cannot start, and its ticks go
/// unchecked until a later boot starts it (or a Config frame that comes
/// later, a SetConfig's answer, and then a State frame).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub struct LostConfig {
    /// The first tick that came without a configuration.
    pub seq: u32,
    /// The ticks received without one.
    pub ticks: u64,
    /// A tick was checked after them.
    pub recovered: bool,
}

impl std::fmt::Display for LostConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "tick {} arrived before any config frame (the boot's Config frame was lost): the reference could not start, {} received ticks unchecked",
            self.seq, self.ticks
        )?;
        if self.recovered {
            write!(f, "; checking started again after them")?;
        }
        Ok(())
    }
}

/// The checker's counters and findings.
#[derive(Debug, Clone, Default, Serialize, schemars::JsonSchema)]
#[schemars(title = "poda.CheckReport")]
pub struct CheckReport {
    /// Tick frames the checker was given (after the hello, on a live line).
    pub ticks_received: u64,
    pub ticks_checked: u64,
    /// Sequence gaps, in order.
    pub gaps: Vec<Gap>,
    /// Ticks lost in gaps, and received ticks left unchecked: after gaps,
    /// and those of a boot whose Config frame was lost.
    pub ticks_lost: u64,
    pub ticks_unchecked: u64,
    /// State frames checked against the reference's state while in step.
    pub states_checked: u64,
    /// Ticks between State frames, as the latest one said (None: none seen).
    pub state_every: Option<u8>,
    /// Ticks with at least one divergent field.
    pub divergent_ticks: u64,
    /// Total divergent fields.
    pub divergences: u64,
    /// The first divergences, in order (at most [`Checker::KEEP`]).
    pub first: Vec<Divergence>,
    pub errors: Vec<CheckError>,
    /// Boots whose Config frame was lost, in order.
    pub lost_configs: Vec<LostConfig>,
    pub configs: u64,
    pub calibrations_checked: u64,
}

impl CheckReport {
    /// Keeps a divergence in full while fewer than [`Checker::KEEP`] are kept.
    fn keep(&mut self, d: Divergence) {
        if self.first.len() < Checker::KEEP {
            self.first.push(d);
        }
    }

    /// True when everything checked agreed and nothing was uncheckable
    /// (gaps are not counted here: see [`CheckReport::gaps_resumed`]).
    pub fn clean(&self) -> bool {
        self.divergences == 0 && self.errors.is_empty() && self.lost_configs.is_empty()
    }

    /// True when the check resumed after every gap, or the session ended
    /// before the State frame after the last one was due (at most
    /// `state_every` received ticks unchecked): no gap cost more than the
    /// State frames' period.
    pub fn gaps_resumed(&self) -> bool {
        self.unresumed_gaps().next().is_none()
    }

    /// The gaps that break [`CheckReport::gaps_resumed`].
    pub fn unresumed_gaps(&self) -> impl Iterator<Item = &Gap> {
        let every = self.state_every.map_or(0, u64::from);
        self.gaps.iter().filter(move |g| g.resumed_from.is_none() && (every == 0 || g.unchecked > every))
    }

    /// Checked ticks as a fraction of those received (None before any).
    pub fn checked_fraction(&self) -> Option<f64> {
        (self.ticks_received > 0).then(|| self.ticks_checked as f64 / self.ticks_received as f64)
    }
}

/// The checker. See the module docs.
#[derive(Debug, Default)]
pub struct Checker {
    est: Option<Estimator>,
    pending: VecDeque<Config>,
    /// main.c's calibration sequencing, mirrored by the reference.
    cal: CalSequence,
    /// A StartCalibration the host sent that the firmware has not begun yet.
    cal_requested: Option<(u16, u16)>,
    seq: Sequence,
    /// Checking stopped after lost frames (or an out-of-order tick); it
    /// resumes at the next State frame (or hello).
    suspended: bool,
    /// The ResumeConfig error was reported for the current suspension.
    config_reported: bool,
    /// A hello was seen: the first tick after it must be tick 0.
    booted: bool,
    /// This boot's ticks came without its Config frame (the open entry of
    /// `report.lost_configs`).
    config_lost: bool,
    /// Joined a running board (its hello sent again): no reference until a
    /// Config frame and then a State frame.
    joined: bool,
    report: CheckReport,
}

impl Checker {
    /// Divergences kept in full; the rest are counted.
    pub const KEEP: usize = 64;

    pub fn new() -> Self {
        Self::default()
    }

    /// This boot's ticks come without its Config frame (lost on the
    /// line): a host can ask the board to reset.
    pub fn config_missing(&self) -> bool {
        self.config_lost && self.est.is_none()
    }

    /// A command the host sent to the firmware (so the reference can follow).
    pub fn command(&mut self, frame: &Frame) {
        if let Frame::StartCalibration(c) = frame {
            self.cal_requested = Some((c.n, c.settle));
        }
    }

    /// A frame from the firmware.
    pub fn frame(&mut self, frame: &Frame, t_ns: u64) {
        match frame {
            // Sent again (GetConfig): the same boot goes on. A check that
            // has no reference yet (a session that joined the running board)
            // starts from the next State frame, after the Config frame.
            Frame::Hello(h) if h.sent_again() => {
                if self.est.is_none() && !self.booted {
                    self.joined = true;
                    self.seq.resume_at(h.next_seq.wrapping_sub(1));
                }
            }
            Frame::Hello(_) => {
                // A new boot: the firmware starts from scratch.
                self.est = None;
                self.pending.clear();
                self.cal = CalSequence::default();
                self.cal_requested = None;
                self.seq.restart();
                self.suspended = false;
                self.config_reported = false;
                self.booted = true;
                self.config_lost = false;
                self.joined = false;
            }
            Frame::Config(c) => {
                self.report.configs += 1;
                if self.est.is_none() {
                    self.est = Some(Estimator::new(EstConfig::from_wire(c)));
                    // After ticks that came without it, or joining a running
                    // board, the firmware's state is not the reference's
                    // fresh one: a State frame resumes.
                    let joined = std::mem::take(&mut self.joined);
                    if self.config_lost || joined {
                        self.suspended = true;
                    }
                } else {
                    self.pending.push_back(*c);
                }
            }
            Frame::Tick(t) => self.tick(t, t_ns),
            Frame::CalResult(r) => self.cal_result(r, t_ns),
            Frame::State(w) => self.state(w, t_ns),
            Frame::SetConfig(_)
            | Frame::StartCalibration(_)
            | Frame::Reset(_)
            | Frame::Inject(_)
            | Frame::GetConfig(_) => {}
        }
    }

    /// Lost ticks: the reference cannot know what the firmware computed in
    /// them, so checking stops until the next State frame.
    /// Ticks lost while already suspended count in the open gap: a gap is
    /// one suspension of the check, from the first loss to the resume.
    fn gap(&mut self, from: Option<u32>, to: u32, lost: u32) {
        self.report.ticks_lost += u64::from(lost);
        match self.report.gaps.last_mut().filter(|g| self.suspended && g.resumed_from.is_none()) {
            Some(open) => open.lost += lost,
            None => {
                self.report.gaps.push(Gap { from, to, lost, unchecked: 0, resumed_from: None });
                self.config_reported = false;
            }
        }
        self.suspended = true;
    }

    fn tick(&mut self, t: &Tick, t_ns: u64) {
        self.report.ticks_received += 1;
        let step = self.seq.step(t.seq);
        if self.est.is_some() {
            match step {
                SeqStep::Gap { prev, missing } => self.gap(Some(prev), t.seq, missing),
                // The first ticks after a boot lost: the reference starts at tick 0.
                SeqStep::First if self.booted && t.seq > 0 => self.gap(None, t.seq, t.seq),
                SeqStep::OutOfOrder { prev } => {
                    self.report.errors.push(CheckError::OutOfOrder { seq: t.seq, prev });
                    self.suspended = true;
                }
                SeqStep::First | SeqStep::Next => {}
            }
        }
        if self.suspended {
            self.report.ticks_unchecked += 1;
            if let Some(g) = self.report.gaps.last_mut().filter(|g| g.resumed_from.is_none()) {
                g.unchecked += 1;
            }
            return;
        }
        let Some(est) = self.est.as_mut() else {
            self.report.ticks_unchecked += 1;
            match self.report.lost_configs.last_mut().filter(|_| self.config_lost) {
                Some(open) => open.ticks += 1,
                None => {
                    self.config_lost = true;
                    self.report.lost_configs.push(LostConfig { seq: t.seq, ticks: 1, recovered: false });
                }
            }
            return;
        };
        Self::apply_configs(est, &mut self.pending, t.seq);
        let inputs = EstInput::from_tick(t);
        // The firmware applies a command between ticks; its CALIBRATING flag
        // says from which tick on, whatever the line's latency.
        if t.est_flags & est::CALIBRATING != 0 && !self.cal.active() {
            if let Some((n, settle)) = self.cal_requested.take() {
                self.cal.start(n, settle);
            }
        }
        let calibrating = self.cal.step(inputs.health, inputs.accel);
        est.step(&inputs);
        let mine = est.outputs();
        let theirs = Outputs::of_tick(t);
        let mut diverged = 0u64;
        let mut push = |report: &mut CheckReport, field: String, fw: f32, rf: f32| {
            diverged += 1;
            report.keep(Divergence::new(t.seq, t_ns, field, fw, rf, inputs));
        };
        for ((name, i, fw), (_, _, rf)) in theirs.floats().zip(mine.floats()) {
            if !same_bits(fw, rf) {
                let field =
                    if matches!(name, "range_f" | "fused_h") { name.to_string() } else { format!("{name}[{i}]") };
                push(&mut self.report, field, fw, rf);
            }
        }
        if theirs.est_flags != mine.est_flags {
            push(&mut self.report, "est_flags".into(), theirs.est_flags as f32, mine.est_flags as f32);
        }
        if (t.est_flags & est::CALIBRATING != 0) != calibrating {
            push(
                &mut self.report,
                "est_flags.calibrating".into(),
                f32::from(u8::from(!calibrating)),
                f32::from(u8::from(calibrating)),
            );
        }
        self.report.ticks_checked += 1;
        for l in self.report.lost_configs.iter_mut().rev().take_while(|l| !l.recovered) {
            l.recovered = true;
        }
        if diverged > 0 {
            self.report.divergent_ticks += 1;
            self.report.divergences += diverged;
        }
    }

    /// The configurations in force from tick `seq` on.
    fn apply_configs(est: &mut Estimator, pending: &mut VecDeque<Config>, seq: u32) {
        while let Some(c) = pending.front() {
            if c.effective_seq > seq {
                break;
            }
            est.set_config(EstConfig::from_wire(c));
            pending.pop_front();
        }
    }

    /// A State frame: resumes a suspended check from it; in step, checks it
    /// against the reference's state, field for field.
    fn state(&mut self, w: &State, t_ns: u64) {
        self.report.state_every = Some(w.every);
        if self.est.is_none() {
            return;
        }
        // The last tick received this boot; before the first, the one before tick 0.
        let last = self.seq.last();
        if last.is_none() && !self.booted {
            return;
        }
        let next = last.map_or(0, |l| l + 1);
        if w.seq >= next {
            // The ticks up to this State frame's were lost (if in step, the
            // gap shows here first); it opens a gap or adds to the open one,
            // and the next tick is this one's successor.
            self.gap(last, w.seq, w.seq - next + 1);
            self.seq.resume_at(w.seq);
        }
        let l = w.seq.max(last.unwrap_or(0));
        if self.suspended {
            if w.seq < l {
                return; // older than a tick already received
            }
            let Some(est) = self.est.as_mut() else { return };
            Self::apply_configs(est, &mut self.pending, w.seq);
            let host = config_crc(&est.config);
            if host != w.config_crc {
                if !self.config_reported {
                    self.config_reported = true;
                    self.report.errors.push(CheckError::ResumeConfig { seq: w.seq, firmware: w.config_crc, host });
                }
                return;
            }
            let (state, cal) = state_from_frame(w);
            est.state = state;
            self.cal = cal;
            self.seq.resume_at(w.seq);
            self.suspended = false;
            if let Some(g) = self.report.gaps.last_mut().filter(|g| g.resumed_from.is_none()) {
                g.resumed_from = Some(w.seq);
            }
            return;
        }
        if w.seq != l {
            return; // older than the last tick received
        }
        let Some(est) = self.est.as_ref() else { return };
        let mine = state_frame_fill(w.seq, &est.state, &est.config, &self.cal, w.every);
        let (mut fw, mut rf) = (Vec::new(), Vec::new());
        w.encode(&mut fw);
        mine.encode(&mut rf);
        let mut diverged = 0u64;
        for f in State::LAYOUT.fields {
            let n = f.size / f.count;
            for i in 0..f.count {
                let at = f.offset + i * n;
                let (a, b) = (&fw[at..at + n], &rf[at..at + n]);
                if a != b {
                    let name = if f.count > 1 { format!("state.{}[{i}]", f.name) } else { format!("state.{}", f.name) };
                    let (x, y) = (field_value(f.c_type, a), field_value(f.c_type, b));
                    diverged += 1;
                    self.report.keep(Divergence::new(w.seq, t_ns, name, x, y, EstInput::default()));
                }
            }
        }
        self.report.states_checked += 1;
        self.report.divergences += diverged;
    }

    fn cal_result(&mut self, r: &CalResult, t_ns: u64) {
        let Some(mine) = self.cal.finish() else {
            self.report.errors.push(CheckError::UnexpectedCalResult);
            return;
        };
        self.report.calibrations_checked += 1;
        let seq = self.seq.last().unwrap_or(0);
        let fail = |report: &mut CheckReport, field: String, fw: f32, rf: f32| {
            report.divergences += 1;
            report.keep(Divergence::new(seq, t_ns, field, fw, rf, EstInput::default()));
        };
        for (k, (&fw, rf)) in r.sums.iter().zip(mine.sums.iter()).enumerate() {
            if fw != *rf {
                fail(&mut self.report, format!("cal.sums[{k}]"), fw as f32, *rf as f32);
            }
        }
        if (r.ok != 0) != mine.ok {
            fail(&mut self.report, "cal.ok".into(), f32::from(r.ok), f32::from(u8::from(mine.ok)));
        }
        if mine.ok {
            for (k, (&fw, &rf)) in r.x.iter().zip(mine.x.iter()).enumerate() {
                if !same_bits(fw, rf) {
                    fail(&mut self.report, format!("cal.x[{k}]"), fw, rf);
                }
            }
        }
    }

    /// The reference estimator as it stands (None before the first config).
    pub fn estimator(&self) -> Option<&Estimator> {
        self.est.as_ref()
    }

    pub fn report(&self) -> &CheckReport {
        &self.report
    }

    pub fn into_report(self) -> CheckReport {
        self.report
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ulp_distance_counts_representable_steps() {
        let a = 1.0f32;
        let b = f32::from_bits(a.to_bits() + 3);
        assert_eq!(ulp_distance(a, b), 3);
        assert_eq!(ulp_distance(b, a), 3);
        assert_eq!(ulp_distance(0.0, -0.0), 0);
        assert_eq!(ulp_distance(f32::from_bits(1), -f32::from_bits(1)), 2);
        assert_eq!(ulp_distance(f32::NAN, 1.0), u64::MAX);
    }

    /// A stand-in firmware: the reference itself, sending its tick frames
    /// and a State frame after every second tick, as state_frame.c does.
    fn stream(config: &Config, ticks: u32) -> Vec<Frame> {
        use poda_reference::state_frame::STATE_EVERY;
        let mut e = Estimator::new(EstConfig::from_wire(config));
        let cal = CalSequence::default();
        let mut out = vec![Frame::Config(*config)];
        for seq in 0..ticks {
            let shake = if seq % 2 == 0 { 20 } else { -20 };
            let t = Tick {
                seq,
                accel: [shake, -shake, 264 + shake],
                gyro: [3, -2, 1],
                lidar_cm: 120 + (seq % 7) as u16,
                health: poda_proto::dev::ALL,
                ..Tick::default()
            };
            e.step(&EstInput::from_tick(&t));
            let o = e.outputs();
            out.push(Frame::Tick(Tick {
                acc_cal: o.acc_cal,
                acc_f: o.acc_f,
                range_f: o.range_f,
                att: o.att,
                pos: o.pos,
                vel: o.vel,
                fused_h: o.fused_h,
                p_diag: o.p_diag,
                est_flags: o.est_flags,
                ..t
            }));
            if (seq + 1) % u32::from(STATE_EVERY) == 0 {
                out.push(Frame::State(state_frame_fill(seq, &e.state, &e.config, &cal, STATE_EVERY)));
            }
        }
        out
    }

    fn tick_seq(f: &Frame) -> Option<u32> {
        if let Frame::Tick(t) = f {
            Some(t.seq)
        } else {
            None
        }
    }

    #[test]
    fn a_gap_is_reported_and_the_check_resumes_from_the_next_state_frame() {
        let config = EstConfig::default_for(0.1).to_wire(0, 0);
        let frames = stream(&config, 200);
        let mut c = Checker::new();
        // Ticks 50..=52 lost; tick 101 lost with the State frame after it; the State frame of tick 149 lost, then tick 150.
        for f in &frames {
            let lost = match f {
                Frame::Tick(t) => (50..=52).contains(&t.seq) || t.seq == 101 || t.seq == 150,
                Frame::State(w) => w.seq == 101 || w.seq == 149,
                _ => false,
            };
            if !lost {
                c.frame(f, 0);
            }
        }
        let r = c.report();
        assert!(r.clean(), "{:?} {:?}", r.first, r.errors);
        assert_eq!(r.ticks_received, 195);
        let gaps: Vec<(u32, u32, u32, u64, Option<u32>)> =
            r.gaps.iter().map(|g| (g.from.unwrap_or(u32::MAX), g.to, g.lost, g.unchecked, g.resumed_from)).collect();
        // State 51 resumes at once; 53 unchecked, State 53 resumes; 102 and
        // 103 unchecked, State 103 resumes; 151 unchecked, State 151 resumes.
        assert_eq!(
            gaps,
            [
                (49, 51, 2, 0, Some(51)),
                (51, 53, 1, 1, Some(53)),
                (100, 102, 1, 2, Some(103)),
                (149, 151, 1, 1, Some(151))
            ]
        );
        assert_eq!((r.ticks_lost, r.ticks_unchecked, r.ticks_checked), (5, 4, 191));
        assert!(r.gaps_resumed());
        assert!(r.states_checked > 90, "{}", r.states_checked);
    }

    #[test]
    fn ticks_lost_right_after_a_boot_are_a_gap_not_a_first_tick() {
        let config = EstConfig::default_for(0.1).to_wire(0, 0);
        for lost_state in [false, true] {
            let mut c = Checker::new();
            c.frame(&Frame::Hello(poda_proto::Hello::default()), 0);
            // Tick 0 lost (and, the second time, ticks 1 and 2 and the State frame of 1).
            let lost = |f: &&Frame| match f {
                Frame::Tick(t) => t.seq == 0 || (lost_state && t.seq <= 2),
                Frame::State(w) => lost_state && w.seq == 1,
                _ => false,
            };
            for f in stream(&config, 20).iter().filter(|f| !lost(f)) {
                c.frame(f, 0);
            }
            let r = c.report();
            assert!(r.clean(), "{:?} {:?}", r.first, r.errors);
            let g = &r.gaps[..];
            if lost_state {
                assert_eq!((g.len(), g[0].from, g[0].to, g[0].lost, g[0].unchecked), (1, None, 3, 3, 1), "{g:?}");
                assert_eq!(g[0].resumed_from, Some(3));
            } else {
                assert_eq!((g.len(), g[0].from, g[0].to, g[0].lost, g[0].unchecked), (1, None, 1, 1, 1), "{g:?}");
                assert_eq!(g[0].resumed_from, Some(1), "the State frame of tick 1 came after it");
            }
            assert!(g[0].to_string().starts_with("gap after the boot: "), "{}", g[0]);
        }
    }

    #[test]
    fn a_boot_whose_config_frame_was_lost_is_unchecked_until_a_boot_that_has_one() {
        let config = EstConfig::default_for(0.1).to_wire(0, 0);
        let frames = stream(&config, 20);
        let mut c = Checker::new();
        // The first boot's Config frame lost: its ticks cannot be checked.
        c.frame(&Frame::Hello(poda_proto::Hello::default()), 0);
        for f in frames.iter().filter(|f| !matches!(f, Frame::Config(_))) {
            c.frame(f, 0);
        }
        let r = c.report();
        assert!(c.config_missing() && !r.clean());
        assert_eq!(r.lost_configs, [LostConfig { seq: 0, ticks: 20, recovered: false }]);
        assert_eq!((r.ticks_checked, r.ticks_unchecked), (0, 20));
        assert!(
            r.lost_configs[0].to_string().starts_with("tick 0 arrived before any config frame"),
            "{}",
            r.lost_configs[0]
        );
        // A new boot (the host asked for a reset) with its Config frame.
        c.frame(&Frame::Hello(poda_proto::Hello::default()), 0);
        assert!(!c.config_missing(), "a new boot has not lost its Config frame yet");
        for f in &frames {
            c.frame(f, 0);
        }
        let r = c.report();
        assert!(!c.config_missing());
        assert_eq!(r.lost_configs, [LostConfig { seq: 0, ticks: 20, recovered: true }]);
        assert_eq!((r.ticks_checked, r.ticks_unchecked, r.divergences), (20, 20, 0));
    }

    /// A session that joined the running board: its hello sent again
    /// (`next_seq` 10), the Config frame, then the stream from tick 10 on.
    /// The firmware's state is not a fresh reference's: checking waits for
    /// the State frame of tick 11 and goes on from there, no gap, no lost
    /// Config; a hello sent again to a check under way changes nothing.
    #[test]
    fn a_joined_board_is_checked_from_its_first_state_frame() {
        let config = EstConfig::default_for(0.1).to_wire(0, 0);
        let frames = stream(&config, 30);
        let again = |next_seq| Frame::Hello(poda_proto::Hello { next_seq, ..poda_proto::Hello::default() });
        let mut c = Checker::new();
        c.frame(&again(10), 0);
        c.frame(&Frame::Config(Config { effective_seq: 10, ..config }), 0);
        for f in frames.iter().filter(|f| match f {
            Frame::Tick(t) => t.seq >= 10,
            Frame::State(w) => w.seq >= 10,
            _ => false,
        }) {
            c.frame(f, 0);
            if matches!(f, Frame::Tick(t) if t.seq == 20) {
                c.frame(&again(21), 0);
            }
        }
        let r = c.report();
        assert_eq!(r.divergences, 0, "{:?}", r.first);
        // Ticks 10 and 11 wait (tick 11's State frame follows it); 12..=29 are checked.
        assert_eq!((r.ticks_checked, r.ticks_unchecked), (18, 2));
        assert!(r.gaps.is_empty() && r.lost_configs.is_empty() && r.errors.is_empty(), "{r:?}");
        assert!(r.states_checked >= 8);
    }

    #[test]
    fn a_config_frame_after_ticks_without_one_waits_for_a_state_frame() {
        let config = EstConfig::default_for(0.1).to_wire(0, 0);
        let frames = stream(&config, 20);
        let mut c = Checker::new();
        c.frame(&Frame::Hello(poda_proto::Hello::default()), 0);
        // Ticks 0..=4 without a configuration, then one arrives (as after a
        // SetConfig): the firmware's state is not a fresh reference's, so
        // checking waits for the State frame of tick 5.
        for f in frames.iter().filter(|f| matches!(f, Frame::Tick(t) if t.seq < 5)) {
            c.frame(f, 0);
        }
        c.frame(&Frame::Config(config), 0);
        for f in frames.iter().filter(|f| match f {
            Frame::Tick(t) => t.seq >= 5,
            Frame::State(w) => w.seq >= 5,
            _ => false,
        }) {
            c.frame(f, 0);
        }
        let r = c.report();
        assert_eq!(r.divergences, 0, "{:?}", r.first);
        // Tick 5 waits (its State frame follows it); 6..=19 are checked.
        assert_eq!((r.ticks_checked, r.ticks_unchecked), (14, 6));
        assert!(r.lost_configs[0].recovered);
    }

    #[test]
    fn a_state_frame_that_disagrees_is_a_divergence_and_a_lost_config_blocks_the_resume() {
        let config = EstConfig::default_for(0.1).to_wire(0, 0);
        let mut frames = stream(&config, 20);
        if let Some(Frame::State(w)) = frames.iter_mut().find(|f| matches!(f, Frame::State(w) if w.seq == 9)) {
            w.fl_still += 1;
        }
        let mut c = Checker::new();
        for f in &frames {
            c.frame(f, 0);
        }
        let r = c.report();
        assert_eq!(r.divergences, 1);
        assert_eq!(r.first[0].field, "state.fl_still");
        assert_eq!(r.first[0].seq, 9);

        // The firmware went on with another configuration whose Config frame was lost.
        let mut other = config;
        other.acc_q = 0.05;
        let mut c = Checker::new();
        c.frame(&Frame::Config(config), 0);
        for f in stream(&other, 20).iter().skip(1).filter(|f| tick_seq(f) != Some(5)) {
            c.frame(f, 0);
        }
        let r = c.report();
        assert!(matches!(r.errors[..], [CheckError::ResumeConfig { seq: 5, .. }]), "{:?}", r.errors);
        assert!(!r.gaps_resumed());
        assert_eq!(r.gaps[0].resumed_from, None);
    }

    #[test]
    fn a_repeated_sequence_number_is_reported_not_underflowed() {
        let mut c = Checker::new();
        c.frame(&Frame::Config(Config::default()), 0);
        let t = Tick { seq: 7, ..Tick::default() };
        c.frame(&Frame::Tick(t), 1);
        c.frame(&Frame::Tick(t), 2);
        assert_eq!(c.report().errors, [CheckError::OutOfOrder { seq: 7, prev: 7 }]);
        let mut c = Checker::new();
        c.frame(&Frame::Config(Config::default()), 0);
        c.frame(&Frame::Tick(Tick { seq: u32::MAX, ..Tick::default() }), 1);
        c.frame(&Frame::Tick(Tick { seq: 3, ..Tick::default() }), 2);
        assert!(matches!(c.report().errors[..], [CheckError::OutOfOrder { seq: 3, .. }]), "{:?}", c.report().errors);
    }
}
