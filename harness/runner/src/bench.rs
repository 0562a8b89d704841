//! The benchmark behind `hil bench` and `cargo bench -p poda-runner`: one
//! run prints every performance figure of issue 11 beside its target.
//!
//! Two kinds of figure:
//! - **exact** (the same on every run and machine): awake cycles per tick,
//!   step and estimator cycles, flash, static SRAM and the stack's
//!   high-water mark. They come from the simulated CPU (cycle counter, the
//!   sleep callback's count, the painted stack in SRAM) and the ELF.
//! - **timed** (wall clock, medians of several runs): the harness against a
//!   bare simavr-ffi loop on the same ELF doing the same firmware work,
//!   real-time factors, decoder and reference throughput, and the speed-up
//!   of independent runs spread over all cores.

use crate::checker::Checker;
use crate::run::{run, RunConfig, RunError, RunOutput};
use crate::source::SampleSource;
use crate::synthetic::Hover;
use crate::vector::VectorSource;
use crate::{firmware, F_CPU, MCU};
use poda_devices::bus::Fault;
use poda_proto::Decoder;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The value the stack is painted with at boot (firmware/src/hal/stack.c).
pub const STACK_PAINT: u8 = 0xC5;
/// Last SRAM address of the ATmega2560.
pub const RAMEND: usize = 0x21FF;

/// Why the benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("no prebuilt firmware at {0} Hz")]
    NoFirmware(u32),
    #[error("run {what}: {source}")]
    Run {
        what: String,
        #[source]
        source: RunError,
    },
    #[error("bare simavr loop on {elf}: {source}")]
    Bare {
        elf: PathBuf,
        #[source]
        source: poda_sim::SimError,
    },
    #[error("cannot read the landing vector {path}: {message}")]
    Vector { path: PathBuf, message: String },
    #[error("a campaign worker thread panicked")]
    Panicked,
    #[error("cannot size {elf} with {tool}: {message} (binutils-avr: run ci/setup)")]
    Size { elf: PathBuf, tool: &'static str, message: String },
}

/// How much work each timed figure gets.
#[derive(Debug, Clone, Copy)]
pub struct BenchOptions {
    /// Repetitions of each timed run (the median is reported).
    pub repeats: usize,
    /// Virtual seconds of the hover runs.
    pub hover_s: f64,
    /// Independent runs in the campaign-throughput figure.
    pub campaign_runs: usize,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self { repeats: 3, hover_s: 60.0, campaign_runs: 8 }
    }
}

/// A figure with its target.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Target {
    pub key: &'static str,
    pub value: f64,
    /// `>=` or `<=`.
    pub op: &'static str,
    pub bound: f64,
    pub met: bool,
}

/// Every figure of one benchmark run. The `--json` keys of `hil bench`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BenchReport {
    /// Wall time of a bare simavr-ffi loop divided by the harness's, same ELF
    /// and firmware work (every device detached in both): 1.0 = no overhead
    /// (the median over pairs of runs; the wall times are medians too).
    pub harness_vs_bare: f64,
    pub harness_wall_s: f64,
    pub bare_wall_s: f64,
    /// Virtual seconds per wall second: the 2-min landing vector at 10 Hz.
    pub rtf_landing_10hz: f64,
    /// The hover at 100 Hz.
    pub rtf_hover_100hz: f64,
    /// The hover at 250 Hz (the TICK_HZ=250 build, telemetry included).
    pub rtf_hover_250hz: f64,
    /// Cycles the CPU was awake per tick (everything but SLEEP), 10 Hz landing.
    pub awake_cycles_per_tick: f64,
    /// The same at 100 Hz (hover).
    pub awake_cycles_per_tick_100hz: f64,
    /// The same at 250 Hz (hover).
    pub awake_cycles_per_tick_250hz: f64,
    pub step_cycles_max: u32,
    pub estimator_cycles_max: u32,
    /// Max cycles per estimator stage, in poda_proto::est::STAGES order.
    pub stage_cycles_max: Vec<(String, u32)>,
    /// .text + .data (what is written to flash).
    pub flash_bytes: u64,
    /// .data + .bss + .noinit.
    pub sram_static_bytes: u64,
    /// Deepest stack use seen in the landing run (painted stack, exact).
    pub stack_high_water_bytes: u64,
    /// Tick frames decoded per second (COBS, CRC, layout).
    pub decoder_frames_per_s: f64,
    /// Tick frames checked per second (the Rust reference on each frame's raw inputs).
    pub reference_frames_per_s: f64,
    /// Independent runs: wall time on 1 thread over wall time on all cores.
    pub campaign_speedup: f64,
    pub campaign_threads: usize,
    /// CPU seconds the campaign took on all cores over those it took on 1
    /// thread (the same runs): 1.0 when the cores do not slow each other
    /// down; above it, the speed-up's ceiling is threads / ratio whatever
    /// the harness does. None where /proc/self/stat cannot be read.
    pub campaign_cpu_ratio: Option<f64>,
    /// Ticks of the landing run that overran their period (status OVERRUN).
    pub overruns_landing_10hz: u64,
    pub overruns_hover_100hz: u64,
    pub overruns_250hz: u64,
    /// Fields of the 250 Hz hover where the firmware and the reference disagree.
    pub divergences_250hz: u64,
    /// Tick frames of the 250 Hz hover (`hover_s` × 250 when none was lost).
    pub ticks_250hz: u64,
    pub targets: Vec<Target>,
}

impl BenchReport {
    /// True when every target is met.
    pub fn all_met(&self) -> bool {
        self.targets.iter().all(|t| t.met)
    }

    /// The human table: one figure a line, with its target.
    pub fn human(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(s, "hil bench (exact: simulated cycles and ELF sizes; timed: medians)");
        let _ = writeln!(
            s,
            "  harness vs bare simavr  {:>10.3}   (bare {:.3} s, harness {:.3} s, same ELF, devices detached)",
            self.harness_vs_bare, self.bare_wall_s, self.harness_wall_s
        );
        let _ = writeln!(s, "  RTF landing-2min 10 Hz  {:>10.1}x", self.rtf_landing_10hz);
        let _ = writeln!(s, "  RTF hover 100 Hz        {:>10.1}x", self.rtf_hover_100hz);
        let _ = writeln!(
            s,
            "  RTF hover 250 Hz        {:>10.1}x   ({} ticks, {} divergences)",
            self.rtf_hover_250hz, self.ticks_250hz, self.divergences_250hz
        );
        let _ = writeln!(
            s,
            "  awake cycles / tick     {:>10.0}   (100 Hz: {:.0}; 250 Hz: {:.0})",
            self.awake_cycles_per_tick, self.awake_cycles_per_tick_100hz, self.awake_cycles_per_tick_250hz
        );
        let _ = writeln!(s, "  step cycles max         {:>10}", self.step_cycles_max);
        let _ = writeln!(s, "  estimator cycles max    {:>10}", self.estimator_cycles_max);
        for (name, c) in &self.stage_cycles_max {
            let _ = writeln!(s, "    {name:<21} {c:>10}");
        }
        let _ = writeln!(s, "  flash                   {:>10} B", self.flash_bytes);
        let _ = writeln!(s, "  SRAM static             {:>10} B", self.sram_static_bytes);
        let _ = writeln!(s, "  stack high-water        {:>10} B", self.stack_high_water_bytes);
        let _ = writeln!(s, "  decoder                 {:>10.0} frames/s", self.decoder_frames_per_s);
        let _ = writeln!(s, "  reference (checker)     {:>10.0} frames/s", self.reference_frames_per_s);
        let _ = writeln!(
            s,
            "  campaign speed-up       {:>10.2}   ({} threads{})",
            self.campaign_speedup,
            self.campaign_threads,
            self.campaign_cpu_ratio.map_or(String::new(), |r| format!(
                "; the runs took {r:.2}x the CPU they take one at a time: at most {:.2} on these cores",
                self.campaign_threads as f64 / r
            ))
        );
        let _ = writeln!(
            s,
            "  overruns                {:>10}   (landing 10 Hz; hover 100 Hz: {}; 250 Hz: {})",
            self.overruns_landing_10hz, self.overruns_hover_100hz, self.overruns_250hz
        );
        let _ = writeln!(s, "targets:");
        for t in &self.targets {
            let _ = writeln!(
                s,
                "  {:<28} {:>12.3} {} {:<10} {}",
                t.key,
                t.value,
                t.op,
                t.bound,
                if t.met { "ok" } else { "MISSED" }
            );
        }
        s
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[v.len() / 2]
}

fn elf_for(hz: u32) -> Result<PathBuf, BenchError> {
    firmware::prebuilt(hz).ok_or(BenchError::NoFirmware(hz))
}

fn run_named(what: &str, config: &RunConfig, source: &dyn SampleSource) -> Result<RunOutput, BenchError> {
    run(config, source).map_err(|source| BenchError::Run { what: what.to_string(), source })
}

/// Harness and bare loop, same ELF, every device detached: the firmware
/// takes the same path (every read NACKed) in both, so the wall times
/// differ only by what the harness adds (decoding, checking, the TWI and
/// UART callbacks, the per-byte loop). Timed in pairs, the order swapped
/// each pair (at least [`HARNESS_VS_BARE_PAIRS`]: each run is a third of a
/// second): the median of the pairs' ratios, and the median wall times.
fn harness_vs_bare(elf: &Path, opts: &BenchOptions) -> Result<(f64, f64, f64), BenchError> {
    let source = Hover { duration_s: opts.hover_s, ..Hover::default() };
    let mut config = RunConfig::new(elf.to_path_buf(), (opts.hover_s * 1e9) as u64);
    for name in poda_proto::dev::NAMES {
        config.faults.push((name.to_string(), Fault::Detached));
    }
    let bare_err = |source| BenchError::Bare { elf: elf.to_path_buf(), source };
    let cycles = run_named("with every device detached", &config, &source)?.cycles;
    let bare_run = || -> Result<f64, BenchError> {
        let mut avr = poda_sim::Avr::load(MCU, F_CPU, elf).map_err(bare_err)?;
        let started = Instant::now();
        avr.run_bare(cycles).map_err(bare_err)?;
        Ok(started.elapsed().as_secs_f64())
    };
    let harness_run = || -> Result<f64, BenchError> {
        Ok(run_named("with every device detached", &config, &source)?.wall.as_secs_f64())
    };
    let (mut harness, mut bare, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..opts.repeats.max(HARNESS_VS_BARE_PAIRS) {
        let (h, b) = if k % 2 == 0 {
            let h = harness_run()?;
            (h, bare_run()?)
        } else {
            let b = bare_run()?;
            (harness_run()?, b)
        };
        harness.push(h);
        bare.push(b);
        ratio.push(b / h);
    }
    Ok((median(ratio), median(harness), median(bare)))
}

/// The fewest harness/bare pairs [`harness_vs_bare`] times.
pub const HARNESS_VS_BARE_PAIRS: usize = 7;

/// The hover at `hz` for `hover_s`, `repeats` times: the median real-time
/// factor and the last run.
fn hover_rtf(elf: &Path, hz: u32, opts: &BenchOptions) -> Result<(f64, RunOutput), BenchError> {
    let hover = Hover { duration_s: opts.hover_s, ..Hover::default() };
    let cfg = RunConfig::new(elf.to_path_buf(), (opts.hover_s * 1e9) as u64);
    let mut rtf = Vec::new();
    let mut last = None;
    for _ in 0..opts.repeats.max(1) {
        let out = run_named(&format!("hover at {hz} Hz"), &cfg, &hover)?;
        rtf.push(out.virtual_ns as f64 / 1e9 / out.wall.as_secs_f64());
        last = Some(out);
    }
    let Some(out) = last else { unreachable!("at least one repeat") };
    Ok((median(rtf), out))
}

/// Awake cycles per tick over a run: everything the CPU did between
/// sleeps (boot included, which the ticks then amortise).
fn awake_per_tick(out: &RunOutput) -> f64 {
    out.awake_cycles as f64 / out.ticks.len().max(1) as f64
}

fn overruns(out: &RunOutput) -> u64 {
    out.ticks.iter().filter(|t| t.frame.status & poda_proto::status::OVERRUN != 0).count() as u64
}

/// The deepest stack use: SRAM from the end of the static data up to
/// RAMEND was painted at boot; the lowest byte no longer painted is the
/// deepest the stack reached.
pub fn stack_high_water(data_space: &[u8], end_of_static: usize) -> Option<u64> {
    if data_space.len() <= RAMEND || end_of_static > RAMEND {
        return None;
    }
    let region = &data_space[end_of_static..=RAMEND];
    let untouched = region.iter().take_while(|&&b| b == STACK_PAINT).count();
    Some((region.len() - untouched) as u64)
}

/// Section sizes of an AVR ELF, from `avr-size -A`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Sizes {
    pub text: u64,
    pub data: u64,
    pub bss: u64,
    pub noinit: u64,
}

impl Sizes {
    pub fn flash(&self) -> u64 {
        self.text + self.data
    }
    pub fn sram_static(&self) -> u64 {
        self.data + self.bss + self.noinit
    }
    /// The first SRAM address after the static data (`_end`): SRAM starts
    /// at 0x200 on the ATmega2560 and .data, .bss, .noinit follow each other.
    pub fn end_of_static(&self) -> usize {
        0x200 + self.sram_static() as usize
    }
}

/// Parses `avr-size -A` output.
pub fn parse_sizes(text: &str) -> Sizes {
    let mut s = Sizes::default();
    for line in text.lines() {
        let mut it = line.split_whitespace();
        let (Some(name), Some(size)) = (it.next(), it.next()) else { continue };
        let Ok(size) = size.parse::<u64>() else { continue };
        match name {
            ".text" => s.text = size,
            ".data" => s.data = size,
            ".bss" => s.bss = size,
            ".noinit" => s.noinit = size,
            _ => {}
        }
    }
    s
}

/// Sizes the ELF with binutils-avr's `avr-size`.
pub fn elf_sizes(elf: &Path) -> Result<Sizes, BenchError> {
    let err = |message: String| BenchError::Size { elf: elf.to_path_buf(), tool: "avr-size", message };
    let out = Command::new("avr-size").arg("-A").arg(elf).output().map_err(|e| err(e.to_string()))?;
    if !out.status.success() {
        return Err(err(String::from_utf8_lossy(&out.stderr).trim().to_string()));
    }
    let sizes = parse_sizes(&String::from_utf8_lossy(&out.stdout));
    if sizes.text == 0 {
        return Err(err("no .text section in its output".into()));
    }
    Ok(sizes)
}

/// Decodes the run's telemetry bytes again and again: frames per second.
fn decoder_throughput(out: &RunOutput) -> f64 {
    let rounds = (200_000 / out.frames.len().max(1)).max(1);
    let started = Instant::now();
    let mut frames = 0u64;
    for _ in 0..rounds {
        let mut d = Decoder::new();
        d.push(&out.uart);
        frames += d.count() as u64;
    }
    frames as f64 / started.elapsed().as_secs_f64()
}

/// Runs the checker (the reference on each tick's raw inputs) over the
/// run's frames again and again: tick frames per second.
fn reference_throughput(out: &RunOutput) -> f64 {
    let rounds = (100_000 / out.ticks.len().max(1)).max(1);
    let started = Instant::now();
    let mut checked = 0u64;
    for _ in 0..rounds {
        let mut c = Checker::new();
        for f in &out.frames {
            c.frame(&f.frame, f.t_ns);
        }
        checked += c.report().ticks_checked;
    }
    checked as f64 / started.elapsed().as_secs_f64()
}

/// CPU seconds this process has used, all its threads (finished ones
/// included): /proc/self/stat's utime + stime, in USER_HZ ticks (100 a
/// second on Linux whatever the kernel's own HZ). None without that file.
fn process_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name (field 2) may hold spaces: count from its ')'.
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    // fields[0] is field 3 (state): utime is field 14, stime 15.
    let utime: f64 = fields.get(11)?.parse().ok()?;
    let stime: f64 = fields.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
}

/// One campaign's wall and CPU seconds.
#[derive(Debug, Clone, Copy)]
struct Spent {
    wall_s: f64,
    cpu_s: Option<f64>,
}

/// `n` independent hover runs (seeds 1..=n) on `threads` threads.
fn campaign_spent(elf: &Path, opts: &BenchOptions, threads: usize) -> Result<Spent, BenchError> {
    let seconds = opts.hover_s / 2.0;
    let cpu0 = process_cpu_s();
    let started = Instant::now();
    let results = crate::campaign::parallel_map(opts.campaign_runs, threads, &|i| {
        let source = Hover { duration_s: seconds, seed: i as u64 + 1, ..Hover::default() };
        let config = RunConfig::new(elf.to_path_buf(), (seconds * 1e9) as u64);
        run_named(&format!("campaign seed {}", i + 1), &config, &source).map(|_| ())
    })
    .map_err(|_| BenchError::Panicked)?;
    for r in results {
        r?;
    }
    let wall_s = started.elapsed().as_secs_f64();
    Ok(Spent { wall_s, cpu_s: cpu0.zip(process_cpu_s()).map(|(a, b)| b - a) })
}

/// The campaign on 1 thread and on `threads`, `repeats` times, the two
/// side by side each time (so a slow spell of a shared machine falls on
/// both): the pair whose wall-time ratio is the median.
fn campaign_pair(elf: &Path, opts: &BenchOptions, threads: usize) -> Result<(Spent, Spent), BenchError> {
    let mut pairs = Vec::new();
    for _ in 0..opts.repeats.max(1) {
        pairs.push((campaign_spent(elf, opts, 1)?, campaign_spent(elf, opts, threads)?));
    }
    pairs.sort_by(|a, b| (a.0.wall_s / a.1.wall_s).total_cmp(&(b.0.wall_s / b.1.wall_s)));
    Ok(pairs[pairs.len() / 2])
}

/// Function symbols of an AVR ELF (byte address, size, name) from
/// `avr-nm`, sorted by address.
pub fn elf_functions(elf: &Path) -> Result<Vec<(u32, u32, String)>, BenchError> {
    let err = |message: String| BenchError::Size { elf: elf.to_path_buf(), tool: "avr-nm", message };
    let out = Command::new("avr-nm")
        .args(["-S", "-n", "--defined-only"])
        .arg(elf)
        .output()
        .map_err(|e| err(e.to_string()))?;
    if !out.status.success() {
        return Err(err(String::from_utf8_lossy(&out.stderr).trim().to_string()));
    }
    let mut f = parse_functions(&String::from_utf8_lossy(&out.stdout));
    f.sort();
    Ok(f)
}

/// Parses `avr-nm -S` lines (`addr size type name`): the code symbols.
pub fn parse_functions(text: &str) -> Vec<(u32, u32, String)> {
    text.lines()
        .filter_map(|line| {
            let mut it = line.split_whitespace();
            let (addr, size, kind, name) = (it.next()?, it.next()?, it.next()?, it.next()?);
            if !matches!(kind, "T" | "t" | "W" | "w") {
                return None;
            }
            let addr = u32::from_str_radix(addr, 16).ok()?;
            let size = u32::from_str_radix(size, 16).ok()?;
            (addr < 0x80_0000 && size > 0).then(|| (addr, size, name.to_string()))
        })
        .collect()
}

/// The ATmega2560's interrupt vectors the firmware uses, by number.
fn vector_name(name: &str) -> Option<&'static str> {
    Some(match name.strip_prefix("__vector_")?.parse::<u32>().ok()? {
        17 => "ISR TIMER1_COMPA (tick)",
        25 => "ISR USART0_RX",
        26 => "ISR USART0_UDRE",
        35 => "ISR TIMER3_OVF (cycle counter)",
        39 => "ISR TWI",
        47 => "ISR TIMER5_COMPA (TWI bound)",
        _ => return None,
    })
}

/// Where the awake cycles go: [`awake_profile`].
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct AwakeProfile {
    /// Awake cycles per tick by function, largest first.
    pub functions: Vec<(String, f64)>,
    pub ticks: u64,
    /// Ticks with status OVERRUN.
    pub overruns: u64,
}

/// Awake cycles per tick by firmware function (exact, simulated): the
/// hover at `elf`'s rate for `seconds`, every instruction's cycles charged
/// to the function its PC lies in (the sleeps left out), divided by the
/// ticks (boot included).
pub fn awake_profile(elf: &Path, seconds: f64) -> Result<AwakeProfile, BenchError> {
    let source = Hover { duration_s: seconds, ..Hover::default() };
    awake_profile_of(elf, &source, None)
}

/// [`awake_profile`] over any source (a vector: its whole length, the board
/// booted with `eeprom`, as `hil run` boots it).
pub fn awake_profile_of(
    elf: &Path,
    source: &dyn SampleSource,
    eeprom: Option<&[u8]>,
) -> Result<AwakeProfile, BenchError> {
    let functions = elf_functions(elf)?;
    let what = "the awake profile";
    let run_err = |source: RunError| BenchError::Run { what: what.to_string(), source };
    let tracks = crate::run::aligned_tracks(elf, source, eeprom).map_err(run_err)?;
    let mut avr = crate::run::power_up(elf, crate::run::platform_bus(tracks), eeprom, F_CPU).map_err(run_err)?;
    let end = poda_sim::ns_to_cycles(source.duration_ns(), F_CPU);
    let mut by_fn = vec![0u64; functions.len() + 1];
    let mut session = crate::session::Session::at_boot();
    while avr.cycle() < end {
        let (pc, c0, s0) = (avr.pc(), avr.cycle(), avr.slept_cycles());
        avr.run_bare(1).map_err(|e| run_err(RunError::Sim(e)))?;
        let awake = (avr.cycle() - c0).saturating_sub(avr.slept_cycles() - s0);
        let i = functions.partition_point(|f| f.0 <= pc);
        let slot = match i.checked_sub(1) {
            Some(k) if pc < functions[k].0 + functions[k].1 => k,
            _ => functions.len(),
        };
        by_fn[slot] += awake;
        if !avr.uart_output().is_empty() {
            let bytes = avr.take_uart_output();
            session.push(&bytes, avr.time_ns());
        }
    }
    let tick_frames: Vec<_> = session
        .frames()
        .iter()
        .filter_map(|f| match &f.frame {
            poda_proto::Frame::Tick(t) => Some(t.status),
            _ => None,
        })
        .collect();
    let overruns = tick_frames.iter().filter(|&&s| s & poda_proto::status::OVERRUN != 0).count() as u64;
    let ticks = tick_frames.len().max(1);
    let mut out: Vec<(String, f64)> = by_fn
        .iter()
        .enumerate()
        .filter(|(_, &c)| c > 0)
        .map(|(i, &c)| {
            let name = functions.get(i).map_or("(outside any symbol)", |f| f.2.as_str());
            (vector_name(name).map_or_else(|| name.to_string(), str::to_string), c as f64 / ticks as f64)
        })
        .collect();
    out.sort_by(|a, b| b.1.total_cmp(&a.1));
    Ok(AwakeProfile { functions: out, ticks: tick_frames.len() as u64, overruns })
}

/// The committed 2-min landing vector.
pub fn landing_vector() -> PathBuf {
    firmware::source_dir().join("../vectors/landing-2min.mcap")
}

/// Runs every figure.
pub fn run_bench(opts: &BenchOptions) -> Result<BenchReport, BenchError> {
    let elf10 = elf_for(10)?;
    let elf100 = elf_for(100)?;

    let (harness_vs_bare, harness_wall_s, bare_wall_s) = harness_vs_bare(&elf10, opts)?;

    // The 2-min landing at 10 Hz: RTF, awake cycles, stage cycles, stack.
    let path = landing_vector();
    let landing =
        VectorSource::open(&path).map_err(|e| BenchError::Vector { path: path.clone(), message: e.to_string() })?;
    // booted as `hil run` boots it: with the vector's calibration (X and the LiDAR table)
    let cfg = RunConfig { eeprom: landing.power_up_eeprom(), ..RunConfig::new(elf10.clone(), landing.duration_ns()) };
    let mut rtf = Vec::new();
    let mut last = None;
    for _ in 0..opts.repeats.max(1) {
        let out = run_named("landing-2min at 10 Hz", &cfg, &landing)?;
        rtf.push(out.virtual_ns as f64 / 1e9 / out.wall.as_secs_f64());
        last = Some(out);
    }
    let Some(landing_out) = last else { unreachable!("at least one repeat") };
    let rtf_landing_10hz = median(rtf);

    let (rtf_hover_100hz, hover_out) = hover_rtf(&elf100, 100, opts)?;
    let (rtf_hover_250hz, hover250_out) = hover_rtf(&elf_for(250)?, 250, opts)?;

    let cycles = crate::summary::StepCycles::of(&landing_out.ticks);
    let max = |s: Option<crate::summary::CycleStats>| s.map(|s| s.max).unwrap_or(0);
    let sizes = elf_sizes(&elf10)?;
    let stack = stack_high_water(&landing_out.data_space, sizes.end_of_static()).unwrap_or(0);

    let threads = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let (one, all) = campaign_pair(&elf10, opts, threads)?;

    let mut r = BenchReport {
        harness_vs_bare,
        harness_wall_s,
        bare_wall_s,
        rtf_landing_10hz,
        rtf_hover_100hz,
        awake_cycles_per_tick: awake_per_tick(&landing_out),
        awake_cycles_per_tick_100hz: awake_per_tick(&hover_out),
        awake_cycles_per_tick_250hz: awake_per_tick(&hover250_out),
        rtf_hover_250hz,
        overruns_250hz: overruns(&hover250_out),
        divergences_250hz: hover250_out.check.divergences,
        ticks_250hz: hover250_out.ticks.len() as u64,
        step_cycles_max: max(cycles.step),
        estimator_cycles_max: max(cycles.estimator),
        stage_cycles_max: cycles.stages.iter().map(|(n, s)| (n.clone(), max(*s))).collect(),
        flash_bytes: sizes.flash(),
        sram_static_bytes: sizes.sram_static(),
        stack_high_water_bytes: stack,
        decoder_frames_per_s: decoder_throughput(&landing_out),
        reference_frames_per_s: reference_throughput(&landing_out),
        campaign_speedup: one.wall_s / all.wall_s,
        campaign_threads: threads,
        campaign_cpu_ratio: one.cpu_s.zip(all.cpu_s).and_then(|(a, b)| (a > 0.0).then(|| b / a)),
        overruns_landing_10hz: overruns(&landing_out),
        overruns_hover_100hz: overruns(&hover_out),
        targets: Vec::new(),
    };
    r.targets = targets(&r);
    Ok(r)
}

/// Issue 11's targets.
pub fn targets(r: &BenchReport) -> Vec<Target> {
    let at_least = |key, value: f64, bound| Target { key, value, op: ">=", bound, met: value >= bound };
    let at_most = |key, value: f64, bound| Target { key, value, op: "<=", bound, met: value <= bound };
    let mut t = vec![
        at_least("harness_vs_bare", r.harness_vs_bare, 0.95),
        at_least("rtf_landing_10hz", r.rtf_landing_10hz, 300.0),
        at_least("rtf_hover_100hz", r.rtf_hover_100hz, 30.0),
        at_most("awake_cycles_per_tick", r.awake_cycles_per_tick, 30_000.0),
        at_most("estimator_cycles_max", r.estimator_cycles_max as f64, 20_000.0),
        at_most("sram_static+stack_bytes", (r.sram_static_bytes + r.stack_high_water_bytes) as f64, 4096.0),
        at_most("flash_bytes", r.flash_bytes as f64, 48.0 * 1024.0),
        at_most("overruns", (r.overruns_landing_10hz + r.overruns_hover_100hz) as f64, 0.0),
        at_most("overruns_250hz", r.overruns_250hz as f64, 0.0),
        at_most("divergences_250hz", r.divergences_250hz as f64, 0.0),
    ];
    if r.campaign_threads >= 2 {
        t.push(at_least("campaign_speedup", r.campaign_speedup, 1.8));
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The process's CPU time, threads included, counts work done on
    /// another thread (polled: ticks are 10 ms, the bound is generous).
    #[test]
    #[cfg(target_os = "linux")]
    fn process_cpu_counts_every_thread() {
        let before = process_cpu_s().expect("/proc/self/stat is read");
        let worker = std::thread::spawn(move || {
            let mut x = 0u64;
            for k in 0..2_000_000_000u64 {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(k);
                if k % 1_000_000 == 0 && process_cpu_s().is_some_and(|c| c > before) {
                    return x;
                }
            }
            x
        });
        worker.join().expect("the worker ran");
        assert!(process_cpu_s().expect("read again") > before);
    }

    #[test]
    fn avr_size_output_is_parsed() {
        let text = "build/poda.elf  :\nsection           size      addr\n.data               60   8388864\n.text            16880         0\n.bss              1881   8388924\n.comment            17         0\nTotal            18838\n";
        let s = parse_sizes(text);
        assert_eq!(s, Sizes { text: 16880, data: 60, bss: 1881, noinit: 0 });
        assert_eq!(s.flash(), 16940);
        assert_eq!(s.sram_static(), 1941);
        assert_eq!(s.end_of_static(), 0x200 + 1941);
    }

    #[test]
    fn avr_nm_output_gives_the_code_symbols() {
        let text = "000000e4 00000004 T __ctors_end\n00001b60 00000128 T telemetry_send\n0000219e 0000009c T __vector_39\n00800ccd 00000001 b ticks_pending\n00000000 W __heap_end\n";
        let f = parse_functions(text);
        assert_eq!(
            f,
            vec![
                (0xe4, 4, "__ctors_end".to_string()),
                (0x1b60, 0x128, "telemetry_send".to_string()),
                (0x219e, 0x9c, "__vector_39".to_string()),
            ]
        );
        assert_eq!(vector_name("__vector_39"), Some("ISR TWI"));
        assert_eq!(vector_name("__vector_1"), None);
    }

    #[test]
    fn the_high_water_mark_is_the_lowest_unpainted_byte() {
        let mut mem = vec![0u8; RAMEND + 1];
        let end = 0x961;
        mem[end..].fill(STACK_PAINT);
        assert_eq!(stack_high_water(&mem, end), Some(0));
        // The stack reached 0x2100; a byte above it that happens to equal
        // the paint does not matter.
        mem[0x2100..].fill(0x11);
        mem[0x2150] = STACK_PAINT;
        assert_eq!(stack_high_water(&mem, end), Some((RAMEND + 1 - 0x2100) as u64));
        assert_eq!(stack_high_water(&mem[..100], end), None);
    }
}
