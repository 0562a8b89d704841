//! The one device base: what every emulated register-level I²C sensor has
//! in common, written once.
//!
//! A device file supplies only its register map and its physics, as a type
//! implementing [`RegisterDevice`]: how a data byte written to a register
//! acts ([`RegisterDevice::write_reg`]), how time moves the device on
//! (sample clocks, conversions, status bits: [`RegisterDevice::update`]),
//! what reading a register sets off ([`RegisterDevice::after_read`]) and how
//! a driver decodes the data registers ([`RegisterDevice::output`]).
//! [`Emulated`] wraps it with the rest: the 7-bit address, the register file
//! and pointer protocol ([`RegFile`]), the sample [`Track`] it serves and the
//! log of what it served ([`Served`]). The one [`I2cDevice`] impl, for every
//! `Emulated<D>`, runs the bus protocol the same way for all of them
//! (SENSORS.md §1, §8 "Generic I²C slave core"):
//!
//! * START (SLA+R/W addressed to the device): ACKed unless the device is
//!   not answering ([`RegisterDevice::answers`]); a transaction begins, the
//!   pointer is kept, then the physics is brought up to date.
//! * A written byte: the physics is brought up to date, the register file
//!   classifies the byte (pointer or data, [`RegFile::write_byte`]); a data
//!   byte goes to [`RegisterDevice::write_reg`] and the physics runs again,
//!   so the write's effects show at once.
//! * A read byte: the physics is brought up to date; the first read of
//!   [`RegisterDevice::DATA_START`] in a read transaction (a burst that
//!   starts there, or at a status register before it) logs the sample the
//!   data registers hold; the byte at the pointer is returned,
//!   [`RegisterDevice::after_read`] applies its side effects, and the pointer
//!   moves on by the device's rule.
//! * STOP: the transaction ends; the physics is brought up to date (a
//!   measurement held back during a read burst is published).
//!
//! The base also does the generic faults of the device's timeline
//! ([`crate::fault`]): NACKs, absence and power-on again, lateness, frozen
//! or stale registers. The physics reads its input through
//! [`Chip::input_at`] (the track with the noise, bias and spike faults
//! applied) and asks [`Chip::specific`] for its own kinds.

use crate::fault::{DeviceFaults, Input, InputMap, Kind, Specific, Window};
use crate::regs::{DeviceStats, RegFile, Written};
use crate::{I2cDevice, Nanos, Served, Track};

/// The state the device base owns and lends to the physics: the register
/// file, the track being served and the device's faults.
#[derive(Debug, Clone)]
pub struct Chip<S> {
    pub regs: RegFile,
    pub track: Track<S>,
    pub faults: DeviceFaults<S>,
}

impl<S: Copy> Chip<S> {
    /// The physical input at `t`: the track's sample with the noise, bias
    /// and spike faults active at `t` applied (the track's sample when
    /// there are none).
    pub fn input_at(&self, t: Nanos) -> S {
        self.faults.input_at(&self.track, t)
    }

    /// Whether the device-specific fault `s` is active at `t`.
    pub fn specific(&self, s: Specific, t: Nanos) -> bool {
        self.faults.specific(s, t)
    }
}

/// The physical input of `track` through `faults` (for physics that walks
/// the track while it holds the register file mutably).
pub fn input<'a, S>(track: &'a Track<S>, faults: &'a DeviceFaults<S>) -> Input<'a, S> {
    Input { track, faults }
}

/// A device's register map and physics: everything that differs from one
/// emulated part to the next. See the module documentation for when each
/// method is called.
///
/// `Clone`: the device base keeps a copy of the power-on state for a device
/// that is unplugged and plugged back in ([`crate::fault::Kind::Absent`]).
pub trait RegisterDevice: Clone + Send + 'static {
    /// What one entry of the served log holds (the decoded data registers).
    type Sample: Copy + Send + 'static;
    /// Short name, e.g. "adxl345" (the name faults and reports use).
    const NAME: &'static str;
    /// The register at which a read transaction counts as reading a sample
    /// (the first data register, after the pointer mask).
    const DATA_START: u8;
    /// The unit of the physical input the noise, bias and spike faults act
    /// on (empty: the device has none, and takes no such fault).
    const INPUT_UNIT: &'static str = "";
    /// How many axes that input has (1 or 3; 0 without one).
    const INPUT_AXES: usize = 0;
    /// The device-specific fault kinds the device does.
    const SPECIFIC_FAULTS: &'static [Specific] = &[];

    /// How a change of the physical input (in [`RegisterDevice::INPUT_UNIT`],
    /// per axis) changes a track sample; None without a physical input.
    fn input_map(&self) -> Option<InputMap<Self::Sample>> {
        None
    }

    /// Brings the device up to virtual time `now`: sample clocks,
    /// conversions, status registers, and the data registers unless a read
    /// burst is under way.
    fn update(&mut self, chip: &mut Chip<Self::Sample>, now: Nanos);

    /// A data byte the master wrote to register `reg`. The register file
    /// stores nothing by itself: the device decides what to keep.
    fn write_reg(&mut self, chip: &mut Chip<Self::Sample>, reg: u8, value: u8, now: Nanos);

    /// The sample the data registers hold, as a driver decodes it.
    fn output(regs: &RegFile) -> Self::Sample;

    /// Side effects of the master having read register `reg` (clearing a
    /// ready flag, locking the output). None by default.
    fn after_read(&mut self, _chip: &mut Chip<Self::Sample>, _reg: u8) {}

    /// Whether the device answers its address at `now` (false while it is
    /// re-initialising after a reset). Always by default.
    fn answers(&self, _now: Nanos) -> bool {
        true
    }
}

/// An emulated device on the bus: a [`RegisterDevice`] with its address,
/// register file, track and served log.
pub struct Emulated<D: RegisterDevice> {
    address: u8,
    chip: Chip<D::Sample>,
    served: Vec<Served<D::Sample>>,
    /// The current read transaction has logged its sample.
    served_this_read: bool,
    device: D,
    /// The register file and physics to come back with after an absence
    /// (taken when the faults are set).
    power_on: Option<Box<(RegFile, D)>>,
    /// Unplugged by an absent window: back in its power-on state once the
    /// window is over.
    unplugged: bool,
    /// A slow device: when the first NACKed START of the current attempt came.
    slow_since: Option<Nanos>,
    /// In a stuck or dropout window whose start the physics has been
    /// brought up to (the registers freeze as they were at the window's
    /// start, not at the last bus event before it).
    frozen: bool,
}

/// What the device does with a bus event, its faults considered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// Off the bus: NACK, reads 0xFF.
    Gone,
    /// Address ACKed, data NACKed, reads 0xFF.
    NackData,
    /// Registers frozen.
    Stuck,
    /// Physics stopped.
    Dropout,
    Normal,
}

impl<D: RegisterDevice> Emulated<D> {
    /// The device `device` at 7-bit `address`, with register file `regs`
    /// (already holding its power-on values) serving `track`.
    pub fn from_parts(address: u8, regs: RegFile, track: Track<D::Sample>, device: D) -> Self {
        Self {
            address,
            chip: Chip { regs, track, faults: DeviceFaults::default() },
            served: Vec::new(),
            served_this_read: false,
            device,
            power_on: None,
            unplugged: false,
            slow_since: None,
            frozen: false,
        }
    }

    /// The same device at another 7-bit address.
    pub fn with_address(mut self, address: u8) -> Self {
        self.address = address;
        self
    }

    /// Every sample served: one entry per read transaction that read
    /// [`RegisterDevice::DATA_START`], with the time of that byte.
    pub fn served(&self) -> &[Served<D::Sample>] {
        &self.served
    }

    /// The stored value of register `r` (after the device's pointer mask),
    /// as of the last bus activity (no side effects).
    pub fn reg(&self, r: u8) -> u8 {
        self.chip.regs.get(r & self.chip.regs.pointer_mask())
    }

    /// The register pointer, as of the last bus activity.
    pub fn pointer(&self) -> u8 {
        self.chip.regs.pointer()
    }

    /// Transaction and byte counters.
    pub fn stats(&self) -> DeviceStats {
        self.chip.regs.stats()
    }

    /// The track being served.
    pub fn track(&self) -> &Track<D::Sample> {
        &self.chip.track
    }

    /// The register map and physics.
    pub fn device(&self) -> &D {
        &self.device
    }

    /// The register map and physics, with the chip state it works on (for
    /// device-specific builders such as a BMP280's calibration).
    pub(crate) fn parts_mut(&mut self) -> (&mut D, &mut Chip<D::Sample>) {
        (&mut self.device, &mut self.chip)
    }

    /// Sets the device's fault timeline (replacing the one it had). A
    /// timeline with an absent window keeps the present state as the
    /// power-on state to come back in: set faults before the run. Errors
    /// name a kind the device cannot do.
    pub fn set_fault_windows(&mut self, windows: Vec<Window>) -> Result<(), String> {
        for w in &windows {
            match w.kind {
                crate::fault::Kind::Specific(s) if !D::SPECIFIC_FAULTS.contains(&s) => {
                    return Err(format!("{} has no {} fault", D::NAME, s.name()));
                }
                k if k.is_physical() && D::INPUT_AXES == 0 => {
                    return Err(format!("{} has no physical input for a {} fault", D::NAME, k.name()));
                }
                _ => {}
            }
        }
        let map = if windows.iter().any(|w| w.kind.is_physical()) { self.device.input_map() } else { None };
        self.chip.faults.set(windows, map);
        self.power_on = self.chip.faults.has_absent().then(|| Box::new((self.chip.regs.clone(), self.device.clone())));
        self.unplugged = false;
        self.slow_since = None;
        Ok(())
    }

    /// The device's fault timeline.
    pub fn fault_windows(&self) -> &[Window] {
        self.chip.faults.windows()
    }

    /// What the faults make of a bus event at `now`; plugs the device back
    /// in (power-on state) once an absence is over.
    fn mode(&mut self, now: Nanos) -> Mode {
        let a = self.chip.faults.active(now);
        if a.absent {
            self.unplugged = true;
            return Mode::Gone;
        }
        if std::mem::take(&mut self.unplugged) {
            if let Some(p) = &self.power_on {
                self.chip.regs.power_on(&p.0);
                self.device = p.1.clone();
            }
        }
        let mode = if a.silent {
            Mode::Gone
        } else if a.nack_data {
            Mode::NackData
        } else if a.stuck {
            Mode::Stuck
        } else if a.dropout {
            Mode::Dropout
        } else {
            Mode::Normal
        };
        let freezes = matches!(mode, Mode::Stuck | Mode::Dropout);
        if freezes && !self.frozen {
            // The physics runs lazily, at bus events: catch up to just
            // before the window's start, so the samples (and ready flags)
            // published between the last bus event and the window are
            // there, as on a part that froze at that instant.
            let start = self
                .chip
                .faults
                .windows()
                .iter()
                .filter(|w| matches!(w.kind, Kind::Stuck | Kind::Dropout) && w.active(now))
                .map(|w| w.start_ns)
                .min();
            if let Some(start) = start {
                self.device.update(&mut self.chip, start.saturating_sub(1));
            }
        }
        self.frozen = freezes;
        mode
    }

    /// Whether a START at `now` is NACKed by a nack or slow window.
    fn refuses_address(&mut self, now: Nanos) -> bool {
        let a = self.chip.faults.active(now);
        if a.nack {
            return true;
        }
        match a.slow {
            Some(delay) => {
                let since = *self.slow_since.get_or_insert(now);
                if now.saturating_sub(since) < delay {
                    return true;
                }
                self.slow_since = None;
                false
            }
            None => {
                self.slow_since = None;
                false
            }
        }
    }
}

impl<D: RegisterDevice> I2cDevice for Emulated<D> {
    fn name(&self) -> &'static str {
        D::NAME
    }

    fn address(&self) -> u8 {
        self.address
    }

    fn start(&mut self, read: bool, now: Nanos) -> bool {
        let mode = self.mode(now);
        if mode == Mode::Gone || self.refuses_address(now) || !self.device.answers(now) {
            return false;
        }
        self.chip.regs.start(read);
        self.served_this_read = false;
        if mode == Mode::Normal || mode == Mode::NackData {
            self.device.update(&mut self.chip, now);
        }
        true
    }

    fn write(&mut self, byte: u8, now: Nanos) -> bool {
        let mode = self.mode(now);
        if matches!(mode, Mode::Gone | Mode::NackData) || !self.device.answers(now) {
            return false;
        }
        let physics = mode == Mode::Normal;
        if physics {
            self.device.update(&mut self.chip, now);
        }
        if let Written::Data { reg, value } = self.chip.regs.write_byte(byte) {
            if mode != Mode::Stuck {
                self.device.write_reg(&mut self.chip, reg, value, now);
            }
            if physics {
                self.device.update(&mut self.chip, now);
            }
        }
        true
    }

    fn read(&mut self, _master_ack: bool, now: Nanos) -> u8 {
        let mode = self.mode(now);
        if matches!(mode, Mode::Gone | Mode::NackData) {
            return 0xFF;
        }
        if mode == Mode::Normal {
            self.device.update(&mut self.chip, now);
        }
        let r = self.chip.regs.pointer();
        if r == D::DATA_START && !self.served_this_read {
            self.served_this_read = true;
            self.served.push(Served { t_ns: now, sample: D::output(&self.chip.regs) });
        }
        let value = self.chip.regs.get(r);
        if mode != Mode::Stuck {
            self.device.after_read(&mut self.chip, r);
        }
        self.chip.regs.finish_read();
        value
    }

    fn stop(&mut self, now: Nanos) {
        let mode = self.mode(now);
        self.chip.regs.stop();
        if mode == Mode::Normal || mode == Mode::NackData {
            self.device.update(&mut self.chip, now);
        }
    }

    fn set_faults(&mut self, windows: Vec<Window>) -> Result<(), String> {
        self.set_fault_windows(windows)
    }

    fn faults(&self) -> &[Window] {
        self.fault_windows()
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn as_any_mut(&mut self) -> &mut dyn std::any::Any {
        self
    }
}
