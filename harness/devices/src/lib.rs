//! Register-level emulators of the five I²C devices on the PODA platform
//! (ADXL345, ITG-3205, HMC5883L, BMP280 on the DFRobot 10-DoF IMU, and a
//! Garmin LIDAR-Lite v3), plus the bus that routes a TWI master's
//! transactions to them.
//!
//! Nothing here knows about simavr: the simulator layer (`poda-sim`) turns
//! simavr's TWI messages into calls on [`Bus`], and the unit tests drive the
//! devices directly the way a firmware driver would (see shared/SENSORS.md
//! for the register-level facts each device follows).
//!
//! Each device answers from a [`Track`]: time-stamped samples, served
//! sample-and-hold at the virtual time of the read (DESIGN.md §2). Every time
//! the firmware starts reading a device's data registers, the device logs
//! the sample it served ([`Served`]), so end-to-end tests can check that the
//! telemetry carries exactly what was served.
//!
//! Every device is one file holding only its register map and physics (a
//! [`RegisterDevice`]); the device base ([`Emulated`], in `device.rs`) does
//! the bus protocol, the register pointer, the track and the served log the
//! same way for all of them. A new device is a new [`RegisterDevice`]
//! (tests/toy_device.rs shows one in full).

pub mod adxl345;
pub mod bmp280;
pub mod bus;
pub mod device;
pub mod fault;
pub mod fault_spec;
pub mod hmc5883l;
pub mod itg3205;
pub mod lidar_lite_v3;
pub mod regs;
pub mod track;

#[cfg(test)]
mod fault_tests;

pub use adxl345::Adxl345;
pub use bmp280::{Bmp280, Calibration};
pub use bus::{Bus, BusEvent, BusFaultError};
pub use device::{Chip, Emulated, RegisterDevice};
pub use fault::{Fault, Kind as FaultKind, Specific, Window as FaultWindow};
pub use fault_spec::{FaultEntry, FaultSpec, FaultSpecError, FaultSpecOrName, Faults, IntoFaultSpec};
pub use hmc5883l::Hmc5883l;
pub use itg3205::Itg3205;
pub use lidar_lite_v3::LidarLiteV3;
pub use regs::DeviceStats;
pub use track::{Served, Track, TrackError, Tracks};

/// Virtual time in nanoseconds since the simulation started.
pub type Nanos = u64;

/// One raw accelerometer sample, in ADXL345 counts (full resolution, 3.9 mg/LSB).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[schemars(title = "poda.AccelSample", description = "ADXL345 x/y/z counts, full resolution (3.9 mg/LSB)")]
pub struct AccelSample {
    pub raw: [i16; 3],
}

/// One raw gyro sample: ITG-3205 temperature and x/y/z rate counts (14.375 LSB per °/s).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[schemars(
    title = "poda.GyroSample",
    description = "ITG-3205 temperature counts (T = 35 + (temp + 13200) / 280 degC) and x/y/z rate counts (14.375 LSB per deg/s)"
)]
pub struct GyroSample {
    pub temp: i16,
    pub rate: [i16; 3],
}

/// One raw magnetometer sample in HMC5883L counts, in x, y, z order
/// (the device itself places them X, Z, Y in its registers).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[schemars(title = "poda.MagSample", description = "HMC5883L x/y/z counts at 1090 LSB/Ga (-4096 = overflow)")]
pub struct MagSample {
    #[schemars(inner(range(min = -4096, max = 2047)))]
    pub raw: [i16; 3],
}

/// One raw barometer sample: the 20-bit uncompensated BMP280 temperature and pressure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[schemars(title = "poda.BaroSample", description = "BMP280 20-bit uncompensated temperature and pressure")]
pub struct BaroSample {
    #[schemars(range(max = 1_048_575))]
    pub adc_t: u32,
    #[schemars(range(max = 1_048_575))]
    pub adc_p: u32,
}

/// One LIDAR-Lite v3 measurement: distance in cm as the device reports it
/// (1 cm for an invalid measurement).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[schemars(title = "poda.LidarSample", description = "LIDAR-Lite v3 distance in cm (1 = invalid measurement)")]
pub struct LidarSample {
    #[schemars(range(max = 4000))]
    pub distance_cm: u16,
}

/// What an I²C slave does when a master talks to it. The bus calls these in
/// the order they happen on the wire; `now` is the virtual time.
///
/// Answers are synchronous (simavr has no clock stretching): `start` and
/// `write` return whether the device ACKs; `read` returns the byte the
/// device drives, and `master_ack` says whether the master will ACK it
/// (true: more bytes follow).
pub trait I2cDevice: Send + 'static {
    /// Short name, e.g. "adxl345".
    fn name(&self) -> &'static str;
    /// 7-bit address.
    fn address(&self) -> u8;
    /// SLA+R (`read` = true) or SLA+W addressed to this device. A START
    /// after an earlier START without STOP is a repeated start.
    fn start(&mut self, read: bool, now: Nanos) -> bool;
    /// A data byte written by the master.
    fn write(&mut self, byte: u8, now: Nanos) -> bool;
    /// A data byte read by the master.
    fn read(&mut self, master_ack: bool, now: Nanos) -> u8;
    /// STOP condition.
    fn stop(&mut self, now: Nanos);
    /// Sets the device's fault timeline; an error names a kind it cannot do.
    fn set_faults(&mut self, windows: Vec<fault::Window>) -> Result<(), String>;
    /// The device's fault timeline.
    fn faults(&self) -> &[fault::Window];
    /// For [`Bus::device`]: lets the owner get the concrete device back
    /// (written once, for every [`Emulated`] device).
    fn as_any(&self) -> &dyn std::any::Any;
    /// Mutable form of [`I2cDevice::as_any`].
    fn as_any_mut(&mut self) -> &mut dyn std::any::Any;
}

/// Virtual nanoseconds in `ms` milliseconds.
pub(crate) const fn ms(ms: u64) -> Nanos {
    ms * 1_000_000
}

/// Whole `period`s from `anchor` to `t` (0 before the anchor): a device
/// with a sample clock started at `anchor` has a new tick in `(a, b]` when
/// this grows from `a` to `b`.
pub(crate) fn periods_elapsed(anchor: Nanos, period: Nanos, t: Nanos) -> u64 {
    t.saturating_sub(anchor) / period.max(1)
}

/// How many events of a schedule whose first event is at `first` and which
/// repeats every `period` have happened by `t` (at or before it): a device
/// that last looked at `a` has new events at `b` when this grows.
pub(crate) fn events_by(first: Nanos, period: Nanos, t: Nanos) -> u64 {
    if t < first {
        0
    } else {
        (t - first) / period.max(1) + 1
    }
}

/// Helpers the unit tests use to drive a device through [`Bus`] the way a
/// firmware driver does (SENSORS.md §1.3: register write, STOP, then a read
/// transaction).
#[cfg(test)]
pub(crate) mod testutil {
    use crate::{Bus, Nanos};

    /// Zero-length write (START, SLA+W, STOP): whether the address was ACKed.
    pub fn probe(bus: &mut Bus, addr7: u8, t: Nanos) -> bool {
        let acked = bus.start(addr7 << 1, t);
        bus.stop(t);
        acked
    }

    /// One write transaction carrying `bytes`; true if the address and
    /// every byte were ACKed.
    pub fn write_raw(bus: &mut Bus, addr7: u8, bytes: &[u8], t: Nanos) -> bool {
        let mut acked = bus.start(addr7 << 1, t);
        for &b in bytes {
            acked &= bus.write(b, t);
        }
        bus.stop(t);
        acked
    }

    /// `[reg, data…]` in one write transaction.
    pub fn write_regs(bus: &mut Bus, addr7: u8, reg: u8, data: &[u8], t: Nanos) -> bool {
        let mut bytes = vec![reg];
        bytes.extend_from_slice(data);
        write_raw(bus, addr7, &bytes, t)
    }

    /// One read transaction of `n` bytes from wherever the pointer is
    /// (the master ACKs every byte but the last).
    pub fn read_raw(bus: &mut Bus, addr7: u8, n: usize, t: Nanos) -> Vec<u8> {
        bus.start(addr7 << 1 | 1, t);
        let out = (0..n).map(|i| bus.read(i + 1 < n, t)).collect();
        bus.stop(t);
        out
    }

    /// Write `[reg]`, STOP, then read `n` bytes (Arduino `Wire` style).
    pub fn read_regs(bus: &mut Bus, addr7: u8, reg: u8, n: usize, t: Nanos) -> Vec<u8> {
        write_raw(bus, addr7, &[reg], t);
        read_raw(bus, addr7, n, t)
    }

    /// Write `[reg]`, repeated START, then read `n` bytes (`i2c_transfer` style).
    pub fn read_regs_rs(bus: &mut Bus, addr7: u8, reg: u8, n: usize, t: Nanos) -> Vec<u8> {
        bus.start(addr7 << 1, t);
        bus.write(reg, t);
        bus.start(addr7 << 1 | 1, t);
        let out = (0..n).map(|i| bus.read(i + 1 < n, t)).collect();
        bus.stop(t);
        out
    }

    /// A small deterministic pseudo-random generator (64-bit LCG) for the
    /// fuzz-style tests.
    pub struct Lcg(pub u64);

    impl Lcg {
        pub fn next_u32(&mut self) -> u32 {
            self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (self.0 >> 33) as u32
        }

        pub fn below(&mut self, n: u32) -> u32 {
            self.next_u32() % n.max(1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::testutil::*;
    use super::*;

    fn tracks_bus() -> Bus {
        let accel = Track::new(vec![
            (0, AccelSample { raw: [i16::MIN, 0, i16::MAX] }),
            (ms(7), AccelSample { raw: [256, -256, 4000] }),
            (ms(50), AccelSample { raw: [-1, 1, 0] }),
        ])
        .expect("valid track");
        let gyro = Track::new(vec![
            (0, GyroSample { temp: i16::MIN, rate: [i16::MAX, 0, -1] }),
            (ms(3), GyroSample { temp: -16000, rate: [1438, -1438, 7] }),
        ])
        .expect("valid track");
        let mag = Track::new(vec![
            (0, MagSample { raw: [i16::MAX, i16::MIN, 0] }),
            (ms(20), MagSample { raw: [545, -545, 2047] }),
        ])
        .expect("valid track");
        let baro = Track::new(vec![
            (0, BaroSample { adc_t: u32::MAX, adc_p: 0 }),
            (ms(30), Calibration::DATASHEET.invert(2500, 101_325)),
        ])
        .expect("valid track");
        let lidar = Track::new(vec![
            (0, LidarSample { distance_cm: u16::MAX }),
            (ms(5), LidarSample { distance_cm: 1 }),
            (ms(9), LidarSample { distance_cm: 420 }),
        ])
        .expect("valid track");
        let mut bus = Bus::new();
        bus.attach(Adxl345::new(accel))
            .attach(Itg3205::new(gyro))
            .attach(Hmc5883l::new(mag))
            .attach(Bmp280::new(baro))
            .attach(LidarLiteV3::new(lidar));
        bus
    }

    /// Register bytes that make devices do things, mixed into the random stream.
    const INTERESTING: [u8; 24] = [
        0x00, 0x01, 0x02, 0x03, 0x08, 0x0F, 0x16, 0x1B, 0x22, 0x2C, 0x2D, 0x31, 0x32, 0x3E, 0x80, 0x8F, 0xB6, 0xE0,
        0xF3, 0xF4, 0xF5, 0xF7, 0xFC, 0xFF,
    ];

    #[test]
    fn random_bus_traffic_never_panics() {
        let addresses = [0x53, 0x68, 0x1E, 0x77, 0x62, 0x1D, 0x76, 0x00, 0x7F];
        for seed in 0..8u64 {
            let mut bus = tracks_bus();
            if seed == 7 {
                bus.set_fault("bmp280", Fault::SilentFrom(ms(40)));
            }
            let mut rng = Lcg(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
            let mut t: Nanos = 0;
            for _ in 0..20_000 {
                t = match rng.below(100) {
                    0 => t.saturating_sub(Nanos::from(rng.next_u32())),
                    1 => t.saturating_add(Nanos::from(rng.next_u32()) << 16),
                    2 => u64::MAX - Nanos::from(rng.below(1000)),
                    3 => 0,
                    _ => t.saturating_add(Nanos::from(rng.below(200_000))),
                };
                let byte = if rng.below(2) == 0 {
                    INTERESTING[rng.below(INTERESTING.len() as u32) as usize]
                } else {
                    rng.next_u32() as u8
                };
                match rng.below(10) {
                    0 => {
                        let a = addresses[rng.below(addresses.len() as u32) as usize];
                        bus.start(a << 1 | (rng.below(2) as u8), t);
                    }
                    1 => {
                        bus.start(byte, t);
                    }
                    2..=4 => {
                        bus.write(byte, t);
                    }
                    5..=7 => {
                        bus.read(rng.below(4) != 0, t);
                    }
                    _ => bus.stop(t),
                }
            }
        }
    }

    /// Whatever state the devices are in, a data burst returns exactly the
    /// bytes of the sample logged for it.
    #[test]
    fn served_log_matches_bytes_read() {
        let mut bus = tracks_bus();
        let mut rng = Lcg(12345);
        let mut t: Nanos = 0;
        // Config writes (register, value) a firmware might make.
        let configs: [(u8, u8, u8); 16] = [
            (0x53, 0x2D, 0x08),
            (0x53, 0x31, 0x0B),
            (0x53, 0x31, 0x04),
            (0x53, 0x31, 0x03),
            (0x53, 0x2D, 0x00),
            (0x68, 0x3E, 0x80),
            (0x68, 0x3E, 0x40),
            (0x68, 0x3E, 0x01),
            (0x1E, 0x02, 0x00),
            (0x1E, 0x02, 0x01),
            (0x1E, 0x01, 0xE0),
            (0x77, 0xF4, 0x57),
            (0x77, 0xF4, 0x55),
            (0x77, 0xE0, 0xB6),
            (0x62, 0x00, 0x04),
            (0x62, 0x00, 0x03),
        ];
        for _ in 0..2_000 {
            t += Nanos::from(rng.below(3_000_000));
            if rng.below(3) == 0 {
                let (a, r, v) = configs[rng.below(configs.len() as u32) as usize];
                assert!(write_regs(&mut bus, a, r, &[v], t));
            }
            match rng.below(5) {
                0 => {
                    let b = read_regs(&mut bus, 0x53, 0x32, 6, t);
                    let w = |i: usize| i16::from_le_bytes([b[i], b[i + 1]]);
                    let last = bus.device::<Adxl345>().and_then(|d| d.served().last().copied());
                    assert_eq!(last, Some(Served { t_ns: t, sample: AccelSample { raw: [w(0), w(2), w(4)] } }));
                }
                1 => {
                    let b = read_regs(&mut bus, 0x68, 0x1B, 8, t);
                    let w = |i: usize| i16::from_be_bytes([b[i], b[i + 1]]);
                    let sample = GyroSample { temp: w(0), rate: [w(2), w(4), w(6)] };
                    let last = bus.device::<Itg3205>().and_then(|d| d.served().last().copied());
                    assert_eq!(last, Some(Served { t_ns: t, sample }));
                }
                2 => {
                    let b = read_regs(&mut bus, 0x1E, 0x03, 6, t);
                    let w = |i: usize| i16::from_be_bytes([b[i], b[i + 1]]);
                    let last = bus.device::<Hmc5883l>().and_then(|d| d.served().last().copied());
                    assert_eq!(last, Some(Served { t_ns: t, sample: MagSample { raw: [w(0), w(4), w(2)] } }));
                }
                3 => {
                    let b = read_regs(&mut bus, 0x77, 0xF7, 6, t);
                    let sample = BaroSample {
                        adc_t: bmp280::decode_adc([b[3], b[4], b[5]]),
                        adc_p: bmp280::decode_adc([b[0], b[1], b[2]]),
                    };
                    let last = bus.device::<Bmp280>().and_then(|d| d.served().last().copied());
                    assert_eq!(last, Some(Served { t_ns: t, sample }));
                }
                _ => {
                    let b = read_regs(&mut bus, 0x62, 0x8F, 2, t);
                    let sample = LidarSample { distance_cm: u16::from_be_bytes([b[0], b[1]]) };
                    let last = bus.device::<LidarLiteV3>().and_then(|d| d.served().last().copied());
                    assert_eq!(last, Some(Served { t_ns: t, sample }));
                }
            }
        }
        let total: usize = [
            bus.device::<Adxl345>().map_or(0, |d| d.served().len()),
            bus.device::<Itg3205>().map_or(0, |d| d.served().len()),
            bus.device::<Hmc5883l>().map_or(0, |d| d.served().len()),
            bus.device::<Bmp280>().map_or(0, |d| d.served().len()),
            bus.device::<LidarLiteV3>().map_or(0, |d| d.served().len()),
        ]
        .iter()
        .sum();
        assert_eq!(total, 2_000);
    }
}
