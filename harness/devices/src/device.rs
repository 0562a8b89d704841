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
//! * A read byte: the physics is brought up to date; the first byte of a
//!   read transaction that starts at [`RegisterDevice::DATA_START`] logs the
//!   sample the data registers hold; the byte at the pointer is returned,
//!   [`RegisterDevice::after_read`] applies its side effects, and the pointer
//!   moves on by the device's rule.
//! * STOP: the transaction ends; the physics is brought up to date (a
//!   measurement held back during a read burst is published).

use crate::regs::{DeviceStats, RegFile, Written};
use crate::{I2cDevice, Nanos, Served, Track};

/// The state the device base owns and lends to the physics: the register
/// file and the track being served.
#[derive(Debug, Clone)]
pub struct Chip<S> {
    pub regs: RegFile,
    pub track: Track<S>,
}

/// A device's register map and physics: everything that differs from one
/// emulated part to the next. See the module documentation for when each
/// method is called.
pub trait RegisterDevice: Send + 'static {
    /// What one entry of the served log holds (the decoded data registers).
    type Sample: Copy + Send + 'static;
    /// Short name, e.g. "adxl345" (the name faults and reports use).
    const NAME: &'static str;
    /// The register at which a read transaction counts as reading a sample
    /// (the first data register, after the pointer mask).
    const DATA_START: u8;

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
    device: D,
}

impl<D: RegisterDevice> Emulated<D> {
    /// The device `device` at 7-bit `address`, with register file `regs`
    /// (already holding its power-on values) serving `track`.
    pub fn from_parts(address: u8, regs: RegFile, track: Track<D::Sample>, device: D) -> Self {
        Self { address, chip: Chip { regs, track }, served: Vec::new(), device }
    }

    /// The same device at another 7-bit address.
    pub fn with_address(mut self, address: u8) -> Self {
        self.address = address;
        self
    }

    /// Every sample served: one entry per read transaction that started at
    /// [`RegisterDevice::DATA_START`], with the time the read began.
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
}

impl<D: RegisterDevice> I2cDevice for Emulated<D> {
    fn name(&self) -> &'static str {
        D::NAME
    }

    fn address(&self) -> u8 {
        self.address
    }

    fn start(&mut self, read: bool, now: Nanos) -> bool {
        if !self.device.answers(now) {
            return false;
        }
        self.chip.regs.start(read);
        self.device.update(&mut self.chip, now);
        true
    }

    fn write(&mut self, byte: u8, now: Nanos) -> bool {
        if !self.device.answers(now) {
            return false;
        }
        self.device.update(&mut self.chip, now);
        if let Written::Data { reg, value } = self.chip.regs.write_byte(byte) {
            self.device.write_reg(&mut self.chip, reg, value, now);
            self.device.update(&mut self.chip, now);
        }
        true
    }

    fn read(&mut self, _master_ack: bool, now: Nanos) -> u8 {
        self.device.update(&mut self.chip, now);
        let r = self.chip.regs.pointer();
        if self.chip.regs.at_first_read() && r == D::DATA_START {
            self.served.push(Served { t_ns: now, sample: D::output(&self.chip.regs) });
        }
        let value = self.chip.regs.get(r);
        self.device.after_read(&mut self.chip, r);
        self.chip.regs.finish_read();
        value
    }

    fn stop(&mut self, now: Nanos) {
        self.chip.regs.stop();
        self.device.update(&mut self.chip, now);
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn as_any_mut(&mut self) -> &mut dyn std::any::Any {
        self
    }
}
