//! The run summary `hil run` prints (human form) and `hil run --json` emits.

use crate::run::RunOutput;
use poda_proto::dev;
use serde::Serialize;

/// One device as the firmware reported it at boot.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct DeviceSummary {
    pub name: &'static str,
    /// 7-bit I²C address.
    pub address: u8,
    /// Answered at boot and passed its ID check.
    pub present: bool,
    /// The ID the firmware read, as hex ("0xe5", "H43"; the LIDAR reports its STATUS).
    pub id: String,
    /// Ticks in which it was read, successfully or not (its health bit or
    /// a fault bit set): every tick, but for a part slower than the tick,
    /// which the firmware reads no faster than it makes samples (main.c's
    /// READ_EVERY: the BMP280 every 3rd tick at 100 Hz, every 9th at 250 Hz;
    /// the HMC5883L every 3rd at 250 Hz).
    pub read_ticks: u64,
    /// Ticks in which its read succeeded.
    pub healthy_ticks: u64,
    /// Ticks whose value the estimator used (read, not flagged invalid, stale or out of range).
    pub usable_ticks: u64,
    /// The fault flags the firmware raised for it (Tick `faults`), one entry per flag seen.
    pub flagged: Vec<FlagSpans>,
    /// Times (s) of the ticks in which the firmware (re-)initialised it (Tick `reinit`).
    pub reinit_s: Vec<f64>,
}

/// One fault flag of one device over a run: how many ticks had it, and
/// the runs of consecutive ticks that did, first and last tick time (s).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FlagSpans {
    /// The fault:: name, lower case ("nack", "timeout", ...).
    pub flag: String,
    pub ticks: u64,
    pub spans: Vec<[f64; 2]>,
}

impl FlagSpans {
    /// Device `i`'s flags over `ticks` (consecutive: adjacent in the list,
    /// the ticks in which the device was not read left out: a part slower
    /// than the tick, or a LiDAR re-initialised at 100 Hz, whose read is the
    /// next tick's, does not split a span).
    pub fn of(ticks: &[crate::Received<poda_proto::Tick>], i: usize) -> Vec<FlagSpans> {
        let mut out = Vec::new();
        for (name, bit, _) in poda_proto::fault::TABLE {
            let mut f = FlagSpans { flag: name.to_ascii_lowercase(), ticks: 0, spans: Vec::new() };
            let mut prev = false;
            for t in ticks.iter().filter(|t| t.frame.read(i)) {
                let on = t.frame.faults[i] & bit != 0;
                let at = t.t_ns as f64 / 1e9;
                if on {
                    f.ticks += 1;
                    match f.spans.last_mut() {
                        Some(span) if prev => span[1] = at,
                        _ => f.spans.push([at, at]),
                    }
                }
                prev = on;
            }
            if f.ticks > 0 {
                out.push(f);
            }
        }
        out
    }
}

/// A reset mid-run: when, and the cause the next hello reported.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ResetSummary {
    /// Time of the new boot's hello, on the run's one timeline (the
    /// simulator's clock goes on across a reset, as the world does).
    pub t_s: f64,
    /// MCUSR at that boot.
    pub reset_cause: u8,
    /// Its bits by name ("WDRF").
    pub cause: String,
}

/// The names of the reset_cause:: bits set in `mcusr`, "+"-joined ("none" if none).
pub fn reset_cause_names(mcusr: u8) -> String {
    let names: Vec<&str> =
        poda_proto::reset_cause::TABLE.iter().filter(|(_, bit, _)| mcusr & bit != 0).map(|(n, _, _)| *n).collect();
    if names.is_empty() {
        "none".into()
    } else {
        names.join("+")
    }
}

/// min / mean / max of a cycle count.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct CycleStats {
    pub min: u32,
    pub mean: f64,
    pub max: u32,
}

impl CycleStats {
    pub fn of(values: impl Iterator<Item = u32>) -> Option<Self> {
        let (mut min, mut max, mut sum, mut n) = (u32::MAX, 0u32, 0u64, 0u64);
        for v in values {
            min = min.min(v);
            max = max.max(v);
            sum += v as u64;
            n += 1;
        }
        (n > 0).then(|| CycleStats { min, mean: sum as f64 / n as f64, max })
    }
}

/// Cycle statistics per tick, exact from the simulation.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct StepCycles {
    pub step: Option<CycleStats>,
    pub estimator: Option<CycleStats>,
    /// Per stage, in poda_proto::est::STAGES order.
    pub stages: Vec<(String, Option<CycleStats>)>,
}

impl StepCycles {
    pub fn of(ticks: &[crate::Received<poda_proto::Tick>]) -> Self {
        StepCycles {
            step: CycleStats::of(ticks.iter().map(|t| t.frame.step_cycles)),
            estimator: CycleStats::of(ticks.iter().map(|t| t.frame.est_cycles)),
            stages: poda_proto::est::STAGES
                .iter()
                .enumerate()
                .map(|(i, name)| {
                    (name.to_string(), CycleStats::of(ticks.iter().map(|t| t.frame.stage_cycles[i] as u32)))
                })
                .collect(),
        }
    }
}

/// What a run did, in numbers.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Summary {
    pub source: String,
    pub firmware_version: String,
    pub protocol_version: u16,
    pub tick_hz: u16,
    pub frames: u64,
    pub tick_frames: u64,
    pub corrupt_frames: u64,
    pub virtual_seconds: f64,
    pub wall_seconds: f64,
    pub real_time_factor: f64,
    pub simulated_cycles: u64,
    pub devices: Vec<DeviceSummary>,
    /// Cycles per tick: the whole step (sensor reads and estimator) from the
    /// tick interrupt, the estimator alone, and each estimator stage.
    pub step_cycles: StepCycles,
    /// Estimate fields that differ from the reference, bit for bit.
    pub divergences: u64,
    /// Ticks checked against the reference.
    pub ticks_checked: u64,
    /// Tick frames the checker was given, and those left unchecked after a
    /// sequence gap until the State frame it resumed from.
    pub ticks_received: u64,
    pub ticks_unchecked: u64,
    /// Sequence gaps (none on a simulated USART), each with what it cost.
    pub gaps: Vec<crate::checker::Gap>,
    /// The first divergences, in full.
    pub first_divergences: Vec<crate::checker::Divergence>,
    /// What could not be checked (missing frames, no configuration).
    pub check_errors: Vec<String>,
    /// Raw values in the telemetry that differ from what the emulated
    /// devices served (simulation only; should always be 0).
    pub served_mismatches: u64,
    /// Ticks that reported a TWI timeout, an overrun, a transmit stall.
    pub twi_timeout_ticks: u64,
    pub overrun_ticks: u64,
    pub tx_stall_ticks: u64,
    /// Resets mid-run (hellos after the first).
    pub resets: Vec<ResetSummary>,
}

impl Summary {
    pub fn of(out: &RunOutput, source: String) -> Self {
        let h = &out.hello.frame;
        let ids = [
            format!("{:#04x}", h.adxl_devid),
            format!("{:#04x}", h.itg_whoami),
            String::from_utf8_lossy(&h.hmc_id).chars().map(|c| if c.is_ascii_graphic() { c } else { '?' }).collect(),
            format!("{:#04x}", h.bmp_id),
            format!("status {:#04x}", h.lidar_status),
        ];
        let devices = (0..5)
            .map(|i| DeviceSummary {
                name: dev::NAMES[i],
                address: dev::ADDRESSES[i],
                present: h.present & (1 << i) != 0,
                id: ids[i].clone(),
                read_ticks: out.ticks.iter().filter(|t| t.frame.read(i)).count() as u64,
                healthy_ticks: out.ticks.iter().filter(|t| t.frame.health & (1 << i) != 0).count() as u64,
                usable_ticks: out.ticks.iter().filter(|t| t.frame.usable() & (1 << i) != 0).count() as u64,
                flagged: FlagSpans::of(&out.ticks, i),
                reinit_s: out
                    .ticks
                    .iter()
                    .filter(|t| t.frame.reinit & (1 << i) != 0)
                    .map(|t| t.t_ns as f64 / 1e9)
                    .collect(),
            })
            .collect();
        let count = |bit: u8| out.ticks.iter().filter(|t| t.frame.status & bit != 0).count() as u64;
        let virtual_seconds = out.virtual_ns as f64 / 1e9;
        let wall_seconds = out.wall.as_secs_f64();
        Summary {
            source,
            firmware_version: h.fw_version_string(),
            protocol_version: h.proto_version,
            tick_hz: h.tick_hz,
            frames: out.decoder.frames,
            tick_frames: out.ticks.len() as u64,
            corrupt_frames: out.decoder.corrupt_frames,
            virtual_seconds,
            wall_seconds,
            real_time_factor: if wall_seconds > 0.0 { virtual_seconds / wall_seconds } else { f64::INFINITY },
            simulated_cycles: out.cycles,
            devices,
            step_cycles: StepCycles::of(&out.ticks),
            divergences: out.check.divergences,
            ticks_checked: out.check.ticks_checked,
            ticks_received: out.check.ticks_received,
            ticks_unchecked: out.check.ticks_unchecked,
            gaps: out.check.gaps.clone(),
            first_divergences: out.check.first.iter().take(10).cloned().collect(),
            check_errors: out
                .check
                .errors
                .iter()
                .map(|e| e.to_string())
                .chain(out.served_mismatches().into_iter().take(10))
                .collect(),
            served_mismatches: out.served_mismatches().len() as u64,
            twi_timeout_ticks: count(poda_proto::status::TWI_TIMEOUT),
            overrun_ticks: count(poda_proto::status::OVERRUN),
            tx_stall_ticks: count(poda_proto::status::TX_STALL),
            resets: out
                .resets
                .iter()
                .map(|r| ResetSummary {
                    t_s: r.t_ns as f64 / 1e9,
                    reset_cause: r.frame.reset_cause,
                    cause: reset_cause_names(r.frame.reset_cause),
                })
                .collect(),
        }
    }

    /// The human form.
    pub fn human(&self) -> String {
        let mut s = String::new();
        s += &format!("poda-hil run: {}\n", self.source);
        s += &format!(
            "  firmware {} (protocol {}), {} Hz tick, ATmega2560 @ 16 MHz under simavr\n",
            self.firmware_version, self.protocol_version, self.tick_hz
        );
        s += "  devices:\n";
        for d in &self.devices {
            let of = if d.read_ticks < self.tick_frames && d.present {
                format!("{} reads ({} ticks)", d.read_ticks, self.tick_frames)
            } else {
                format!("{} ticks", self.tick_frames)
            };
            s += &format!(
                "    {:<14} 0x{:02X}  {:<8} id {:<12} healthy in {} of {}\n",
                d.name,
                d.address,
                if d.present { "present" } else { "MISSING" },
                d.id,
                d.healthy_ticks,
                of
            );
            for f in &d.flagged {
                let spans = first_few(f.spans.iter().map(|[a, b]| span_s(*a, *b)));
                s += &format!("      flagged {} in {} ticks: {spans}\n", f.flag, f.ticks);
            }
            if !d.reinit_s.is_empty() {
                s +=
                    &format!("      re-initialised at {}\n", first_few(d.reinit_s.iter().map(|t| format!("{t:.1} s"))));
            }
        }
        for r in &self.resets {
            s += &format!(
                "  RESET: the firmware booted again (reset cause {:#04x}: {}); its hello at {:.3} s of the new boot's clock\n",
                r.reset_cause, r.cause, r.t_s
            );
        }
        s += &format!("  frames: {} ({} ticks), corrupt: {}\n", self.frames, self.tick_frames, self.corrupt_frames);
        let fmt = |c: &Option<CycleStats>| match c {
            Some(c) => format!("min {:>6} / mean {:>9.1} / max {:>6}", c.min, c.mean, c.max),
            None => "-".to_string(),
        };
        s += "  cycles per tick (exact, simulated):\n";
        s += &format!("    {:<12} {}\n", "step", fmt(&self.step_cycles.step));
        s += &format!("    {:<12} {}\n", "estimator", fmt(&self.step_cycles.estimator));
        for (name, c) in &self.step_cycles.stages {
            s += &format!("      {:<10} {}\n", name, fmt(c));
        }
        if self.divergences == 0 && self.check_errors.is_empty() {
            s += &format!(
                "  checker: {} ticks bit-exact against the reference; raw inputs equal what the devices served\n",
                self.ticks_checked
            );
        } else {
            s += &format!(
                "  checker: {} DIVERGENT fields over {} ticks checked\n",
                self.divergences, self.ticks_checked
            );
            for d in &self.first_divergences {
                s += &format!("    {d}\n");
            }
            for e in &self.check_errors {
                s += &format!("    {e}\n");
            }
        }
        if !self.gaps.is_empty() {
            s += &format!(
                "  gaps: {}, {} of {} received ticks checked, {} unchecked until a State frame\n",
                self.gaps.len(),
                self.ticks_checked,
                self.ticks_received,
                self.ticks_unchecked
            );
            for g in &self.gaps {
                s += &format!("    {g}\n");
            }
        }
        if self.twi_timeout_ticks + self.overrun_ticks + self.tx_stall_ticks > 0 {
            s += &format!(
                "  faults: {} ticks with a TWI timeout, {} overruns, {} transmit stalls\n",
                self.twi_timeout_ticks, self.overrun_ticks, self.tx_stall_ticks
            );
        }
        s += &format!(
            "  {:.3} s virtual in {:.3} s wall: {:.0}x real time ({} cycles)\n",
            self.virtual_seconds, self.wall_seconds, self.real_time_factor, self.simulated_cycles
        );
        s
    }
}

/// A span of ticks, one tick as its time alone.
fn span_s(a: f64, b: f64) -> String {
    let (a, b) = (format!("{a:.1}"), format!("{b:.1}"));
    if a == b {
        format!("{a} s")
    } else {
        format!("{a}–{b} s")
    }
}

/// The first eight items, comma-separated, and how many more there
/// are (`--json` has them all): a device probed every few ticks while it
/// is missing would otherwise fill a screen with one-tick spans.
fn first_few(items: impl ExactSizeIterator<Item = String>) -> String {
    const SHOWN: usize = 8;
    let n = items.len();
    let shown: Vec<String> = items.take(SHOWN).collect();
    if n > SHOWN {
        format!("{} (+{} more; --json lists them all)", shown.join(", "), n - SHOWN)
    } else {
        shown.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use poda_proto::{dev, fault, Tick};

    /// A flag's spans join across the ticks the device was not read in,
    /// and break at a tick it was read without the flag.
    #[test]
    fn flag_spans_skip_the_ticks_a_device_was_not_read_in() {
        let lidar = 4;
        let tick = |k: u64, health: u8, f: u8| {
            let mut frame = Tick { seq: k as u32, health, ..Tick::default() };
            frame.faults[lidar] = f;
            crate::Received { t_ns: k * 10_000_000, frame }
        };
        let ticks = [
            tick(0, 0, fault::TIMEOUT),
            tick(1, 0, 0), // re-initialised, read at the next tick
            tick(2, 0, fault::TIMEOUT),
            tick(3, dev::LIDAR, 0),
            tick(4, 0, fault::TIMEOUT),
        ];
        let spans = FlagSpans::of(&ticks, lidar);
        assert_eq!(spans.len(), 1);
        assert_eq!((spans[0].flag.as_str(), spans[0].ticks), ("timeout", 3));
        assert_eq!(spans[0].spans, vec![[0.0, 0.02], [0.04, 0.04]]);
    }

    /// A device probed every other tick while missing: its one-tick spans
    /// are shown as times, the first eight of them, and counted beyond.
    #[test]
    fn a_long_list_of_spans_is_cut_to_its_first_eight() {
        assert_eq!(span_s(0.1, 0.1), "0.1 s");
        assert_eq!(span_s(30.0, 40.04), "30.0–40.0 s");
        let spans = first_few((0..50).map(|k| span_s(0.1 + 0.2 * f64::from(k), 0.1 + 0.2 * f64::from(k))));
        assert_eq!(spans, "0.1 s, 0.3 s, 0.5 s, 0.7 s, 0.9 s, 1.1 s, 1.3 s, 1.5 s (+42 more; --json lists them all)");
        assert_eq!(first_few(["a".to_string(), "b".to_string()].into_iter()), "a, b");
    }
}
