//! Register-level emulation of the Honeywell **HMC5883L** magnetometer as
//! an I²C slave (SENSORS.md §5.1; bus rules §1).
//!
//! * Address 0x1E, fixed (§5.1.1). Identification 0x0A–0x0C = 'H' '4' '3'.
//! * CRA 0x00 (default 0x10), CRB 0x01 (0x20), MR 0x02 (0x01), data
//!   0x03–0x08 in register order X, Z, Y, each MSB first (§5.1.2, §5.1.4),
//!   SR 0x09 (bit 0 RDY, bit 1 LOCK). Everything else reads 0 and ignores
//!   writes; the data, SR and ID registers are read-only (§1.5).
//! * Pointer rule after each byte (⚠️ §5.1.6): after 0x08 go to 0x03, after
//!   any address ≥ 0x0C go to 0x00, otherwise + 1. So a 7-byte read from 0x03
//!   returns X, Z, Y and X MSB again. Writes use the same rule (❓: drivers
//!   only do single writes).
//! * **Data lock** (§5.1.5): once any data byte has been read, the output
//!   registers take no new measurement until all six have been read (tracked
//!   across transactions, e.g. DFRobot's 2-byte reads at 0x03, 0x07, 0x05),
//!   or CRA or MR is written. Measurements that complete while locked are
//!   lost. SR LOCK shows that state. The datasheet also sets LOCK when MR is
//!   read; that is not emulated (a driver polling MR for the end of a single
//!   measurement would otherwise lock out the very data it waits for).
//! * RDY is set when a measurement is placed in the output registers, and
//!   cleared once all six have been read or when a single measurement is
//!   started.
//! * Modes (MR bits 1:0, §5.1.3): **continuous** (00) measures every 1/DO
//!   (CRA bits 4:2: 0.75 … 75 Hz; the reserved 111 is taken as 75 Hz), the
//!   first measurement completing 6 ms after the write to MR or CRA that
//!   started or re-timed it (⚠️: the HMC5883L operational example waits
//!   6 ms; the older HMC5883 text says 2/fDO). **Single** (01) completes one
//!   measurement 6 ms after the write (§5.1.7), then MR reads idle: bits 1:0
//!   become 11, so 0x01 reads back 0x03 (⚠️ the one observation in §5.1.3).
//!   **Idle** (10, 11): no measurements. At power-on MR = 0x01 runs one
//!   measurement that completes at 56 ms (§5.1.7).
//! * A measurement completing at time t takes the track sample at t. Track
//!   counts are at the default gain (GN = 001, 1090 LSB/Ga); other CRB gains
//!   scale them by (LSB/Ga of the gain)/1090, rounded. "The very first
//!   measurement after a gain change maintains the same gain as the
//!   previous setting" (§5.1.3) is honoured. A value outside −2048…2047
//!   reads −4096 (0xF000), the overflow code (§5.1.4).
//! * Not emulated: averaging (MA), bias self-test (MS), the high-speed
//!   bit, noise.

use crate::device::{Chip, Emulated, RegisterDevice};
use crate::regs::{Protocol, RegFile, WriteMode};
use crate::{events_by, ms, MagSample, Nanos, Track};

/// The HMC5883L's fixed 7-bit address.
pub const DEFAULT_ADDRESS: u8 = 0x1E;

/// Register addresses (SENSORS.md §5.1.2).
pub mod reg {
    pub const CRA: u8 = 0x00;
    pub const CRB: u8 = 0x01;
    pub const MR: u8 = 0x02;
    pub const DATA_X_MSB: u8 = 0x03;
    pub const DATA_Z_MSB: u8 = 0x05;
    pub const DATA_Y_MSB: u8 = 0x07;
    pub const DATA_Y_LSB: u8 = 0x08;
    pub const SR: u8 = 0x09;
    pub const IRA: u8 = 0x0A;
    pub const IRB: u8 = 0x0B;
    pub const IRC: u8 = 0x0C;
}

/// SR RDY bit.
pub const SR_RDY: u8 = 0x01;
/// SR LOCK bit.
pub const SR_LOCK: u8 = 0x02;
/// The value a register holds after an overflow.
pub const OVERFLOW: i16 = -4096;
/// LSB per gauss for each CRB gain code GN (§5.1.3).
pub const GAIN_LSB_PER_GAUSS: [i32; 8] = [1370, 1090, 820, 660, 440, 390, 330, 230];
/// The gain the track's counts are at (GN = 001).
pub const TRACK_GAIN: u8 = 1;
/// Time from a trigger to a completed measurement (single mode, and the
/// first one in continuous mode).
pub const MEASUREMENT_NS: Nanos = ms(6);
/// When the power-on single measurement completes.
pub const POWER_ON_MEASUREMENT_NS: Nanos = ms(56);
/// All six data bytes read.
const ALL_READ: u8 = 0x3F;

/// Continuous-mode period for a CRA value (DO bits 4:2).
pub fn period_ns(cra: u8) -> Nanos {
    const PERIODS: [Nanos; 8] =
        [1_333_333_333, 666_666_667, 333_333_333, 133_333_333, 66_666_667, 33_333_333, 13_333_333, 13_333_333];
    PERIODS[usize::from((cra >> 2) & 0x07)]
}

/// One axis as the device reports it: `counts` at the track gain, scaled to
/// gain code `gn`, or [`OVERFLOW`] outside −2048…2047.
pub fn scale_axis(counts: i16, gn: u8) -> i16 {
    let gain = GAIN_LSB_PER_GAUSS[usize::from(gn & 0x07)];
    let base = GAIN_LSB_PER_GAUSS[usize::from(TRACK_GAIN)];
    let num = i32::from(counts) * gain;
    let half = if num < 0 { -base / 2 } else { base / 2 };
    let v = (num + half) / base;
    if (-2048..=2047).contains(&v) {
        v as i16
    } else {
        OVERFLOW
    }
}

/// The HMC5883L's increment rule (§5.1.6).
fn next_pointer(r: u8) -> u8 {
    match r {
        reg::DATA_Y_LSB => reg::DATA_X_MSB,
        reg::IRC..=u8::MAX => 0,
        _ => r + 1,
    }
}

/// The emulated HMC5883L (its register map and physics on the device base).
/// [`Emulated::with_address`] moves it (the real part's address is fixed;
/// for wiring experiments only).
pub type Hmc5883l = Emulated<Hmc5883lModel>;

/// The HMC5883L's register map and physics.
#[derive(Debug, Clone)]
pub struct Hmc5883lModel {
    /// Time of the write to MR/CRA that (re)started the continuous schedule.
    anchor: Nanos,
    /// Measurements up to this time have been looked at.
    checked_until: Nanos,
    /// Completion time of a pending single measurement.
    single_due: Option<Nanos>,
    /// Data bytes read since the output was last unlocked (bit i = register 3 + i).
    read_mask: u8,
    ready: bool,
    /// Gain code the next measurement uses.
    gain: u8,
    /// A gain written to CRB, effective from the second measurement after.
    gain_pending: Option<u8>,
}

impl Hmc5883l {
    /// An HMC5883L at 0x1E serving `track`, in its power-on state.
    pub fn new(track: Track<MagSample>) -> Self {
        let protocol = Protocol { write_mode: WriteMode::Sequential, pointer_mask: 0xFF, next: next_pointer };
        let mut regs = RegFile::new(protocol);
        regs.set(reg::CRA, 0x10);
        regs.set(reg::CRB, 0x20);
        regs.set(reg::MR, 0x01);
        regs.set(reg::IRA, b'H');
        regs.set(reg::IRB, b'4');
        regs.set(reg::IRC, b'3');
        let model = Hmc5883lModel {
            anchor: 0,
            checked_until: 0,
            single_due: Some(POWER_ON_MEASUREMENT_NS),
            read_mask: 0,
            ready: false,
            gain: TRACK_GAIN,
            gain_pending: None,
        };
        Emulated::from_parts(DEFAULT_ADDRESS, regs, track, model)
    }
}

impl Hmc5883lModel {
    fn locked(&self) -> bool {
        self.read_mask != 0
    }

    /// `count` measurements completed, the last one at `t`.
    fn measured(&mut self, chip: &mut Chip<MagSample>, t: Nanos, count: u64) {
        let gain = match self.gain_pending.take() {
            Some(new) if count >= 2 => {
                self.gain = new;
                new
            }
            Some(new) => std::mem::replace(&mut self.gain, new),
            None => self.gain,
        };
        if self.locked() {
            return;
        }
        let s = if chip.specific(crate::fault::Specific::Overflow, t) {
            [OVERFLOW; 3]
        } else {
            chip.input_at(t).raw.map(|v| scale_axis(v, gain))
        };
        for (r, v) in [(reg::DATA_X_MSB, s[0]), (reg::DATA_Z_MSB, s[2]), (reg::DATA_Y_MSB, s[1])] {
            chip.regs.set_be16(r, v as u16);
        }
        self.ready = true;
    }

    fn set_sr(&self, regs: &mut RegFile) {
        let rdy = if self.ready { SR_RDY } else { 0 };
        let lock = if self.locked() { SR_LOCK } else { 0 };
        regs.set(reg::SR, rdy | lock);
    }

    /// A write to MR or CRA: unlock and restart the measurement schedule.
    fn retime(&mut self, now: Nanos) {
        self.read_mask = 0;
        self.anchor = now;
        self.checked_until = now;
    }
}

impl RegisterDevice for Hmc5883lModel {
    type Sample = MagSample;
    const NAME: &'static str = "hmc5883l";
    const INPUT_UNIT: &'static str = "Ga";
    const INPUT_AXES: usize = 3;
    const SPECIFIC_FAULTS: &'static [crate::fault::Specific] = &[crate::fault::Specific::Overflow];

    /// The track's counts at the track gain (GAIN_LSB_PER_GAUSS[TRACK_GAIN] per gauss).
    fn input_map(&self) -> Option<crate::fault::InputMap<MagSample>> {
        let per_ga = f64::from(GAIN_LSB_PER_GAUSS[usize::from(TRACK_GAIN)]);
        Some(std::sync::Arc::new(move |s: MagSample, d: [f64; 3]| MagSample {
            raw: [0, 1, 2].map(|i| crate::fault::add_counts(s.raw[i], d[i], per_ga)),
        }))
    }
    const DATA_START: u8 = reg::DATA_X_MSB;

    /// The x, y, z counts the data registers hold.
    fn output(regs: &RegFile) -> MagSample {
        let word = |r: u8| regs.get_be16(r) as i16;
        MagSample { raw: [word(reg::DATA_X_MSB), word(reg::DATA_Y_MSB), word(reg::DATA_Z_MSB)] }
    }

    fn update(&mut self, chip: &mut Chip<MagSample>, now: Nanos) {
        let mr = chip.regs.get(reg::MR);
        match mr & 0x03 {
            0 => {
                let first = self.anchor.saturating_add(MEASUREMENT_NS);
                let period = period_ns(chip.regs.get(reg::CRA));
                let (before, after) = (events_by(first, period, self.checked_until), events_by(first, period, now));
                if after > before {
                    let t = first.saturating_add((after - 1).saturating_mul(period));
                    self.measured(chip, t, after - before);
                }
            }
            1 => {
                if let Some(due) = self.single_due.filter(|&due| due <= now) {
                    self.single_due = None;
                    self.measured(chip, due, 1);
                    chip.regs.set(reg::MR, mr | 0x03);
                }
            }
            _ => {}
        }
        self.checked_until = self.checked_until.max(now);
        self.set_sr(&mut chip.regs);
    }

    fn write_reg(&mut self, chip: &mut Chip<MagSample>, r: u8, value: u8, now: Nanos) {
        let regs = &mut chip.regs;
        match r {
            reg::CRA => {
                regs.set(r, value & 0x7F);
                self.retime(now);
            }
            reg::CRB => {
                regs.set(r, value & 0xE0);
                self.gain_pending = Some(value >> 5);
            }
            reg::MR => {
                regs.set(r, value & 0x83);
                self.retime(now);
                if value & 0x03 == 0x01 {
                    self.single_due = Some(now.saturating_add(MEASUREMENT_NS));
                    self.ready = false;
                } else {
                    self.single_due = None;
                }
            }
            _ => {}
        }
    }

    /// Reading a data register marks it read; once all six are, the output unlocks.
    fn after_read(&mut self, chip: &mut Chip<MagSample>, r: u8) {
        if (reg::DATA_X_MSB..=reg::DATA_Y_LSB).contains(&r) {
            self.read_mask |= 1 << (r - reg::DATA_X_MSB);
            if self.read_mask == ALL_READ {
                self.read_mask = 0;
                self.ready = false;
            }
            self.set_sr(&mut chip.regs);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;
    use crate::{Bus, Fault, Served};

    const A: u8 = DEFAULT_ADDRESS;

    fn mag(x: i16, y: i16, z: i16) -> MagSample {
        MagSample { raw: [x, y, z] }
    }

    fn bus_with(track: Track<MagSample>) -> Bus {
        let mut bus = Bus::new();
        bus.attach(Hmc5883l::new(track));
        bus
    }

    fn dev(bus: &Bus) -> &Hmc5883l {
        bus.device::<Hmc5883l>().expect("hmc5883l attached")
    }

    /// The PODA firmware's init: ID check, CRA 0x18 (75 Hz), CRB 0x20, MR 0x00.
    fn firmware_init(bus: &mut Bus, t: Nanos) {
        assert_eq!(read_regs(bus, A, reg::IRA, 3, t), b"H43".to_vec());
        assert!(write_regs(bus, A, reg::CRA, &[0x18], t));
        assert!(write_regs(bus, A, reg::CRB, &[0x20], t));
        assert!(write_regs(bus, A, reg::MR, &[0x00], t));
    }

    fn read6(bus: &mut Bus, t: Nanos) -> [i16; 3] {
        let b = read_regs(bus, A, reg::DATA_X_MSB, 6, t);
        let w = |i: usize| i16::from_be_bytes([b[i], b[i + 1]]);
        [w(0), w(4), w(2)] // x, y, z
    }

    #[test]
    fn identity_and_defaults() {
        let mut bus = bus_with(Track::constant(mag(0, 0, 0)));
        assert_eq!(read_regs(&mut bus, A, reg::CRA, 3, 0), vec![0x10, 0x20, 0x01]);
        assert_eq!(read_regs(&mut bus, A, reg::IRA, 3, 0), vec![0x48, 0x34, 0x33]);
        // Linux HMC5843 reads 6 bytes from 0x0A: after 0x0C the pointer goes to 0x00.
        assert_eq!(read_regs(&mut bus, A, reg::IRA, 6, 0), vec![b'H', b'4', b'3', 0x10, 0x20, 0x01]);
        assert_eq!(read_regs(&mut bus, A, reg::SR, 1, 0), vec![0]);
        assert_eq!(read_regs(&mut bus, A, 0x20, 2, 0), vec![0, 0x10], "≥ 0x0C wraps to 0x00");
        write_regs(&mut bus, A, reg::IRA, &[0x00], 0);
        assert_eq!(read_regs(&mut bus, A, reg::IRA, 1, 0), vec![b'H']);
        assert!(probe(&mut bus, A, 0));
    }

    #[test]
    fn power_on_single_measurement() {
        let mut bus = bus_with(Track::constant(mag(545, -100, 7)));
        assert_eq!(read_regs(&mut bus, A, reg::MR, 1, ms(55)), vec![0x01]);
        assert_eq!(read6(&mut bus, ms(55)), [0, 0, 0]);
        assert_eq!(read_regs(&mut bus, A, reg::MR, 1, ms(56)), vec![0x03], "idle after the measurement");
        assert_eq!(read_regs(&mut bus, A, reg::SR, 1, ms(56)), vec![SR_RDY]);
        // 0.5 Ga at the default gain is 545: bytes 02 21 (§5.1.4).
        assert_eq!(read_regs(&mut bus, A, reg::DATA_X_MSB, 2, ms(57)), vec![0x02, 0x21]);
        assert_eq!(read_regs(&mut bus, A, reg::SR, 1, ms(57)), vec![SR_RDY | SR_LOCK]);
    }

    #[test]
    fn seven_byte_read_wraps_to_x() {
        let mut bus = bus_with(Track::constant(mag(0x0102, 0x0506, 0x0304)));
        firmware_init(&mut bus, 0);
        let b = read_regs(&mut bus, A, reg::DATA_X_MSB, 7, ms(10));
        assert_eq!(b, vec![0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x01]);
        // Another read without re-pointing continues at X LSB.
        assert_eq!(read_raw(&mut bus, A, 1, ms(10)), vec![0x02]);
        assert_eq!(dev(&bus).served(), &[Served { t_ns: ms(10), sample: mag(0x0102, 0x0506, 0x0304) }]);
    }

    #[test]
    fn continuous_mode_and_lock_across_transactions() {
        let track =
            Track::new(vec![(0, mag(1, 1, 1)), (ms(15), mag(2, 2, 2)), (ms(30), mag(3, 3, 3))]).expect("valid track");
        let mut bus = bus_with(track);
        firmware_init(&mut bus, 0); // continuous, 75 Hz: at 6 ms, 19.33 ms, 32.67 ms …
        assert_eq!(read_regs(&mut bus, A, reg::SR, 1, ms(5)), vec![0]);
        assert_eq!(read6(&mut bus, ms(7)), [1, 1, 1]);
        assert_eq!(read6(&mut bus, ms(20)), [2, 2, 2]);
        // DFRobot-style: X, then Y, then Z in separate 2-byte reads. After
        // the X read the output is locked, so the 32.67 ms measurement is lost.
        assert_eq!(read_regs(&mut bus, A, reg::DATA_X_MSB, 2, ms(21)), vec![0, 2]);
        assert_eq!(read_regs(&mut bus, A, reg::SR, 1, ms(21)), vec![SR_LOCK], "RDY cleared by the read at 20 ms");
        assert_eq!(read_regs(&mut bus, A, reg::DATA_Y_MSB, 2, ms(33)), vec![0, 2]);
        assert_eq!(read_regs(&mut bus, A, reg::DATA_Z_MSB, 2, ms(34)), vec![0, 2]);
        assert_eq!(read_regs(&mut bus, A, reg::SR, 1, ms(34)), vec![0], "unlocked, not ready");
        // Next measurement at 46 ms.
        assert_eq!(read6(&mut bus, ms(45)), [2, 2, 2]);
        assert_eq!(read6(&mut bus, ms(47)), [3, 3, 3]);
        // Writing MR unlocks.
        read_regs(&mut bus, A, reg::DATA_X_MSB, 1, ms(50));
        assert_eq!(dev(&bus).reg(reg::SR) & SR_LOCK, SR_LOCK);
        write_regs(&mut bus, A, reg::MR, &[0x00], ms(51));
        assert_eq!(dev(&bus).reg(reg::SR) & SR_LOCK, 0);
        let served: Vec<_> = dev(&bus).served().iter().map(|s| s.sample.raw[0]).collect();
        assert_eq!(served, vec![1, 2, 2, 2, 3, 3]);
    }

    #[test]
    fn single_mode_then_idle() {
        let track = Track::new(vec![(0, mag(1, 2, 3)), (ms(105), mag(4, 5, 6))]).expect("valid track");
        let mut bus = bus_with(track);
        write_regs(&mut bus, A, reg::MR, &[0x01], ms(100));
        assert_eq!(read_regs(&mut bus, A, reg::SR, 1, ms(105)), vec![0]);
        assert_eq!(read_regs(&mut bus, A, reg::MR, 1, ms(105)), vec![0x01]);
        assert_eq!(read_regs(&mut bus, A, reg::SR, 1, ms(106)), vec![SR_RDY]);
        assert_eq!(read_regs(&mut bus, A, reg::MR, 1, ms(106)), vec![0x03]);
        assert_eq!(read6(&mut bus, ms(200)), [4, 5, 6]);
        // Idle: no more measurements.
        write_regs(&mut bus, A, reg::MR, &[0x02], ms(201));
        assert_eq!(read_regs(&mut bus, A, reg::SR, 1, ms(500)), vec![0]);
    }

    #[test]
    fn gain_and_overflow() {
        assert_eq!(scale_axis(545, 1), 545);
        assert_eq!(scale_axis(1090, 7), 230);
        assert_eq!(scale_axis(-1090, 4), -440);
        assert_eq!(scale_axis(2047, 1), 2047);
        assert_eq!(scale_axis(2048, 1), OVERFLOW);
        assert_eq!(scale_axis(-2049, 1), OVERFLOW);
        assert_eq!(scale_axis(-2048, 1), -2048);
        assert_eq!(scale_axis(2000, 0), OVERFLOW); // 2515 at 1370 LSB/Ga
        assert_eq!(scale_axis(i16::MIN, 0), OVERFLOW);

        let mut bus = bus_with(Track::constant(mag(1090, -3000, 0)));
        firmware_init(&mut bus, 0);
        let b = read_regs(&mut bus, A, reg::DATA_X_MSB, 6, ms(7));
        assert_eq!(b, vec![0x04, 0x42, 0x00, 0x00, 0xF0, 0x00]);
        // CRB = 0xE0 (±8.1 Ga): the first measurement after keeps the old gain.
        write_regs(&mut bus, A, reg::CRB, &[0xE0], ms(8));
        assert_eq!(read_regs(&mut bus, A, reg::CRB, 1, ms(8)), vec![0xE0]);
        assert_eq!(read6(&mut bus, ms(20)), [1090, OVERFLOW, 0]);
        assert_eq!(read6(&mut bus, ms(33)), [230, -633, 0]);
    }

    #[test]
    fn adafruit_and_datasheet_init_sequences() {
        // Adafruit: MR 0x00 then CRB 0x20, CRA left at 15 Hz.
        let mut bus = bus_with(Track::constant(mag(10, 20, 30)));
        write_regs(&mut bus, A, reg::MR, &[0x00], 0);
        write_regs(&mut bus, A, reg::CRB, &[0x20], 0);
        assert_eq!(read6(&mut bus, ms(6)), [10, 20, 30]);
        // Datasheet continuous loop: CRA 0x70, CRB 0xA0 (390 LSB/Ga), MR 0x00.
        let mut bus = bus_with(Track::constant(mag(1090, 0, -1090)));
        write_regs(&mut bus, A, reg::CRA, &[0x70], 0);
        write_regs(&mut bus, A, reg::CRB, &[0xA0], 0);
        write_regs(&mut bus, A, reg::MR, &[0x00], 0);
        assert_eq!(read_regs(&mut bus, A, reg::CRA, 1, 0), vec![0x70]);
        assert_eq!(read6(&mut bus, ms(6)), [1090, 0, -1090], "first measurement, old gain");
        assert_eq!(read6(&mut bus, ms(6) + period_ns(0x70)), [390, 0, -390]);
    }

    #[test]
    fn nack_when_faulted() {
        let mut bus = bus_with(Track::constant(mag(0, 0, 0)));
        assert!(!probe(&mut bus, 0x1F, 0));
        bus.set_fault("hmc5883l", Fault::SilentFrom(0));
        assert!(!probe(&mut bus, A, 0));
        assert_eq!(read_regs(&mut bus, A, reg::IRA, 3, 0), vec![0xFF; 3]);
    }
}
