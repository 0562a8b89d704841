//! Register-level emulation of the Bosch **BMP280** barometer as an I²C
//! slave (SENSORS.md §6; bus rules §1). The trimming words, the datasheet's
//! 32-bit integer compensation and its inversion ([`Calibration`]) are in
//! their own module, `bmp280/compensation.rs`, re-exported here.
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
//!   conversion: the track sample at that conversion's end time, through the
//!   IIR filter. A skipped channel (osrs = 000) reads 0x80000 (§6.3). The
//!   registers are shadowed: a conversion completing during a read burst is
//!   published when the burst ends (§6.5).
//! * **IIR filter** (config bits 4:2, [`filter_coefficient`]: off, 2, 4, 8,
//!   16 for 000 … 100 and above; BMP-DS §3.3.3, SENSORS.md §6.3): every
//!   conversion of a measured channel updates the channel's filter memory by
//!   the datasheet's recursion, filtered = (memory · (c − 1) + adc) / c, and
//!   the output registers show the new memory, rounded to 20 bits
//!   ([`iir_step`], [`iir_output`]; the memory keeps 16 fractional bits so a
//!   step response settles exactly on its target). Filter off is c = 1, the
//!   adc value itself. Writing config resets the filter, as does a reset:
//!   the next value passes through unchanged and becomes the memory. A
//!   skipped channel keeps its memory (BMP-DS p14). In normal mode every
//!   conversion counts, read or not: they are replayed at their own end
//!   times when the device is next addressed.
//! * Not emulated: quantisation to the osrs resolution and noise (§6.4,
//!   §6.9); the track's adc values are served as they are (masked to 20
//!   bits). Build tracks with [`Calibration::invert`].

mod compensation;

pub use compensation::{Calibration, ADC_MAX, ADC_MIN};

use crate::device::{input, Chip, Emulated, RegisterDevice};
use crate::fault::{Input, InputMap, Specific};
use crate::regs::{next_wrapping, Protocol, RegFile, WriteMode};
use crate::{events_by, ms, BaroSample, Nanos, Track};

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

/// The IIR filter coefficient c for a config value (filter, bits 4:2):
/// 1 (off), 2, 4, 8, 16; codes 101–111 act as 16, as in Bosch's API.
pub fn filter_coefficient(config: u8) -> u64 {
    match (config >> 2) & 0x07 {
        0 => 1,
        1 => 2,
        2 => 4,
        3 => 8,
        _ => 16,
    }
}

/// Fractional bits of the IIR filter memory.
const IIR_FRACTION_BITS: u32 = 16;

/// One step of the IIR filter (BMP-DS §3.3.3): the new filter memory, in
/// 2^-16 LSB, from the old one (`None` just after a reset: the value then
/// passes through unchanged) and a 20-bit `adc` value, with coefficient `c`.
pub fn iir_step(memory: Option<u64>, adc: u32, c: u64) -> u64 {
    let x = u64::from(adc & 0xF_FFFF) << IIR_FRACTION_BITS;
    match memory {
        None => x,
        Some(m) => (m * (c - 1) + x) / c,
    }
}

/// The 20-bit value the output registers show for a filter memory (rounded).
pub fn iir_output(memory: u64) -> u32 {
    let rounded = (memory + (1 << (IIR_FRACTION_BITS - 1))) >> IIR_FRACTION_BITS;
    // At most 0xFFFFF: the memory is a weighted mean of 20-bit values.
    rounded.min(0xF_FFFF) as u32
}

/// The three data-register bytes for a 20-bit adc value (msb, lsb, xlsb).
pub fn encode_adc(adc: u32) -> [u8; 3] {
    [(adc >> 12) as u8, (adc >> 4) as u8, ((adc & 0x0F) << 4) as u8]
}

/// The 20-bit adc value from three data-register bytes.
pub fn decode_adc(b: [u8; 3]) -> u32 {
    u32::from(b[0]) << 12 | u32::from(b[1]) << 4 | u32::from(b[2]) >> 4
}

/// The emulated BMP280 (its register map and physics on the device base).
pub type Bmp280 = Emulated<Bmp280Model>;

/// The BMP280's register map and physics.
#[derive(Debug, Clone)]
pub struct Bmp280Model {
    calibration: Calibration,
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
    /// IIR filter memory of temperature and pressure (`None`: reset).
    iir: [Option<u64>; 2],
}

impl Bmp280 {
    /// A BMP280 at 0x77 with the datasheet calibration, serving `track`,
    /// in its power-on state.
    pub fn new(track: Track<BaroSample>) -> Self {
        let protocol = Protocol { write_mode: WriteMode::Pairs, pointer_mask: 0xFF, next: next_wrapping };
        let mut regs = RegFile::new(protocol);
        let mut model = Bmp280Model {
            calibration: Calibration::DATASHEET,
            reset_at: 0,
            forced_end: None,
            normal_anchor: None,
            checked_until: 0,
            pending: None,
            iir: [None; 2],
        };
        regs.set(reg::ID, CHIP_ID);
        model.load_calibration(&mut regs);
        model.power_on_reset(&mut regs, 0);
        Emulated::from_parts(DEFAULT_ADDRESS, regs, track, model)
    }

    /// The same device with other trimming words.
    pub fn with_calibration(mut self, calibration: Calibration) -> Self {
        let (model, chip) = self.parts_mut();
        model.calibration = calibration;
        model.load_calibration(&mut chip.regs);
        self
    }

    /// The trimming words served at 0x88–0x9F.
    pub fn calibration(&self) -> &Calibration {
        &self.device().calibration
    }
}

fn set_data(regs: &mut RegFile, s: BaroSample) {
    for (i, b) in encode_adc(s.adc_p).into_iter().chain(encode_adc(s.adc_t)).enumerate() {
        regs.set(reg::PRESS_MSB + i as u8, b);
    }
}

impl Bmp280Model {
    fn load_calibration(&self, regs: &mut RegFile) {
        for (i, b) in self.calibration.to_bytes().into_iter().enumerate() {
            regs.set(reg::CALIB00 + i as u8, b);
        }
    }

    fn power_on_reset(&mut self, regs: &mut RegFile, now: Nanos) {
        regs.set(reg::CTRL_MEAS, 0);
        regs.set(reg::CONFIG, 0);
        set_data(regs, BaroSample { adc_t: SKIPPED, adc_p: SKIPPED });
        self.reset_at = now;
        self.forced_end = None;
        self.normal_anchor = None;
        self.pending = None;
        self.checked_until = now;
        self.iir = [None; 2];
    }

    /// The result of a conversion ending at `t` with settings `ctrl_meas`
    /// and filter coefficient `c`: a measured channel goes through its
    /// filter, a skipped one reads 0x80000 and keeps its filter memory.
    fn convert(&mut self, track: Input<'_, BaroSample>, t: Nanos, ctrl_meas: u8, c: u64) -> BaroSample {
        let s = track.at(t);
        // A skipped fault reads the pressure channel as oversampling off does.
        let ctrl_meas = if track.faults.specific(Specific::Skipped, t) { ctrl_meas & !0x1C } else { ctrl_meas };
        let mut channel = |i: usize, osrs: u8, adc: u32| {
            if osrs & 0x07 == 0 {
                SKIPPED
            } else {
                let m = iir_step(self.iir[i], adc, c);
                self.iir[i] = Some(m);
                iir_output(m)
            }
        };
        BaroSample { adc_t: channel(0, ctrl_meas >> 5, s.adc_t), adc_p: channel(1, ctrl_meas >> 2, s.adc_p) }
    }

    /// Conversions `from + 1 ..= to` of the normal-mode schedule whose first
    /// conversion ends at `first_end`, one every `period`, each through the
    /// filter; returns the last one's result. With the filter off only the
    /// last one matters. With it on, once the memory stops changing over a
    /// stretch where the track holds one value, the rest of the stretch
    /// changes nothing and is skipped.
    fn normal_conversions(
        &mut self,
        track: Input<'_, BaroSample>,
        ctrl: u8,
        c: u64,
        schedule: [Nanos; 2],
        from: u64,
        to: u64,
    ) -> BaroSample {
        let [first_end, period] = schedule;
        let end = |k: u64| first_end.saturating_add((k - 1).saturating_mul(period));
        let mut k = if c == 1 { to } else { from + 1 };
        loop {
            let before = self.iir;
            let out = self.convert(track, end(k), ctrl, c);
            if k >= to {
                return out;
            }
            k = if self.iir != before {
                k + 1
            } else {
                match track.next_time_after(end(k)) {
                    // The first conversion ending at or after the next track sample.
                    Some(next) => (next.saturating_sub(first_end).div_ceil(period.max(1)) + 1).clamp(k + 1, to),
                    None => to,
                }
            };
        }
    }
}

impl RegisterDevice for Bmp280Model {
    type Sample = BaroSample;
    const NAME: &'static str = "bmp280";
    const DATA_START: u8 = reg::PRESS_MSB;
    const INPUT_UNIT: &'static str = "Pa";
    const INPUT_AXES: usize = 1;
    const SPECIFIC_FAULTS: &'static [Specific] = &[Specific::Skipped];

    /// The pressure, in Pa through the device's own calibration (the
    /// firmware's compensation of the sample, the change added, inverted
    /// back at the sample's temperature); the temperature is not an input.
    fn input_map(&self) -> Option<InputMap<BaroSample>> {
        let cal = self.calibration;
        Some(std::sync::Arc::new(move |s: BaroSample, d: [f64; 3]| {
            let (t_fine, _) = cal.compensate_t(s.adc_t);
            let p = f64::from(cal.compensate_p(s.adc_p, t_fine)) + d[0];
            BaroSample { adc_t: s.adc_t, adc_p: cal.invert_p(p.round().clamp(0.0, f64::from(u32::MAX)) as u32, t_fine) }
        }))
    }

    /// The 20-bit values the data registers hold.
    fn output(regs: &RegFile) -> BaroSample {
        let three = |r: u8| decode_adc([regs.get(r), regs.get(r + 1), regs.get(r + 2)]);
        BaroSample { adc_t: three(reg::TEMP_MSB), adc_p: three(reg::PRESS_MSB) }
    }

    fn update(&mut self, chip: &mut Chip<BaroSample>, now: Nanos) {
        let regs = &mut chip.regs;
        let ctrl = regs.get(reg::CTRL_MEAS);
        if let Some(end) = self.forced_end.filter(|&end| end <= now) {
            let c = filter_coefficient(regs.get(reg::CONFIG));
            self.pending = Some(self.convert(input(&chip.track, &chip.faults), end, ctrl, c));
            self.forced_end = None;
            regs.set(reg::CTRL_MEAS, ctrl & !0x03);
        }
        let mut measuring = self.forced_end.is_some();
        if let Some(anchor) = self.normal_anchor {
            let t_meas = t_measure_ns(ctrl);
            let period = t_meas.saturating_add(t_standby_ns(regs.get(reg::CONFIG)));
            let first_end = anchor.saturating_add(t_meas);
            let done = |t: Nanos| events_by(first_end, period, t);
            let (before, after) = (done(self.checked_until), done(now));
            if after > before {
                let c = filter_coefficient(regs.get(reg::CONFIG));
                let track = input(&chip.track, &chip.faults);
                self.pending = Some(self.normal_conversions(track, ctrl, c, [first_end, period], before, after));
            }
            if now >= anchor && (now - anchor) % period < t_meas {
                measuring = true;
            }
        }
        self.checked_until = self.checked_until.max(now);
        if !regs.in_read_burst() {
            if let Some(s) = self.pending.take() {
                set_data(regs, s);
            }
        }
        let im_update = now >= self.reset_at && now - self.reset_at < STARTUP_NS;
        let status = if measuring { STATUS_MEASURING } else { 0 } | if im_update { STATUS_IM_UPDATE } else { 0 };
        regs.set(reg::STATUS, status);
    }

    fn write_reg(&mut self, chip: &mut Chip<BaroSample>, r: u8, value: u8, now: Nanos) {
        let regs = &mut chip.regs;
        match r {
            reg::RESET if value == RESET_MAGIC => self.power_on_reset(regs, now),
            reg::CTRL_MEAS => {
                regs.set(r, value);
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
                // Bit 1 is reserved. Writing the filter resets it.
                regs.set(r, value & !0x02);
                self.iir = [None; 2];
                if self.normal_anchor.is_some() {
                    self.normal_anchor = Some(now);
                    self.checked_until = now;
                }
            }
            _ => {}
        }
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
        assert_eq!(dev(&bus).pointer(), reg::CALIB00);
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

    /// One forced conversion (×1 T, ×1 P unless `ctrl` says otherwise,
    /// 5.5 ms) triggered at `t` and read 6 ms later.
    fn forced(bus: &mut Bus, ctrl: u8, t: Nanos) -> BaroSample {
        assert!(write_regs(bus, A, reg::CTRL_MEAS, &[ctrl], t));
        read_data(bus, t + ms(6))
    }

    #[test]
    fn iir_step_response_matches_the_datasheet_table() {
        // BMP-DS Table 6: samples to reach >= 75 % of a step, for filter off, 2, 4, 8, 16.
        let (a, b) = (baro(400_000, 300_000), baro(500_000, 420_000));
        for (code, samples) in [(0u8, 1u64), (1, 2), (2, 5), (3, 11), (4, 22), (7, 22)] {
            let track = Track::new(vec![(0, a), (ms(100), b)]).expect("valid track");
            let mut bus = bus_with(track);
            write_regs(&mut bus, A, reg::CONFIG, &[code << 2], 0);
            assert_eq!(filter_coefficient(code << 2), [1, 2, 4, 8, 16, 16, 16, 16][usize::from(code)]);
            assert_eq!(forced(&mut bus, 0x25, 0), a, "the first value after a reset passes through");
            assert_eq!(forced(&mut bus, 0x25, ms(50)), a);
            let reached = |s: BaroSample| {
                4 * (s.adc_t - a.adc_t) >= 3 * (b.adc_t - a.adc_t) && 4 * (s.adc_p - a.adc_p) >= 3 * (b.adc_p - a.adc_p)
            };
            let n = (1..=40u64).find(|&n| reached(forced(&mut bus, 0x25, ms(100) + n * ms(10)))).expect("reaches 75 %");
            assert_eq!(n, samples, "filter code {code}");
        }
    }

    #[test]
    fn iir_matches_the_datasheet_recursion_over_every_normal_mode_conversion() {
        // Normal mode, x1/x1 (5.5 ms) + t_sb 0.5 ms: a conversion ends every 6 ms
        // from 15.5 ms; the track changes every 7 ms; reads come at irregular
        // times, so most conversions are never read and must still count.
        let mut rng = Lcg(2024);
        let track_samples: Vec<(Nanos, BaroSample)> = (0..150u64)
            .map(|i| (i * ms(7), baro(300_000 + rng.below(400_000), 200_000 + rng.below(600_000))))
            .collect();
        let track = Track::new(track_samples).expect("valid track");
        for code in [1u8, 2, 3, 4] {
            let c = filter_coefficient(code << 2) as f64;
            let mut bus = bus_with(track.clone());
            assert!(write_raw(&mut bus, A, &[reg::CONFIG, code << 2, reg::CTRL_MEAS, 0x27], ms(10)));
            let end = |k: u64| ms(10) + 5_500_000 + (k - 1) * ms(6);
            // The datasheet's recursion in f64, one step per conversion.
            let mut reference: Vec<[f64; 2]> = Vec::new();
            let mut t = ms(10);
            while t < ms(1200) {
                t += Nanos::from(rng.below(40_000_000));
                let got = read_data(&mut bus, t);
                while end(reference.len() as u64 + 1) <= t {
                    let x = track.at(end(reference.len() as u64 + 1));
                    let x = [f64::from(x.adc_t), f64::from(x.adc_p)];
                    let y = match reference.last() {
                        None => x,
                        Some(y) => [0, 1].map(|i| (y[i] * (c - 1.0) + x[i]) / c),
                    };
                    reference.push(y);
                }
                let Some(y) = reference.last() else {
                    assert_eq!(got, baro(SKIPPED, SKIPPED), "nothing converted yet at {t}");
                    continue;
                };
                for (got, want) in [(got.adc_t, y[0]), (got.adc_p, y[1])] {
                    assert!((f64::from(got) - want).abs() <= 1.0, "filter {c}, {t} ns: {got} against {want}");
                }
            }
            assert!(reference.len() > 190, "{} conversions", reference.len());
            // Long after the track's last sample the filter has settled on it exactly.
            let last = *track.at(u64::MAX);
            assert_eq!(read_data(&mut bus, ms(60_000)), baro(last.adc_t, last.adc_p));
        }
    }

    #[test]
    fn writing_config_resets_the_filter_and_a_skipped_channel_keeps_its_memory() {
        let track = Track::new(vec![
            (0, baro(400_000, 300_000)),
            (ms(1000), baro(480_000, 340_000)),
            (ms(2000), baro(520_000, 360_000)),
        ])
        .expect("valid track");
        let mut bus = bus_with(track);
        write_regs(&mut bus, A, reg::CONFIG, &[0x08], 0); // filter 4
        for i in 0..5 {
            assert_eq!(forced(&mut bus, 0x25, i * ms(10)), baro(400_000, 300_000));
        }
        // The step: a quarter of the way per conversion.
        assert_eq!(forced(&mut bus, 0x25, ms(1000)), baro(420_000, 310_000));
        assert_eq!(forced(&mut bus, 0x25, ms(1010)), baro(435_000, 317_500));
        // Writing config (even the same value) resets it: the next value passes through.
        write_regs(&mut bus, A, reg::CONFIG, &[0x08], ms(1020));
        assert_eq!(forced(&mut bus, 0x25, ms(1030)), baro(480_000, 340_000));
        // Temperature skipped (osrs_t 000): it reads 0x80000 and its memory
        // stays at 480 000 while the pressure filters on.
        assert_eq!(forced(&mut bus, 0x05, ms(2000)), baro(SKIPPED, 345_000));
        assert_eq!(forced(&mut bus, 0x05, ms(2010)), baro(SKIPPED, 348_750));
        // Re-enabled: filtered from the memory of its last measurement.
        assert_eq!(forced(&mut bus, 0x25, ms(2020)), baro(490_000, 351_563), "351 562.5, rounded");
        // A soft reset resets the filter too.
        write_regs(&mut bus, A, reg::RESET, &[RESET_MAGIC], ms(2030));
        write_regs(&mut bus, A, reg::CONFIG, &[0x08], ms(2032));
        assert_eq!(forced(&mut bus, 0x25, ms(2040)), baro(520_000, 360_000));
        // Off again: the adc values themselves.
        write_regs(&mut bus, A, reg::CONFIG, &[0x00], ms(2050));
        assert_eq!(forced(&mut bus, 0x25, ms(2060)), baro(520_000, 360_000));
    }
}
