//! One simulated run, end to end.

use crate::checker::CheckReport;
use crate::session::{Session, SessionEvent, SessionStats};
use crate::source::{SampleSource, SourceError, TimeOrigin, Tracks};
use crate::{F_CPU, MCU};
use poda_devices::{
    adxl345::Adxl345, bmp280::Bmp280, hmc5883l::Hmc5883l, itg3205::Itg3205, lidar_lite_v3::LidarLiteV3, Bus, Nanos,
};
use poda_proto::{DecoderStats, Frame, FrameError, Hello, Tick};
use poda_sim::{Avr, SimError};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// What to run.
pub struct RunConfig {
    /// The firmware ELF.
    pub elf: PathBuf,
    /// Virtual time to run for.
    pub duration_ns: Nanos,
    /// Faults to apply, by device name (poda_proto::dev::NAMES): specs
    /// (poda_devices::fault_spec) or the (name, Fault) shorthand.
    pub faults: poda_devices::Faults,
    /// Record every bus event (large; for debugging and tests).
    pub trace_bus: bool,
    /// Virtual time allowed from reset to the hello frame.
    pub hello_budget_ns: Nanos,
    /// Host commands: each is sent once virtual time has reached its time
    /// (checked at every telemetry byte), and shown to the checker.
    pub commands: Vec<(Nanos, Frame)>,
    /// EEPROM contents at power-up (None: as simavr starts it).
    pub eeprom: Option<Vec<u8>>,
    /// Raw bytes for the firmware's serial input, sent like `commands`
    /// (line noise, damaged commands: the firmware must reject them).
    pub host_bytes: Vec<(Nanos, Vec<u8>)>,
    /// The board's crystal off its 16 MHz by this many parts per million
    /// ([`crate::crystal_hz`]): the firmware's clock, its tick among it,
    /// runs that much fast (or slow) against the sensors' clocks and the
    /// vector's samples, so their phases drift over a run as on a real
    /// board, where they are fixed in a simulation at 0.
    pub crystal_ppm: i32,
}

impl RunConfig {
    pub fn new(elf: PathBuf, duration_ns: Nanos) -> Self {
        Self {
            elf,
            duration_ns,
            faults: poda_devices::Faults::default(),
            trace_bus: false,
            hello_budget_ns: 2_000_000_000,
            commands: Vec::new(),
            eeprom: None,
            host_bytes: Vec::new(),
            crystal_ppm: 0,
        }
    }
}

/// A frame and the virtual time its last byte left the USART.
#[derive(Debug, Clone, PartialEq)]
pub struct Received<T> {
    pub t_ns: Nanos,
    pub frame: T,
}

/// A run's results.
#[derive(Debug)]
pub struct RunOutput {
    pub hello: Received<Hello>,
    /// The hellos after the first: the firmware reset mid-run (a watchdog
    /// reset, say); the checker starts again from each, as at boot.
    pub resets: Vec<Received<Hello>>,
    /// Every tick frame, of every boot, in order.
    pub ticks: Vec<Received<Tick>>,
    /// Every frame, in order (hello, configs, ticks, calibration results).
    pub frames: Vec<Received<Frame>>,
    /// The checker's findings: every tick against the reference.
    pub check: CheckReport,
    /// Corrupt blocks: the error, stream offset and length.
    pub corrupt: Vec<(FrameError, u64, usize)>,
    pub decoder: DecoderStats,
    /// The session's counters: resets, sequence gaps, late ticks, silences.
    pub stream: SessionStats,
    /// Every byte the firmware sent, in order.
    pub uart: Vec<u8>,
    pub virtual_ns: Nanos,
    /// The MCU's clock in the run, Hz ([`crate::F_CPU`] but for a crystal
    /// off by some ppm: `RunConfig::crystal_ppm`).
    pub mcu_hz: u32,
    /// The firmware stopped sending frames: the run was stopped there.
    pub stall: Option<Stall>,
    pub wall: Duration,
    pub cycles: u64,
    /// Cycles the CPU was awake (not in SLEEP), exact.
    pub awake_cycles: u64,
    /// The data space (registers, I/O, SRAM) at the end of the run: the
    /// painted stack region tells the stack's high-water mark.
    pub data_space: Vec<u8>,
    /// The bus after the run, devices and their served logs included.
    pub bus: Bus,
    /// EEPROM contents at the end of the run.
    pub eeprom: Vec<u8>,
}

/// A firmware that sent no frame for [`crate::verdict::sim_stall_limit_ns`]
/// (a hang its watchdog did not end): where it was and since when.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Stall {
    /// Program counter (byte address) when the run was stopped.
    pub pc: u32,
    /// Virtual time when the run was stopped.
    pub t_ns: Nanos,
    /// Virtual time of the last frame.
    pub last_frame_ns: Nanos,
    pub period_ns: Nanos,
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Source(#[from] SourceError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Fault(poda_devices::BusFaultError),
    #[error("{0}")]
    Protocol(FrameError),
    #[error("no hello frame within {budget_s} s of virtual time ({bytes} bytes received, {corrupt} corrupt blocks)")]
    NoHello { budget_s: f64, bytes: u64, corrupt: u64 },
}

/// The five devices of the PODA platform, each served from its track.
pub fn platform_bus(tracks: Tracks) -> Bus {
    let mut bus = Bus::new();
    bus.attach(Adxl345::new(tracks.accel))
        .attach(Itg3205::new(tracks.gyro))
        .attach(Hmc5883l::new(tracks.mag))
        .attach(Bmp280::new(tracks.baro))
        .attach(LidarLiteV3::new(tracks.lidar));
    bus
}

/// The simulated USART's side of a run: its bytes into the session (from
/// boot: every frame kept and checked), a reset recorded (the checker
/// starts again from its hello), a protocol mismatch made fatal, the host's
/// commands sent once the firmware said hello.
struct Capture {
    session: Session,
    uart: Vec<u8>,
    /// The first hello, with its time.
    hello: Option<Received<Hello>>,
    /// The later ones.
    resets: Vec<Received<Hello>>,
    fatal: Option<RunError>,
    /// Commands (or raw bytes) not yet sent, in time order.
    commands: std::collections::VecDeque<(Nanos, HostTx)>,
}

/// Something for the firmware's serial input.
#[allow(clippy::large_enum_variant)] // a handful per run
#[derive(Debug, Clone)]
enum HostTx {
    Command(Frame),
    Raw(Vec<u8>),
}

impl Capture {
    fn new(commands: std::collections::VecDeque<(Nanos, HostTx)>) -> Self {
        Self { session: Session::at_boot(), uart: Vec::new(), hello: None, resets: Vec::new(), fatal: None, commands }
    }

    /// Takes the bytes the firmware sent since the last call; frames are
    /// stamped with the virtual time their last byte went out.
    fn take(&mut self, avr: &mut Avr) {
        let start = self.uart.len();
        avr.append_uart_output(&mut self.uart);
        let t_ns = avr.time_ns();
        for event in self.session.push(&self.uart[start..], t_ns) {
            match event {
                SessionEvent::Hello { hello, reset: true } => self.resets.push(Received { t_ns, frame: hello }),
                SessionEvent::Hello { hello, reset: false } => self.hello = Some(Received { t_ns, frame: hello }),
                SessionEvent::VersionMismatch(e) => self.fatal = Some(RunError::Protocol(e)),
            }
        }
        while self.hello.is_some() && self.commands.front().is_some_and(|(t, _)| *t <= t_ns) {
            match self.commands.pop_front() {
                Some((_, HostTx::Command(cmd))) => {
                    self.session.command_sent(&cmd);
                    avr.uart_send(&cmd.to_wire());
                }
                Some((_, HostTx::Raw(bytes))) => avr.uart_send(&bytes),
                None => {}
            }
        }
    }

    fn frames(&self) -> &[Received<Frame>] {
        self.session.frames()
    }
}

/// The simulated board at power-up: `elf` loaded, `bus` attached, the
/// EEPROM as given (None: as simavr starts it), its clock at `frequency` Hz
/// ([`F_CPU`], or [`crate::crystal_hz`] of a crystal off by some ppm).
pub fn power_up(elf: &std::path::Path, bus: Bus, eeprom: Option<&[u8]>, frequency: u32) -> Result<Avr, RunError> {
    let mut avr = Avr::load(MCU, frequency, elf)?;
    avr.attach_bus(bus);
    if let Some(ee) = eeprom {
        avr.set_eeprom(ee)?;
    }
    Ok(avr)
}

/// The source's tracks, on the simulation's clock. A board recording
/// (time origin "hello") holds tick k's values at k periods; here each
/// device's track is moved onto the simulated firmware's read times, found
/// by booting `elf` once to its first tick (boot and tick timing are
/// deterministic to a few cycles, given the same EEPROM):
/// - ADXL345 and ITG-3205 latch their data at the read: sample k becomes
///   valid half a period before tick k's read, far from any jitter;
/// - HMC5883L, BMP280 and the LIDAR sample on their own schedule (output
///   rate, conversion, measurement triggered in tick k − 1): sample k
///   becomes valid 2 µs after that device's read in tick k − 1 (the reads
///   repeat to within 1 µs of the tick grid), so what it measures between
///   the two reads is sample k, as on the board. A conversion that ends
///   in the 2 µs after a read takes sample k − 1 where the board's took
///   the world at that instant: the margin is kept small because a
///   conversion period commensurate with the tick (the BMP280's 38 ms is
///   19 ticks at 100 Hz for 5 conversions) lands on the same phase after
///   every read cycle (20 µs was hit by one phase of five).
pub fn aligned_tracks(
    elf: &std::path::Path,
    source: &dyn SampleSource,
    eeprom: Option<&[u8]>,
) -> Result<Tracks, RunError> {
    let tracks = source.tracks()?;
    if source.time_origin() != TimeOrigin::Hello {
        return Ok(tracks);
    }
    // The same EEPROM as the run: loading a calibration takes boot time,
    // which moves every tick.
    let mut avr = power_up(elf, platform_bus(tracks.clone()), eeprom, F_CPU)?;
    let mut session = Session::at_boot();
    avr.run_until(3_000_000_000, "the first tick (to align a recording)", |a| {
        session.push(&a.take_uart_output(), a.time_ns());
        session.hello().is_some() && session.stats().boot_ticks > 0
    })?;
    let (hello_t, hz) = match (session.stats().boot_ns, session.hello()) {
        (Some(t), Some(h)) => (t, h.tick_hz),
        _ => (0, 10),
    };
    let period = 1_000_000_000 / u64::from(hz.max(1));
    let Some(bus) = avr.bus() else { return Ok(tracks) };
    let first = [
        bus.device::<Adxl345>().and_then(|d| d.served().first().map(|s| s.t_ns)),
        bus.device::<Itg3205>().and_then(|d| d.served().first().map(|s| s.t_ns)),
        bus.device::<Hmc5883l>().and_then(|d| d.served().first().map(|s| s.t_ns)),
        bus.device::<Bmp280>().and_then(|d| d.served().first().map(|s| s.t_ns)),
        bus.device::<LidarLiteV3>().and_then(|d| d.served().first().map(|s| s.t_ns)),
    ];
    let after = [period / 2, period / 2, 2_000, 2_000, 2_000];
    let mut offsets = [0; 5];
    for i in 0..5 {
        offsets[i] = first[i].unwrap_or(hello_t + period).saturating_sub(period) + after[i];
    }
    Ok(tracks.shifted(offsets))
}

/// Runs `config` with data from `source`.
pub fn run(config: &RunConfig, source: &dyn SampleSource) -> Result<RunOutput, RunError> {
    run_observed(config, source, &mut |_| true)
}

/// [`run`], showing each frame to `observe` as it arrives (to record it as
/// it goes); the run stops early when `observe` returns false.
pub fn run_observed(
    config: &RunConfig,
    source: &dyn SampleSource,
    observe: &mut dyn FnMut(&Received<Frame>) -> bool,
) -> Result<RunOutput, RunError> {
    let bus = faulted_bus(config, source)?;
    let started = Instant::now();
    let mut avr = power_up(&config.elf, bus, config.eeprom.as_deref(), crate::crystal_hz(config.crystal_ppm))?;
    let mut cap = Capture::new(host_queue(config));
    let mut shown = Shown { observe, count: 0, stopped: false };
    boot(&mut avr, &mut cap, &mut shown, config.hello_budget_ns)?;
    let stall = run_ticks(&mut avr, &mut cap, &mut shown, config.duration_ns)?;
    let wall = started.elapsed();
    let hello = cap.hello.take().ok_or(RunError::NoHello { budget_s: 0.0, bytes: 0, corrupt: 0 })?;
    let (check, log, stream, decoder) = cap.session.into_parts();
    let ticks = log
        .frames
        .iter()
        .filter_map(|f| match f.frame {
            Frame::Tick(t) => Some(Received { t_ns: f.t_ns, frame: t }),
            _ => None,
        })
        .collect();
    Ok(RunOutput {
        hello,
        resets: cap.resets,
        ticks,
        frames: log.frames,
        check,
        corrupt: log.corrupt,
        decoder,
        stream,
        uart: cap.uart,
        virtual_ns: avr.time_ns(),
        mcu_hz: avr.frequency(),
        stall,
        wall,
        cycles: avr.cycle(),
        awake_cycles: avr.awake_cycles(),
        data_space: avr.data_space(),
        eeprom: avr.eeprom(),
        bus: avr.detach_bus().unwrap_or_default(),
    })
}

/// The platform's bus on the source's (aligned) tracks, with the run's
/// faults and bus trace.
fn faulted_bus(config: &RunConfig, source: &dyn SampleSource) -> Result<Bus, RunError> {
    let mut bus = platform_bus(aligned_tracks(&config.elf, source, config.eeprom.as_deref())?);
    for f in config.faults.iter() {
        bus.add_fault(&f.device, f.window).map_err(RunError::Fault)?;
    }
    if config.trace_bus {
        bus.enable_trace();
    }
    Ok(bus)
}

/// The host's commands and raw bytes, in time order.
fn host_queue(config: &RunConfig) -> std::collections::VecDeque<(Nanos, HostTx)> {
    let mut commands: Vec<(Nanos, HostTx)> =
        config.commands.iter().map(|(t, f)| (*t, HostTx::Command(f.clone()))).collect();
    commands.extend(config.host_bytes.iter().map(|(t, b)| (*t, HostTx::Raw(b.clone()))));
    commands.sort_by_key(|(t, _)| *t);
    commands.into()
}

/// The frames shown to the run's observer so far.
struct Shown<'a> {
    observe: &'a mut dyn FnMut(&Received<Frame>) -> bool,
    count: usize,
    stopped: bool,
}

impl Shown<'_> {
    /// Shows the frames not shown yet; true once the observer asked to stop.
    fn show(&mut self, cap: &Capture) -> bool {
        let frames = cap.frames();
        for f in &frames[self.count..] {
            if !(self.observe)(f) {
                self.stopped = true;
            }
        }
        self.count = frames.len();
        self.stopped
    }
}

/// Boot: the hello frame must arrive within its budget.
fn boot(avr: &mut Avr, cap: &mut Capture, shown: &mut Shown, budget: Nanos) -> Result<(), RunError> {
    avr.run_for(poda_sim::ns_to_cycles(budget, avr.frequency()), |a| {
        cap.take(a);
        shown.show(cap) || cap.hello.is_some() || cap.fatal.is_some()
    })?;
    if let Some(e) = cap.fatal.take() {
        return Err(e);
    }
    if cap.hello.is_none() {
        let stats = cap.session.decoder_stats();
        return Err(RunError::NoHello {
            budget_s: budget as f64 / 1e9,
            bytes: stats.bytes,
            corrupt: stats.corrupt_frames,
        });
    }
    Ok(())
}

/// Runs one tick period at a time to `duration_ns`, watching for a
/// firmware that stopped sending frames (a hang): it is stopped there and
/// reported with its PC.
fn run_ticks(
    avr: &mut Avr,
    cap: &mut Capture,
    shown: &mut Shown,
    duration_ns: Nanos,
) -> Result<Option<Stall>, RunError> {
    let hz = cap.hello.as_ref().map_or(10, |h| h.frame.tick_hz.max(1));
    let period_ns = 1_000_000_000 / u64::from(hz);
    let end_cycle = poda_sim::ns_to_cycles(duration_ns, avr.frequency());
    let chunk = poda_sim::ns_to_cycles(period_ns, avr.frequency());
    let limit = crate::verdict::sim_stall_limit_ns(u32::from(hz));
    // The simulator's cycles run on across an MCU reset (one timeline).
    while avr.cycle() < end_cycle {
        let mut stop = false;
        let budget = chunk.min(end_cycle - avr.cycle());
        avr.run_for(budget, |a| {
            cap.take(a);
            stop = shown.show(cap);
            stop || cap.fatal.is_some()
        })?;
        if let Some(e) = cap.fatal.take() {
            return Err(e);
        }
        if stop {
            break;
        }
        let last = cap.frames().last().map_or(0, |f| f.t_ns);
        let now = avr.time_ns();
        if now.saturating_sub(last) > limit {
            return Ok(Some(Stall { pc: avr.pc(), t_ns: now, last_frame_ns: last, period_ns }));
        }
    }
    Ok(None)
}

impl RunOutput {
    /// In simulation, checks that every raw value in the telemetry is
    /// exactly what the emulated device served for that tick's read (the
    /// checker's input side). Returns one message per mismatch.
    pub fn served_mismatches(&self) -> Vec<String> {
        use poda_proto::dev;
        let mut m = ServedCheck { ticks: self.ticks.iter().map(|t| &t.frame).collect(), out: Vec::new() };
        let b = &self.bus;
        m.device("accel", dev::ACCEL, b.device::<Adxl345>().map(|d| d.served()), |t| t.accel, |s| s.raw);
        m.device(
            "gyro",
            dev::GYRO,
            b.device::<Itg3205>().map(|d| d.served()),
            |t| (t.gyro_temp, t.gyro),
            |s| (s.temp, s.rate),
        );
        m.device("mag", dev::MAG, b.device::<Hmc5883l>().map(|d| d.served()), |t| t.mag, |s| s.raw);
        m.device(
            "baro",
            dev::BARO,
            b.device::<Bmp280>().map(|d| d.served()),
            |t| (t.baro_adc_t, t.baro_adc_p),
            |s| (s.adc_t, s.adc_p),
        );
        m.device("lidar", dev::LIDAR, b.device::<LidarLiteV3>().map(|d| d.served()), |t| t.lidar_cm, |s| s.distance_cm);
        m.out
    }
}

/// Tick frames that may still be inside the board when a run stops: the one
/// being built and the firmware's two transmit buffers (uart.c).
const IN_FLIGHT_FRAMES: usize = 3;

/// [`RunOutput::served_mismatches`]: the tick frames, and what differs so far.
struct ServedCheck<'a> {
    ticks: Vec<&'a Tick>,
    out: Vec<String>,
}

impl ServedCheck<'_> {
    /// One device: the value of each tick that reports its read healthy
    /// (`bit`) against what it served, in order.
    fn device<S, V: PartialEq + std::fmt::Debug>(
        &mut self,
        name: &str,
        bit: u8,
        served: Option<&[poda_devices::Served<S>]>,
        value: impl Fn(&Tick) -> V,
        of: impl Fn(&S) -> V,
    ) {
        let Some(served) = served else { return };
        let mut it = served.iter();
        for t in self.ticks.iter().filter(|t| t.health & bit != 0) {
            match it.next() {
                Some(s) if of(&s.sample) == value(t) => {}
                Some(s) => self.out.push(format!(
                    "tick {}: {name} telemetry {:?}, device served {:?} at {} ns",
                    t.seq,
                    value(t),
                    of(&s.sample),
                    s.t_ns
                )),
                None => self.out.push(format!("tick {}: {name} read reported but the device served nothing", t.seq)),
            }
        }
        // Reads of the last ticks whose frames had not left the board when
        // the run stopped may be left: a tick's reads come before its frame
        // is encoded, and the firmware holds two frames (one on the line,
        // one queued; at 250 Hz, with the loop behind its tick, both are
        // often full). More than that were lost.
        let left = it.count();
        if left > IN_FLIGHT_FRAMES {
            self.out.push(format!("{name}: {left} reads served that no tick frame reports"));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use poda_devices::Served;

    fn check(reported: &[u16], served: &[u16]) -> Vec<String> {
        let ticks: Vec<Tick> = reported
            .iter()
            .enumerate()
            .map(|(i, &cm)| Tick { seq: i as u32, lidar_cm: cm, health: poda_proto::dev::LIDAR, ..Tick::default() })
            .collect();
        let served: Vec<Served<u16>> = served.iter().map(|&cm| Served { t_ns: 0, sample: cm }).collect();
        let mut m = ServedCheck { ticks: ticks.iter().collect(), out: Vec::new() };
        m.device("lidar", poda_proto::dev::LIDAR, Some(&served), |t| t.lidar_cm, |s| *s);
        m.out
    }

    #[test]
    fn reads_whose_frames_were_still_in_the_board_are_not_lost_ones() {
        assert!(check(&[100, 101], &[100, 101]).is_empty());
        assert!(check(&[100, 101], &[100, 101, 102, 103, 104]).is_empty(), "three frames in flight");
        let lost = check(&[100, 101], &[100, 101, 102, 103, 104, 105]);
        assert_eq!(lost, ["lidar: 4 reads served that no tick frame reports"]);
        let wrong = check(&[100, 7], &[100, 101]);
        assert_eq!(wrong.len(), 1);
        assert!(wrong[0].starts_with("tick 1: lidar telemetry 7, device served 101"), "{wrong:?}");
    }
}
