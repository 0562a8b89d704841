//! Register-level emulation of the Garmin **LIDAR-Lite v3** laser
//! rangefinder as an I²C slave (SENSORS.md §7; bus rules §1).
//!
//! * Address 0x62 (§7.1). The secondary-address unlock (0x18–0x1A, 0x1E) is
//!   stored but not acted on: the device keeps answering its one address.
//! * Register byte bit 7 is the auto-increment flag (§7.4); as SENSORS
//!   recommends, it is masked off and the pointer always auto-increments
//!   (over 0x00–0x7F, wrapping), so 0x8F and plain 0x0F both read the
//!   distance as two bytes, and writes auto-increment too.
//! * ACQ_COMMAND 0x00 (write-only, reads 0): 0x00 resets every register to
//!   its default, clears the results and cancels a measurement; the device
//!   then re-initialises for [`REINIT_NS`] = 22 ms ("re-initialization takes
//!   approximately 22 ms", Garmin's v3 library, SENSORS.md §7.5), NACKing
//!   its address, and any further byte of the reset's own transaction,
//!   until then (❓ §7.5, §9.6: the NACK itself is an assumption, and what
//!   §8 asks the core to allow for). Any non-zero
//!   value starts a measurement (⚠️ §7.4): 0x03 without receiver-bias
//!   correction, anything else (0x04, the v3HP's 0x01) with it. A command
//!   during a measurement restarts it.
//! * STATUS 0x01: 0x20 (health) when idle, 0x21 while busy (⚠️ §7.3); bit 3
//!   (invalid signal) while the last result is the invalid reading, 1 cm
//!   (§7.6).
//! * Busy time (❓ §7.5, an assumption): [`DEFAULT_BUSY_NS`] = 3.7 ms for
//!   0x03 (the 270 Hz typical update rate) and [`DEFAULT_BIAS_BUSY_NS`] =
//!   4.5 ms for a bias-corrected measurement; both set by
//!   [`LidarLiteV3::with_busy_ns`].
//! * When a measurement completes at time t: FULL_DELAY 0x0F/0x10 (cm,
//!   big-endian) = the track sample at t; LAST_DELAY 0x14/0x15 = the previous
//!   FULL_DELAY; VELOCITY 0x09 = the signed difference in cm, clamped to
//!   i8; SIGNAL_STRENGTH 0x0E = 100, PEAK_CORR 0x0C = 180, NOISE_PEAK
//!   0x0D = 40 for a valid reading (inside PX4's acceptance window, §7.6),
//!   5 / 20 / 40 for an invalid one. A measurement completing during a read
//!   burst is published when the burst ends.
//! * Defaults (§7.3): SIG_COUNT_VAL 0x02 = 0x80, ACQ_CONFIG 0x04 = 0x08,
//!   OUTER_LOOP_COUNT 0x11 = 0x01, REF_COUNT_VAL 0x12 = 0x05,
//!   THRESHOLD_BYPASS 0x1C and I2C_CONFIG 0x1E = 0x00. Identity (❓ §7.2):
//!   HW_VERSION 0x41 = [`HW_VERSION`] (0x16, above ArduPilot's v2 limit of
//!   0x15), SW_VERSION 0x4F = [`SW_VERSION`] (0x01), UNIT_ID 0x16/0x17 =
//!   [`DEFAULT_UNIT_ID`] (a made-up serial; PX4 takes a non-zero UNIT_ID
//!   with a non-zero HW_VERSION for a v2, so use
//!   [`LidarLiteV3::with_unit_id`]`(0)` for PX4).
//! * Not emulated: OUTER_LOOP_COUNT bursts and free-running mode,
//!   MEASURE_DELAY, the correlation record, noise.

use crate::device::{Chip, Emulated, RegisterDevice};
use crate::fault::{InputMap, Specific};
use crate::regs::{Protocol, RegFile, WriteMode};
use crate::{LidarSample, Nanos, Track};

/// The default 7-bit address.
pub const DEFAULT_ADDRESS: u8 = 0x62;
/// Busy time of a measurement without bias correction (ACQ_COMMAND 0x03).
pub const DEFAULT_BUSY_NS: Nanos = 3_700_000;
/// Busy time of a bias-corrected measurement (ACQ_COMMAND 0x04).
pub const DEFAULT_BIAS_BUSY_NS: Nanos = 4_500_000;
/// HW_VERSION value.
pub const HW_VERSION: u8 = 0x16;
/// SW_VERSION value.
pub const SW_VERSION: u8 = 0x01;
/// UNIT_ID value unless set with [`LidarLiteV3::with_unit_id`].
pub const DEFAULT_UNIT_ID: u16 = 0xA53C;
/// How long the device re-initialises (NACKing) after ACQ_COMMAND = 0x00.
pub const REINIT_NS: Nanos = 22_000_000;
/// The distance an invalid measurement reports.
pub const INVALID_CM: u16 = 1;

/// Register addresses (SENSORS.md §7.3).
pub mod reg {
    pub const ACQ_COMMAND: u8 = 0x00;
    pub const STATUS: u8 = 0x01;
    pub const SIG_COUNT_VAL: u8 = 0x02;
    pub const ACQ_CONFIG_REG: u8 = 0x04;
    pub const VELOCITY: u8 = 0x09;
    pub const PEAK_CORR: u8 = 0x0C;
    pub const NOISE_PEAK: u8 = 0x0D;
    pub const SIGNAL_STRENGTH: u8 = 0x0E;
    pub const FULL_DELAY_HIGH: u8 = 0x0F;
    pub const FULL_DELAY_LOW: u8 = 0x10;
    pub const OUTER_LOOP_COUNT: u8 = 0x11;
    pub const REF_COUNT_VAL: u8 = 0x12;
    pub const LAST_DELAY_HIGH: u8 = 0x14;
    pub const UNIT_ID_HIGH: u8 = 0x16;
    pub const UNIT_ID_LOW: u8 = 0x17;
    pub const I2C_ID_HIGH: u8 = 0x18;
    pub const I2C_ID_LOW: u8 = 0x19;
    pub const I2C_SEC_ADDR: u8 = 0x1A;
    pub const THRESHOLD_BYPASS: u8 = 0x1C;
    pub const I2C_CONFIG: u8 = 0x1E;
    pub const COMMAND: u8 = 0x40;
    pub const HW_VERSION: u8 = 0x41;
    pub const MEASURE_DELAY: u8 = 0x45;
    pub const SW_VERSION: u8 = 0x4F;
    pub const ACQ_SETTINGS: u8 = 0x5D;
    pub const POWER_CONTROL: u8 = 0x65;
}

/// STATUS busy bit.
pub const STATUS_BUSY: u8 = 0x01;
/// STATUS invalid-signal bit.
pub const STATUS_INVALID: u8 = 0x08;
/// STATUS health bit.
pub const STATUS_HEALTH: u8 = 0x20;

/// Registers the master may write, with their reset values.
const WRITABLE_DEFAULTS: [(u8, u8); 13] = [
    (reg::SIG_COUNT_VAL, 0x80),
    (reg::ACQ_CONFIG_REG, 0x08),
    (reg::OUTER_LOOP_COUNT, 0x01),
    (reg::REF_COUNT_VAL, 0x05),
    (reg::I2C_ID_HIGH, 0x00),
    (reg::I2C_ID_LOW, 0x00),
    (reg::I2C_SEC_ADDR, 0x00),
    (reg::THRESHOLD_BYPASS, 0x00),
    (reg::I2C_CONFIG, 0x00),
    (reg::COMMAND, 0x00),
    (reg::MEASURE_DELAY, 0x00),
    (reg::ACQ_SETTINGS, 0x00),
    (reg::POWER_CONTROL, 0x00),
];

/// Registers holding a measurement's results.
const RESULTS: [u8; 9] = [
    reg::VELOCITY,
    reg::PEAK_CORR,
    reg::NOISE_PEAK,
    reg::SIGNAL_STRENGTH,
    reg::FULL_DELAY_HIGH,
    reg::FULL_DELAY_LOW,
    reg::LAST_DELAY_HIGH,
    reg::LAST_DELAY_HIGH + 1,
    reg::STATUS,
];

/// Always increment, over the 7-bit register space.
fn next_pointer(r: u8) -> u8 {
    r.wrapping_add(1) & 0x7F
}

/// The emulated LIDAR-Lite v3 (its register map and physics on the device base).
pub type LidarLiteV3 = Emulated<LidarLiteV3Model>;

/// The LIDAR-Lite v3's register map and physics.
#[derive(Debug, Clone)]
pub struct LidarLiteV3Model {
    busy_ns: Nanos,
    bias_busy_ns: Nanos,
    /// Completion time of the running measurement.
    busy_until: Option<Nanos>,
    /// End of the re-initialisation after a reset command (0: none yet).
    reinit_until: Nanos,
}

impl LidarLiteV3 {
    /// A LIDAR-Lite v3 at 0x62 serving `track`, in its power-on state, with
    /// the default busy times.
    pub fn new(track: Track<LidarSample>) -> Self {
        let protocol = Protocol { write_mode: WriteMode::Sequential, pointer_mask: 0x7F, next: next_pointer };
        let mut regs = RegFile::new(protocol);
        let mut model = LidarLiteV3Model {
            busy_ns: DEFAULT_BUSY_NS,
            bias_busy_ns: DEFAULT_BIAS_BUSY_NS,
            busy_until: None,
            reinit_until: 0,
        };
        regs.set(reg::HW_VERSION, HW_VERSION);
        regs.set(reg::SW_VERSION, SW_VERSION);
        regs.set_be16(reg::UNIT_ID_HIGH, DEFAULT_UNIT_ID);
        model.reset(&mut regs);
        Emulated::from_parts(DEFAULT_ADDRESS, regs, track, model)
    }

    /// The same device with other busy times: `plain_ns` for ACQ_COMMAND
    /// 0x03, `bias_corrected_ns` for 0x04 (and any other non-zero command).
    pub fn with_busy_ns(mut self, plain_ns: Nanos, bias_corrected_ns: Nanos) -> Self {
        let (model, _) = self.parts_mut();
        model.busy_ns = plain_ns;
        model.bias_busy_ns = bias_corrected_ns;
        self
    }

    /// The same device with another UNIT_ID (0x16/0x17).
    pub fn with_unit_id(mut self, unit_id: u16) -> Self {
        let (_, chip) = self.parts_mut();
        chip.regs.set_be16(reg::UNIT_ID_HIGH, unit_id);
        self
    }
}

impl LidarLiteV3Model {
    /// ACQ_COMMAND = 0x00: defaults back, results cleared.
    fn reset(&mut self, regs: &mut RegFile) {
        for (r, v) in WRITABLE_DEFAULTS {
            regs.set(r, v);
        }
        for r in RESULTS {
            regs.set(r, 0);
        }
        regs.set(reg::STATUS, STATUS_HEALTH);
        self.busy_until = None;
    }

    fn complete(chip: &mut Chip<LidarSample>, t: Nanos) {
        let distance = if chip.specific(Specific::Invalid, t) { INVALID_CM } else { chip.input_at(t).distance_cm };
        let regs = &mut chip.regs;
        let previous = regs.get_be16(reg::FULL_DELAY_HIGH);
        let velocity = (i32::from(distance) - i32::from(previous)).clamp(-128, 127) as i8;
        let valid = distance != INVALID_CM;
        regs.set_be16(reg::LAST_DELAY_HIGH, previous);
        regs.set_be16(reg::FULL_DELAY_HIGH, distance);
        regs.set(reg::VELOCITY, velocity as u8);
        regs.set(reg::SIGNAL_STRENGTH, if valid { 100 } else { 5 });
        regs.set(reg::PEAK_CORR, if valid { 180 } else { 20 });
        regs.set(reg::NOISE_PEAK, 40);
    }
}

impl RegisterDevice for LidarLiteV3Model {
    type Sample = LidarSample;
    const NAME: &'static str = "lidar_lite_v3";
    const DATA_START: u8 = reg::FULL_DELAY_HIGH;
    const INPUT_UNIT: &'static str = "cm";
    const INPUT_AXES: usize = 1;
    const SPECIFIC_FAULTS: &'static [Specific] = &[Specific::Busy, Specific::Invalid];

    /// The distance in cm; an invalid reading (no return) stays invalid, and
    /// a valid one stays above the invalid value.
    fn input_map(&self) -> Option<InputMap<LidarSample>> {
        Some(std::sync::Arc::new(|s: LidarSample, d: [f64; 3]| {
            if s.distance_cm == INVALID_CM {
                return s;
            }
            let cm = (f64::from(s.distance_cm) + d[0]).round().clamp(f64::from(INVALID_CM + 1), f64::from(u16::MAX));
            LidarSample { distance_cm: cm as u16 }
        }))
    }

    fn output(regs: &RegFile) -> LidarSample {
        LidarSample { distance_cm: regs.get_be16(reg::FULL_DELAY_HIGH) }
    }

    fn update(&mut self, chip: &mut Chip<LidarSample>, now: Nanos) {
        // A busy fault holds a measurement back; it completes, with the
        // sample of that moment, at the first look after the fault.
        let stuck_busy = chip.specific(Specific::Busy, now);
        if !chip.regs.in_read_burst() && !stuck_busy {
            if let Some(end) = self.busy_until.filter(|&end| end <= now) {
                self.busy_until = None;
                Self::complete(chip, if chip.specific(Specific::Busy, end) { now } else { end });
            }
        }
        let regs = &mut chip.regs;
        let busy = if self.busy_until.is_some() || stuck_busy { STATUS_BUSY } else { 0 };
        let invalid = if regs.get_be16(reg::FULL_DELAY_HIGH) == INVALID_CM { STATUS_INVALID } else { 0 };
        regs.set(reg::STATUS, STATUS_HEALTH | busy | invalid);
    }

    fn write_reg(&mut self, chip: &mut Chip<LidarSample>, r: u8, value: u8, now: Nanos) {
        match r {
            reg::ACQ_COMMAND => match value {
                0x00 => {
                    self.reset(&mut chip.regs);
                    self.reinit_until = now.saturating_add(REINIT_NS);
                }
                0x03 => self.busy_until = Some(now.saturating_add(self.busy_ns)),
                _ => self.busy_until = Some(now.saturating_add(self.bias_busy_ns)),
            },
            _ => {
                if WRITABLE_DEFAULTS.iter().any(|&(w, _)| w == r) {
                    chip.regs.set(r, value);
                }
            }
        }
    }

    /// Not while re-initialising after a reset command.
    fn answers(&self, now: Nanos) -> bool {
        now >= self.reinit_until
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;
    use crate::{ms, Bus, Fault};

    const A: u8 = DEFAULT_ADDRESS;

    fn cm(distance_cm: u16) -> LidarSample {
        LidarSample { distance_cm }
    }

    fn bus_with(dev: LidarLiteV3) -> Bus {
        let mut bus = Bus::new();
        bus.attach(dev);
        bus
    }

    fn dev(bus: &Bus) -> &LidarLiteV3 {
        bus.device::<LidarLiteV3>().expect("lidar attached")
    }

    fn status(bus: &mut Bus, t: Nanos) -> u8 {
        read_regs(bus, A, reg::STATUS, 1, t)[0]
    }

    fn distance(bus: &mut Bus, t: Nanos) -> u16 {
        let b = read_regs(bus, A, 0x8F, 2, t);
        u16::from_be_bytes([b[0], b[1]])
    }

    #[test]
    fn defaults_and_identity() {
        let mut bus = bus_with(LidarLiteV3::new(Track::constant(cm(100))));
        assert!(probe(&mut bus, A, 0));
        assert_eq!(status(&mut bus, 0), 0x20);
        assert_eq!(read_regs(&mut bus, A, reg::SIG_COUNT_VAL, 3, 0), vec![0x80, 0, 0x08]);
        assert_eq!(read_regs(&mut bus, A, reg::OUTER_LOOP_COUNT | 0x80, 2, 0), vec![0x01, 0x05]);
        assert_eq!(read_regs(&mut bus, A, reg::HW_VERSION, 1, 0), vec![HW_VERSION]);
        assert_eq!(read_regs(&mut bus, A, reg::SW_VERSION, 1, 0), vec![SW_VERSION]);
        assert_eq!(read_regs(&mut bus, A, reg::UNIT_ID_HIGH | 0x80, 2, 0), DEFAULT_UNIT_ID.to_be_bytes().to_vec());
        assert_eq!(read_regs(&mut bus, A, reg::ACQ_COMMAND, 1, 0), vec![0], "write-only");
        assert_eq!(distance(&mut bus, 0), 0, "nothing measured yet");
        let mut bus = bus_with(LidarLiteV3::new(Track::constant(cm(1))).with_unit_id(0).with_address(0x63));
        assert!(!probe(&mut bus, A, 0));
        assert_eq!(read_regs(&mut bus, 0x63, reg::UNIT_ID_HIGH, 2, 0), vec![0, 0]);
    }

    #[test]
    fn garmin_sequence_busy_then_data() {
        let track = Track::new(vec![(0, cm(250)), (ms(4), cm(260)), (ms(20), cm(240))]).expect("valid track");
        let mut bus = bus_with(LidarLiteV3::new(track));
        // configure(0): 0x02 <- 0x80, 0x04 <- 0x08, 0x1C <- 0x00, each its own transaction.
        assert!(write_regs(&mut bus, A, reg::SIG_COUNT_VAL, &[0x80], 0));
        assert!(write_regs(&mut bus, A, reg::ACQ_CONFIG_REG, &[0x08], ms(1)));
        assert!(write_regs(&mut bus, A, reg::THRESHOLD_BYPASS, &[0x00], ms(2)));
        // distance(true): 0x00 <- 0x04 at 3 ms; busy for 4.5 ms.
        assert!(write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x04], ms(3)));
        assert_eq!(status(&mut bus, ms(3)), 0x21);
        assert_eq!(status(&mut bus, ms(7)), 0x21);
        assert_eq!(status(&mut bus, ms(7) + 500_000), 0x20);
        // The reading is the track sample at completion (7.5 ms), not at the command.
        assert_eq!(distance(&mut bus, ms(8)), 260);
        assert_eq!(read_regs(&mut bus, A, reg::VELOCITY, 1, ms(8)), vec![127], "260 - 0 clamps to i8");
        // distance(false): 0x03, 3.7 ms.
        write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x03], ms(18));
        assert_eq!(status(&mut bus, ms(21)), 0x21);
        assert_eq!(distance(&mut bus, ms(21)), 260, "old value while busy");
        assert_eq!(status(&mut bus, ms(21) + 700_000), 0x20);
        assert_eq!(distance(&mut bus, ms(22)), 240);
        assert_eq!(read_regs(&mut bus, A, reg::LAST_DELAY_HIGH | 0x80, 2, ms(22)), vec![0x01, 0x04]);
        assert_eq!(read_regs(&mut bus, A, reg::VELOCITY, 1, ms(22)), vec![(-20i8) as u8]);
        assert_eq!(read_regs(&mut bus, A, reg::PEAK_CORR, 3, ms(22)), vec![180, 40, 100]);
        let served: Vec<_> = dev(&bus).served().iter().map(|s| (s.t_ns, s.sample.distance_cm)).collect();
        assert_eq!(served, vec![(ms(8), 260), (ms(21), 260), (ms(22), 240)]);
    }

    #[test]
    fn busy_times_are_configurable_and_plain_0x0f_reads_work() {
        let mut bus = bus_with(LidarLiteV3::new(Track::constant(cm(0x0123))).with_busy_ns(ms(1), ms(2)));
        write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x03], 0);
        assert_eq!(status(&mut bus, ms(1) - 1), 0x21);
        assert_eq!(status(&mut bus, ms(1)), 0x20);
        write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x01], ms(10)); // v3HP takeRange
        assert_eq!(status(&mut bus, ms(11)), 0x21);
        assert_eq!(status(&mut bus, ms(12)), 0x20);
        // v3HP reads 2 bytes from plain 0x0F (repeated start).
        assert_eq!(read_regs_rs(&mut bus, A, reg::FULL_DELAY_HIGH, 2, ms(12)), vec![0x01, 0x23]);
        // Old ArduPilot: two single-byte reads.
        assert_eq!(read_regs(&mut bus, A, reg::FULL_DELAY_LOW, 1, ms(12)), vec![0x23]);
        assert_eq!(dev(&bus).served().len(), 1);
    }

    #[test]
    fn velocity_clamps_and_invalid_reading() {
        let track = Track::new(vec![(0, cm(1000)), (ms(10), cm(1))]).expect("valid track");
        let mut bus = bus_with(LidarLiteV3::new(track));
        write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x04], 0);
        assert_eq!(read_regs(&mut bus, A, reg::VELOCITY, 1, ms(5)), vec![127]);
        write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x04], ms(10));
        assert_eq!(read_regs(&mut bus, A, reg::VELOCITY, 1, ms(15)), vec![(-128i8) as u8]);
        assert_eq!(status(&mut bus, ms(15)), 0x20 | STATUS_INVALID);
        assert_eq!(distance(&mut bus, ms(15)), 1);
        assert_eq!(read_regs(&mut bus, A, reg::SIGNAL_STRENGTH, 1, ms(15)), vec![5]);
    }

    #[test]
    fn reset_command_and_writes() {
        let mut bus = bus_with(LidarLiteV3::new(Track::constant(cm(300))));
        // Burst write with the auto-increment bit: 0x02, 0x03 (not writable), 0x04.
        assert!(write_regs(&mut bus, A, 0x82, &[0x1D, 0x55, 0x00], 0));
        assert_eq!(read_regs(&mut bus, A, reg::SIG_COUNT_VAL, 3, 0), vec![0x1D, 0, 0x00]);
        write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x04], 0);
        assert_eq!(distance(&mut bus, ms(5)), 300);
        // Read-only registers ignore writes.
        write_regs(&mut bus, A, reg::FULL_DELAY_HIGH, &[0xFF, 0xFF], ms(5));
        assert_eq!(distance(&mut bus, ms(5)), 300);
        write_regs(&mut bus, A, reg::HW_VERSION, &[0], ms(5));
        assert_eq!(dev(&bus).reg(reg::HW_VERSION), HW_VERSION);
        // ACQ_COMMAND = 0: defaults back, results cleared, a measurement
        // cancelled, once the 22 ms re-initialisation is over.
        write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x04], ms(6));
        write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x00], ms(7));
        assert_eq!(status(&mut bus, ms(29)), 0x20);
        assert_eq!(read_regs(&mut bus, A, reg::SIG_COUNT_VAL, 3, ms(29)), vec![0x80, 0, 0x08]);
        assert_eq!(distance(&mut bus, ms(29)), 0);
        assert_eq!(dev(&bus).reg(reg::HW_VERSION), HW_VERSION);
    }

    #[test]
    fn reset_nacks_for_22_ms_while_it_reinitialises() {
        // Garmin's reset(): 0x00 <- 0x00, "re-initialization takes approximately 22 ms".
        let mut bus = bus_with(LidarLiteV3::new(Track::constant(cm(300))));
        write_regs(&mut bus, A, reg::SIG_COUNT_VAL, &[0x1D], ms(1));
        write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x04], ms(2));
        assert!(write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x00], ms(10)), "the reset itself is ACKed");
        let acks_before = bus.stats().acked_starts;
        assert!(!probe(&mut bus, A, ms(10)), "straight after the reset");
        assert!(!write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x04], ms(20)), "a measurement command is NACKed");
        assert_eq!(status(&mut bus, ms(31) + 999_999), 0xFF, "a busy poll reads the pull-ups");
        assert_eq!(bus.stats().acked_starts, acks_before, "nothing was ACKed in the window");
        assert!(probe(&mut bus, A, ms(32)), "answers again 22 ms after the reset");
        assert_eq!(status(&mut bus, ms(32)), 0x20, "idle: the NACKed command started nothing");
        assert_eq!(read_regs(&mut bus, A, reg::SIG_COUNT_VAL, 1, ms(32)), vec![0x80], "defaults back");
        assert_eq!(distance(&mut bus, ms(32)), 0, "the measurement started before the reset was cancelled");
        // Bytes after the reset in its own transaction are NACKed too.
        assert!(!write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x00, 0x1D], ms(40)));
        assert!(probe(&mut bus, A, ms(62)));
        assert_eq!(read_regs(&mut bus, A, reg::SIG_COUNT_VAL, 1, ms(62)), vec![0x80]);
        // A driver that waits as Garmin says, then measures.
        write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x04], ms(62));
        assert_eq!(distance(&mut bus, ms(67)), 300);
    }

    #[test]
    fn poda_firmware_pipeline() {
        // lidar_init: probe, STATUS, configure(0), first 0x04; lidar_read: poll, 0x8F, next 0x04.
        let track = Track::new(vec![(0, cm(500)), (ms(100), cm(510))]).expect("valid track");
        let mut bus = bus_with(LidarLiteV3::new(track));
        assert!(probe(&mut bus, A, 0));
        assert_eq!(status(&mut bus, 0), 0x20);
        write_regs(&mut bus, A, reg::SIG_COUNT_VAL, &[0x80], 0);
        write_regs(&mut bus, A, reg::ACQ_CONFIG_REG, &[0x08], ms(1));
        write_regs(&mut bus, A, reg::THRESHOLD_BYPASS, &[0x00], ms(2));
        write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x04], ms(3));
        let mut got = Vec::new();
        for tick in 1..=3u64 {
            let mut t = ms(100 * tick);
            while status(&mut bus, t) & STATUS_BUSY != 0 {
                t += 70_000;
            }
            got.push(distance(&mut bus, t));
            write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x04], t);
        }
        assert_eq!(got, vec![500, 510, 510]);
        assert_eq!(dev(&bus).served().iter().map(|s| s.sample).collect::<Vec<_>>(), vec![cm(500), cm(510), cm(510)]);
    }

    #[test]
    fn nack_when_faulted() {
        let mut bus = bus_with(LidarLiteV3::new(Track::constant(cm(0))));
        bus.set_fault("lidar_lite_v3", Fault::SilentFrom(ms(1)));
        assert!(write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x04], 0));
        assert!(!write_regs(&mut bus, A, reg::ACQ_COMMAND, &[0x04], ms(1)));
        // The Garmin busy poll reads 0xFF: "busy" forever.
        assert_eq!(status(&mut bus, ms(10)), 0xFF);
    }
}
