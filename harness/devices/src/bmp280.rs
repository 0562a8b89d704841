//! Register-level emulation of the Bosch **BMP280** barometer as an I²C
//! slave (SENSORS.md §6; bus rules §1), plus the datasheet's 32-bit integer
//! compensation and its inversion ([`Calibration`]).
//!
//! * Address 0x77 (SDO high, as on the tested SEN0140 V2), 0x76 with
//!   [`Bmp280::with_address`] (§6.1). id 0xD0 = 0x58.
//! * Trimming words at 0x88–0x9F, little-endian, from a [`Calibration`]
//!   (default: the datasheet example set, §6.6); 0xA0/0xA1 read 0x00.
//! * reset 0xE0: writing 0xB6 runs the full power-on reset (ctrl_meas 0xF4 =
//!   config 0xF5 = 0x00, data registers 0x80000, no conversion) and sets
//!   status.im_update for 2 ms (§6.2, §6.5, §6.8 step 8); other values do
//!   nothing; it always reads 0x00. im_update is also set for the first
//!   2 ms after power-on (virtual time 0).
//! * status 0xF3: bit 3 measuring while a conversion runs, bit 0 im_update.
//! * **Writes are (register, data) pairs, no auto-increment** (§6.5); reads
//!   auto-increment (wrapping). Only ctrl_meas, config and reset are
//!   writable; everything else ignores writes, and unimplemented registers
//!   read 0x00.
//! * Modes (ctrl_meas bits 1:0, §6.3): sleep (00) makes no conversions;
//!   forced (01 or 10) makes one conversion lasting t_measure, with measuring
//!   set, then the mode bits return to 00; normal (11) repeats conversions
//!   with period t_measure + t_sb (config bits 7:5), starting at the write
//!   that selected normal mode. Writing ctrl_meas or config again restarts
//!   the schedule at that write (❓ §9.5 whether config writes are ignored in
//!   normal mode: here they are accepted). A forced trigger during a
//!   conversion restarts it.
//! * t_measure = 1 ms + 2 ms·N_T + (0.5 ms + 2 ms·N_P if pressure is on)
//!   (§6.5, typical figures), N = 0, 1, 2, 4, 8, 16 for osrs 000 … 101+.
//! * The data registers 0xF7–0xFC (press msb lsb xlsb, temp msb lsb xlsb,
//!   xlsb holding bits 3:0 in its bits 7:4, §6.4) hold the last completed
//!   conversion: the track sample at that conversion's end time. A skipped
//!   channel (osrs = 000) reads 0x80000 (§6.3). The registers are shadowed:
//!   a conversion completing during a read burst is published when the
//!   burst ends (§6.5).
//! * Not emulated: the IIR filter, quantisation to the osrs resolution and
//!   noise (§6.4, §6.9); the track's adc values are served as they are
//!   (masked to 20 bits). Build tracks with [`Calibration::invert`].

use crate::regs::{next_wrapping, DeviceStats, Protocol, RegFile, WriteMode, Written};
use crate::{ms, BaroSample, I2cDevice, Nanos, Served, Track};

/// 7-bit address with SDO to VDDIO (the tested SEN0140 V2).
pub const DEFAULT_ADDRESS: u8 = 0x77;
/// 7-bit address with SDO to GND.
pub const ALT_ADDRESS: u8 = 0x76;

/// Register addresses (SENSORS.md §6.2).
pub mod reg {
    pub const CALIB00: u8 = 0x88;
    pub const ID: u8 = 0xD0;
    pub const RESET: u8 = 0xE0;
    pub const STATUS: u8 = 0xF3;
    pub const CTRL_MEAS: u8 = 0xF4;
    pub const CONFIG: u8 = 0xF5;
    pub const PRESS_MSB: u8 = 0xF7;
    pub const TEMP_MSB: u8 = 0xFA;
}

/// chip_id value.
pub const CHIP_ID: u8 = 0x58;
/// The value that, written to 0xE0, resets the device.
pub const RESET_MAGIC: u8 = 0xB6;
/// status measuring bit.
pub const STATUS_MEASURING: u8 = 0x08;
/// status im_update bit.
pub const STATUS_IM_UPDATE: u8 = 0x01;
/// What a skipped channel, and both channels after reset, read.
pub const SKIPPED: u32 = 0x80000;
/// How long im_update stays set after power-on or a soft reset.
pub const STARTUP_NS: Nanos = ms(2);
/// The lowest adc value the Bosch API accepts (it rejects 0 and ≥ 0xFFFF0, §6.7).
pub const ADC_MIN: u32 = 1;
/// The highest adc value the Bosch API accepts.
pub const ADC_MAX: u32 = 0xFFFEF;

/// The oversampling factor N for an osrs code (0 = skipped).
pub fn oversampling(osrs: u8) -> u64 {
    match osrs & 0x07 {
        0 => 0,
        1 => 1,
        2 => 2,
        3 => 4,
        4 => 8,
        _ => 16,
    }
}

/// Typical measurement time for a ctrl_meas value (§6.5).
pub fn t_measure_ns(ctrl_meas: u8) -> Nanos {
    let n_t = oversampling(ctrl_meas >> 5);
    let n_p = oversampling(ctrl_meas >> 2);
    let p = if n_p > 0 { 500_000 + 2_000_000 * n_p } else { 0 };
    1_000_000 + 2_000_000 * n_t + p
}

/// Normal-mode standby time for a config value (t_sb, bits 7:5, §6.3).
pub fn t_standby_ns(config: u8) -> Nanos {
    const T_SB: [Nanos; 8] =
        [500_000, 62_500_000, 125_000_000, 250_000_000, 500_000_000, 1_000_000_000, 2_000_000_000, 4_000_000_000];
    T_SB[usize::from(config >> 5)]
}

/// The twelve trimming words (SENSORS.md §6.6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Calibration {
    pub dig_t1: u16,
    pub dig_t2: i16,
    pub dig_t3: i16,
    pub dig_p1: u16,
    pub dig_p2: i16,
    pub dig_p3: i16,
    pub dig_p4: i16,
    pub dig_p5: i16,
    pub dig_p6: i16,
    pub dig_p7: i16,
    pub dig_p8: i16,
    pub dig_p9: i16,
}

impl Default for Calibration {
    /// The datasheet example set.
    fn default() -> Self {
        Self::DATASHEET
    }
}

impl Calibration {
    /// The datasheet example set: realistic and inside Bosch's self-test ranges.
    pub const DATASHEET: Calibration = Calibration {
        dig_t1: 27504,
        dig_t2: 26435,
        dig_t3: -1000,
        dig_p1: 36477,
        dig_p2: -10685,
        dig_p3: 3024,
        dig_p4: 2855,
        dig_p5: 140,
        dig_p6: -7,
        dig_p7: 15500,
        dig_p8: -14600,
        dig_p9: 6000,
    };

    /// The 24 bytes at 0x88–0x9F: each word LSB first, in datasheet order.
    pub fn to_bytes(&self) -> [u8; 24] {
        let words: [[u8; 2]; 12] = [
            self.dig_t1.to_le_bytes(),
            self.dig_t2.to_le_bytes(),
            self.dig_t3.to_le_bytes(),
            self.dig_p1.to_le_bytes(),
            self.dig_p2.to_le_bytes(),
            self.dig_p3.to_le_bytes(),
            self.dig_p4.to_le_bytes(),
            self.dig_p5.to_le_bytes(),
            self.dig_p6.to_le_bytes(),
            self.dig_p7.to_le_bytes(),
            self.dig_p8.to_le_bytes(),
            self.dig_p9.to_le_bytes(),
        ];
        let mut out = [0u8; 24];
        for (chunk, w) in out.chunks_exact_mut(2).zip(words) {
            chunk.copy_from_slice(&w);
        }
        out
    }

    /// The words from the 24 bytes at 0x88–0x9F (the inverse of [`Calibration::to_bytes`]).
    pub fn from_bytes(b: &[u8; 24]) -> Self {
        let u = |i: usize| u16::from_le_bytes([b[2 * i], b[2 * i + 1]]);
        let s = |i: usize| i16::from_le_bytes([b[2 * i], b[2 * i + 1]]);
        Self {
            dig_t1: u(0),
            dig_t2: s(1),
            dig_t3: s(2),
            dig_p1: u(3),
            dig_p2: s(4),
            dig_p3: s(5),
            dig_p4: s(6),
            dig_p5: s(7),
            dig_p6: s(8),
            dig_p7: s(9),
            dig_p8: s(10),
            dig_p9: s(11),
        }
    }

    /// The datasheet's 32-bit integer temperature compensation, shift form
    /// (SENSORS.md §6.7, as the PODA firmware does it in C): returns
    /// `(t_fine, T)` with T in 0.01 °C. `adc_t` is the 20-bit raw value.
    /// Arithmetic wraps as 32-bit two's complement, like the C code, so no
    /// input panics.
    pub fn compensate_t(&self, adc_t: u32) -> (i32, i32) {
        let adc = adc_t as i32;
        let t1 = i32::from(self.dig_t1);
        let t2 = i32::from(self.dig_t2);
        let t3 = i32::from(self.dig_t3);
        let var1 = ((adc >> 3).wrapping_sub(t1 << 1)).wrapping_mul(t2) >> 11;
        let d = (adc >> 4).wrapping_sub(t1);
        let var2 = (d.wrapping_mul(d) >> 12).wrapping_mul(t3) >> 14;
        let t_fine = var1.wrapping_add(var2);
        let t = t_fine.wrapping_mul(5).wrapping_add(128) >> 8;
        (t_fine, t)
    }

    /// The datasheet's 32-bit integer pressure compensation, shift form
    /// (SENSORS.md §6.7): pressure in Pa from the 20-bit `adc_p` and the
    /// `t_fine` of [`Calibration::compensate_t`]. Returns 0 when the
    /// divisor is 0, like the datasheet routine.
    pub fn compensate_p(&self, adc_p: u32, t_fine: i32) -> u32 {
        let adc = adc_p as i32;
        let p1 = i32::from(self.dig_p1);
        let p2 = i32::from(self.dig_p2);
        let p3 = i32::from(self.dig_p3);
        let p4 = i32::from(self.dig_p4);
        let p5 = i32::from(self.dig_p5);
        let p6 = i32::from(self.dig_p6);
        let p7 = i32::from(self.dig_p7);
        let p8 = i32::from(self.dig_p8);
        let p9 = i32::from(self.dig_p9);

        let mut var1 = (t_fine >> 1).wrapping_sub(64000);
        let s = var1 >> 2;
        let ss = s.wrapping_mul(s);
        let mut var2 = (ss >> 11).wrapping_mul(p6);
        var2 = var2.wrapping_add(var1.wrapping_mul(p5).wrapping_mul(2));
        var2 = (var2 >> 2).wrapping_add(p4 << 16);
        var1 = ((p3.wrapping_mul(ss >> 13) >> 3).wrapping_add(p2.wrapping_mul(var1) >> 1)) >> 18;
        var1 = 32768i32.wrapping_add(var1).wrapping_mul(p1) >> 15;
        if var1 == 0 {
            return 0;
        }
        let divisor = var1 as u32;
        let mut p = (1_048_576i32.wrapping_sub(adc) as u32).wrapping_sub((var2 >> 12) as u32).wrapping_mul(3125);
        p = if p < 0x8000_0000 { (p << 1) / divisor } else { (p / divisor).wrapping_mul(2) };
        let q = p >> 3;
        let c9 = p9.wrapping_mul((q.wrapping_mul(q) >> 13) as i32) >> 12;
        let c8 = ((p >> 2) as i32).wrapping_mul(p8) >> 13;
        (p as i32).wrapping_add(c9.wrapping_add(c8).wrapping_add(p7) >> 4) as u32
    }

    /// The smallest adc_T in [`ADC_MIN`]…[`ADC_MAX`] whose integer T is at
    /// least `temp_centi` (0.01 °C), by binary search on
    /// [`Calibration::compensate_t`] (SENSORS.md §6.8 step 2). Out-of-range
    /// targets give the nearest end of the range.
    pub fn invert_t(&self, temp_centi: i32) -> u32 {
        let (mut lo, mut hi) = (ADC_MIN, ADC_MAX);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if self.compensate_t(mid).1 < temp_centi {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// The adc_P in [`ADC_MIN`]…[`ADC_MAX`] whose pressure at `t_fine` is
    /// closest to `pressure_pa` (the lowest such adc_P on a tie), by binary
    /// search on [`Calibration::compensate_p`] (SENSORS.md §6.8 step 4).
    pub fn invert_p(&self, pressure_pa: u32, t_fine: i32) -> u32 {
        let (mut lo, mut hi) = (ADC_MIN, ADC_MAX);
        // P falls as adc_P rises: find the first adc_P with P ≤ target.
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if self.compensate_p(mid, t_fine) > pressure_pa {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        let candidates = [lo.saturating_sub(1).max(ADC_MIN), lo, (lo + 1).min(ADC_MAX)];
        let mut best = lo;
        let mut best_err = u32::MAX;
        for a in candidates {
            let err = self.compensate_p(a, t_fine).abs_diff(pressure_pa);
            if err < best_err {
                best = a;
                best_err = err;
            }
        }
        best
    }

    /// The raw sample that makes the firmware's compensation report
    /// `temp_centi` (0.01 °C) and `pressure_pa` (SENSORS.md §6.8).
    pub fn invert(&self, temp_centi: i32, pressure_pa: u32) -> BaroSample {
        let adc_t = self.invert_t(temp_centi);
        let (t_fine, _) = self.compensate_t(adc_t);
        BaroSample { adc_t, adc_p: self.invert_p(pressure_pa, t_fine) }
    }
}

/// The three data-register bytes for a 20-bit adc value (msb, lsb, xlsb).
pub fn encode_adc(adc: u32) -> [u8; 3] {
    [(adc >> 12) as u8, (adc >> 4) as u8, ((adc & 0x0F) << 4) as u8]
}

/// The 20-bit adc value from three data-register bytes.
pub fn decode_adc(b: [u8; 3]) -> u32 {
    u32::from(b[0]) << 12 | u32::from(b[1]) << 4 | u32::from(b[2]) >> 4
}

/// The emulated BMP280.
pub struct Bmp280 {
    address: u8,
    track: Track<BaroSample>,
    calibration: Calibration,
    regs: RegFile,
    /// Time of the last power-on or soft reset.
    reset_at: Nanos,
    /// End time of a running forced-mode conversion.
    forced_end: Option<Nanos>,
    /// Start of the normal-mode schedule, while in normal mode.
    normal_anchor: Option<Nanos>,
    /// Normal-mode conversions up to this time have been looked at.
    checked_until: Nanos,
    /// A completed conversion not yet in the data registers (shadowing).
    pending: Option<BaroSample>,
    served: Vec<Served<BaroSample>>,
}

impl Bmp280 {
    /// A BMP280 at 0x77 with the datasheet calibration, serving `track`,
    /// in its power-on state.
    pub fn new(track: Track<BaroSample>) -> Self {
        let protocol = Protocol { write_mode: WriteMode::Pairs, pointer_mask: 0xFF, next: next_wrapping };
        let mut dev = Self {
            address: DEFAULT_ADDRESS,
            track,
            calibration: Calibration::DATASHEET,
            regs: RegFile::new(protocol),
            reset_at: 0,
            forced_end: None,
            normal_anchor: None,
            checked_until: 0,
            pending: None,
            served: Vec::new(),
        };
        dev.regs.set(reg::ID, CHIP_ID);
        dev.load_calibration();
        dev.power_on_reset(0);
        dev
    }

    /// The same device at another 7-bit address (0x76 with SDO low).
    pub fn with_address(mut self, address: u8) -> Self {
        self.address = address;
        self
    }

    /// The same device with other trimming words.
    pub fn with_calibration(mut self, calibration: Calibration) -> Self {
        self.calibration = calibration;
        self.load_calibration();
        self
    }

    /// The trimming words served at 0x88–0x9F.
    pub fn calibration(&self) -> &Calibration {
        &self.calibration
    }

    /// Every sample served: one entry per read transaction that started at
    /// press_msb (0xF7), as the 20-bit values the registers held.
    pub fn served(&self) -> &[Served<BaroSample>] {
        &self.served
    }

    /// The stored value of register `r`, as of the last bus activity (no side effects).
    pub fn reg(&self, r: u8) -> u8 {
        self.regs.get(r)
    }

    /// Transaction and byte counters.
    pub fn stats(&self) -> DeviceStats {
        self.regs.stats()
    }

    /// The track being served.
    pub fn track(&self) -> &Track<BaroSample> {
        &self.track
    }

    fn load_calibration(&mut self) {
        for (i, b) in self.calibration.to_bytes().into_iter().enumerate() {
            self.regs.set(reg::CALIB00 + i as u8, b);
        }
    }

    fn power_on_reset(&mut self, now: Nanos) {
        self.regs.set(reg::CTRL_MEAS, 0);
        self.regs.set(reg::CONFIG, 0);
        self.set_data(BaroSample { adc_t: SKIPPED, adc_p: SKIPPED });
        self.reset_at = now;
        self.forced_end = None;
        self.normal_anchor = None;
        self.pending = None;
        self.checked_until = now;
    }

    fn set_data(&mut self, s: BaroSample) {
        for (i, b) in encode_adc(s.adc_p).into_iter().chain(encode_adc(s.adc_t)).enumerate() {
            self.regs.set(reg::PRESS_MSB + i as u8, b);
        }
    }

    /// The 20-bit values the data registers hold.
    fn output(&self) -> BaroSample {
        let three = |r: u8| decode_adc([self.regs.get(r), self.regs.get(r + 1), self.regs.get(r + 2)]);
        BaroSample { adc_t: three(reg::TEMP_MSB), adc_p: three(reg::PRESS_MSB) }
    }

    /// The result of a conversion ending at `t` with settings `ctrl_meas`.
    fn convert(&self, t: Nanos, ctrl_meas: u8) -> BaroSample {
        let s = self.track.at(t);
        let channel = |osrs: u8, adc: u32| {
            if osrs & 0x07 == 0 {
                SKIPPED
            } else {
                adc & 0xF_FFFF
            }
        };
        BaroSample { adc_t: channel(ctrl_meas >> 5, s.adc_t), adc_p: channel(ctrl_meas >> 2, s.adc_p) }
    }

    fn update(&mut self, now: Nanos) {
        let ctrl = self.regs.get(reg::CTRL_MEAS);
        if let Some(end) = self.forced_end.filter(|&end| end <= now) {
            self.pending = Some(self.convert(end, ctrl));
            self.forced_end = None;
            self.regs.set(reg::CTRL_MEAS, ctrl & !0x03);
        }
        let mut measuring = self.forced_end.is_some();
        if let Some(anchor) = self.normal_anchor {
            let t_meas = t_measure_ns(ctrl);
            let period = t_meas.saturating_add(t_standby_ns(self.regs.get(reg::CONFIG)));
            let first_end = anchor.saturating_add(t_meas);
            let done = |t: Nanos| {
                if t < first_end {
                    0
                } else {
                    (t - first_end) / period + 1
                }
            };
            let (before, after) = (done(self.checked_until), done(now));
            if after > before {
                let end = first_end.saturating_add((after - 1).saturating_mul(period));
                self.pending = Some(self.convert(end, ctrl));
            }
            if now >= anchor && (now - anchor) % period < t_meas {
                measuring = true;
            }
        }
        self.checked_until = self.checked_until.max(now);
        if !self.regs.in_read_burst() {
            if let Some(s) = self.pending.take() {
                self.set_data(s);
            }
        }
        let im_update = now >= self.reset_at && now - self.reset_at < STARTUP_NS;
        let status = if measuring { STATUS_MEASURING } else { 0 } | if im_update { STATUS_IM_UPDATE } else { 0 };
        self.regs.set(reg::STATUS, status);
    }

    fn write_reg(&mut self, r: u8, value: u8, now: Nanos) {
        match r {
            reg::RESET if value == RESET_MAGIC => self.power_on_reset(now),
            reg::CTRL_MEAS => {
                self.regs.set(r, value);
                self.forced_end = None;
                self.normal_anchor = None;
                match value & 0x03 {
                    0 => {}
                    3 => {
                        self.normal_anchor = Some(now);
                        self.checked_until = now;
                    }
                    _ => self.forced_end = Some(now.saturating_add(t_measure_ns(value))),
                }
            }
            reg::CONFIG => {
                // Bit 1 is reserved.
                self.regs.set(r, value & !0x02);
                if self.normal_anchor.is_some() {
                    self.normal_anchor = Some(now);
                    self.checked_until = now;
                }
            }
            _ => {}
        }
    }
}

impl I2cDevice for Bmp280 {
    fn name(&self) -> &'static str {
        "bmp280"
    }

    fn address(&self) -> u8 {
        self.address
    }

    fn start(&mut self, read: bool, now: Nanos) -> bool {
        self.regs.start(read);
        self.update(now);
        true
    }

    fn write(&mut self, byte: u8, now: Nanos) -> bool {
        self.update(now);
        if let Written::Data { reg, value } = self.regs.write_byte(byte) {
            self.write_reg(reg, value, now);
            self.update(now);
        }
        true
    }

    fn read(&mut self, _master_ack: bool, now: Nanos) -> u8 {
        self.update(now);
        let r = self.regs.pointer();
        if self.regs.at_first_read() && r == reg::PRESS_MSB {
            self.served.push(Served { t_ns: now, sample: self.output() });
        }
        let value = self.regs.get(r);
        self.regs.finish_read();
        value
    }

    fn stop(&mut self, now: Nanos) {
        self.regs.stop();
        self.update(now);
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn as_any_mut(&mut self) -> &mut dyn std::any::Any {
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;
    use crate::{Bus, Fault};

    const A: u8 = DEFAULT_ADDRESS;
    const CAL: Calibration = Calibration::DATASHEET;

    fn bus_with(track: Track<BaroSample>) -> Bus {
        let mut bus = Bus::new();
        bus.attach(Bmp280::new(track));
        bus
    }

    fn dev(bus: &Bus) -> &Bmp280 {
        bus.device::<Bmp280>().expect("bmp280 attached")
    }

    fn baro(adc_t: u32, adc_p: u32) -> BaroSample {
        BaroSample { adc_t, adc_p }
    }

    fn read_data(bus: &mut Bus, t: Nanos) -> BaroSample {
        let b = read_regs(bus, A, reg::PRESS_MSB, 6, t);
        baro(decode_adc([b[3], b[4], b[5]]), decode_adc([b[0], b[1], b[2]]))
    }

    #[test]
    fn worked_example() {
        // SENSORS.md §6.7 and shared/tools/bmp280_check.py.
        let (t_fine, t) = CAL.compensate_t(519_888);
        assert_eq!((t_fine, t), (128_422, 2508));
        assert_eq!(CAL.compensate_p(415_148, t_fine), 100_656);
        assert_eq!(
            encode_adc(415_148).into_iter().chain(encode_adc(519_888)).collect::<Vec<_>>(),
            vec![0x65, 0x5A, 0xC0, 0x7E, 0xED, 0x00]
        );
    }

    #[test]
    fn matches_the_python_reference() {
        // (adc_T, adc_P, t_fine, T, P) from temp32/press32 of bmp280_check.py (random.seed(7)).
        let rows: [(u32, u32, i32, i32, u32); 16] = [
            (469781, 279088, 47887, 935, 121214),
            (507001, 541277, 107737, 2104, 78486),
            (325315, 237977, -185916, -3631, 119109),
            (580956, 249351, 226161, 4417, 133280),
            (491726, 505548, 83189, 1625, 83958),
            (330408, 466042, -177628, -3469, 83720),
            (412563, 219658, -44422, -868, 127579),
            (345061, 427355, -153819, -3004, 90413),
            (519242, 236624, 127382, 2488, 131594),
            (426176, 247559, -22420, -438, 123830),
            (588907, 422570, 238858, 4665, 102666),
            (330990, 633508, -176690, -3451, 57799),
            (596460, 264907, 250908, 4901, 131443),
            (417041, 530629, -37180, -726, 76903),
            (628955, 505658, 302687, 5912, 89476),
            (332433, 502568, -174336, -3405, 78120),
        ];
        for (adc_t, adc_p, t_fine, t, p) in rows {
            assert_eq!(CAL.compensate_t(adc_t), (t_fine, t), "adc_T {adc_t}");
            assert_eq!(CAL.compensate_p(adc_p, t_fine), p, "adc_P {adc_p}");
        }
    }

    #[test]
    fn inversion_table() {
        // SENSORS.md §6.8 step 4.
        let table: [(i32, u32, u32, u32, [u8; 6]); 4] = [
            (2500, 101_325, 519_616, 411_176, [0x64, 0x62, 0x80, 0x7E, 0xDC, 0x00]),
            (2000, 95_000, 503_664, 443_645, [0x6C, 0x4F, 0xD0, 0x7A, 0xF7, 0x00]),
            (-1000, 85_000, 408_360, 478_626, [0x74, 0xDA, 0x20, 0x63, 0xB2, 0x80]),
            (4000, 110_000, 567_568, 375_393, [0x5B, 0xA6, 0x10, 0x8A, 0x91, 0x00]),
        ];
        for (t, p, adc_t, adc_p, regs) in table {
            let s = CAL.invert(t, p);
            assert_eq!(s, baro(adc_t, adc_p), "target {t} / {p}");
            let (t_fine, t_out) = CAL.compensate_t(s.adc_t);
            assert_eq!(t_out, t);
            assert_eq!(CAL.compensate_t(s.adc_t - 1).1, t - 1, "smallest adc_T");
            assert_eq!(CAL.compensate_p(s.adc_p, t_fine), p);
            let bytes: Vec<u8> = encode_adc(adc_p).into_iter().chain(encode_adc(adc_t)).collect();
            assert_eq!(bytes, regs.to_vec());
        }
        // Extreme targets clamp to the valid adc range and do not panic.
        assert_eq!(CAL.invert_t(i32::MAX), ADC_MAX);
        assert_eq!(CAL.invert_t(i32::MIN), ADC_MIN);
        let _ = CAL.invert(i32::MIN, u32::MAX);
        let _ = CAL.invert(i32::MAX, 0);
    }

    #[test]
    fn compensation_never_panics() {
        let zero = Calibration::from_bytes(&[0; 24]);
        let ones = Calibration::from_bytes(&[0xFF; 24]);
        for cal in [CAL, zero, ones] {
            for adc in [0, 1, 0x7FFFF, 0x80000, 0xFFFFF, u32::MAX, 0x8000_0000] {
                let (t_fine, _) = cal.compensate_t(adc);
                for tf in [t_fine, i32::MIN, i32::MAX, 0] {
                    let _ = cal.compensate_p(adc, tf);
                }
            }
        }
        assert_eq!(zero.compensate_p(415_148, 128_422), 0, "zero divisor");
    }

    #[test]
    fn calibration_bytes() {
        let b = CAL.to_bytes();
        assert_eq!(&b[..6], &[0x70, 0x6B, 0x43, 0x67, 0x18, 0xFC]);
        assert_eq!(&b[18..], &[0x8C, 0x3C, 0xF8, 0xC6, 0x70, 0x17]);
        assert_eq!(Calibration::from_bytes(&b), CAL);
        assert_eq!(Calibration::default(), CAL);
        // Served at 0x88..0x9F; a 26-byte read (DFRobot) also gets 0xA0/0xA1 = 0.
        let mut bus = bus_with(Track::constant(baro(0, 0)));
        let r = read_regs(&mut bus, A, reg::CALIB00, 26, 0);
        assert_eq!(&r[..24], &b);
        assert_eq!(&r[24..], &[0, 0]);
        // Adafruit: 12 separate 2-byte reads.
        assert_eq!(read_regs(&mut bus, A, 0x8E, 2, 0), vec![0x7D, 0x8E]);
        // Another calibration.
        let other = Calibration { dig_t1: 0x1234, ..CAL };
        let mut bus = Bus::new();
        bus.attach(Bmp280::new(Track::constant(baro(0, 0))).with_calibration(other).with_address(ALT_ADDRESS));
        assert_eq!(read_regs(&mut bus, ALT_ADDRESS, reg::CALIB00, 2, 0), vec![0x34, 0x12]);
        assert!(!probe(&mut bus, DEFAULT_ADDRESS, 0));
    }

    #[test]
    fn id_reset_values_and_status() {
        let mut bus = bus_with(Track::constant(baro(519_888, 415_148)));
        assert_eq!(read_regs(&mut bus, A, reg::ID, 1, 0), vec![0x58]);
        assert_eq!(read_regs(&mut bus, A, reg::STATUS, 1, ms(1)), vec![STATUS_IM_UPDATE]);
        assert_eq!(read_regs(&mut bus, A, reg::STATUS, 3, ms(2)), vec![0, 0, 0]);
        assert_eq!(read_regs(&mut bus, A, reg::PRESS_MSB, 6, ms(3)), vec![0x80, 0, 0, 0x80, 0, 0]);
        assert_eq!(read_regs(&mut bus, A, reg::RESET, 1, ms(3)), vec![0]);
        assert_eq!(read_regs(&mut bus, A, 0xD1, 1, ms(3)), vec![0], "unimplemented");
        // Sleep mode: nothing changes.
        assert_eq!(read_data(&mut bus, ms(1000)), baro(SKIPPED, SKIPPED));
        // Read-only registers ignore writes.
        write_raw(&mut bus, A, &[reg::ID, 0x00, reg::CALIB00, 0x00, reg::PRESS_MSB, 0x00], ms(1000));
        assert_eq!(dev(&bus).reg(reg::ID), 0x58);
        assert_eq!(dev(&bus).reg(reg::CALIB00), 0x70);
        assert_eq!(dev(&bus).reg(reg::PRESS_MSB), 0x80);
    }

    #[test]
    fn writes_are_pairs() {
        let mut bus = bus_with(Track::constant(baro(519_888, 415_148)));
        // Bosch conf_sensor: [F4, v4, F5, v5] in one transaction.
        assert!(write_raw(&mut bus, A, &[reg::CTRL_MEAS, 0x54, reg::CONFIG, 0xA0], 0));
        assert_eq!(read_regs(&mut bus, A, reg::CTRL_MEAS, 2, 0), vec![0x54, 0xA0]);
        // [F5, 0x00, 0x00]: the third byte is a register address, not data
        // for F6; a dangling register byte just sets the pointer.
        assert!(write_raw(&mut bus, A, &[reg::CONFIG, 0x00, reg::CALIB00], 0));
        assert_eq!(dev(&bus).regs.pointer(), reg::CALIB00);
        assert_eq!(read_raw(&mut bus, A, 2, 0), vec![0x70, 0x6B]);
        assert_eq!(read_regs(&mut bus, A, reg::CTRL_MEAS, 2, 0), vec![0x54, 0x00]);
    }

    #[test]
    fn soft_reset() {
        let mut bus = bus_with(Track::constant(baro(519_888, 415_148)));
        write_raw(&mut bus, A, &[reg::CONFIG, 0x00, reg::CTRL_MEAS, 0x57], 0);
        assert_eq!(read_data(&mut bus, ms(50)), baro(519_888, 415_148));
        // The firmware's init: 0xB6 -> 0xE0, 12 ms, calibration, then the config pair.
        assert!(write_regs(&mut bus, A, reg::RESET, &[0xB6], ms(100)));
        assert_eq!(read_regs(&mut bus, A, reg::STATUS, 1, ms(101)), vec![STATUS_IM_UPDATE]);
        assert_eq!(read_regs(&mut bus, A, reg::CTRL_MEAS, 2, ms(101)), vec![0, 0]);
        assert_eq!(read_data(&mut bus, ms(102)), baro(SKIPPED, SKIPPED));
        assert_eq!(read_regs(&mut bus, A, reg::STATUS, 1, ms(102)), vec![0]);
        assert_eq!(read_regs(&mut bus, A, reg::CALIB00, 24, ms(112)), CAL.to_bytes().to_vec());
        // Other values written to 0xE0 do nothing.
        write_raw(&mut bus, A, &[reg::CTRL_MEAS, 0x57], ms(120));
        write_regs(&mut bus, A, reg::RESET, &[0xB5], ms(121));
        assert_eq!(dev(&bus).reg(reg::CTRL_MEAS), 0x57);
    }

    #[test]
    fn forced_mode() {
        let track =
            Track::new(vec![(0, baro(500_000, 400_000)), (ms(10), baro(510_000, 410_000))]).expect("valid track");
        let mut bus = bus_with(track);
        // Moonshot: F4 = 0x55 (×2 T, ×16 P, forced): 1 + 4 + 0.5 + 32 = 37.5 ms.
        assert_eq!(t_measure_ns(0x55), 37_500_000);
        write_regs(&mut bus, A, reg::CTRL_MEAS, &[0x55], ms(5));
        assert_eq!(read_regs(&mut bus, A, reg::STATUS, 1, ms(5)), vec![STATUS_MEASURING]);
        assert_eq!(read_regs(&mut bus, A, reg::CTRL_MEAS, 1, ms(42)), vec![0x55]);
        assert_eq!(read_data(&mut bus, ms(42)), baro(SKIPPED, SKIPPED));
        assert_eq!(read_regs(&mut bus, A, reg::STATUS, 1, ms(42) + 500_000), vec![0]);
        assert_eq!(read_regs(&mut bus, A, reg::CTRL_MEAS, 1, ms(43)), vec![0x54], "back to sleep");
        assert_eq!(read_data(&mut bus, ms(43)), baro(510_000, 410_000));
        // Temperature skipped (osrs_t 000), ×1 pressure: 1 + 0.5 + 2 = 3.5 ms.
        write_regs(&mut bus, A, reg::CTRL_MEAS, &[0x05], ms(50));
        assert_eq!(read_data(&mut bus, ms(54)), baro(SKIPPED, 410_000));
        let served: Vec<_> = dev(&bus).served().iter().map(|s| s.sample).collect();
        assert_eq!(served, vec![baro(SKIPPED, SKIPPED), baro(510_000, 410_000), baro(SKIPPED, 410_000)]);
    }

    #[test]
    fn normal_mode_holds_the_last_completed_conversion() {
        let track = Track::new(vec![
            (0, baro(500_000, 400_000)),
            (ms(30), baro(501_000, 401_000)),
            (ms(60), baro(502_000, 402_000)),
        ])
        .expect("valid track");
        let mut bus = bus_with(track);
        // The PODA firmware: F5 = 0x00, F4 = 0x57 (×2 T, ×16 P, normal), one pair transaction.
        assert!(write_raw(&mut bus, A, &[reg::CONFIG, 0x00, reg::CTRL_MEAS, 0x57], ms(10)));
        let period = t_measure_ns(0x57) + t_standby_ns(0); // 37.5 + 0.5 = 38 ms
        assert_eq!(period, ms(38));
        assert_eq!(read_data(&mut bus, ms(47)), baro(SKIPPED, SKIPPED), "first conversion ends at 47.5 ms");
        assert_eq!(read_regs(&mut bus, A, reg::STATUS, 1, ms(47)), vec![STATUS_MEASURING]);
        assert_eq!(read_regs(&mut bus, A, reg::STATUS, 1, ms(47) + 750_000), vec![0], "standby");
        // The first conversion ended at 47.5 ms: the track sample of 30 ms.
        assert_eq!(read_data(&mut bus, ms(48)), baro(501_000, 401_000));
        assert_eq!(read_regs(&mut bus, A, reg::STATUS, 1, ms(48)), vec![STATUS_MEASURING], "second conversion");
        // Second ends at 85.5 ms, after the 60 ms sample.
        assert_eq!(read_data(&mut bus, ms(85)), baro(501_000, 401_000));
        assert_eq!(read_data(&mut bus, ms(86)), baro(502_000, 402_000));
        assert_eq!(read_regs(&mut bus, A, reg::CTRL_MEAS, 1, ms(86)), vec![0x57], "mode stays normal");
        // Adafruit-style separate reads of T (0xFA) then P (0xF7).
        assert_eq!(decode_adc(read_regs(&mut bus, A, reg::TEMP_MSB, 3, ms(90)).try_into().expect("3 bytes")), 502_000);
        // DFRobot's result: F4 = 0x93 (×8 T, ×8 P, normal), F5 = 0x40 (t_sb 125 ms).
        write_raw(&mut bus, A, &[reg::CTRL_MEAS, 0x93, reg::CONFIG, 0x40], ms(100));
        assert_eq!(read_regs(&mut bus, A, reg::CTRL_MEAS, 2, ms(100)), vec![0x93, 0x40]);
        // Back to sleep: no more conversions.
        write_regs(&mut bus, A, reg::CTRL_MEAS, &[0x00], ms(200));
        assert_eq!(read_regs(&mut bus, A, reg::STATUS, 1, ms(500)), vec![0]);
    }

    #[test]
    fn burst_is_shadowed() {
        let track =
            Track::new(vec![(0, baro(500_000, 400_000)), (ms(5), baro(510_000, 410_000))]).expect("valid track");
        let mut bus = bus_with(track);
        write_regs(&mut bus, A, reg::CTRL_MEAS, &[0x25], 0); // ×1/×1 forced: 5.5 ms
        write_raw(&mut bus, A, &[reg::PRESS_MSB], ms(5));
        bus.start(A << 1 | 1, ms(5));
        let mut b = vec![bus.read(true, ms(5))];
        for i in 1..6 {
            b.push(bus.read(i < 5, ms(6)));
        }
        bus.stop(ms(6));
        assert_eq!(b, vec![0x80, 0, 0, 0x80, 0, 0], "conversion ended mid-burst: not visible");
        assert_eq!(read_data(&mut bus, ms(6)), baro(510_000, 410_000));
        assert_eq!(dev(&bus).served().len(), 2);
    }

    #[test]
    fn nack_when_faulted() {
        let mut bus = bus_with(Track::constant(baro(0, 0)));
        assert!(probe(&mut bus, A, 0));
        assert!(!probe(&mut bus, ALT_ADDRESS, 0), "only one address answers");
        bus.set_fault("bmp280", Fault::Detached);
        assert!(!write_regs(&mut bus, A, reg::RESET, &[0xB6], 0));
        assert_eq!(read_regs(&mut bus, A, reg::ID, 1, 0), vec![0xFF]);
    }
}
