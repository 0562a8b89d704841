//! The verdict of a check: one type that owns the exit codes of `hil run`,
//! `hil board`, `hil record` and `hil sim`.
//!
//! - 0: something was checked and nothing was found;
//! - 1: findings (a divergence, corrupt frames, missing or late ticks, a
//!   stall, fewer ticks than the duration implies, an accuracy envelope
//!   exceeded, nothing checked at all, ...);
//! - 2: the check could not run (or could not run to its end: the port went
//!   away, the firmware crashed).
//!
//! A verdict is an open list of [`Finding`]s, each naming the rule that
//! fired (`"divergence"`, `"stall"`, `"accuracy.pos_rmse"`, ...), a message
//! for people and data for scripts, so any check plugs in by pushing its
//! findings. A verdict that checked nothing is never clean: [`Verdict::close`]
//! adds the [`rule::NOTHING_CHECKED`] finding.

use serde::Serialize;

/// Rule names used by the harness's own checks (any other name is fine too).
pub mod rule {
    /// An estimate field differs from the reference (bit for bit).
    pub const DIVERGENCE: &str = "divergence";
    /// The checker could not follow the firmware (no config, lost frames).
    pub const UNCHECKABLE: &str = "uncheckable";
    /// Blocks on the line that failed to decode.
    pub const CORRUPT_FRAMES: &str = "corrupt_frames";
    /// Tick sequence numbers skipped.
    pub const MISSING_TICKS: &str = "missing_ticks";
    /// Ticks the firmware itself flagged as late (overrun).
    pub const LATE_TICKS: &str = "late_ticks";
    /// No frame for [`super::STALL_PERIODS`] tick periods (in simulation
    /// [`super::sim_stall_limit_ns`], live [`super::LIVE_STALL_MIN_NS`] at least).
    pub const STALL: &str = "stall";
    /// Fewer tick frames than the time run implies.
    pub const FEW_TICKS: &str = "few_ticks";
    /// Nothing was checked (no tick at all).
    pub const NOTHING_CHECKED: &str = "nothing_checked";
    /// The board never said hello.
    pub const NO_HELLO: &str = "no_hello";
    /// A raw value in the telemetry that the emulated device did not serve.
    pub const SERVED_MISMATCH: &str = "served_mismatch";
    /// A replayed recording does not reproduce the recorded ticks.
    pub const REPLAY_MISMATCH: &str = "replay_mismatch";
    /// The stream (serial port, TCP connection) failed or closed mid-check.
    pub const STREAM_LOST: &str = "stream_lost";
    /// The firmware faulted in the simulator (stack overflow, crash, halt).
    pub const FIRMWARE_FAULT: &str = "firmware_fault";
    /// The firmware reset mid-run (a second hello): a watchdog reset is a hung main loop.
    pub const RESET: &str = "reset";
    /// A recording could not be written.
    pub const RECORDING: &str = "recording";
    /// Stopped by the user (Ctrl-C) before the end of a run.
    pub const INTERRUPTED: &str = "interrupted";
}

/// A firmware that sends no frame for this many tick periods has stalled
/// (in simulation, but not before its watchdog had its chance:
/// [`sim_stall_limit_ns`]).
pub const STALL_PERIODS: u64 = 5;

/// Time a hung main loop takes to say hello again: the watchdog fires,
/// then the boot (sensor inits with their waits, EEPROM loads) sends the
/// hello, well under 250 ms.
pub const REBOOT_NS: u64 = 250_000_000;

/// A simulated firmware silent for longer than this at `tick_hz` has
/// stalled: [`STALL_PERIODS`] tick periods, but at least its watchdog's
/// timeout and a reboot (at 100 Hz, 5 periods are 50 ms, and the 250 ms
/// watchdog would never get to reset a hung loop).
pub fn sim_stall_limit_ns(tick_hz: u32) -> u64 {
    let period = 1_000_000_000 / u64::from(tick_hz.max(1));
    (STALL_PERIODS * period).max(poda_proto::reset_cause::watchdog_ns(tick_hz) + REBOOT_NS)
}

/// How bad a finding is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Severity {
    /// The check ran and found something wrong: exit 1.
    Finding,
    /// The check could not run (to its end): exit 2.
    CouldNotRun,
}

/// One thing a check found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Finding {
    /// The rule that fired, e.g. [`rule::STALL`].
    pub rule: String,
    pub severity: Severity,
    /// What happened, for people (names what and where).
    pub message: String,
    /// The figures behind it, for scripts.
    pub data: serde_json::Value,
}

impl Finding {
    /// A finding (exit 1).
    pub fn new(rule: &str, message: impl Into<String>, data: serde_json::Value) -> Self {
        Finding { rule: rule.to_string(), severity: Severity::Finding, message: message.into(), data }
    }

    /// Something that kept the check from running (exit 2).
    pub fn could_not_run(rule: &str, message: impl Into<String>, data: serde_json::Value) -> Self {
        Finding { rule: rule.to_string(), severity: Severity::CouldNotRun, message: message.into(), data }
    }
}

impl std::fmt::Display for Finding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "[{}] {}", self.rule, self.message)
    }
}

/// The overall outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Clean,
    Findings,
    CouldNotRun,
}

impl Status {
    pub fn exit_code(self) -> u8 {
        match self {
            Status::Clean => 0,
            Status::Findings => 1,
            Status::CouldNotRun => 2,
        }
    }
}

/// The verdict: what was checked and what was found.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Verdict {
    /// Ticks checked (against the reference, or against a recording).
    pub checked: u64,
    pub findings: Vec<Finding>,
}

impl Verdict {
    /// A verdict over `checked` ticks, no findings yet.
    pub fn new(checked: u64) -> Self {
        Verdict { checked, findings: Vec::new() }
    }

    pub fn push(&mut self, f: Finding) -> &mut Self {
        self.findings.push(f);
        self
    }

    /// Adds a finding (exit 1).
    pub fn finding(&mut self, rule: &str, message: impl Into<String>, data: serde_json::Value) -> &mut Self {
        self.push(Finding::new(rule, message, data))
    }

    /// Adds a could-not-run finding (exit 2).
    pub fn could_not_run(&mut self, rule: &str, message: impl Into<String>, data: serde_json::Value) -> &mut Self {
        self.push(Finding::could_not_run(rule, message, data))
    }

    /// Ends the verdict: a check that checked nothing gets the
    /// [`rule::NOTHING_CHECKED`] finding. Idempotent.
    pub fn close(&mut self) -> &mut Self {
        if self.checked == 0 && !self.fired(rule::NOTHING_CHECKED) {
            self.finding(
                rule::NOTHING_CHECKED,
                "no tick was checked: a check that checked nothing is not a pass",
                serde_json::json!({}),
            );
        }
        self
    }

    /// True if a finding of `rule` is in the list.
    pub fn fired(&self, rule: &str) -> bool {
        self.findings.iter().any(|f| f.rule == rule)
    }

    pub fn status(&self) -> Status {
        if self.findings.iter().any(|f| f.severity == Severity::CouldNotRun) {
            Status::CouldNotRun
        } else if !self.findings.is_empty() || self.checked == 0 {
            Status::Findings
        } else {
            Status::Clean
        }
    }

    pub fn exit_code(&self) -> u8 {
        self.status().exit_code()
    }

    /// The rules that fired, in order, without repeats.
    pub fn rules(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for f in &self.findings {
            if !out.contains(&f.rule.as_str()) {
                out.push(&f.rule);
            }
        }
        out
    }

    /// The verdict in one line, then one line per finding.
    pub fn human(&self) -> String {
        let mut s = match self.status() {
            Status::Clean => format!("verdict: clean, {} ticks checked (exit 0)\n", self.checked),
            Status::Findings => {
                format!("verdict: FINDINGS ({}), {} ticks checked (exit 1)\n", self.rules().join(", "), self.checked)
            }
            Status::CouldNotRun => format!(
                "verdict: COULD NOT RUN ({}), {} ticks checked (exit 2)\n",
                self.rules().join(", "),
                self.checked
            ),
        };
        for f in &self.findings {
            s += &format!("  {f}\n");
        }
        s
    }

    /// The JSON form: `status`, `exit_code`, `checked`, `rules`, `findings`.
    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "status": self.status(),
            "exit_code": self.exit_code(),
            "checked": self.checked,
            "rules": self.rules(),
            "findings": self.findings,
        })
    }
}

/// The longest silence in a tick stream: between the hello and the first
/// tick, between two ticks, or from the last tick to `end_ns`. Returns
/// (start of the silence, its length), both ns.
pub fn longest_silence(hello_ns: u64, ticks_ns: impl Iterator<Item = u64>, end_ns: u64) -> (u64, u64) {
    let mut prev = hello_ns;
    let mut best = (hello_ns, 0u64);
    for t in ticks_ns.chain(std::iter::once(end_ns)) {
        let gap = t.saturating_sub(prev);
        if gap > best.1 {
            best = (prev, gap);
        }
        prev = prev.max(t);
    }
    best
}

/// The ticks a stream should hold after `span_ns` from its hello at
/// `period_ns` (the first tick comes about one period after the hello).
pub fn expected_ticks(span_ns: u64, period_ns: u64) -> u64 {
    span_ns / period_ns.max(1)
}

/// The verdict of a simulated run: the checker's findings, the decoder's,
/// the served values, and the tick stream's timing (missing, late, stalled,
/// too few for the time run).
pub fn of_run(out: &crate::RunOutput) -> Verdict {
    use serde_json::json;
    let mut v = Verdict::new(out.check.ticks_checked);
    checker_findings(&mut v, &out.check);
    if out.decoder.corrupt_frames > 0 {
        v.finding(
            rule::CORRUPT_FRAMES,
            format!("{} corrupt blocks on the serial line", out.decoder.corrupt_frames),
            json!({"corrupt_frames": out.decoder.corrupt_frames}),
        );
    }
    // The session counted them (crate::session::Sequence), as for a live one.
    let (missing, out_of_order) = (out.stream.missing_ticks, out.stream.out_of_order_ticks);
    if missing > 0 || out_of_order > 0 {
        v.finding(
            rule::MISSING_TICKS,
            format!("{missing} ticks missing from the sequence, {out_of_order} repeated or out of order"),
            json!({"missing_ticks": missing, "out_of_order": out_of_order}),
        );
    }
    let late = out.stream.late_ticks;
    if late > 0 {
        v.finding(
            rule::LATE_TICKS,
            format!("{late} ticks flagged late by the firmware (a step overran its period)"),
            json!({"late_ticks": late}),
        );
    }
    for r in &out.resets {
        v.finding(
            rule::RESET,
            format!(
                "the firmware reset (reset cause {:#04x}: {}; its hello {:.6} s after the reset); checking started again from that hello",
                r.frame.reset_cause,
                crate::summary::reset_cause_names(r.frame.reset_cause),
                r.t_ns as f64 / 1e9
            ),
            json!({"t_ns": r.t_ns, "reset_cause": r.frame.reset_cause}),
        );
    }
    let served = out.served_mismatches();
    if !served.is_empty() {
        v.finding(
            rule::SERVED_MISMATCH,
            format!("{} raw values unlike what the emulated devices served; first: {}", served.len(), served[0]),
            json!({"served_mismatches": served.len()}),
        );
    }
    let period = 1_000_000_000 / u64::from(out.hello.frame.tick_hz.max(1));
    if let Some(s) = &out.stall {
        v.finding(
            rule::STALL,
            format!(
                "the firmware stalled: no frame since {:.6} s ({} tick periods); stopped at {:.6} s of virtual time with PC {:#07x}",
                s.last_frame_ns as f64 / 1e9,
                (s.t_ns - s.last_frame_ns) / period.max(1),
                s.t_ns as f64 / 1e9,
                s.pc
            ),
            json!({"pc": s.pc, "t_ns": s.t_ns, "last_frame_ns": s.last_frame_ns, "ticks": out.ticks.len()}),
        );
    } else {
        let span = out.virtual_ns.saturating_sub(out.hello.t_ns);
        // The tick runs on the MCU's clock: a crystal off by some ppm
        // makes its period that much off the nominal one.
        let mcu_period = (u128::from(period) * u128::from(crate::F_CPU) / u128::from(out.mcu_hz.max(1))) as u64;
        let expected = expected_ticks(span, mcu_period);
        let got = out.ticks.len() as u64;
        if got + 2 < expected {
            v.finding(
                rule::FEW_TICKS,
                format!(
                    "{got} tick frames in {:.3} s after the hello, where {expected} were due at {} Hz",
                    span as f64 / 1e9,
                    out.hello.frame.tick_hz
                ),
                json!({"ticks": got, "expected": expected}),
            );
        }
    }
    v.close();
    v
}

/// The checker's findings: divergences and what it could not check.
pub fn checker_findings(v: &mut Verdict, c: &crate::checker::CheckReport) {
    use serde_json::json;
    if c.divergences > 0 {
        let first = c.first.first().map(|d| d.to_string()).unwrap_or_default();
        v.finding(
            rule::DIVERGENCE,
            format!("{} estimate fields in {} ticks differ from the reference; first: {first}", c.divergences, c.divergent_ticks),
            json!({"divergences": c.divergences, "divergent_ticks": c.divergent_ticks, "first_field": c.first.first().map(|d| d.field.clone())}),
        );
    }
    for e in &c.errors {
        v.finding(rule::UNCHECKABLE, e.to_string(), json!({}));
    }
    for l in &c.lost_configs {
        v.finding(rule::UNCHECKABLE, l.to_string(), json!({ LOST_CONFIG: l }));
    }
}

/// The detail key of the findings for boots whose Config frame was lost
/// (`hil board --allow-gaps` lets those it recovered from pass).
pub const LOST_CONFIG: &str = "lost_config";

/// A live board's silence longer than this is a stall: [`STALL_PERIODS`]
/// tick periods, but at least 2 s (a USB or Wi-Fi link delivers in bursts).
pub const LIVE_STALL_MIN_NS: u64 = 2_000_000_000;

/// The verdict of a live session (`hil board`, `hil record`): the
/// checker's findings, the line's (corrupt frames, missing, repeated or late
/// ticks), the board's (no hello, a stall, fewer ticks than the time
/// implies) and the stream's (it failed or closed: could not run to the
/// end). `paced` is false for an injection session, whose ticks come at
/// the host's pace, not the board's clock.
pub fn of_live(o: &crate::live::LiveOutcome, paced: bool) -> Verdict {
    let report = o.session.check();
    let s = o.session.stats();
    let mut v = Verdict::new(report.ticks_checked);
    checker_findings(&mut v, report);
    line_findings(&mut v, &o.name, &s);
    let end_ns = o.elapsed.as_nanos() as u64;
    board_findings(&mut v, o, paced, &s, end_ns);
    stream_findings(&mut v, o, end_ns);
    v.close();
    v
}

/// The line's findings: corrupt blocks, ticks missing or out of order,
/// ticks the firmware flagged late.
fn line_findings(v: &mut Verdict, name: &str, s: &crate::session::SessionStats) {
    use serde_json::json;
    if s.corrupt_frames > 0 {
        v.finding(
            rule::CORRUPT_FRAMES,
            format!("{name}: {} corrupt blocks on the line ({} bytes, {} frames)", s.corrupt_frames, s.bytes, s.frames),
            json!({"corrupt_frames": s.corrupt_frames, "bytes": s.bytes, "frames": s.frames}),
        );
    }
    if s.missing_ticks > 0 || s.out_of_order_ticks > 0 {
        v.finding(
            rule::MISSING_TICKS,
            format!(
                "{name}: {} ticks missing from the sequence, {} repeated or out of order",
                s.missing_ticks, s.out_of_order_ticks
            ),
            json!({"missing_ticks": s.missing_ticks, "out_of_order": s.out_of_order_ticks}),
        );
    }
    if s.late_ticks > 0 {
        v.finding(
            rule::LATE_TICKS,
            format!("{name}: {} ticks flagged late by the firmware (a step overran its period)", s.late_ticks),
            json!({"late_ticks": s.late_ticks}),
        );
    }
}

/// The board's findings: no hello; for a paced session, a stall or fewer
/// ticks than the time since the latest boot implies.
fn board_findings(
    v: &mut Verdict,
    o: &crate::live::LiveOutcome,
    paced: bool,
    s: &crate::session::SessionStats,
    end_ns: u64,
) {
    use serde_json::json;
    let name = &o.name;
    match (o.session.hello(), s.hello_ns) {
        (Some(h), Some(hello_ns)) if paced => {
            pace_findings(v, name, h, s, hello_ns, end_ns);
        }
        (Some(_), _) => {}
        (None, _) => {
            v.finding(
                rule::NO_HELLO,
                format!(
                    "{name}: no hello frame in {:.1} s ({} bytes, {} corrupt blocks, {} tick frames): nothing could be checked",
                    end_ns as f64 / 1e9,
                    s.bytes,
                    s.corrupt_frames,
                    s.tick_frames
                ),
                json!({"bytes": s.bytes, "corrupt_frames": s.corrupt_frames, "tick_frames": s.tick_frames}),
            );
        }
    }
}

/// A paced session's longest silence against the stall limit, else its
/// tick count since the latest boot against the time.
fn pace_findings(
    v: &mut Verdict,
    name: &str,
    h: &poda_proto::Hello,
    s: &crate::session::SessionStats,
    hello_ns: u64,
    end_ns: u64,
) {
    use serde_json::json;
    let period = s.period_ns.max(1);
    let last = s.last_frame_ns.unwrap_or(hello_ns);
    let (start, gap) = if end_ns.saturating_sub(last) > s.longest_silence.1 {
        (last, end_ns.saturating_sub(last))
    } else {
        s.longest_silence
    };
    let limit = (STALL_PERIODS * period).max(LIVE_STALL_MIN_NS);
    if gap > limit {
        v.finding(
            rule::STALL,
            format!(
                "{name}: no frame for {:.1} s from {:.1} s on ({} tick periods at {} Hz): the board stalled",
                gap as f64 / 1e9,
                start as f64 / 1e9,
                gap / period,
                h.tick_hz
            ),
            json!({"silence_ns": gap, "from_ns": start, "tick_hz": h.tick_hz}),
        );
    } else {
        // Since the latest boot (a reset loses the ticks of its boot).
        let boot = s.boot_ns.unwrap_or(hello_ns);
        let expected = expected_ticks(end_ns.saturating_sub(boot), period);
        let got = s.boot_ticks;
        if got + 5 + expected / 10 < expected {
            v.finding(
                rule::FEW_TICKS,
                format!(
                    "{name}: {got} tick frames in {:.1} s after the hello, where {expected} were due at {} Hz",
                    end_ns.saturating_sub(boot) as f64 / 1e9,
                    h.tick_hz
                ),
                json!({"ticks": got, "expected": expected}),
            );
        }
    }
}

/// The stream's findings: it failed, or the peer closed it.
fn stream_findings(v: &mut Verdict, o: &crate::live::LiveOutcome, end_ns: u64) {
    use serde_json::json;
    let name = &o.name;
    if let Some(e) = &o.stream_error {
        v.could_not_run(rule::STREAM_LOST, e.clone(), json!({"after_ns": end_ns}));
    } else if o.closed {
        v.could_not_run(
            rule::STREAM_LOST,
            format!("{name}: the stream ended (the peer closed it) after {:.1} s", end_ns as f64 / 1e9),
            json!({"after_ns": end_ns}),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_codes_follow_the_worst_finding_and_nothing_checked_is_never_clean() {
        let mut v = Verdict::new(10);
        assert_eq!(v.exit_code(), 0);
        v.finding(rule::CORRUPT_FRAMES, "3 corrupt", serde_json::json!({"corrupt_frames": 3}));
        assert_eq!(v.exit_code(), 1);
        v.could_not_run(rule::STREAM_LOST, "gone", serde_json::json!({}));
        assert_eq!(v.exit_code(), 2);
        assert_eq!(v.rules(), ["corrupt_frames", "stream_lost"]);

        let mut empty = Verdict::new(0);
        assert_eq!(empty.exit_code(), 1);
        empty.close().close();
        assert_eq!(empty.rules(), [rule::NOTHING_CHECKED]);
        assert!(empty.human().contains("nothing_checked"), "{}", empty.human());
        assert_eq!(empty.json()["exit_code"], 1);
    }

    #[test]
    fn a_lost_config_is_uncheckable() {
        let report = crate::checker::CheckReport {
            ticks_received: 30,
            ticks_checked: 25,
            ticks_unchecked: 5,
            lost_configs: vec![crate::checker::LostConfig { seq: 0, ticks: 5, recovered: true }],
            ..Default::default()
        };
        let mut v = Verdict::new(report.ticks_checked);
        checker_findings(&mut v, &report);
        v.close();
        assert_eq!((v.exit_code(), v.rules()), (1, vec![rule::UNCHECKABLE]));
        let f = &v.findings[0];
        assert!(
            f.message.contains("the boot's Config frame was lost") && f.message.contains("5 received ticks unchecked"),
            "{}",
            f.message
        );
        assert_eq!(f.data[LOST_CONFIG]["recovered"], true, "{}", f.data);
    }

    #[test]
    fn the_longest_silence_counts_the_start_and_the_end() {
        // Hello at 0, ticks at 100..=500 every 100, end at 2000: the tail.
        let ticks = (1..=5).map(|k| k * 100);
        assert_eq!(longest_silence(0, ticks, 2000), (500, 1500));
        // No tick at all: the whole span from the hello.
        assert_eq!(longest_silence(50, std::iter::empty(), 1050), (50, 1000));
        assert_eq!(expected_ticks(1_000_000_000, 100_000_000), 10);
    }
}
