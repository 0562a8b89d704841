//! The unsafe part: simavr-ffi calls, the C callbacks, and ownership of
//! the `avr_t`. Everything above this module is safe.

use crate::{cycles_to_ns, Shared, SimError};
use simavr_ffi as sys;
use std::ffi::{c_void, CString};
use std::path::Path;
use std::ptr::NonNull;

/// `AVR_IOCTL_DEF(a, b, c, d)` from sim_io.h (a function-like macro bindgen cannot see).
const fn ioctl_def(a: u8, b: u8, c: u8, d: u8) -> u32 {
    ((a as u32) << 24) | ((b as u32) << 16) | ((c as u32) << 8) | d as u32
}

// simavr's enum values as simavr-ffi exports them (sim_avr.h, avr_uart.h,
// avr_twi.h), in the types the calls take.
const CPU_RUNNING: i32 = sys::cpu_Running as i32;
const CPU_SLEEPING: i32 = sys::cpu_Sleeping as i32;
const CPU_DONE: i32 = sys::cpu_Done as i32;
const CPU_CRASHED: i32 = sys::cpu_Crashed as i32;
const UART_IRQ_INPUT: i32 = sys::UART_IRQ_INPUT as i32;
const UART_IRQ_OUTPUT: i32 = sys::UART_IRQ_OUTPUT as i32;
const UART_IRQ_OUT_XON: i32 = sys::UART_IRQ_OUT_XON as i32;
/// simavr's UART receive FIFO holds 64 bytes; feed at most this many at once.
const UART_FIFO_CHUNK: usize = 60;
const TWI_IRQ_INPUT: i32 = sys::TWI_IRQ_INPUT as i32;
const TWI_IRQ_OUTPUT: i32 = sys::TWI_IRQ_OUTPUT as i32;
const TWI_COND_START: u8 = sys::TWI_COND_START as u8;
const TWI_COND_STOP: u8 = sys::TWI_COND_STOP as u8;
const TWI_COND_ACK: u8 = sys::TWI_COND_ACK as u8;
const TWI_COND_WRITE: u8 = sys::TWI_COND_WRITE as u8;
const TWI_COND_READ: u8 = sys::TWI_COND_READ as u8;

/// What `avr_run` reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum CpuState {
    Running,
    Sleeping,
    Done,
    Crashed,
}

extern "C" {
    fn free(p: *mut c_void);
    fn vsnprintf(
        buf: *mut std::ffi::c_char,
        n: usize,
        fmt: *const std::ffi::c_char,
        ap: *mut sys::__va_list_tag,
    ) -> i32;
}

/// simavr's global logger, replaced: its default prints loader chatter to
/// stdout (which belongs to `hil --json`) whatever the level. Errors still
/// reach stderr; everything else is dropped.
unsafe extern "C" fn logger(
    _avr: *mut sys::avr_t,
    level: i32,
    format: *const std::ffi::c_char,
    ap: *mut sys::__va_list_tag,
) {
    if level > sys::LOG_ERROR as i32 || format.is_null() {
        return;
    }
    let mut buf = [0 as std::ffi::c_char; 512];
    let n = unsafe { vsnprintf(buf.as_mut_ptr(), buf.len(), format, ap) };
    if n > 0 {
        let msg = unsafe { std::ffi::CStr::from_ptr(buf.as_ptr()) };
        eprint!("simavr: {}", msg.to_string_lossy());
    }
}

fn install_logger() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| unsafe { sys::avr_global_logger_set(Some(logger)) });
}

/// The sleep callback: return at once, so simavr jumps over sleeps instead
/// of holding virtual time to wall time with usleep. It counts the cycles
/// slept (simavr then advances the counter by `1 + how_long`), so the
/// firmware's awake cycles are exact: total minus slept.
unsafe extern "C" fn sleep_noop(avr: *mut sys::avr_t, how_long: sys::avr_cycle_count_t) {
    let shared = unsafe { (*avr).custom.data } as *mut Shared;
    if let Some(shared) = unsafe { shared.as_mut() } {
        shared.slept_cycles += 1 + how_long;
    }
}

/// Owns an `avr_t` and the heap-pinned [`Shared`] its callbacks use.
pub(crate) struct RawAvr {
    avr: NonNull<sys::avr_t>,
    shared: Box<Shared>,
    twi_input: *mut sys::avr_irq_t,
    /// SPL:SPH in the data space, for the per-instruction stack check.
    sp_bytes: Option<NonNull<[u8; 2]>>,
}

// The avr_t is used from one thread at a time (we own it, and &mut self
// guards every call); nothing in it is tied to the creating thread.
unsafe impl Send for RawAvr {}

/// Checks that the bindings pack a TWI message as `on_twi_message` unpacks it (asserted in tests).
pub fn version_check() -> bool {
    // avr_twi_irq_msg packs (msg, addr, data) into bits 8.., 16.., 24..
    let v = unsafe { sys::avr_twi_irq_msg(0x12, 0x34, 0x56) };
    v == 0x5634_1200
}

impl RawAvr {
    pub(crate) fn new(mcu: &str, frequency: u32, elf: &Path) -> Result<Self, SimError> {
        let elf_err = |reason: &str| SimError::Elf { path: elf.to_path_buf(), reason: reason.to_string() };
        if !elf.is_file() {
            return Err(elf_err("no such file"));
        }
        let bytes = std::fs::read(elf).map_err(|e| elf_err(&e.to_string()))?;
        crate::elf::check(&bytes).map_err(|reason| elf_err(&reason))?;
        let c_mcu = CString::new(mcu).map_err(|_| SimError::UnknownMcu(mcu.to_string()))?;
        let c_path = CString::new(elf.as_os_str().as_encoded_bytes()).map_err(|_| elf_err("path has a NUL byte"))?;
        install_logger();
        unsafe {
            let mut fw: sys::elf_firmware_t = std::mem::zeroed();
            if sys::elf_read_firmware(c_path.as_ptr(), &mut fw) != 0 {
                return Err(elf_err("not a readable AVR ELF file"));
            }
            let avr = NonNull::new(sys::avr_make_mcu_by_name(c_mcu.as_ptr()))
                .ok_or_else(|| SimError::UnknownMcu(mcu.to_string()))?;
            let a = avr.as_ptr();
            if sys::avr_init(a) != 0 {
                free(a.cast());
                return Err(SimError::UnknownMcu(mcu.to_string()));
            }
            (*a).frequency = frequency;
            (*a).set_log(sys::LOG_NONE as _); // simavr would print to stdout, which belongs to `hil --json`; failures come back as SimError
            sys::avr_load_firmware(a, &mut fw);
            (*a).sleep = Some(sleep_noop);

            let mut shared = Box::new(Shared { frequency, ..Default::default() });
            let param: *mut Shared = &mut *shared;
            // The sleep callback reaches the shared state through `custom.data`
            // (simavr passes it only to custom init/deinit hooks, which are unset).
            (*a).custom.data = param.cast();

            // USART0: no echo to stdout, no usleep on RX polling; capture bytes.
            let mut flags: u32 = 0;
            let uart = b'0';
            sys::avr_ioctl(a, ioctl_def(b'u', b'a', b'g', uart), (&mut flags as *mut u32).cast());
            flags &= !(sys::AVR_UART_FLAG_STDIO | sys::AVR_UART_FLAG_POLL_SLEEP);
            sys::avr_ioctl(a, ioctl_def(b'u', b'a', b's', uart), (&mut flags as *mut u32).cast());
            let uart_out = sys::avr_io_getirq(a, ioctl_def(b'u', b'a', b'r', uart), UART_IRQ_OUTPUT);
            if !uart_out.is_null() {
                sys::avr_irq_register_notify(uart_out, Some(on_uart_byte), param.cast());
            }
            // Host -> firmware bytes: fed in chunks the receive FIFO can hold;
            // simavr raises XON when the firmware has emptied it.
            let uart_in = sys::avr_io_getirq(a, ioctl_def(b'u', b'a', b'r', uart), UART_IRQ_INPUT);
            let uart_xon = sys::avr_io_getirq(a, ioctl_def(b'u', b'a', b'r', uart), UART_IRQ_OUT_XON);
            shared.uart_input = uart_in;
            if !uart_xon.is_null() {
                sys::avr_irq_register_notify(uart_xon, Some(on_uart_xon), param.cast());
            }

            // TWI: messages from the master go to our bus; answers go back in.
            let twi_out = sys::avr_io_getirq(a, ioctl_def(b't', b'w', b'i', 0), TWI_IRQ_OUTPUT);
            let twi_input = sys::avr_io_getirq(a, ioctl_def(b't', b'w', b'i', 0), TWI_IRQ_INPUT);
            let sp_bytes = if (*a).ramend > 0x5E && !(*a).data.is_null() {
                NonNull::new((*a).data.add(0x5D).cast::<[u8; 2]>())
            } else {
                None
            };
            let mut raw = RawAvr { avr, shared, twi_input, sp_bytes };
            raw.shared.twi_avr = a;
            if !twi_out.is_null() && !twi_input.is_null() {
                raw.shared.twi_input = twi_input;
                sys::avr_irq_register_notify(twi_out, Some(on_twi_message), param.cast());
                let twi_status = sys::avr_io_getirq(a, ioctl_def(b't', b'w', b'i', 0), TWI_IRQ_STATUS);
                if !twi_status.is_null() {
                    sys::avr_irq_register_notify(twi_status, Some(on_twi_status), param.cast());
                }
            }
            Ok(raw)
        }
    }

    /// EEPROM contents (`size` bytes from 0), or None if the MCU has none.
    pub(crate) fn eeprom(&self, size: usize) -> Option<Vec<u8>> {
        let mut buf = vec![0u8; size];
        let mut desc = sys::avr_eeprom_desc_t { ee: buf.as_mut_ptr(), offset: 0, size: size as u32 };
        let r = unsafe {
            sys::avr_ioctl(
                self.avr.as_ptr(),
                ioctl_def(b'e', b'e', b'g', b'p'),
                (&mut desc as *mut sys::avr_eeprom_desc_t).cast(),
            )
        };
        (r == 0).then_some(buf)
    }

    /// Writes EEPROM contents from offset 0; false if they do not fit.
    pub(crate) fn set_eeprom(&mut self, data: &[u8]) -> bool {
        if data.is_empty() {
            return true;
        }
        let mut copy = data.to_vec();
        let mut desc = sys::avr_eeprom_desc_t { ee: copy.as_mut_ptr(), offset: 0, size: copy.len() as u32 };
        let r = unsafe {
            sys::avr_ioctl(
                self.avr.as_ptr(),
                ioctl_def(b'e', b'e', b's', b'p'),
                (&mut desc as *mut sys::avr_eeprom_desc_t).cast(),
            )
        };
        r == 0
    }

    pub(crate) fn shared(&self) -> &Shared {
        &self.shared
    }

    pub(crate) fn shared_mut(&mut self) -> &mut Shared {
        &mut self.shared
    }

    pub(crate) fn frequency(&self) -> u32 {
        self.shared.frequency
    }

    pub(crate) fn cycle(&self) -> u64 {
        unsafe { (*self.avr.as_ptr()).cycle }
    }

    pub(crate) fn pc(&self) -> u32 {
        unsafe { (*self.avr.as_ptr()).pc }
    }

    /// The data space (registers, I/O and SRAM, `ramend + 1` bytes).
    pub(crate) fn data_space(&self) -> Vec<u8> {
        unsafe {
            let a = self.avr.as_ptr();
            let len = (*a).ramend as usize + 1;
            if (*a).data.is_null() {
                return Vec::new();
            }
            std::slice::from_raw_parts((*a).data, len).to_vec()
        }
    }

    /// A byte of data space (registers, I/O, SRAM); None past RAMEND.
    #[inline]
    pub(crate) fn data_byte(&self, addr: u16) -> Option<u8> {
        let a = self.avr.as_ptr();
        unsafe {
            if addr > (*a).ramend || (*a).data.is_null() {
                return None;
            }
            Some(*(*a).data.add(usize::from(addr)))
        }
    }

    /// A reader of the stack pointer straight from the data space (SPL at
    /// 0x5D, SPH at 0x5E; every MCU simavr knows has them there and a
    /// data space far larger), for a loop to keep in a register. It falls
    /// back to [`RawAvr::sp`] when the data space is not there.
    #[inline(always)]
    pub(crate) fn sp_reader(&self) -> SpReader {
        SpReader(self.sp_bytes)
    }

    /// The stack pointer (SPH:SPL at data addresses 0x5E:0x5D).
    #[inline]
    pub(crate) fn sp(&self) -> u16 {
        let lo = self.data_byte(0x5D).unwrap_or(0);
        let hi = self.data_byte(0x5E).unwrap_or(0);
        u16::from_le_bytes([lo, hi])
    }

    /// One `avr_run`: one instruction, or one sleep jump to the next event.
    #[inline]
    pub(crate) fn step(&mut self) -> CpuState {
        let _ = self.twi_input;
        match unsafe { sys::avr_run(self.avr.as_ptr()) } {
            CPU_RUNNING => CpuState::Running,
            CPU_SLEEPING => CpuState::Sleeping,
            CPU_CRASHED => CpuState::Crashed,
            CPU_DONE => CpuState::Done,
            // Limbo/Stopped/Step states do not occur without gdb; treat as halted.
            _ => CpuState::Done,
        }
    }
}

impl Drop for RawAvr {
    fn drop(&mut self) {
        unsafe {
            sys::avr_terminate(self.avr.as_ptr());
            free(self.avr.as_ptr().cast());
        }
    }
}

/// Feeds queued host bytes into the UART while the receive FIFO has room.
pub(crate) fn feed_uart(shared: &mut Shared) {
    if shared.uart_input.is_null() {
        return;
    }
    while shared.uart_in_flight < UART_FIFO_CHUNK {
        let Some(b) = shared.uart_in.pop_front() else { break };
        shared.uart_in_flight += 1;
        unsafe { sys::avr_raise_irq(shared.uart_input, b as u32) };
    }
}

unsafe extern "C" fn on_uart_xon(_irq: *mut sys::avr_irq_t, value: u32, param: *mut c_void) {
    let shared = unsafe { &mut *(param as *mut Shared) };
    if value != 0 {
        shared.uart_in_flight = 0;
        feed_uart(shared);
    }
}

unsafe extern "C" fn on_uart_byte(_irq: *mut sys::avr_irq_t, value: u32, param: *mut c_void) {
    let shared = unsafe { &mut *(param as *mut Shared) };
    shared.uart_out.push(value as u8);
    shared.uart_total += 1;
    // Avr::run_for stops at the end of this step.
    shared.stop_raw = 0;
    if let Some(times) = shared.uart_times.as_mut() {
        let cycle = shared.cycle_base + unsafe { (*shared.twi_avr).cycle };
        times.push(cycles_to_ns(cycle, shared.frequency));
    }
}

/// The TWI slave adapter: simavr presents the address byte with START
/// (8-bit form), data bytes with WRITE or READ (READ carries the master's
/// ACK), and STOP. Slaves answer synchronously by raising the TWI input
/// irq: ACK for the address and written bytes, READ with the data byte.
unsafe extern "C" fn on_twi_message(_irq: *mut sys::avr_irq_t, value: u32, param: *mut c_void) {
    let shared = unsafe { &mut *(param as *mut Shared) };
    let msg = (value >> 8) as u8;
    let addr = (value >> 16) as u8;
    let data = (value >> 24) as u8;
    let avr = shared.twi_avr;
    let input = shared.twi_input;
    if avr.is_null() || input.is_null() {
        return;
    }
    let now = cycles_to_ns(shared.cycle_base + unsafe { (*avr).cycle }, shared.frequency);
    let Some(bus) = shared.bus.as_mut() else { return };
    let answer = |m: u8, d: u8| unsafe { sys::avr_raise_irq(input, sys::avr_twi_irq_msg(m, addr, d)) };
    if msg & TWI_COND_STOP != 0 {
        bus.stop(now);
    }
    if msg & TWI_COND_START != 0 {
        if bus.start_lost(addr, now) {
            // Bus-error injection: nobody answers, and on_twi_status turns
            // the address phase's status into an arbitration loss.
            shared.twi_lost = true;
        } else if bus.start(addr, now) {
            answer(TWI_COND_ACK, 1);
        }
        return;
    }
    if msg & TWI_COND_WRITE != 0 {
        if bus.write(data, now) {
            answer(TWI_COND_ACK, 1);
        }
    } else if msg & TWI_COND_READ != 0 {
        let byte = bus.read(msg & TWI_COND_ACK != 0, now);
        answer(TWI_COND_READ, byte);
    }
}

// ---- Bus-error injection (the `bus_error` fault, docs/faults.md) ----
// simavr's TWI sets every status itself and never reports a bus error
// (0x00) or an arbitration loss (0x38). For a START the bus says is lost
// (Bus::start_lost), the status simavr sets at the end of the address
// phase (SLA+W/R ACK or NACK) is replaced by 0x38 before the TWINT
// interrupt flag is raised, so the firmware reads an arbitration loss, as
// with another master on the bus.

const TWI_IRQ_STATUS: i32 = sys::TWI_IRQ_STATUS as i32;
/// TWSR's data-space address on the ATmega2560 (status in bits 7..3).
const TWSR: usize = 0xB9;
/// TWI status "arbitration lost in SLA+R/W or data bytes".
const TW_ARB_LOST: u8 = 0x38;

unsafe extern "C" fn on_twi_status(_irq: *mut sys::avr_irq_t, value: u32, param: *mut c_void) {
    let shared = unsafe { &mut *(param as *mut Shared) };
    let avr = shared.twi_avr;
    // The address phase's outcomes: MT SLA ACK/NACK, MR SLA ACK/NACK.
    if !shared.twi_lost || avr.is_null() || !matches!(value as u8 & 0xF8, 0x18 | 0x20 | 0x40 | 0x48) {
        return;
    }
    shared.twi_lost = false;
    unsafe {
        let twsr = (*avr).data.add(TWSR);
        *twsr = (*twsr & 0x07) | TW_ARB_LOST;
    }
}

/// Reads SP through the pointer into the data space when there is one.
#[derive(Clone, Copy)]
pub(crate) struct SpReader(Option<NonNull<[u8; 2]>>);

impl SpReader {
    #[inline(always)]
    pub(crate) fn read(self, raw: &RawAvr) -> u16 {
        match self.0 {
            // Two byte loads, not one 16-bit load: simavr has just stored
            // the two bytes one at a time, and a load spanning two stores
            // cannot take them from the store buffer (a stall each step).
            // SAFETY: sp_bytes points into avr->data, allocated by avr_init
            // for ramend + 1 > 0x5E bytes and never reallocated while we own the avr_t.
            Some(p) => unsafe {
                let b = p.as_ptr() as *const u8;
                u16::from_le_bytes([b.read_volatile(), b.add(1).read_volatile()])
            },
            None => raw.sp(),
        }
    }
}
