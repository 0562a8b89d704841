//! Register-level emulation of the Analog Devices **ADXL345** accelerometer
//! as an I²C slave (SENSORS.md §3; bus rules §1).
//!
//! * Address 0x53 (SDO low, as on the SEN0140), 0x1D with
//!   [`Adxl345::with_address`] (§3.1). DEVID 0x00 = 0xE5.
//! * Register map and reset values of §3.2: BW_RATE 0x2C = 0x0A,
//!   POWER_CTL 0x2D = 0x00 (standby), DATA_FORMAT 0x31 = 0x00, the tap /
//!   activity / free-fall / FIFO registers stored as plain read/write bytes
//!   (their functions are not emulated). Reserved 0x01–0x1C and everything
//!   past 0x39 read 0x00 and ignore writes (§1.5). Read-only registers
//!   (DEVID, ACT_TAP_STATUS, INT_SOURCE, DATAx, FIFO_STATUS) ignore writes.
//! * The pointer auto-increments (wrapping) on reads and writes (§1.4).
//! * Data 0x32–0x37: X0 X1 Y0 Y1 Z0 Z1, 16-bit two's complement, LSB first
//!   (§3.4). The track holds full-resolution counts (3.9 mg/LSB, about
//!   256 LSB/g). The output applies, in this order:
//!   1. the offset registers OFSX/OFSY/OFSZ (15.6 mg/LSB = 4 counts, ⚠️ §3.2);
//!   2. DATA_FORMAT (§3.3): FULL_RES = 1 keeps 3.9 mg/LSB and clips to
//!      −256·g…256·g − 1 (±2 g → −512…511, ±16 g → −4096…4095);
//!      FULL_RES = 0 (10-bit) divides by 2^range (arithmetic shift: ±2 g
//!      256 LSB/g, ±4 g 128, ±8 g 64, ±16 g 32) and clips to −512…511;
//!   3. Justify = 1 left-justifies (MSB at bit 15: the value shifted left by
//!      16 − bits, bits = 10 in 10-bit mode, 10 + range at full resolution).
//! * Standby (POWER_CTL Measure bit 3 = 0): the data registers read 0
//!   (❓ §3.9, chosen: zero rather than hold).
//! * DATA_READY (INT_SOURCE bit 7, §3.6) is set, while measuring, when a new
//!   sample is available since the data registers were last read: a new
//!   track sample, or a tick of the output data rate from BW_RATE (anchored
//!   when Measure is set or BW_RATE is written), so a driver that polls
//!   DATA_READY (salvato, §3.6) sees it at the ODR even on a constant track.
//!   Reading any data register clears it, but for a sample that came during
//!   the read's burst (the held registers do not show it yet: it is the
//!   next read's). INT_SOURCE also holds the
//!   Watermark bit 1 at its documented reset value (0x02, ❓ §3.2): the
//!   FIFO, Overrun and tap/activity interrupts are not emulated.
//! * The output follows the track sample-and-hold at the time of the read;
//!   the data registers are held still from the first byte of a read
//!   transaction to its end, so a 6-byte burst is one coherent sample (§3.5).
//!   Not emulated: low-power mode noise, Sleep/AUTO_SLEEP rate changes, the
//!   always-zero LSB at 3200/1600 Hz, self-test.

use crate::device::{Chip, Emulated, RegisterDevice};
use crate::fault::{add_counts, InputMap, Specific};
use crate::regs::{Protocol, RegFile};
use crate::{periods_elapsed, AccelSample, Nanos, Track};

/// 7-bit address with SDO/ALT ADDRESS low (the SEN0140 strapping).
pub const DEFAULT_ADDRESS: u8 = 0x53;
/// 7-bit address with SDO/ALT ADDRESS high.
pub const ALT_ADDRESS: u8 = 0x1D;

/// Register addresses (SENSORS.md §3.2).
pub mod reg {
    pub const DEVID: u8 = 0x00;
    pub const THRESH_TAP: u8 = 0x1D;
    pub const OFSX: u8 = 0x1E;
    pub const OFSY: u8 = 0x1F;
    pub const OFSZ: u8 = 0x20;
    pub const TAP_AXES: u8 = 0x2A;
    pub const ACT_TAP_STATUS: u8 = 0x2B;
    pub const BW_RATE: u8 = 0x2C;
    pub const POWER_CTL: u8 = 0x2D;
    pub const INT_ENABLE: u8 = 0x2E;
    pub const INT_MAP: u8 = 0x2F;
    pub const INT_SOURCE: u8 = 0x30;
    pub const DATA_FORMAT: u8 = 0x31;
    pub const DATAX0: u8 = 0x32;
    pub const DATAZ1: u8 = 0x37;
    pub const FIFO_CTL: u8 = 0x38;
    pub const FIFO_STATUS: u8 = 0x39;
}

/// DEVID value.
pub const DEVID_VALUE: u8 = 0xE5;
/// POWER_CTL Measure bit.
pub const POWER_CTL_MEASURE: u8 = 0x08;
/// DATA_FORMAT FULL_RES bit.
pub const DATA_FORMAT_FULL_RES: u8 = 0x08;
/// DATA_FORMAT Justify bit (1 = left-justified).
pub const DATA_FORMAT_JUSTIFY: u8 = 0x04;
/// INT_SOURCE DATA_READY bit.
pub const INT_DATA_READY: u8 = 0x80;
/// INT_SOURCE Watermark bit, held at its reset value.
pub const INT_WATERMARK: u8 = 0x02;

/// Output-data-rate period for a BW_RATE rate code: ODR = 3200 Hz / 2^(15 − code) (§3.3).
pub fn odr_period_ns(bw_rate: u8) -> Nanos {
    let code = u32::from(bw_rate & 0x0F);
    312_500u64 << (15 - code)
}

/// What the data registers show for one axis: `counts` (full resolution,
/// 3.9 mg/LSB) plus `offset` (OFSx, 15.6 mg/LSB), formatted per `data_format`.
pub fn format_axis(counts: i16, offset: i8, data_format: u8) -> i16 {
    let c = i32::from(counts) + 4 * i32::from(offset);
    let range = u32::from(data_format & 0x03);
    let full_res = data_format & DATA_FORMAT_FULL_RES != 0;
    let (value, bits) = if full_res {
        let limit = 512i32 << range;
        (c.clamp(-limit, limit - 1), 10 + range)
    } else {
        ((c >> range).clamp(-512, 511), 10)
    };
    let value = if data_format & DATA_FORMAT_JUSTIFY != 0 { value << (16 - bits) } else { value };
    // In range by construction: |value| < 2^15.
    value as i16
}

/// The emulated ADXL345 (its register map and physics on the device base).
pub type Adxl345 = Emulated<Adxl345Model>;

/// The ADXL345's register map and physics.
#[derive(Debug, Clone, Default)]
pub struct Adxl345Model {
    /// Anchor of the ODR tick grid while measuring; `None` in standby.
    tick_anchor: Option<Nanos>,
    data_ready: bool,
    /// A sample came during a read burst: the data registers, held still
    /// for the burst, do not show it yet, so reading them does not clear
    /// its DATA_READY; it is published when the burst ends.
    unpublished: bool,
    /// Sample events up to this time have been looked at.
    checked_until: Nanos,
}

impl Adxl345 {
    /// An ADXL345 at 0x53 serving `track`, in its power-on state.
    pub fn new(track: Track<AccelSample>) -> Self {
        let mut regs = RegFile::new(Protocol::sequential());
        regs.set(reg::DEVID, DEVID_VALUE);
        regs.set(reg::BW_RATE, 0x0A);
        regs.set(reg::INT_SOURCE, INT_WATERMARK);
        Emulated::from_parts(DEFAULT_ADDRESS, regs, track, Adxl345Model::default())
    }
}

impl Adxl345Model {
    fn measuring(&self) -> bool {
        self.tick_anchor.is_some()
    }

    fn set_int_source(&self, regs: &mut RegFile) {
        let dr = if self.data_ready { INT_DATA_READY } else { 0 };
        regs.set(reg::INT_SOURCE, dr | INT_WATERMARK);
    }

    fn publish(&self, chip: &mut Chip<AccelSample>, now: Nanos) {
        let raw = if self.measuring() {
            let mut sample = chip.input_at(now).raw;
            if chip.specific(Specific::Saturate, now) {
                // Beyond any range: format_axis clips it to the range's end.
                sample = sample.map(|v| if v < 0 { i16::MIN } else { i16::MAX });
            }
            let format = chip.regs.get(reg::DATA_FORMAT);
            let mut raw = [0i16; 3];
            for (i, out) in raw.iter_mut().enumerate() {
                let offset = chip.regs.get(reg::OFSX + i as u8) as i8;
                *out = format_axis(sample[i], offset, format);
            }
            raw
        } else {
            [0; 3]
        };
        for (i, v) in raw.iter().enumerate() {
            let [lo, hi] = v.to_le_bytes();
            chip.regs.set(reg::DATAX0 + 2 * i as u8, lo);
            chip.regs.set(reg::DATAX0 + 2 * i as u8 + 1, hi);
        }
    }
}

impl RegisterDevice for Adxl345Model {
    type Sample = AccelSample;
    const NAME: &'static str = "adxl345";
    const DATA_START: u8 = reg::DATAX0;
    const INPUT_UNIT: &'static str = "m/s²";
    const INPUT_AXES: usize = 3;
    const SPECIFIC_FAULTS: &'static [Specific] = &[Specific::Saturate];

    /// The track's full-resolution counts, 256 per g (3.9 mg/LSB nominal).
    fn input_map(&self) -> Option<InputMap<AccelSample>> {
        const PER_MS2: f64 = 256.0 / 9.80665;
        Some(std::sync::Arc::new(|s: AccelSample, d: [f64; 3]| AccelSample {
            raw: [0, 1, 2].map(|i| add_counts(s.raw[i], d[i], PER_MS2)),
        }))
    }

    fn output(regs: &RegFile) -> AccelSample {
        let axis = |i: u8| i16::from_le_bytes([regs.get(reg::DATAX0 + 2 * i), regs.get(reg::DATAX0 + 2 * i + 1)]);
        AccelSample { raw: [axis(0), axis(1), axis(2)] }
    }

    fn update(&mut self, chip: &mut Chip<AccelSample>, now: Nanos) {
        if let Some(anchor) = self.tick_anchor {
            let from = self.checked_until;
            let period = odr_period_ns(chip.regs.get(reg::BW_RATE));
            if now > from
                && (chip.track.has_sample_in(from, now)
                    || periods_elapsed(anchor, period, now) > periods_elapsed(anchor, period, from))
            {
                self.data_ready = true;
                self.unpublished = chip.regs.in_read_burst();
            }
        }
        self.checked_until = self.checked_until.max(now);
        if !chip.regs.in_read_burst() {
            self.unpublished = false;
            self.publish(chip, now);
        }
        self.set_int_source(&mut chip.regs);
    }

    fn write_reg(&mut self, chip: &mut Chip<AccelSample>, r: u8, value: u8, now: Nanos) {
        let regs = &mut chip.regs;
        match r {
            reg::THRESH_TAP..=reg::TAP_AXES | reg::INT_ENABLE | reg::INT_MAP | reg::FIFO_CTL => regs.set(r, value),
            reg::BW_RATE => {
                regs.set(r, value & 0x1F);
                if self.measuring() {
                    self.tick_anchor = Some(now);
                }
            }
            reg::POWER_CTL => {
                let value = value & 0x3F;
                regs.set(r, value);
                let measure = value & POWER_CTL_MEASURE != 0;
                if measure && !self.measuring() {
                    self.tick_anchor = Some(now);
                    self.checked_until = now;
                    self.data_ready = false;
                } else if !measure {
                    self.tick_anchor = None;
                    self.data_ready = false;
                }
            }
            // Bit 4 always reads 0 (§3.3).
            reg::DATA_FORMAT => regs.set(r, value & !0x10),
            _ => {}
        }
    }

    /// Reading any data register clears DATA_READY (not that of a sample
    /// that came during the burst, which the held registers do not show).
    fn after_read(&mut self, chip: &mut Chip<AccelSample>, r: u8) {
        if (reg::DATAX0..=reg::DATAZ1).contains(&r) && !self.unpublished {
            self.data_ready = false;
            self.set_int_source(&mut chip.regs);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;
    use crate::{ms, Bus, Fault, Served};

    const A: u8 = DEFAULT_ADDRESS;

    fn bus_with(track: Track<AccelSample>) -> Bus {
        let mut bus = Bus::new();
        bus.attach(Adxl345::new(track));
        bus
    }

    fn accel(x: i16, y: i16, z: i16) -> AccelSample {
        AccelSample { raw: [x, y, z] }
    }

    fn dev(bus: &Bus) -> &Adxl345 {
        bus.device::<Adxl345>().expect("adxl345 attached")
    }

    fn read_xyz(bus: &mut Bus, t: Nanos) -> [i16; 3] {
        let b = read_regs(bus, A, reg::DATAX0, 6, t);
        [i16::from_le_bytes([b[0], b[1]]), i16::from_le_bytes([b[2], b[3]]), i16::from_le_bytes([b[4], b[5]])]
    }

    #[test]
    fn devid_and_reset_values() {
        let mut bus = bus_with(Track::constant(accel(1, 2, 3)));
        assert_eq!(read_regs(&mut bus, A, reg::DEVID, 1, 0), vec![0xE5]);
        assert_eq!(read_regs(&mut bus, A, reg::BW_RATE, 2, 0), vec![0x0A, 0x00]);
        assert_eq!(read_regs(&mut bus, A, reg::INT_SOURCE, 2, 0), vec![0x02, 0x00]);
        // Reserved and unimplemented registers read 0 and ignore writes.
        assert!(write_regs(&mut bus, A, 0x05, &[0x55], 0));
        assert_eq!(read_regs(&mut bus, A, 0x05, 1, 0), vec![0]);
        assert!(write_regs(&mut bus, A, reg::DEVID, &[0x12], 0));
        assert_eq!(read_regs(&mut bus, A, reg::DEVID, 1, 0), vec![0xE5]);
        assert_eq!(read_regs(&mut bus, A, 0xFF, 2, 0), vec![0, 0xE5], "pointer wraps 0xFF -> 0x00");
        // Standby: data reads 0.
        assert_eq!(read_xyz(&mut bus, ms(10)), [0, 0, 0]);
    }

    #[test]
    fn alternative_address() {
        let mut bus = Bus::new();
        bus.attach(Adxl345::new(Track::constant(accel(0, 0, 0))).with_address(ALT_ADDRESS));
        assert!(!probe(&mut bus, DEFAULT_ADDRESS, 0));
        assert_eq!(read_regs(&mut bus, ALT_ADDRESS, 0, 1, 0), vec![0xE5]);
    }

    #[test]
    fn firmware_init_then_full_res_16g() {
        // The PODA firmware and Moonshot (§3.7): DATA_FORMAT 0x0B, BW_RATE 0x0A, POWER_CTL 0x08.
        let mut bus = bus_with(Track::constant(accel(256, -256, 5000)));
        assert!(write_regs(&mut bus, A, reg::DATA_FORMAT, &[0x0B], 0));
        assert!(write_regs(&mut bus, A, reg::BW_RATE, &[0x0A], 0));
        assert!(write_regs(&mut bus, A, reg::POWER_CTL, &[0x08], 0));
        assert_eq!(read_regs(&mut bus, A, reg::POWER_CTL, 1, 0), vec![0x08]);
        let b = read_regs(&mut bus, A, reg::DATAX0, 6, ms(1));
        // +1 g is 0x0100: bytes 00 01; -1 g bytes 00 FF; 5000 clips at 4095.
        assert_eq!(b, vec![0x00, 0x01, 0x00, 0xFF, 0xFF, 0x0F]);
        let served = dev(&bus).served();
        assert_eq!(served, &[Served { t_ns: ms(1), sample: accel(256, -256, 4095) }]);
    }

    #[test]
    fn ranges_full_res_and_10_bit() {
        let mut bus = bus_with(Track::constant(accel(600, -600, -5000)));
        write_regs(&mut bus, A, reg::POWER_CTL, &[0x08], 0);
        // Power-on DATA_FORMAT 0: 10-bit ±2 g clips at -512..511.
        assert_eq!(read_xyz(&mut bus, 0), [511, -512, -512]);
        write_regs(&mut bus, A, reg::DATA_FORMAT, &[0x08], 0); // full res ±2 g
        assert_eq!(read_xyz(&mut bus, 0), [511, -512, -512]);
        write_regs(&mut bus, A, reg::DATA_FORMAT, &[0x09], 0); // full res ±4 g
        assert_eq!(read_xyz(&mut bus, 0), [600, -600, -1024]);
        write_regs(&mut bus, A, reg::DATA_FORMAT, &[0x0B], 0); // full res ±16 g
        assert_eq!(read_xyz(&mut bus, 0), [600, -600, -4096]);
        write_regs(&mut bus, A, reg::DATA_FORMAT, &[0x03], 0); // 10-bit ±16 g, 32 LSB/g
        assert_eq!(read_xyz(&mut bus, 0), [75, -75, -512]);
        write_regs(&mut bus, A, reg::DATA_FORMAT, &[0x01], 0); // 10-bit ±4 g, 128 LSB/g
        assert_eq!(read_xyz(&mut bus, 0), [300, -300, -512]);
    }

    #[test]
    fn left_justify_and_offsets() {
        assert_eq!(format_axis(256, 0, 0x04), 256 << 6); // 10-bit ±2 g, left-justified
        assert_eq!(format_axis(-1, 0, 0x04), -64);
        assert_eq!(format_axis(256, 0, 0x0F), 256 << 3); // full res ±16 g: 13 bits
        assert_eq!(format_axis(4095, 0, 0x0F), 0x7FF8);
        assert_eq!(format_axis(-4096, 0, 0x0F), i16::MIN);
        assert_eq!(format_axis(0, 10, 0x08), 40); // OFSx 15.6 mg/LSB = 4 counts
        assert_eq!(format_axis(i16::MAX, i8::MAX, 0x0B), 4095);
        assert_eq!(format_axis(i16::MIN, i8::MIN, 0x00), -512);
    }

    #[test]
    fn adafruit_style_read_modify_write_and_per_axis_reads() {
        // Adafruit setRange(±8 g): DATA_FORMAT = (old & !0x0F) | 0x02 | 0x08 (§3.7).
        let mut bus = bus_with(Track::constant(accel(-300, 2, 1000)));
        write_regs(&mut bus, A, reg::POWER_CTL, &[0x08], 0);
        let old = read_regs(&mut bus, A, reg::DATA_FORMAT, 1, 0)[0];
        write_regs(&mut bus, A, reg::DATA_FORMAT, &[(old & !0x0F) | 0x02 | 0x08], 0);
        assert_eq!(read_regs(&mut bus, A, reg::DATA_FORMAT, 1, 0), vec![0x0A]);
        // Adafruit getZ: a 2-byte read at 0x36 (repeated-start form too).
        assert_eq!(read_regs(&mut bus, A, 0x36, 2, 0), vec![0xE8, 0x03]);
        assert_eq!(read_regs_rs(&mut bus, A, 0x32, 2, 0), (-300i16).to_le_bytes().to_vec());
        // DFRobot: POWER_CTL 0x00 -> 0x10 -> 0x08.
        for v in [0x00, 0x10, 0x08] {
            write_regs(&mut bus, A, reg::POWER_CTL, &[v], 0);
        }
        assert_eq!(dev(&bus).reg(reg::POWER_CTL), 0x08);
    }

    #[test]
    fn burst_write_auto_increments() {
        let mut bus = bus_with(Track::constant(accel(0, 0, 0)));
        assert!(write_regs(&mut bus, A, reg::OFSX, &[1, 2, 3], 0));
        assert_eq!(read_regs(&mut bus, A, reg::OFSX, 3, 0), vec![1, 2, 3]);
        write_regs(&mut bus, A, reg::POWER_CTL, &[0x08], 0);
        write_regs(&mut bus, A, reg::DATA_FORMAT, &[0x08], 0);
        assert_eq!(read_xyz(&mut bus, 0), [4, 8, 12]);
    }

    #[test]
    fn pointer_survives_stop_and_probe() {
        let mut bus = bus_with(Track::constant(accel(0x0102, 0x0304, 0x0506)));
        write_regs(&mut bus, A, reg::POWER_CTL, &[0x08], 0);
        write_regs(&mut bus, A, reg::DATA_FORMAT, &[0x0B], 0);
        write_raw(&mut bus, A, &[reg::DATAX0], 0);
        assert!(probe(&mut bus, A, 0), "zero-length write is ACKed");
        assert_eq!(read_raw(&mut bus, A, 2, 0), vec![0x02, 0x01]);
        // The pointer kept moving: the next read continues at Y0.
        assert_eq!(read_raw(&mut bus, A, 2, 0), vec![0x04, 0x03]);
        let s = dev(&bus).stats();
        assert_eq!(s.read_transactions, 2);
        assert_eq!(s.bytes_read, 4);
        // Only the read that started at 0x32 was logged.
        assert_eq!(dev(&bus).served().len(), 1);
    }

    #[test]
    fn nack_when_absent_or_faulted() {
        let mut bus = bus_with(Track::constant(accel(0, 0, 0)));
        assert!(!probe(&mut bus, 0x54, 0));
        assert_eq!(read_regs(&mut bus, 0x54, 0, 1, 0), vec![0xFF]);
        assert!(bus.set_fault("adxl345", Fault::SilentFrom(ms(5))));
        assert!(probe(&mut bus, A, ms(4)));
        assert!(!probe(&mut bus, A, ms(5)));
        assert_eq!(read_regs(&mut bus, A, 0, 1, ms(6)), vec![0xFF]);
        bus.set_fault("adxl345", Fault::Detached);
        assert!(!probe(&mut bus, A, 0));
    }

    #[test]
    fn data_ready_and_sample_and_hold() {
        let track = Track::new(vec![(0, accel(1, 1, 1)), (ms(25), accel(2, 2, 2)), (ms(50), accel(3, 3, 3))])
            .expect("valid track");
        let mut bus = bus_with(track);
        write_regs(&mut bus, A, reg::DATA_FORMAT, &[0x08], 0);
        write_regs(&mut bus, A, reg::BW_RATE, &[0x07], 0); // 12.5 Hz: 80 ms
        assert_eq!(read_regs(&mut bus, A, reg::INT_SOURCE, 1, ms(1))[0] & INT_DATA_READY, 0);
        write_regs(&mut bus, A, reg::POWER_CTL, &[0x08], ms(1));
        assert_eq!(read_regs(&mut bus, A, reg::INT_SOURCE, 1, ms(20))[0] & INT_DATA_READY, 0);
        assert_eq!(read_xyz(&mut bus, ms(20)), [1, 1, 1]);
        // New track sample at 25 ms.
        assert_eq!(read_regs(&mut bus, A, reg::INT_SOURCE, 1, ms(26))[0], 0x82);
        assert_eq!(read_regs(&mut bus, A, reg::INT_SOURCE, 1, ms(27))[0], 0x82, "INT_SOURCE read does not clear it");
        assert_eq!(read_xyz(&mut bus, ms(30)), [2, 2, 2]);
        assert_eq!(read_regs(&mut bus, A, reg::INT_SOURCE, 1, ms(30))[0], 0x02, "data read clears it");
        // No new track sample until 50 ms, but an ODR tick at 1 + 80 ms.
        assert_eq!(read_regs(&mut bus, A, reg::INT_SOURCE, 1, ms(49))[0], 0x02);
        assert_eq!(read_xyz(&mut bus, ms(51)), [3, 3, 3]);
        assert_eq!(read_regs(&mut bus, A, reg::INT_SOURCE, 1, ms(80))[0], 0x02);
        assert_eq!(read_regs(&mut bus, A, reg::INT_SOURCE, 1, ms(81))[0], 0x82);
        // Standby clears everything.
        write_regs(&mut bus, A, reg::POWER_CTL, &[0x00], ms(90));
        assert_eq!(read_regs(&mut bus, A, reg::INT_SOURCE, 1, ms(200))[0], 0x02);
        assert_eq!(read_xyz(&mut bus, ms(200)), [0, 0, 0]);
        let served: Vec<_> = dev(&bus).served().iter().map(|s| (s.t_ns, s.sample.raw[0])).collect();
        assert_eq!(served, vec![(ms(20), 1), (ms(30), 2), (ms(51), 3), (ms(200), 0)]);
    }

    #[test]
    fn burst_is_coherent_across_a_sample_boundary() {
        let track = Track::new(vec![(0, accel(1, 1, 1)), (ms(10), accel(2, 2, 2))]).expect("valid track");
        let mut bus = bus_with(track);
        write_regs(&mut bus, A, reg::POWER_CTL, &[0x08], 0);
        write_raw(&mut bus, A, &[reg::DATAX0], ms(9));
        bus.start(A << 1 | 1, ms(9));
        let mut b = vec![bus.read(true, ms(9))];
        for i in 1..6 {
            b.push(bus.read(i < 5, ms(11)));
        }
        bus.stop(ms(11));
        assert_eq!(b, vec![1, 0, 1, 0, 1, 0]);
        assert_eq!(dev(&bus).served()[0], Served { t_ns: ms(9), sample: accel(1, 1, 1) });
        assert_eq!(dev(&bus).reg(reg::DATAX0), 2, "updated once the burst ended");
    }

    /// A sample that comes during a burst of INT_SOURCE and the data (the
    /// firmware's read) is not the one the held registers gave: its
    /// DATA_READY survives the burst's data reads, and the next read sees
    /// it with its data.
    #[test]
    fn a_sample_during_a_burst_stays_ready_after_it() {
        let track = Track::new(vec![(0, accel(1, 1, 1)), (ms(10), accel(2, 2, 2))]).expect("valid track");
        let mut bus = bus_with(track);
        write_regs(&mut bus, A, reg::POWER_CTL, &[0x08], 0);
        let _ = read_regs(&mut bus, A, reg::INT_SOURCE, 8, ms(5));
        write_raw(&mut bus, A, &[reg::INT_SOURCE], ms(9));
        bus.start(A << 1 | 1, ms(9));
        let int_source = bus.read(true, ms(9));
        let rest: Vec<u8> = (1..8).map(|i| bus.read(i < 7, ms(11))).collect();
        bus.stop(ms(11));
        assert_eq!(int_source & INT_DATA_READY, 0, "no sample since 5 ms when the burst began");
        assert_eq!(rest[1..], [1, 0, 1, 0, 1, 0], "the held sample");
        let next = read_regs(&mut bus, A, reg::INT_SOURCE, 8, ms(12));
        assert_eq!(next[0] & INT_DATA_READY, INT_DATA_READY, "the 10 ms sample, not yet read");
        assert_eq!(next[2..], [2, 0, 2, 0, 2, 0]);
        assert_eq!(read_regs(&mut bus, A, reg::INT_SOURCE, 1, ms(13))[0] & INT_DATA_READY, 0, "read now");
    }
}
