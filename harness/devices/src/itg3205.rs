//! Register-level emulation of the InvenSense **ITG-3205** (ITG-3200
//! compatible) gyroscope as an I²C slave (SENSORS.md §4; bus rules §1).
//!
//! * Address 0x68 (AD0 low, as on the SEN0140), 0x69 with
//!   [`Itg3205::with_address`]. WHO_AM_I 0x00 reads 0x68 (§4.1). Writes to
//!   WHO_AM_I are stored (bits 6:1) and read back, but do not move the
//!   device's address (❓ §4.1: "optionally honour").
//! * Registers (§4.2): SMPLRT_DIV 0x15, DLPF_FS 0x16, INT_CFG 0x17,
//!   INT_STATUS 0x1A, data 0x1B–0x22 (TEMP, X, Y, Z, each high byte first,
//!   §4.3), PWR_MGM 0x3E. All reset to 0x00 (DLPF_FS power-on value ❓,
//!   assumed 0x00). Other registers read 0x00 and ignore writes.
//! * Burst reads and writes increment over 0x00–0x22; once the pointer is
//!   past 0x22 it stops advancing and reads return 0 (⚠️ §4.4). PWR_MGM
//!   (0x3E) is addressed directly; after it the pointer also parks at 0x3F.
//! * **DLPF_FS writes take effect at once** and read back straight away
//!   (bits 4:0 stored), like every other register; the sample clock restarts
//!   at the write, as for SMPLRT_DIV. SENSORS.md §4.5 reports one board on
//!   which a read-back straight after the write returned the old value (the
//!   CircuitPython SEN0140 port's README, one board, no datasheet text). That
//!   is not solid enough to model: the datasheet (PS-ITG-3200A §8) says
//!   nothing of a delay, and the widely used DFRobot and FreeIMU drivers set
//!   FS_SEL and then DLPF_CFG by two read-modify-writes in a row, which would
//!   lose FS_SEL on a chip that delayed the write, and they are the vendor's
//!   own drivers for this board's gyro. The delayed write that used to be
//!   modelled here made exactly those drivers lose FS_SEL.
//! * The sample period is (DLPF_CFG = 0 ? 125 µs : 1 ms) · (SMPLRT_DIV + 1)
//!   (§4.2); DLPF_CFG 7 (reserved) is taken as 1 kHz.
//! * INT_STATUS bit 0 RAW_DATA_RDY is set when a new sample is available: a
//!   new track sample or a tick of the sample clock since it was last
//!   cleared. Reading INT_STATUS clears it, or reading any register when
//!   INT_CFG bit 4 INT_ANYRD_2CLEAR is set (⚠️ §4.5). It is set whatever
//!   RAW_RDY_EN says (the enable only routes it to the INT pin).
//!   Bit 2 ITG_RDY (PLL ready) always reads 1: the clock is never waited for
//!   (❓, chosen so drivers that wait for it proceed).
//! * PWR_MGM bit 7 H_RESET restores every register to its reset value and
//!   self-clears (❓ §4.2). Bit 6 SLEEP freezes the output at the sample it
//!   held when SLEEP was set, and stops RAW_DATA_RDY. The STBY_xG bits and
//!   CLK_SEL are stored only.
//! * The output follows the track sample-and-hold at the time of the read;
//!   the data registers are held still from the first byte of a read
//!   transaction to its end, so a burst is one coherent sample. The track
//!   holds temperature and rate counts at FS_SEL = 3 (±2000 °/s, 14.375 LSB
//!   per °/s, §4.3, the only range the datasheet defines). **The rate scale
//!   follows FS_SEL** (DLPF_FS bits 4:3): each step below 3 halves the range
//!   and doubles the counts ([`scale_rate`]: ×2 at FS_SEL 2, ×4 at 1, ×8 at
//!   0, saturating at ±32767/−32768), the pattern of InvenSense's ±250…±2000
//!   °/s gyro ranges. FS_SEL 0–2 are reserved on this part ("without FS_SEL
//!   = 3 every reading is wrong", §4.3; how they are wrong is ❓): the model
//!   makes a driver that never sets FS_SEL = 3 read rates 8× too large,
//!   starting from the power-on DLPF_FS = 0x00. Temperature is not scaled.

use crate::device::{Chip, Emulated, RegisterDevice};
use crate::regs::{Protocol, RegFile, WriteMode};
use crate::{periods_elapsed, GyroSample, Nanos, Track};

/// 7-bit address with AD0 low (the SEN0140 strapping).
pub const DEFAULT_ADDRESS: u8 = 0x68;
/// 7-bit address with AD0 high.
pub const ALT_ADDRESS: u8 = 0x69;

/// Register addresses (SENSORS.md §4.2).
pub mod reg {
    pub const WHO_AM_I: u8 = 0x00;
    pub const SMPLRT_DIV: u8 = 0x15;
    pub const DLPF_FS: u8 = 0x16;
    pub const INT_CFG: u8 = 0x17;
    pub const INT_STATUS: u8 = 0x1A;
    pub const TEMP_OUT_H: u8 = 0x1B;
    pub const GYRO_XOUT_H: u8 = 0x1D;
    pub const GYRO_YOUT_H: u8 = 0x1F;
    pub const GYRO_ZOUT_H: u8 = 0x21;
    pub const GYRO_ZOUT_L: u8 = 0x22;
    pub const PWR_MGM: u8 = 0x3E;
}

/// WHO_AM_I value (bits 6:1 = 110100).
pub const WHO_AM_I_VALUE: u8 = 0x68;
/// INT_STATUS RAW_DATA_RDY bit.
pub const INT_RAW_DATA_RDY: u8 = 0x01;
/// INT_STATUS ITG_RDY bit.
pub const INT_ITG_RDY: u8 = 0x04;
/// INT_CFG INT_ANYRD_2CLEAR bit.
pub const INT_CFG_ANYRD_2CLEAR: u8 = 0x10;
/// PWR_MGM H_RESET bit.
pub const PWR_MGM_H_RESET: u8 = 0x80;
/// PWR_MGM SLEEP bit.
pub const PWR_MGM_SLEEP: u8 = 0x40;

/// Sample period for the given SMPLRT_DIV and DLPF_FS values (§4.2).
pub fn sample_period_ns(smplrt_div: u8, dlpf_fs: u8) -> Nanos {
    let internal: Nanos = if dlpf_fs & 0x07 == 0 { 125_000 } else { 1_000_000 };
    internal * (Nanos::from(smplrt_div) + 1)
}

/// The FS_SEL field of a DLPF_FS value (bits 4:3).
pub fn fs_sel(dlpf_fs: u8) -> u8 {
    (dlpf_fs >> 3) & 0x03
}

/// A rate as the data registers show it at `fs_sel`: `counts` at FS_SEL 3
/// (the track's scale) times 2^(3 − fs_sel), saturated to 16 bits.
pub fn scale_rate(counts: i16, fs_sel: u8) -> i16 {
    let scaled = i32::from(counts) << (3 - (fs_sel & 0x03));
    // In range after the clamp.
    scaled.clamp(i32::from(i16::MIN), i32::from(i16::MAX)) as i16
}

/// The ITG's increment rule: +1 up to 0x22 (and from PWR_MGM), then park.
fn next_pointer(r: u8) -> u8 {
    if r <= reg::GYRO_ZOUT_L || r == reg::PWR_MGM {
        r + 1
    } else {
        r
    }
}

/// The emulated ITG-3205 (its register map and physics on the device base).
pub type Itg3205 = Emulated<Itg3205Model>;

/// The ITG-3205's register map and physics.
#[derive(Debug, Clone, Default)]
pub struct Itg3205Model {
    raw_ready: bool,
    /// Sample events up to this time have been looked at.
    checked_until: Nanos,
    /// Anchor of the sample clock (last reset or rate change).
    tick_anchor: Nanos,
    /// The output held while SLEEP is set.
    frozen: Option<GyroSample>,
}

impl Itg3205 {
    /// An ITG-3205 at 0x68 serving `track`, in its power-on state.
    pub fn new(track: Track<GyroSample>) -> Self {
        let protocol = Protocol { write_mode: WriteMode::Sequential, pointer_mask: 0xFF, next: next_pointer };
        let mut regs = RegFile::new(protocol);
        let mut model = Itg3205Model::default();
        model.reset(&mut regs, 0);
        Emulated::from_parts(DEFAULT_ADDRESS, regs, track, model)
    }
}

impl Itg3205Model {
    /// H_RESET / power-on: every register to its reset value.
    fn reset(&mut self, regs: &mut RegFile, now: Nanos) {
        for r in [reg::SMPLRT_DIV, reg::DLPF_FS, reg::INT_CFG, reg::INT_STATUS, reg::PWR_MGM] {
            regs.set(r, 0);
        }
        regs.set(reg::WHO_AM_I, WHO_AM_I_VALUE);
        self.raw_ready = false;
        self.frozen = None;
        self.tick_anchor = now;
        self.checked_until = now;
    }

    fn set_int_status(&self, regs: &mut RegFile) {
        let rdy = if self.raw_ready { INT_RAW_DATA_RDY } else { 0 };
        regs.set(reg::INT_STATUS, rdy | INT_ITG_RDY);
    }
}

fn period(regs: &RegFile) -> Nanos {
    sample_period_ns(regs.get(reg::SMPLRT_DIV), regs.get(reg::DLPF_FS))
}

impl RegisterDevice for Itg3205Model {
    type Sample = GyroSample;
    const NAME: &'static str = "itg3205";
    const INPUT_UNIT: &'static str = "°/s";
    const INPUT_AXES: usize = 3;

    /// The track's rate counts, 14.375 per °/s; the temperature is not an input.
    fn input_map(&self) -> Option<crate::fault::InputMap<GyroSample>> {
        Some(std::sync::Arc::new(|s: GyroSample, d: [f64; 3]| GyroSample {
            temp: s.temp,
            rate: [0, 1, 2].map(|i| crate::fault::add_counts(s.rate[i], d[i], 14.375)),
        }))
    }
    const DATA_START: u8 = reg::TEMP_OUT_H;

    fn output(regs: &RegFile) -> GyroSample {
        let word = |r: u8| regs.get_be16(r) as i16;
        GyroSample {
            temp: word(reg::TEMP_OUT_H),
            rate: [word(reg::GYRO_XOUT_H), word(reg::GYRO_YOUT_H), word(reg::GYRO_ZOUT_H)],
        }
    }

    fn update(&mut self, chip: &mut Chip<GyroSample>, now: Nanos) {
        let regs = &mut chip.regs;
        if self.frozen.is_none() {
            let from = self.checked_until;
            let period = period(regs);
            if now > from
                && (chip.track.has_sample_in(from, now)
                    || periods_elapsed(self.tick_anchor, period, now) > periods_elapsed(self.tick_anchor, period, from))
            {
                self.raw_ready = true;
            }
        }
        self.checked_until = self.checked_until.max(now);
        if !regs.in_read_burst() {
            let sample = self.frozen.unwrap_or_else(|| {
                let s = chip.faults.input_at(&chip.track, now);
                let fs = fs_sel(regs.get(reg::DLPF_FS));
                GyroSample { temp: s.temp, rate: s.rate.map(|r| scale_rate(r, fs)) }
            });
            regs.set_be16(reg::TEMP_OUT_H, sample.temp as u16);
            for (i, rate) in sample.rate.iter().enumerate() {
                regs.set_be16(reg::GYRO_XOUT_H + 2 * i as u8, *rate as u16);
            }
        }
        self.set_int_status(regs);
    }

    fn write_reg(&mut self, chip: &mut Chip<GyroSample>, r: u8, value: u8, now: Nanos) {
        let regs = &mut chip.regs;
        match r {
            reg::WHO_AM_I => regs.set(r, value & 0x7E),
            // Bits 7:5 of DLPF_FS are not defined.
            reg::SMPLRT_DIV | reg::DLPF_FS => {
                regs.set(r, if r == reg::DLPF_FS { value & 0x1F } else { value });
                self.tick_anchor = now;
            }
            // Bits 3 and 1 are not defined.
            reg::INT_CFG => regs.set(r, value & 0xF5),
            reg::PWR_MGM => {
                if value & PWR_MGM_H_RESET != 0 {
                    self.reset(regs, now);
                } else {
                    regs.set(r, value);
                    if value & PWR_MGM_SLEEP != 0 {
                        if self.frozen.is_none() {
                            self.frozen = Some(Self::output(regs));
                        }
                    } else if self.frozen.take().is_some() {
                        self.checked_until = now;
                    }
                }
            }
            _ => {}
        }
    }

    /// Reading INT_STATUS (or any register with INT_ANYRD_2CLEAR) clears RAW_DATA_RDY.
    fn after_read(&mut self, chip: &mut Chip<GyroSample>, r: u8) {
        if r == reg::INT_STATUS || chip.regs.get(reg::INT_CFG) & INT_CFG_ANYRD_2CLEAR != 0 {
            self.raw_ready = false;
            self.set_int_status(&mut chip.regs);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;
    use crate::{ms, Bus, Fault, Served};

    const A: u8 = DEFAULT_ADDRESS;

    fn gyro(temp: i16, x: i16, y: i16, z: i16) -> GyroSample {
        GyroSample { temp, rate: [x, y, z] }
    }

    fn bus_with(track: Track<GyroSample>) -> Bus {
        let mut bus = Bus::new();
        bus.attach(Itg3205::new(track));
        bus
    }

    fn dev(bus: &Bus) -> &Itg3205 {
        bus.device::<Itg3205>().expect("itg3205 attached")
    }

    /// The PODA firmware's init (the CircuitPython SEN0140 port's, §4.6).
    fn firmware_init(bus: &mut Bus, t: Nanos) {
        let who = read_regs(bus, A, reg::WHO_AM_I, 1, t)[0];
        assert_eq!(who & 0x7E, 0x68);
        assert!(write_regs(bus, A, reg::PWR_MGM, &[0x80], t));
        assert!(write_regs(bus, A, reg::PWR_MGM, &[0x01], t + ms(20)));
        assert!(write_regs(bus, A, reg::DLPF_FS, &[0x1B], t + ms(20)));
        assert!(write_regs(bus, A, reg::SMPLRT_DIV, &[9], t + ms(20)));
    }

    #[test]
    fn who_am_i_and_reset_values() {
        let mut bus = bus_with(Track::constant(gyro(0, 0, 0, 0)));
        assert_eq!(read_regs(&mut bus, A, reg::WHO_AM_I, 1, 0), vec![0x68]);
        assert_eq!(read_regs(&mut bus, A, reg::SMPLRT_DIV, 3, 0), vec![0, 0, 0]);
        assert_eq!(read_regs(&mut bus, A, reg::PWR_MGM, 1, 0), vec![0]);
        assert_eq!(read_regs(&mut bus, A, 0x05, 1, 0), vec![0]);
        write_regs(&mut bus, A, 0x05, &[0xAB], 0);
        assert_eq!(read_regs(&mut bus, A, 0x05, 1, 0), vec![0]);
        assert!(probe(&mut bus, A, 0));
        assert!(!probe(&mut bus, ALT_ADDRESS, 0));
    }

    #[test]
    fn big_endian_data_and_served_log() {
        // +100 °/s = 1438 (05 9E), -100 °/s (FA 62), 25 °C = -16000 (C1 80) (§4.3).
        let mut bus = bus_with(Track::constant(gyro(-16000, 1438, -1438, 1)));
        firmware_init(&mut bus, 0);
        let b = read_regs(&mut bus, A, reg::TEMP_OUT_H, 8, ms(30));
        assert_eq!(b, vec![0xC1, 0x80, 0x05, 0x9E, 0xFA, 0x62, 0x00, 0x01]);
        // A 6-byte read from 0x1D (DFRobot, FreeIMU) is not logged.
        assert_eq!(read_regs(&mut bus, A, reg::GYRO_XOUT_H, 6, ms(31)), b[2..].to_vec());
        // Seeed reads H and L as single bytes.
        assert_eq!(read_regs(&mut bus, A, reg::GYRO_YOUT_H, 1, ms(32)), vec![0xFA]);
        assert_eq!(dev(&bus).served(), &[Served { t_ns: ms(30), sample: gyro(-16000, 1438, -1438, 1) }]);
        assert_eq!(read_regs_rs(&mut bus, A, reg::TEMP_OUT_H, 2, ms(33)), vec![0xC1, 0x80]);
        assert_eq!(dev(&bus).served().len(), 2);
    }

    #[test]
    fn burst_stops_past_0x22() {
        let mut bus = bus_with(Track::constant(gyro(0x0102, 0x0304, 0x0506, 0x0708)));
        write_regs(&mut bus, A, reg::DLPF_FS, &[0x18], 0); // FS_SEL 3: the track's scale
        let b = read_regs(&mut bus, A, reg::GYRO_ZOUT_H, 5, 0);
        assert_eq!(b, vec![0x07, 0x08, 0, 0, 0]);
        assert_eq!(dev(&bus).pointer(), 0x23, "parked past 0x22");
        // A burst through INT_STATUS into the data.
        let b = read_regs(&mut bus, A, 0x19, 4, 0);
        assert_eq!(b[0], 0);
        assert_eq!(&b[2..], &[0x01, 0x02]);
        // Burst write over SMPLRT_DIV, DLPF_FS, INT_CFG.
        assert!(write_regs(&mut bus, A, reg::SMPLRT_DIV, &[7, 0x18, 0x05], 0));
        assert_eq!(read_regs(&mut bus, A, reg::SMPLRT_DIV, 1, 0), vec![7]);
        assert_eq!(read_regs(&mut bus, A, reg::INT_CFG, 1, 0), vec![0x05]);
        // Writes past 0x22 are ignored and do not wander into PWR_MGM.
        write_regs(&mut bus, A, 0x3C, &[0x41, 0x42, 0x43], 0);
        assert_eq!(read_regs(&mut bus, A, reg::PWR_MGM, 1, 0), vec![0]);
    }

    #[test]
    fn dlpf_fs_write_is_immediate_so_read_modify_writes_keep_fs_sel() {
        let mut bus = bus_with(Track::constant(gyro(0, 100, 0, 0)));
        // DFRobot / FreeIMU begin(): SMPLRT_DIV, then FS_SEL = 3 and DLPF_CFG = 0
        // by two read-modify-writes of DLPF_FS in a row.
        write_regs(&mut bus, A, reg::SMPLRT_DIV, &[0], ms(1));
        let old = read_regs(&mut bus, A, reg::DLPF_FS, 1, ms(1))[0];
        write_regs(&mut bus, A, reg::DLPF_FS, &[(old & !0x18) | 3 << 3], ms(1));
        let old = read_regs(&mut bus, A, reg::DLPF_FS, 1, ms(1))[0];
        assert_eq!(old, 0x18, "reads back at once");
        write_regs(&mut bus, A, reg::DLPF_FS, &[old & !0x07], ms(1));
        assert_eq!(read_regs(&mut bus, A, reg::DLPF_FS, 1, ms(1)), vec![0x18], "FS_SEL kept");
        assert_eq!(read_regs(&mut bus, A, reg::GYRO_XOUT_H, 2, ms(2)), vec![0, 100], "FS_SEL 3 scale");
        // The CircuitPython port's check after 5 ms still passes; bits 7:5 are not stored.
        let mut bus = bus_with(Track::constant(gyro(0, 0, 0, 0)));
        firmware_init(&mut bus, 0);
        assert_eq!(read_regs(&mut bus, A, reg::DLPF_FS, 1, ms(25)), vec![0x1B]);
        write_regs(&mut bus, A, reg::DLPF_FS, &[0xFB], ms(26));
        assert_eq!(read_regs(&mut bus, A, reg::DLPF_FS, 1, ms(26)), vec![0x1B]);
    }

    #[test]
    fn rate_scale_follows_fs_sel() {
        assert_eq!(scale_rate(1438, 3), 1438);
        assert_eq!(scale_rate(1438, 2), 2876);
        assert_eq!(scale_rate(-1438, 1), -5752);
        assert_eq!(scale_rate(1438, 0), 11504);
        assert_eq!(scale_rate(5000, 0), i16::MAX, "saturates");
        assert_eq!(scale_rate(-5000, 0), i16::MIN);
        assert_eq!(scale_rate(i16::MIN, 3), i16::MIN);
        let mut bus = bus_with(Track::constant(gyro(-16000, 1438, -1438, 5000)));
        firmware_init(&mut bus, 0); // DLPF_FS 0x1B: FS_SEL 3
        let rates = |bus: &mut Bus, t: Nanos| {
            let b = read_regs(bus, A, reg::TEMP_OUT_H, 8, t);
            let w = |i: usize| i16::from_be_bytes([b[i], b[i + 1]]);
            [w(0), w(2), w(4), w(6)]
        };
        assert_eq!(rates(&mut bus, ms(30)), [-16000, 1438, -1438, 5000]);
        // FS_SEL 2, 1, 0 (DLPF_CFG 3 kept): the counts double at each step; temperature does not move.
        write_regs(&mut bus, A, reg::DLPF_FS, &[0x13], ms(31));
        assert_eq!(rates(&mut bus, ms(31)), [-16000, 2876, -2876, 10000]);
        write_regs(&mut bus, A, reg::DLPF_FS, &[0x0B], ms(32));
        assert_eq!(rates(&mut bus, ms(32)), [-16000, 5752, -5752, 20000]);
        write_regs(&mut bus, A, reg::DLPF_FS, &[0x03], ms(33));
        assert_eq!(rates(&mut bus, ms(33)), [-16000, 11504, -11504, i16::MAX]);
        // H_RESET puts DLPF_FS back to 0x00: FS_SEL 0 until a driver sets 3.
        write_regs(&mut bus, A, reg::DLPF_FS, &[0x18], ms(34));
        write_regs(&mut bus, A, reg::PWR_MGM, &[0x80], ms(35));
        assert_eq!(rates(&mut bus, ms(60)), [-16000, 11504, -11504, i16::MAX]);
        let served: Vec<i16> = dev(&bus).served().iter().map(|s| s.sample.rate[0]).collect();
        assert_eq!(served, vec![1438, 2876, 5752, 11504, 11504], "the log holds what the registers held");
    }

    #[test]
    fn raw_data_ready() {
        let track = Track::new(vec![(0, gyro(0, 1, 1, 1)), (ms(3), gyro(0, 2, 2, 2))]).expect("valid track");
        let mut bus = bus_with(track);
        // The sample clock restarts at the DLPF_FS and SMPLRT_DIV writes, at 0.
        write_regs(&mut bus, A, reg::DLPF_FS, &[0x1B], 0);
        write_regs(&mut bus, A, reg::SMPLRT_DIV, &[99], 0); // 1 kHz / 100: 100 ms
        assert_eq!(read_regs(&mut bus, A, reg::INT_STATUS, 1, ms(1)), vec![0x04]);
        assert_eq!(read_regs(&mut bus, A, reg::DLPF_FS, 1, ms(2)), vec![0x1B]);
        assert_eq!(read_regs(&mut bus, A, reg::INT_STATUS, 1, ms(4)), vec![0x05], "new track sample");
        assert_eq!(read_regs(&mut bus, A, reg::INT_STATUS, 1, ms(5)), vec![0x04], "cleared by reading");
        assert_eq!(read_regs(&mut bus, A, reg::INT_STATUS, 1, ms(100) - 1), vec![0x04]);
        assert_eq!(read_regs(&mut bus, A, reg::INT_STATUS, 1, ms(101)), vec![0x05], "sample clock tick");
        // INT_ANYRD_2CLEAR: reading any register clears it.
        write_regs(&mut bus, A, reg::INT_CFG, &[0x11], ms(150));
        assert!(probe(&mut bus, A, ms(201)));
        assert_eq!(dev(&bus).reg(reg::INT_STATUS), 0x04 | 0x01, "tick at 200 ms");
        read_regs(&mut bus, A, reg::TEMP_OUT_H, 2, ms(202));
        assert_eq!(dev(&bus).reg(reg::INT_STATUS), 0x04);
    }

    #[test]
    fn h_reset_restores_defaults_and_self_clears() {
        let mut bus = bus_with(Track::constant(gyro(0, 0, 0, 0)));
        write_regs(&mut bus, A, reg::SMPLRT_DIV, &[9, 0x1B, 0x11], 0);
        write_regs(&mut bus, A, reg::PWR_MGM, &[0x01], ms(5));
        assert_eq!(read_regs(&mut bus, A, reg::SMPLRT_DIV, 3, ms(5)), vec![9, 0x1B, 0x11]);
        // Seeed: PWR_MGM = 0x80.
        write_regs(&mut bus, A, reg::PWR_MGM, &[0x80], ms(6));
        assert_eq!(read_regs(&mut bus, A, reg::PWR_MGM, 1, ms(6)), vec![0]);
        assert_eq!(read_regs(&mut bus, A, reg::SMPLRT_DIV, 3, ms(6)), vec![0, 0, 0]);
        assert_eq!(read_regs(&mut bus, A, reg::WHO_AM_I, 1, ms(6)), vec![0x68]);
    }

    #[test]
    fn sleep_freezes_output() {
        let track = Track::new(vec![(0, gyro(5, 1, 1, 1)), (ms(10), gyro(6, 2, 2, 2))]).expect("valid track");
        let mut bus = bus_with(track);
        write_regs(&mut bus, A, reg::PWR_MGM, &[0x40], ms(5));
        assert_eq!(read_regs(&mut bus, A, reg::TEMP_OUT_H, 2, ms(20)), vec![0, 5]);
        write_regs(&mut bus, A, reg::PWR_MGM, &[0x01], ms(21));
        assert_eq!(read_regs(&mut bus, A, reg::TEMP_OUT_H, 2, ms(22)), vec![0, 6]);
    }

    #[test]
    fn nack_when_faulted() {
        let mut bus = bus_with(Track::constant(gyro(0, 0, 0, 0)));
        bus.set_fault("itg3205", Fault::Detached);
        assert!(!probe(&mut bus, A, 0));
        assert_eq!(read_regs(&mut bus, A, reg::WHO_AM_I, 1, 0), vec![0xFF]);
        assert_eq!(dev(&bus).stats().read_transactions, 0);
    }
}
