//! A shared register model for the emulated devices: a 256-byte register
//! file and a register pointer, with the "first written byte sets the
//! pointer" protocol every device here uses (SENSORS.md §1.2–§1.5, §8
//! "Generic I²C slave core").
//!
//! * The first byte of a write transaction sets the pointer; later bytes are
//!   data for the register the pointer names, and the pointer then moves on
//!   by the device's increment rule ([`Protocol::next`]). The BMP280 instead
//!   takes (register, data) pairs ([`WriteMode::Pairs`], SENSORS.md §6.5).
//! * A zero-length write (START then STOP with no byte, the "probe" of
//!   SENSORS.md §1.2) is ACKed and leaves the pointer alone.
//! * The pointer survives STOP and repeated START (SENSORS.md §1.3).
//! * Every read returns the register the pointer names and then moves the
//!   pointer on by the same increment rule.
//!
//! The register file only stores bytes. What a register means, which ones
//! are writable and what a read or write sets off is up to each device:
//! [`RegFile::write_byte`] tells the device which register a data byte is
//! for, and the device decides whether to store it. Unimplemented registers
//! stay 0x00 and devices ignore writes to them (SENSORS.md §1.5).

/// How the data bytes of a write transaction are laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WriteMode {
    /// `[reg, d0, d1, …]`: the first byte sets the pointer, every later byte
    /// is data, and the pointer moves on after each one.
    Sequential,
    /// `[reg, d, reg, d, …]`: (register, data) pairs, no auto-increment on
    /// writes (BMP280, SENSORS.md §6.5).
    Pairs,
}

/// A device's pointer protocol.
#[derive(Debug, Clone, Copy)]
pub struct Protocol {
    /// Layout of write transactions.
    pub write_mode: WriteMode,
    /// Bits of a pointer byte that form the register address (the LIDAR-Lite
    /// uses bit 7 as an auto-increment flag and masks it off, SENSORS.md §7.4).
    pub pointer_mask: u8,
    /// Where the pointer goes after a register has been read or written.
    pub next: fn(u8) -> u8,
}

impl Protocol {
    /// Sequential writes, all eight pointer bits, pointer + 1 (wrapping)
    /// after every byte.
    pub const fn sequential() -> Self {
        Self { write_mode: WriteMode::Sequential, pointer_mask: 0xFF, next: next_wrapping }
    }
}

/// The plain increment rule: the next register, 0xFF wrapping to 0x00.
pub fn next_wrapping(r: u8) -> u8 {
    r.wrapping_add(1)
}

/// What a written data byte turned out to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Written {
    /// The byte set the register pointer (already done).
    Pointer(u8),
    /// The byte is data for register `reg`; the device decides whether to
    /// store it (the pointer has already moved on where the protocol says so).
    Data { reg: u8, value: u8 },
}

/// How many transactions and bytes a device has seen.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DeviceStats {
    /// Read transactions (SLA+R ACKed by the device).
    pub read_transactions: u64,
    /// Write transactions, zero-length probes included (SLA+W ACKed).
    pub write_transactions: u64,
    /// Data bytes the master read.
    pub bytes_read: u64,
    /// Data bytes the master wrote.
    pub bytes_written: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Between transactions (after STOP, or before the first START).
    Idle,
    /// In a write transaction that has carried `bytes` data bytes so far.
    Write { bytes: u64 },
    /// In a read transaction that has returned `bytes` data bytes so far.
    Read { bytes: u64 },
}

/// A 256-byte register file, the register pointer and the transaction state.
#[derive(Debug, Clone)]
pub struct RegFile {
    bytes: [u8; 256],
    pointer: u8,
    protocol: Protocol,
    phase: Phase,
    stats: DeviceStats,
}

impl RegFile {
    /// All registers 0x00, pointer at 0x00, between transactions.
    pub fn new(protocol: Protocol) -> Self {
        Self { bytes: [0; 256], pointer: 0, protocol, phase: Phase::Idle, stats: DeviceStats::default() }
    }

    /// The stored value of register `r` (no side effects).
    pub fn get(&self, r: u8) -> u8 {
        self.bytes[usize::from(r)]
    }

    /// Stores `value` in register `r`.
    pub fn set(&mut self, r: u8, value: u8) {
        self.bytes[usize::from(r)] = value;
    }

    /// A big-endian 16-bit value from registers `r` and `r + 1`.
    pub fn get_be16(&self, r: u8) -> u16 {
        u16::from_be_bytes([self.get(r), self.get(r.wrapping_add(1))])
    }

    /// Stores a 16-bit value big-endian in registers `r` and `r + 1`.
    pub fn set_be16(&mut self, r: u8, value: u16) {
        let [hi, lo] = value.to_be_bytes();
        self.set(r, hi);
        self.set(r.wrapping_add(1), lo);
    }

    /// The bits of a pointer byte that form the register address.
    pub fn pointer_mask(&self) -> u8 {
        self.protocol.pointer_mask
    }

    /// The register pointer.
    pub fn pointer(&self) -> u8 {
        self.pointer
    }

    /// Moves the register pointer (device-side, e.g. on a reset).
    pub fn set_pointer(&mut self, r: u8) {
        self.pointer = r;
    }

    /// Power on again from `power_on` (registers, pointer, between
    /// transactions); the counters go on counting.
    pub fn power_on(&mut self, power_on: &RegFile) {
        let stats = self.stats;
        *self = power_on.clone();
        self.phase = Phase::Idle;
        self.stats = stats;
    }

    /// The counters.
    pub fn stats(&self) -> DeviceStats {
        self.stats
    }

    /// SLA+R or SLA+W addressed to the device (START or repeated START):
    /// begins a transaction; the pointer is kept.
    pub fn start(&mut self, read: bool) {
        if read {
            self.stats.read_transactions += 1;
            self.phase = Phase::Read { bytes: 0 };
        } else {
            self.stats.write_transactions += 1;
            self.phase = Phase::Write { bytes: 0 };
        }
    }

    /// STOP: ends the transaction; the pointer is kept.
    pub fn stop(&mut self) {
        self.phase = Phase::Idle;
    }

    /// Whether the next byte read is the first of a read transaction.
    pub fn at_first_read(&self) -> bool {
        !matches!(self.phase, Phase::Read { bytes: 1.. })
    }

    /// Whether a read burst is under way (at least one byte of the current
    /// read transaction has been returned): devices hold their output
    /// registers still until it ends, so a burst reads one coherent sample.
    pub fn in_read_burst(&self) -> bool {
        matches!(self.phase, Phase::Read { bytes: 1.. })
    }

    /// Classifies a byte the master wrote, sets the pointer or moves it on,
    /// and says which register a data byte is for.
    pub fn write_byte(&mut self, byte: u8) -> Written {
        self.stats.bytes_written += 1;
        let index = match self.phase {
            Phase::Write { bytes } => bytes,
            // A data byte with no SLA+W before it cannot happen on a real bus;
            // take it as the first byte of a write.
            Phase::Idle | Phase::Read { .. } => 0,
        };
        self.phase = Phase::Write { bytes: index.saturating_add(1) };
        let is_pointer = match self.protocol.write_mode {
            WriteMode::Sequential => index == 0,
            WriteMode::Pairs => index % 2 == 0,
        };
        if is_pointer {
            self.pointer = byte & self.protocol.pointer_mask;
            Written::Pointer(self.pointer)
        } else {
            let reg = self.pointer;
            if self.protocol.write_mode == WriteMode::Sequential {
                self.pointer = (self.protocol.next)(reg);
            }
            Written::Data { reg, value: byte }
        }
    }

    /// Called by the device after it has produced the byte for a read of
    /// the register at the pointer: counts it and moves the pointer on.
    pub fn finish_read(&mut self) {
        self.stats.bytes_read += 1;
        let bytes = match self.phase {
            Phase::Read { bytes } => bytes,
            Phase::Idle | Phase::Write { .. } => 0,
        };
        self.phase = Phase::Read { bytes: bytes.saturating_add(1) };
        self.pointer = (self.protocol.next)(self.pointer);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequential_pointer_and_data() {
        let mut r = RegFile::new(Protocol::sequential());
        r.start(false);
        assert_eq!(r.write_byte(0x10), Written::Pointer(0x10));
        assert_eq!(r.write_byte(0xAA), Written::Data { reg: 0x10, value: 0xAA });
        assert_eq!(r.write_byte(0xBB), Written::Data { reg: 0x11, value: 0xBB });
        r.stop();
        assert_eq!(r.pointer(), 0x12);
        // A probe leaves the pointer alone.
        r.start(false);
        r.stop();
        assert_eq!(r.pointer(), 0x12);
        r.start(true);
        assert!(r.at_first_read());
        r.finish_read();
        assert!(r.in_read_burst());
        r.start(true); // repeated start
        assert!(r.at_first_read());
        assert_eq!(r.pointer(), 0x13);
        assert_eq!(
            r.stats(),
            DeviceStats { read_transactions: 2, write_transactions: 2, bytes_read: 1, bytes_written: 3 }
        );
    }

    #[test]
    fn pairs_and_mask() {
        let mut r = RegFile::new(Protocol { write_mode: WriteMode::Pairs, pointer_mask: 0x7F, next: next_wrapping });
        r.start(false);
        assert_eq!(r.write_byte(0xF4), Written::Pointer(0x74));
        assert_eq!(r.write_byte(1), Written::Data { reg: 0x74, value: 1 });
        assert_eq!(r.write_byte(0x75), Written::Pointer(0x75));
        assert_eq!(r.write_byte(2), Written::Data { reg: 0x75, value: 2 });
        assert_eq!(r.pointer(), 0x75);
    }
}
