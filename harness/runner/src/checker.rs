//! The frame-by-frame checker: runs the bit-exact reference
//! (`poda-reference`) on each tick frame's raw inputs and compares every
//! estimate field bit for bit (DESIGN.md §1, STYLE.md "the checker reports
//! the first divergence exactly").
//!
//! It is push-style, like the decoder, so the same code checks a simulated
//! run, a serial port or a TCP stream: feed it the commands the host sent
//! ([`Checker::command`]) and the frames that came back
//! ([`Checker::frame`]), in order.

use crate::session::{SeqStep, Sequence};
use poda_proto::{est, CalResult, Config, Frame, Tick};
use poda_reference::estimator::Outputs;
use poda_reference::main_calib::CalSequence;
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
    #[error("tick {seq} arrived before any config frame: the reference cannot start")]
    NoConfig { seq: u32 },
    #[error("tick {seq} follows tick {prev}: {missing} frames are missing; the reference cannot follow the firmware's state, so checking stops until the board boots again")]
    Gap { seq: u32, prev: u32, missing: u32 },
    #[error("tick {seq} follows tick {prev}: a repeated or out-of-order sequence number; checking stops until the board boots again")]
    OutOfOrder { seq: u32, prev: u32 },
    #[error("a calibration result arrived but no calibration was started by this host")]
    UnexpectedCalResult,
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

/// The checker's counters and findings.
#[derive(Debug, Clone, Default, Serialize, schemars::JsonSchema)]
#[schemars(title = "poda.CheckReport")]
pub struct CheckReport {
    pub ticks_checked: u64,
    /// Ticks with at least one divergent field.
    pub divergent_ticks: u64,
    /// Total divergent fields.
    pub divergences: u64,
    /// The first divergences, in order (at most [`Checker::KEEP`]).
    pub first: Vec<Divergence>,
    pub errors: Vec<CheckError>,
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

    /// True when everything checked agreed and nothing was uncheckable.
    pub fn clean(&self) -> bool {
        self.divergences == 0 && self.errors.is_empty()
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
    /// Checking stopped after lost frames; it resumes at the next hello.
    suspended: bool,
    report: CheckReport,
}

impl Checker {
    /// Divergences kept in full; the rest are counted.
    pub const KEEP: usize = 64;

    pub fn new() -> Self {
        Self::default()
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
            Frame::Hello(_) => {
                // A new boot: the firmware starts from scratch.
                self.est = None;
                self.pending.clear();
                self.cal = CalSequence::default();
                self.cal_requested = None;
                self.seq.restart();
                self.suspended = false;
            }
            Frame::Config(c) => {
                self.report.configs += 1;
                if self.est.is_none() {
                    self.est = Some(Estimator::new(EstConfig::from_wire(c)));
                } else {
                    self.pending.push_back(*c);
                }
            }
            Frame::Tick(t) => self.tick(t, t_ns),
            Frame::CalResult(r) => self.cal_result(r, t_ns),
            Frame::SetConfig(_) | Frame::StartCalibration(_) | Frame::Reset(_) | Frame::Inject(_) => {}
        }
    }

    fn tick(&mut self, t: &Tick, t_ns: u64) {
        let step = self.seq.step(t.seq);
        if self.est.is_some() {
            // Lost frames: the reference cannot know what the firmware
            // computed in them, so checking stops until the next boot.
            let lost = match step {
                SeqStep::Gap { prev, missing } => Some(CheckError::Gap { seq: t.seq, prev, missing }),
                SeqStep::OutOfOrder { prev } => Some(CheckError::OutOfOrder { seq: t.seq, prev }),
                SeqStep::First | SeqStep::Next => None,
            };
            if let Some(e) = lost {
                self.report.errors.push(e);
                self.est = None;
                self.suspended = true;
            }
        }
        let Some(est) = self.est.as_mut() else {
            if !self.suspended && !self.report.errors.iter().any(|e| matches!(e, CheckError::NoConfig { .. })) {
                self.report.errors.push(CheckError::NoConfig { seq: t.seq });
            }
            return;
        };
        while let Some(c) = self.pending.front() {
            if c.effective_seq > t.seq {
                break;
            }
            est.set_config(EstConfig::from_wire(c));
            self.pending.pop_front();
        }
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
        if diverged > 0 {
            self.report.divergent_ticks += 1;
            self.report.divergences += diverged;
        }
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
