//! A thin safe layer over `simavr-ffi` (DESIGN.md §3).
//!
//! [`Avr`] owns one simulated microcontroller: load an ELF, run it for a
//! span of virtual time, with SLEEP fast-forwarded (simavr's default sleep
//! callback holds simulated time to wall time; ours is a no-op), USART0
//! bytes captured, and a TWI slave adapter that routes simavr's TWI
//! messages to a [`poda_devices::Bus`]. A halted or crashed CPU, or a run
//! that did not reach its goal in time, comes back as a [`SimError`] with
//! the PC and the virtual time — never a panic.
//!
//! All the unsafe code of the project is in this crate.

mod elf;
mod ffi;

use poda_devices::{Bus, Nanos};
use std::path::{Path, PathBuf};

pub use ffi::version_check;

/// Why a simulation could not go on.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SimError {
    #[error("simavr does not know the MCU {0:?}")]
    UnknownMcu(String),
    #[error("cannot load firmware {path}: {reason}")]
    Elf { path: PathBuf, reason: String },
    #[error("the CPU crashed at PC {pc:#07x} after {} (cycle {cycle})", fmt_time(*t_ns))]
    Crashed { pc: u32, cycle: u64, t_ns: Nanos },
    #[error("the CPU halted (sleep with interrupts off, or a break) at PC {pc:#07x} after {} (cycle {cycle})", fmt_time(*t_ns))]
    Halted { pc: u32, cycle: u64, t_ns: Nanos },
    #[error("EEPROM image of {len} bytes does not fit the MCU's {size} bytes")]
    Eeprom { len: usize, size: usize },
    #[error("stack overflow: SP {sp:#06x} went below {limit:#06x} ({what}) at PC {pc:#07x} after {} (cycle {cycle})", fmt_time(*t_ns))]
    StackOverflow { pc: u32, sp: u16, limit: u16, what: &'static str, cycle: u64, t_ns: Nanos },
    #[error("timed out after {} of virtual time waiting for {what} (PC {pc:#07x})", fmt_time(*t_ns))]
    TimedOut { what: String, pc: u32, cycle: u64, t_ns: Nanos },
}

fn fmt_time(t_ns: Nanos) -> String {
    format!("{:.6} s", t_ns as f64 / 1e9)
}

/// EEPROM size of the ATmega2560.
pub const EEPROM_SIZE: usize = 4096;

/// How a bounded run ended when it did not fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// The cycle budget was used up.
    Deadline,
    /// The caller's condition became true.
    Condition,
}

/// One simulated AVR with its peripherals wired to the harness.
pub struct Avr {
    raw: ffi::RawAvr,
    elf: elf::ElfInfo,
    /// The stack check is armed once SP has been set above the limit
    /// (the C runtime's start-up sets it).
    stack_armed: bool,
    /// The limit when it cannot move (no malloc linked: the end of the
    /// static data), for the check after every instruction.
    fixed_limit: Option<u16>,
    /// The fast path's bound: the fixed limit once armed; above any SP
    /// (every step takes the full check) before that or with a heap.
    fast_floor: u16,
}

/// First SRAM address of the ATmega2560 (below: registers and I/O).
const SRAM_START: u16 = 0x200;

impl std::fmt::Debug for Avr {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Avr").field("cycle", &self.cycle()).field("pc", &self.pc()).finish()
    }
}

impl Avr {
    /// A new MCU (for example "atmega2560") at `frequency` Hz, running
    /// `elf`. Sleep is fast-forwarded and USART0 is captured from reset.
    pub fn load(mcu: &str, frequency: u32, elf: &Path) -> Result<Self, SimError> {
        let info = std::fs::read(elf).ok().and_then(|b| elf::check(&b).ok()).unwrap_or_default();
        let raw = ffi::RawAvr::new(mcu, frequency, elf)?;
        let fixed_limit = if info.brkval.is_none() { info.heap_start } else { None };
        Ok(Self { raw, elf: info, stack_armed: false, fixed_limit, fast_floor: u16::MAX })
    }

    /// Stack pointer.
    pub fn sp(&self) -> u16 {
        self.raw.sp()
    }

    /// The lowest address the stack may reach, and what lies below it: the
    /// heap's end (`__brkval`) once malloc has run, else the end of
    /// .data/.bss (`__heap_start`), else the start of SRAM.
    pub fn stack_limit(&self) -> (u16, &'static str) {
        let brk = self
            .elf
            .brkval
            .and_then(|a| Some(u16::from_le_bytes([self.raw.data_byte(a)?, self.raw.data_byte(a.checked_add(1)?)?])));
        match (brk.filter(|&b| b != 0), self.elf.heap_start) {
            (Some(b), _) => (b, "the heap"),
            (None, Some(h)) => (h, "the end of .data/.bss"),
            (None, None) => (SRAM_START, "the start of SRAM"),
        }
    }

    /// The stack check after an instruction that left SP below the fast
    /// path's floor ([`Avr::run_to_byte`] compares SP with it after every
    /// instruction): arms the check once SP is first above the limit, then
    /// fails when SP is below it.
    #[inline(never)]
    fn check_stack_full(&mut self) -> Result<(), SimError> {
        let sp = self.raw.sp();
        // SP points at the next free byte: a push stored at `limit - 1` or below is in the data.
        let (limit, what) = match self.elf.heap_start {
            Some(h) if self.elf.brkval.is_none() => (h, "the end of .data/.bss"),
            _ => self.stack_limit(),
        };
        if !self.stack_armed {
            self.stack_armed = sp >= limit;
            if self.stack_armed {
                self.fast_floor = self.fixed_limit.unwrap_or(u16::MAX);
            }
            return Ok(());
        }
        if sp < limit {
            return Err(SimError::StackOverflow {
                pc: self.pc(),
                sp,
                limit,
                what,
                cycle: self.cycle(),
                t_ns: self.time_ns(),
            });
        }
        Ok(())
    }

    /// Puts a TWI bus on the MCU's TWI pins; the devices on it answer the
    /// firmware's master transactions.
    pub fn attach_bus(&mut self, bus: Bus) {
        self.raw.shared_mut().bus = Some(bus);
    }

    /// The attached bus.
    pub fn bus(&self) -> Option<&Bus> {
        self.raw.shared().bus.as_ref()
    }

    /// The attached bus, mutably (to change faults mid-run).
    pub fn bus_mut(&mut self) -> Option<&mut Bus> {
        self.raw.shared_mut().bus.as_mut()
    }

    /// Takes the bus back off the MCU.
    pub fn detach_bus(&mut self) -> Option<Bus> {
        self.raw.shared_mut().bus.take()
    }

    /// CPU clock in Hz.
    pub fn frequency(&self) -> u32 {
        self.raw.frequency()
    }

    /// Cycles since power-up. simavr restarts its own counter at an MCU
    /// reset (the watchdog, a Reset command); this one goes on, so virtual
    /// time, the devices' world and the frames' times stay one timeline
    /// across boots, as on a board whose world does not stop for a reset.
    pub fn cycle(&self) -> u64 {
        self.raw.shared().cycle_base + self.raw.cycle()
    }

    /// Takes one simavr step and notes a reset (its counter going back).
    fn step(&mut self) -> ffi::CpuState {
        let state = self.raw.step();
        let raw = self.raw.cycle();
        let shared = self.raw.shared_mut();
        if raw < shared.last_raw_cycle {
            shared.cycle_base += shared.last_raw_cycle;
            // The stop point follows the counter's restart (unless a byte
            // has already brought it down).
            if shared.stop_raw != 0 {
                shared.stop_raw = shared.stop_at.saturating_sub(shared.cycle_base);
            }
        }
        shared.last_raw_cycle = raw;
        state
    }

    /// Virtual time since power-up.
    pub fn time_ns(&self) -> Nanos {
        cycles_to_ns(self.cycle(), self.frequency())
    }

    /// Cycles the CPU spent in SLEEP since power-up (exact).
    pub fn slept_cycles(&self) -> u64 {
        self.raw.shared().slept_cycles
    }

    /// Cycles the CPU was awake since power-up: executing, interrupts included.
    pub fn awake_cycles(&self) -> u64 {
        self.cycle().saturating_sub(self.slept_cycles())
    }

    /// The data space as the firmware sees it now: 32 registers, I/O, then
    /// SRAM up to RAMEND (0x21FF on the ATmega2560), indexed by address.
    pub fn data_space(&self) -> Vec<u8> {
        self.raw.data_space()
    }

    /// Program counter (byte address).
    pub fn pc(&self) -> u32 {
        self.raw.pc()
    }

    /// Bytes the firmware sent on USART0 and nobody took yet.
    pub fn uart_output(&self) -> &[u8] {
        &self.raw.shared().uart_out
    }

    /// Takes the USART0 bytes sent so far.
    pub fn take_uart_output(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.raw.shared_mut().uart_out)
    }

    /// Moves the USART0 bytes sent so far to the end of `to`; the capture
    /// keeps its buffer (no allocation per byte in a per-byte loop).
    pub fn append_uart_output(&mut self, to: &mut Vec<u8>) {
        let out = &mut self.raw.shared_mut().uart_out;
        to.extend_from_slice(out);
        out.clear();
    }

    /// Virtual times (ns) at which each byte in [`Avr::uart_output`] went
    /// out, when timing capture is on.
    pub fn set_uart_timing(&mut self, on: bool) {
        self.raw.shared_mut().uart_times = if on { Some(Vec::new()) } else { None };
    }

    /// Times of the captured bytes (empty unless [`Avr::set_uart_timing`]).
    pub fn take_uart_times(&mut self) -> Vec<Nanos> {
        self.raw.shared_mut().uart_times.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// Sends bytes to the firmware's USART0 receiver (the host side of the
    /// serial line). They arrive at the line's byte rate; simavr's 64-byte
    /// receive FIFO is never overrun.
    pub fn uart_send(&mut self, bytes: &[u8]) {
        let shared = self.raw.shared_mut();
        shared.uart_in.extend(bytes);
        if shared.uart_in_flight == 0 {
            ffi::feed_uart(shared);
        }
    }

    /// Host bytes not yet handed to the simulated UART.
    pub fn uart_send_pending(&self) -> usize {
        self.raw.shared().uart_in.len()
    }

    /// The whole EEPROM (4 KiB on the ATmega2560).
    pub fn eeprom(&self) -> Vec<u8> {
        self.raw.eeprom(EEPROM_SIZE).unwrap_or_default()
    }

    /// Loads EEPROM contents (from address 0), as a board keeps them across
    /// power cycles. Call before running.
    pub fn set_eeprom(&mut self, data: &[u8]) -> Result<(), SimError> {
        if self.raw.set_eeprom(data) {
            Ok(())
        } else {
            Err(SimError::Eeprom { len: data.len(), size: EEPROM_SIZE })
        }
    }

    /// Total USART0 bytes sent since reset.
    pub fn uart_bytes_total(&self) -> u64 {
        self.raw.shared().uart_total
    }

    /// Runs until `cycles` more cycles have passed, or `stop` returns true
    /// (checked after every USART byte the firmware sends). A halt or
    /// crash is an error.
    pub fn run_for(&mut self, cycles: u64, mut stop: impl FnMut(&mut Avr) -> bool) -> Result<Stop, SimError> {
        let deadline = self.cycle().saturating_add(cycles);
        loop {
            let seen = self.raw.shared().uart_total;
            self.run_to_byte(deadline)?;
            if self.raw.shared().uart_total != seen && stop(self) {
                return Ok(Stop::Condition);
            }
            if self.cycle() >= deadline {
                return Ok(Stop::Deadline);
            }
        }
    }

    /// Steps until the cycle `deadline` or the end of the step in which
    /// the firmware sent a USART byte, checking the stack after every
    /// instruction. One compare a step decides both: the byte's callback
    /// brings the stop point (`Shared::stop_raw`, on simavr's own counter)
    /// down to 0.
    fn run_to_byte(&mut self, deadline: u64) -> Result<(), SimError> {
        let shared = self.raw.shared_mut();
        shared.stop_at = deadline;
        shared.stop_raw = deadline.saturating_sub(shared.cycle_base);
        // The stack check's fast path, held in registers across the steps.
        let mut floor = self.fast_floor;
        let sp = self.raw.sp_reader();
        while self.raw.cycle() < self.raw.shared().stop_raw {
            let state = self.step();
            if sp.read(&self.raw) < floor {
                self.check_stack_full()?;
                floor = self.fast_floor;
            }
            self.state_ok(state)?;
        }
        Ok(())
    }

    /// Runs `cycles` more cycles in the tightest loop simavr allows: no
    /// per-byte condition, nothing but `avr_run` (the baseline `hil bench`
    /// compares the harness with). A halt or crash is an error.
    pub fn run_bare(&mut self, cycles: u64) -> Result<(), SimError> {
        let deadline = self.cycle().saturating_add(cycles);
        while self.cycle() < deadline {
            let state = self.step();
            self.state_ok(state)?;
        }
        Ok(())
    }

    /// A halt or crash after a step is an error.
    #[inline]
    fn state_ok(&self, state: ffi::CpuState) -> Result<(), SimError> {
        match state {
            ffi::CpuState::Running | ffi::CpuState::Sleeping => Ok(()),
            ffi::CpuState::Crashed => {
                Err(SimError::Crashed { pc: self.pc(), cycle: self.cycle(), t_ns: self.time_ns() })
            }
            ffi::CpuState::Done => Err(SimError::Halted { pc: self.pc(), cycle: self.cycle(), t_ns: self.time_ns() }),
        }
    }

    /// Runs for a span of virtual time.
    pub fn run_ns(&mut self, span_ns: Nanos) -> Result<(), SimError> {
        let cycles = ns_to_cycles(span_ns, self.frequency());
        self.run_for(cycles, |_| false).map(|_| ())
    }

    /// Runs until `stop` is true, or fails with [`SimError::TimedOut`]
    /// after `budget_ns` of virtual time.
    pub fn run_until(
        &mut self,
        budget_ns: Nanos,
        what: &str,
        stop: impl FnMut(&mut Avr) -> bool,
    ) -> Result<(), SimError> {
        let cycles = ns_to_cycles(budget_ns, self.frequency());
        match self.run_for(cycles, stop)? {
            Stop::Condition => Ok(()),
            Stop::Deadline => Err(SimError::TimedOut {
                what: what.to_string(),
                pc: self.pc(),
                cycle: self.cycle(),
                t_ns: self.time_ns(),
            }),
        }
    }
}

/// Cycle count → virtual nanoseconds (rounded down).
#[inline]
pub fn cycles_to_ns(cycles: u64, frequency: u32) -> Nanos {
    // In 64 bits while the product fits (the first 18 minutes at 16 MHz):
    // the callbacks stamp every byte and bus message with it.
    match cycles.checked_mul(1_000_000_000) {
        Some(p) => p / u64::from(frequency),
        None => (cycles as u128 * 1_000_000_000 / frequency as u128) as Nanos,
    }
}

/// Virtual nanoseconds → cycles (rounded up).
pub fn ns_to_cycles(ns: Nanos, frequency: u32) -> u64 {
    (ns as u128 * frequency as u128).div_ceil(1_000_000_000) as u64
}

/// State the C callbacks reach through their `param` pointer.
pub(crate) struct Shared {
    pub(crate) bus: Option<Bus>,
    pub(crate) uart_out: Vec<u8>,
    pub(crate) uart_times: Option<Vec<Nanos>>,
    pub(crate) uart_total: u64,
    pub(crate) frequency: u32,
    /// The avr_t the callbacks read the cycle counter from.
    pub(crate) twi_avr: *mut simavr_ffi::avr_t,
    /// The TWI input irq slaves answer on.
    pub(crate) twi_input: *mut simavr_ffi::avr_irq_t,
    /// USART0 receive side: bytes waiting, bytes in simavr's FIFO, its irq.
    pub(crate) uart_in: std::collections::VecDeque<u8>,
    pub(crate) uart_in_flight: usize,
    pub(crate) uart_input: *mut simavr_ffi::avr_irq_t,
    /// Cycles the CPU spent asleep (counted by the sleep callback).
    pub(crate) slept_cycles: u64,
    /// Bus-error injection: the current START lost arbitration (a
    /// `bus_error` fault); the address phase's status becomes 0x38.
    pub(crate) twi_lost: bool,
    /// Cycles of the boots before the last MCU reset (simavr's counter
    /// restarts at one), and simavr's counter after the last step.
    pub(crate) cycle_base: u64,
    pub(crate) last_raw_cycle: u64,
    /// [`Avr::run_for`]'s deadline (on the run's whole timeline) and the
    /// same on simavr's counter, brought to 0 by each USART byte.
    pub(crate) stop_at: u64,
    pub(crate) stop_raw: u64,
}

impl Default for Shared {
    fn default() -> Self {
        Self {
            bus: None,
            uart_out: Vec::new(),
            uart_times: None,
            uart_total: 0,
            frequency: 16_000_000,
            twi_avr: std::ptr::null_mut(),
            twi_input: std::ptr::null_mut(),
            uart_in: Default::default(),
            uart_in_flight: 0,
            uart_input: std::ptr::null_mut(),
            slept_cycles: 0,
            twi_lost: false,
            cycle_base: 0,
            last_raw_cycle: 0,
            stop_at: 0,
            stop_raw: 0,
        }
    }
}
