//! The PODA telemetry wire format, defined once (DESIGN.md §5).
//!
//! A frame on the wire is `COBS(type ‖ body ‖ crc16) 0x00`: the body is a
//! packed little-endian struct (the layouts below), the CRC is
//! CRC-16/CCITT-FALSE over type and body, and COBS with a zero delimiter
//! lets a receiver resynchronise at the next zero after any damage.
//!
//! The firmware's C header `firmware/include/poda_proto.h` is generated from
//! these layouts ([`c_header`]); a test fails if the committed header and
//! this crate disagree on any field. The format is documented in
//! docs/protocol.md.

pub mod cobs;
pub mod crc;
pub mod decoder;
pub mod header;
pub mod wire;

pub use decoder::{Decoder, DecoderStats, Event};
pub use header::{c_header, json_schema, markdown_tables};

/// Protocol version: bumped on any change to a layout or to the framing.
pub const PROTO_VERSION: u16 = 7;

/// Longest frame body any layout has; longer runs between zeros are garbage.
pub const MAX_BODY: usize = 512;

/// Bits of [`Hello::present`] and [`Tick::health`], one per device.
pub mod dev {
    pub const ACCEL: u8 = 1 << 0;
    pub const GYRO: u8 = 1 << 1;
    pub const MAG: u8 = 1 << 2;
    pub const BARO: u8 = 1 << 3;
    pub const LIDAR: u8 = 1 << 4;
    /// All five devices.
    pub const ALL: u8 = 0x1F;
    /// Names, in bit order.
    pub const NAMES: [&str; 5] = ["adxl345", "itg3205", "hmc5883l", "bmp280", "lidar_lite_v3"];
    /// 7-bit I²C addresses, in bit order.
    pub const ADDRESSES: [u8; 5] = [0x53, 0x68, 0x1E, 0x77, 0x62];
}

/// Bits of [`Tick::faults`]: what the firmware saw wrong with one device in
/// one tick. The first four are the TWI driver's result codes (a failed
/// read: `health` is clear; the device is re-initialised before its next
/// read), the next three the drivers' checks of a value that was read
/// (`health` is set, but the estimator does not use the value: see
/// [`Tick::usable`]), the last one a device that is not present.
pub mod fault {
    /// The address was not acknowledged (TWI_NACK_ADDR).
    pub const NACK: u8 = 1 << 0;
    /// A data byte was not acknowledged (TWI_NACK_DATA).
    pub const NACK_DATA: u8 = 1 << 1;
    /// An unexpected TWI status code (TWI_BUS_ERROR).
    pub const BUS_ERROR: u8 = 1 << 2;
    /// A TWI status wait hit its bound (TWI_TIMEOUT), or the LiDAR's busy poll did.
    pub const TIMEOUT: u8 = 1 << 3;
    /// The device says the value is not a measurement.
    pub const INVALID: u8 = 1 << 4;
    /// The value has not changed for longer than the device's data rate allows.
    pub const STALE: u8 = 1 << 5;
    /// The value is at the end of the device's range.
    pub const RANGE: u8 = 1 << 6;
    /// The device is not present (not found at boot): probed again every [`reprobe_ticks`].
    pub const MISSING: u8 = 1 << 7;
    /// The bits that flag a value read but not used.
    pub const VALUE: u8 = INVALID | STALE | RANGE;
    /// The bits that flag a failed read: the device is re-initialised before its next read.
    pub const LINK: u8 = NACK | NACK_DATA | BUS_ERROR | TIMEOUT;
    /// Every bit: C name, value, meaning.
    pub const TABLE: [(&str, u8, &str); 8] = [
        ("NACK", NACK, "The read failed: the address was not acknowledged (TWI_NACK_ADDR)."),
        ("NACK_DATA", NACK_DATA, "The read failed: a byte the firmware wrote was not acknowledged (TWI_NACK_DATA)."),
        ("BUS_ERROR", BUS_ERROR, "The read failed: the TWI reported an unexpected status (TWI_BUS_ERROR: a bus error, an arbitration loss)."),
        ("TIMEOUT", TIMEOUT, "The read failed: a TWI status wait hit its bound (TWI_TIMEOUT; the TWI was reset), or the LIDAR-Lite's busy flag did not clear within its poll bound (no new distance; `lidar_cm` is the previous one)."),
        ("INVALID", INVALID, "Read, but not a measurement: LIDAR-Lite 1 cm or less (no return), BMP280 pressure or temperature 0x80000 (skipped)."),
        ("STALE", STALE, "Read, but not a new sample: the device's ready flag (ADXL345 DATA_READY, ITG-3205 RAW_DATA_RDY, HMC5883L RDY, each cleared by the read) was clear, with the raw value unchanged, in `not_ready_reads` reads in a row (1 at 10 Hz: the device stopped sampling), or was still set when looked at again right after a read that found the last read's raw value (a working part's read has just cleared it; set, the ITG-3205's and ADXL345's is cleared and looked at a third time: the device is frozen); or the same raw value as the previous reads for 0.5 s (5 repeats at 10 Hz; at least 2: ADXL345 and HMC5883L all three axes, ITG-3205 temperature and axes, BMP280 both channels; not the LiDAR, whose distance may well repeat): the device stopped updating; or, the BMP280 (forced mode), the conversion the last read started is not done or the one this read starts does not show `measuring`; or, the LiDAR, the acquisition command before the read was not taken (STATUS idle right after it, where a measurement keeps it busy for milliseconds). Also the read in the tick the device was (re-)initialised: it has not measured yet (not the LiDAR, whose read waits for the measurement its init started)."),
        ("RANGE", RANGE, "Read, but at the end of the range: ADXL345 an axis at −4096 or 4095 (±16 g, full resolution), ITG-3205 at −32768 or 32767, HMC5883L −4096 (overflow)."),
        ("MISSING", MISSING, "Not present: not found at boot (or another ID); probed again every tick_hz/4 ticks (a quarter second); found, it is configured and its `reinit` bit is set."),
    ];
    /// Milliseconds a value may stay unchanged before it is stale.
    pub const STALE_MS: u32 = 500;
    /// The repeats of a value at `tick_hz` that make it stale (main.c's STALE_REPEATS).
    pub fn stale_repeats(tick_hz: u32) -> u32 {
        (tick_hz * STALE_MS / 1000).max(2)
    }
    /// The sample rate of the ADXL345 and the ITG-3205 as the firmware sets them.
    pub const READY_ODR_HZ: u32 = 100;
    /// The HMC5883L's, as the firmware sets it (CRA 0x18).
    pub const MAG_ODR_HZ: u32 = 75;
    /// Reads in a row with no new sample (the ready flag clear, the value
    /// unchanged) that make a value stale, for a device sampling at
    /// `odr_hz` read at `read_hz` (main.c's NOT_READY_READS: one more than
    /// a sample period holds reads): the ADXL345 and ITG-3205 1, 2 and 3 at
    /// 10, 100 and 250 Hz; the HMC5883L, which loses a measurement that
    /// completes during the data's burst, counts at twice its read rate
    /// (10, 100 and 83 Hz): 1, 3 and 3.
    ///
    /// ```
    /// use poda_proto::fault::{not_ready_reads, MAG_ODR_HZ, READY_ODR_HZ};
    /// let adxl: Vec<u32> = [10, 100, 250].map(|hz| not_ready_reads(hz, READY_ODR_HZ)).into();
    /// assert_eq!(adxl, [1, 2, 3]);
    /// let hmc: Vec<u32> = [10, 100, 250 / 3].map(|hz| not_ready_reads(2 * hz, MAG_ODR_HZ)).into();
    /// assert_eq!(hmc, [1, 3, 3]);
    /// ```
    pub fn not_ready_reads(read_hz: u32, odr_hz: u32) -> u32 {
        read_hz / odr_hz + 1
    }
    /// Ticks between two probes of a missing device at `tick_hz` (a quarter second).
    pub fn reprobe_ticks(tick_hz: u32) -> u32 {
        (tick_hz / 4).max(1)
    }
}

/// Bits of [`Tick::status`].
pub mod status {
    /// A TWI transaction ran past its deadline this tick (bus stuck or no answer; Timer5, per transaction).
    pub const TWI_TIMEOUT: u8 = 1 << 0;
    /// The previous step overran its tick period.
    pub const OVERRUN: u8 = 1 << 1;
    /// The telemetry buffer was full and the firmware had to wait.
    pub const TX_STALL: u8 = 1 << 2;
    /// A host command was rejected since the last tick (bad CRC, COBS, type or length).
    pub const CMD_REJECTED: u8 = 1 << 3;
    /// Every bit: C name, value, meaning (the header and docs/protocol.md are generated from it).
    pub const TABLE: [(&str, u8, &str); 4] = [
        ("TWI_TIMEOUT", TWI_TIMEOUT, "A TWI transaction ran past its deadline this tick (bus stuck or no answer; Timer5, per transaction)."),
        ("OVERRUN", OVERRUN, "The previous step overran its tick period (or a tick was missed)."),
        ("TX_STALL", TX_STALL, "The telemetry buffer was full when the previous frame was sent and the firmware had to wait."),
        (
            "CMD_REJECTED",
            CMD_REJECTED,
            "A host command was rejected since the last tick: bad COBS, bad CRC, unknown type, wrong body length, longer than the command buffer, or a SetConfig whose values are invalid.",
        ),
    ];
}

frame! {
    /// Sent once at boot: versions, configuration, which devices answered and their IDs.
    pub struct Hello = 0x01 as "poda_hello_t" {
        /// PROTO_VERSION the firmware was built with.
        proto_version: u16,
        /// Firmware version, major.minor.patch.
        fw_version: [u8; 3],
        /// CPU clock in Hz.
        f_cpu: u32,
        /// USART0 baud rate.
        baud: u32,
        /// Tick rate in Hz.
        tick_hz: u16,
        /// MCUSR at boot (reset cause).
        reset_cause: u8,
        /// Devices that answered at boot and passed their ID check (dev:: bits).
        present: u8,
        /// ADXL345 DEVID (0xE5 expected; 0 if it did not answer).
        adxl_devid: u8,
        /// ITG-3205 WHO_AM_I (0x68 expected).
        itg_whoami: u8,
        /// HMC5883L identification A/B/C ('H' '4' '3').
        hmc_id: [u8; 3],
        /// BMP280 chip id (0x58 expected).
        bmp_id: u8,
        /// LIDAR-Lite v3 STATUS at boot (it has no ID register; 0x20 = healthy).
        lidar_status: u8,
        /// BMP280 trimming registers 0x88..0x9F as read (dig_T1..dig_P9, LSB first).
        bmp_calib: [u8; 24],
        /// TWI status waits that hit their bound during boot (each reset the TWI).
        boot_twi_timeouts: u16,
        /// The accelerometer calibration matrix X in use at boot (Eq. 2, row-major 3×4).
        calib_x: [f32; 12],
        /// Where it came from (config_source:: values).
        calib_source: u8,
        /// 0: sensors on the I²C bus; 1: injection build (sensor values come from the host's Inject frames).
        mode: u8,
        /// Where the LiDAR bias table in use at boot came from (config_source:: values; DEFAULT = none).
        lidar_bias_source: u8,
        /// 0 in the Hello a boot sends. In one sent again (GetConfig with `hello` = 1: a host that joined a running board) the seq of the next tick: the same boot goes on, not a reset; the parts' IDs, status and trimming are as last read (a re-probe reads them again).
        next_seq: u32,
    }
}

frame! {
    /// One per tick: the raw values the step read, health and timing.
    pub struct Tick = 0x02 as "poda_tick_t" {
        /// Tick sequence number, from 0 at the first tick after boot.
        seq: u32,
        /// Tick time in µs since the first tick (seq × period).
        t_us: u32,
        /// ADXL345 x/y/z counts (full resolution).
        accel: [i16; 3],
        /// ITG-3205 temperature counts.
        gyro_temp: i16,
        /// ITG-3205 x/y/z rate counts.
        gyro: [i16; 3],
        /// HMC5883L x/y/z counts (reordered from the device's X, Z, Y).
        mag: [i16; 3],
        /// BMP280 20-bit raw temperature.
        baro_adc_t: u32,
        /// BMP280 20-bit raw pressure.
        baro_adc_p: u32,
        /// BMP280 temperature in 0.01 °C (datasheet 32-bit integer compensation).
        baro_t_centi: i32,
        /// BMP280 pressure in Pa (datasheet 32-bit integer compensation).
        baro_p_pa: u32,
        /// LIDAR-Lite v3 distance in cm.
        lidar_cm: u16,
        /// LIDAR-Lite v3 STATUS from the last poll.
        lidar_status: u8,
        /// Devices whose read succeeded this tick (dev:: bits). A present, working part whose samples come slower than the tick is read only every few ticks (no faster than it makes samples: the BMP280 every 3rd tick at 100 Hz and every 9th at 250 Hz, the HMC5883L every 3rd at 250 Hz; and the LiDAR, each read starting its next measurement, every 2nd at 250 Hz); on the others its bit and its fault bits are clear and the frame keeps its last values.
        health: u8,
        /// status:: bits.
        status: u8,
        /// CPU cycles from the tick interrupt to the end of the step (sensor reads and estimator), before telemetry.
        step_cycles: u32,
        /// Calibrated acceleration, Eq. (2), m/s² (x, y, z).
        acc_cal: [f32; 3],
        /// Pre-filtered (1-D Kalman) acceleration, m/s².
        acc_f: [f32; 3],
        /// Pre-filtered LIDAR range, m.
        range_f: f32,
        /// Roll, pitch, yaw from the integrated gyro rates, rad.
        att: [f32; 3],
        /// Position estimate of the 6-state KF, Eqs. (4)-(12), m.
        pos: [f32; 3],
        /// Velocity estimate, m/s.
        vel: [f32; 3],
        /// Fused height, Eq. (13), m.
        fused_h: f32,
        /// Diagonal of P: position variances (m²), then velocity variances (m²/s²).
        p_diag: [f32; 6],
        /// est:: flags.
        est_flags: u8,
        /// Cycles of each estimator stage: calib, prefilter, attitude, kf6, fusion, detect.
        stage_cycles: [u16; 6],
        /// Cycles of the whole estimator step (all stages, no I²C, no telemetry).
        est_cycles: u32,
        /// What the firmware saw wrong with each device this tick (fault:: bits), in dev:: bit order: accel, gyro, mag, baro, lidar.
        faults: [u8; 5],
        /// Devices the firmware has configured and reads (dev:: bits): those found at boot and those a re-probe brought back.
        present: u8,
        /// Devices (re-)initialised this tick, their configuration written again (dev:: bits): a missing device a re-probe found, or a device whose reads failed and now answer again.
        reinit: u8,
    }
}

frame! {
    /// The estimator configuration, sent after the hello frame and whenever it changes.
    pub struct Config = 0x03 as "poda_config_t" {
        /// First tick sequence number computed with this configuration.
        effective_seq: u32,
        /// Where X came from: config_source:: values.
        source: u8,
        /// Eq. (2) matrix X, row-major 3×4: raw ADXL345 counts → g.
        x: [f32; 12],
        /// Gravity, m/s².
        g: f32,
        /// Tick period, s.
        dt: f32,
        /// Acceleration pre-filter process noise q, (m/s²)².
        acc_q: f32,
        /// Acceleration pre-filter measurement noise r, (m/s²)².
        acc_r: f32,
        /// Range pre-filter process noise q, m².
        range_q: f32,
        /// Range pre-filter measurement noise r, m².
        range_r: f32,
        /// Eq. (12) R = kf_r·I, m²/s⁴.
        kf_r: f32,
        /// Initial position variance, m².
        kf_p0_pos: f32,
        /// Initial velocity variance, m²/s².
        kf_p0_vel: f32,
        /// Lower bound of every variance.
        var_floor: f32,
        /// Eq. (13) σ_L², m².
        sigma2_lidar: f32,
        /// Eq. (13) σ_acc², m².
        sigma2_acc: f32,
        /// Obstacle threshold on the range, m.
        obstacle_m: f32,
        /// Landing-zone threshold on the fused height, m.
        landing_m: f32,
        /// Touchdown threshold on the fused height, m.
        touchdown_m: f32,
        /// Hysteresis of every detection flag, m.
        hysteresis_m: f32,
        /// Gyro samples averaged for the bias.
        gyro_bias_n: u16,
        /// Estimator profile: profile:: values (0 = paper, 1 = flight).
        profile: u8,
        /// Points used in the LiDAR bias table (0 = no correction, at most 16).
        lidar_bias_n: u8,
        /// LiDAR readings of the bias table, m, strictly increasing.
        lidar_bias_at_m: [f32; 16],
        /// Bias at each reading (reading − true range), m; the corrected range is reading − interp(bias), constant beyond the ends.
        lidar_bias_m: [f32; 16],
        /// Where the LiDAR bias table came from (config_source:: values: DEFAULT = none, EEPROM, HOST).
        lidar_bias_source: u8,
        /// Flight: variance of the vertical acceleration noise driving the height filter's process noise, m²/s⁴.
        fl_acc_q: f32,
        /// Flight: variance of the horizontal acceleration noise driving the x-y process noise, m²/s⁴.
        fl_hacc_q: f32,
        /// Flight: variance of the tilt-compensated LiDAR height measurement, m².
        fl_range_r: f32,
        /// Flight: innovation gate, squared normalised innovation (ν²/S) above which a range is rejected.
        fl_gate_k2: f32,
        /// Flight: consecutive rejected ranges after which the height is re-initialised from the range.
        fl_reinit_n: u16,
        /// Flight: cosine of the largest tilt at which the range is used.
        fl_cos_tilt: f32,
        /// Flight: correlation time of the horizontal (Gauss–Markov) velocity, s.
        fl_vel_tau: f32,
        /// Flight: variance of a zero-velocity update, m²/s².
        fl_zupt_r: f32,
        /// Flight: still when | |a|² − g² | is below this, m²/s⁴ ...
        fl_still_a2: f32,
        /// Flight: ... for this many consecutive ticks.
        fl_still_n: u16,
        /// Flight: ... each tick no raw accelerometer axis changing by more than this many counts (the motors' vibration always does).
        fl_still_counts: u16,
        /// Flight: time constant of the roll/pitch correction towards the accelerometer's gravity direction, s (≥ dt).
        fl_att_tau: f32,
        /// Flight: variance of the vertical velocity when the height starts from its first range (power-up), m²/s².
        fl_p0_vz: f32,
    }
}

frame! {
    /// The result of a six-position calibration (Section 2.3, Eq. (3)).
    pub struct CalResult = 0x04 as "poda_cal_result_t" {
        /// 1 if X was solved (and stored in EEPROM), 0 if the system was singular.
        ok: u8,
        /// Samples averaged per position.
        n: u16,
        /// Sums of raw counts per position (+x, −x, +y, −y, +z, −z), x/y/z each.
        sums: [i32; 18],
        /// The solved X, row-major 3×4.
        x: [f32; 12],
    }
}

frame! {
    /// Every STATE_EVERY ticks, after that tick's frame: the estimator's whole state as it stands after the tick `seq` (est_state_t, field for field, without its memo tables, which hold results the covariance and the configuration determine), and the six-position calibration's accumulators. A host that lost frames loads its reference from it and checks on from tick `seq` + 1.
    pub struct State = 0x05 as "poda_state_t" {
        /// The tick after whose step this is the state.
        seq: u32,
        /// Ticks between two State frames (PODA_STATE_EVERY of the build).
        every: u8,
        /// CRC-16/CCITT-FALSE of the Config body in use (`effective_seq`, `source` and `lidar_bias_source` zero): which configuration the state goes on with.
        config_crc: u16,
        /// Calibrated acceleration, m/s² (est_state_t acc_cal).
        acc_cal: [f32; 3],
        /// Acceleration pre-filter: the three states (acc_f.x).
        acc_f_x: [f32; 3],
        /// Acceleration pre-filter: the shared variance (acc_f.p).
        acc_f_p: f32,
        /// Acceleration pre-filter started (acc_f.init).
        acc_f_init: u8,
        /// Range pre-filter state, m (range_f.x).
        range_f_x: f32,
        /// Range pre-filter variance (range_f.p).
        range_f_p: f32,
        /// Range pre-filter started (range_f.init).
        range_f_init: u8,
        /// Gyro counts summed for the bias so far.
        gyro_sum: [i32; 3],
        /// Gyro samples summed so far.
        gyro_n: u16,
        /// Gyro bias, counts.
        gyro_bias: [f32; 3],
        /// Roll, pitch, yaw, rad.
        att: [f32; 3],
        /// Position, m.
        pos: [f32; 3],
        /// Velocity, m/s.
        vel: [f32; 3],
        /// Paper profile: the per-axis covariance [pp, pv, vv].
        p: [f32; 3],
        /// Paper profile: the height the integration starts from, m.
        z0: f32,
        /// The last valid range, bias-corrected, m.
        range_c: f32,
        /// Fused height, m.
        fused_h: f32,
        /// z0 is set.
        z0_set: u8,
        /// est:: flags (CALIBRATING excluded: main.c adds it to the tick frame).
        flags: u8,
        /// Flight: vertical covariance [hh, hv, vv].
        fl_pz: [f32; 3],
        /// Flight: horizontal covariance, shared by x and y.
        fl_pxy: [f32; 3],
        /// Flight: ranges rejected in a row.
        fl_rejects: u16,
        /// Flight: ticks since the height last took a range.
        fl_unaided: u16,
        /// Flight: still ticks in a row.
        fl_still: u16,
        /// Flight: the height has started from a range.
        fl_h_init: u8,
        /// Flight: last tick's raw accelerometer counts.
        fl_prev_accel: [i16; 3],
        /// Flight: fl_prev_accel is set.
        fl_prev_set: u8,
        /// Six-position calibration: sums of raw counts per position (+x, −x, +y, −y, +z, −z), x/y/z each.
        cal_sum: [i32; 18],
        /// Samples collected per position.
        cal_count: [u16; 6],
        /// Samples to average per position.
        cal_n: u16,
        /// Samples in one orientation before collecting.
        cal_settle: u16,
        /// Consecutive samples in the current orientation.
        cal_stable: u16,
        /// The orientation of the last sample (0xFF: none yet).
        cal_last_pos: u8,
        /// 0: no calibration; 1: collecting; 2: complete, solved after this tick's frame.
        cal_active: u8,
    }
}

frame! {
    /// Host → firmware: start the six-position calibration.
    pub struct StartCalibration = 0x82 as "poda_start_calibration_t" {
        /// Samples to average per position.
        n: u16,
        /// Consecutive samples in one orientation before collecting starts.
        settle: u16,
    }
}

/// Type byte of the host → firmware command that replaces the estimator
/// configuration from the next tick on; its body is a [`Config`] (whose
/// `effective_seq` and `source` the firmware ignores).
pub const SET_CONFIG: u8 = 0x81;

/// Values of [`Config::source`] (where the calibration matrix X came from)
/// and of [`Config::lidar_bias_source`] (where the LiDAR bias table did; DEFAULT: no table).
pub mod config_source {
    /// The nominal 3.9 mg/LSB, no offsets.
    pub const DEFAULT: u8 = 0;
    /// Loaded from EEPROM at boot.
    pub const EEPROM: u8 = 1;
    /// Solved by the six-position calibration.
    pub const SIX_POSITION: u8 = 2;
    /// Set by the host.
    pub const HOST: u8 = 3;
    /// Every value: C name, value, meaning.
    pub const TABLE: [(&str, u8, &str); 4] = [
        ("DEFAULT", DEFAULT, "X: the nominal 3.9 mg/LSB, no offsets. LiDAR bias table: none."),
        ("EEPROM", EEPROM, "Loaded from EEPROM at boot."),
        ("SIX_POSITION", SIX_POSITION, "X solved by the six-position calibration (StartCalibration)."),
        ("HOST", HOST, "Set by the host (SetConfig)."),
    ];
}

/// Values of [`Config::profile`].
pub mod profile {
    /// The paper's filter read literally, Eqs. (4)-(13).
    pub const PAPER: u8 = 0;
    /// The well-posed flight filter (the default).
    pub const FLIGHT: u8 = 1;
    /// Names, by value.
    pub const NAMES: [&str; 2] = ["paper", "flight"];
    /// Every value: C name, value, meaning.
    pub const TABLE: [(&str, u8, &str); 2] = [
        ("PAPER", PAPER, "The paper's filter read literally, Eqs. (4)-(13)."),
        ("FLIGHT", FLIGHT, "The well-posed flight filter (the default)."),
    ];
}

/// Largest LiDAR bias table ([`Config::lidar_bias_n`]).
pub const LIDAR_BIAS_MAX: usize = 16;

/// Bits of [`Tick::est_flags`].
pub mod est {
    pub const OBSTACLE: u8 = 0x01;
    pub const LANDING_ZONE: u8 = 0x02;
    pub const TOUCHDOWN: u8 = 0x04;
    pub const GYRO_BIAS_READY: u8 = 0x08;
    pub const RANGE_VALID: u8 = 0x10;
    pub const CALIBRATING: u8 = 0x20;
    /// Every flag: C name, value, meaning.
    pub const TABLE: [(&str, u8, &str); 6] = [
        ("OBSTACLE", OBSTACLE, "The pre-filtered range fell below `obstacle_m`; clears when it is above `obstacle_m` + `hysteresis_m`."),
        ("LANDING_ZONE", LANDING_ZONE, "The fused height fell below `landing_m`; clears above `landing_m` + `hysteresis_m` (flight profile: only while the height is known)."),
        ("TOUCHDOWN", TOUCHDOWN, "The fused height fell below `touchdown_m`; clears above `touchdown_m` + `hysteresis_m` (flight profile: only while the height is known)."),
        ("GYRO_BIAS_READY", GYRO_BIAS_READY, "`gyro_bias_n` gyro samples have been averaged into the gyro bias."),
        ("RANGE_VALID", RANGE_VALID, "This tick's LiDAR read succeeded (health) with a distance above 1 cm."),
        (
            "CALIBRATING",
            CALIBRATING,
            "A six-position calibration is collecting and this tick's accelerometer sample was offered to it: the only sign of its progress until the CalResult frame.",
        ),
    ];
    /// Names of the estimator stages, in the order of [`super::Tick::stage_cycles`].
    pub const STAGES: [&str; 6] = ["calib", "prefilter", "attitude", "kf6", "fusion", "detect"];
}

frame! {
    /// Host → firmware: reset the board (a watchdog reset), as opening the
    /// port does on an Arduino; it then boots and says hello again.
    pub struct Reset = 0x83 as "poda_reset_t" {
        /// Must be RESET_MAGIC (0xA5): a reset is never the result of noise.
        magic: u8,
    }
}

frame! {
    /// Host → firmware (injection builds only): one tick's sensor values; the
    /// firmware runs one step on them and answers with its tick frame.
    pub struct Inject = 0x84 as "poda_inject_t" {
        /// ADXL345 x/y/z counts.
        accel: [i16; 3],
        /// ITG-3205 temperature counts.
        gyro_temp: i16,
        /// ITG-3205 x/y/z counts.
        gyro: [i16; 3],
        /// HMC5883L x/y/z counts.
        mag: [i16; 3],
        /// BMP280 20-bit raw temperature.
        baro_adc_t: u32,
        /// BMP280 20-bit raw pressure.
        baro_adc_p: u32,
        /// LIDAR-Lite v3 distance, cm.
        lidar_cm: u16,
        /// Devices to treat as healthy this tick (dev:: bits).
        health: u8,
    }
}

frame! {
    /// Host → firmware: send the Config frame in use again (a host that lost
    /// it on the line), or the Hello frame and then it (a host that joined a
    /// running board), without resetting the board or changing anything.
    pub struct GetConfig = 0x85 as "poda_get_config_t" {
        /// 1: the Hello frame first; 0: the Config frame only; other values are rejected.
        hello: u8,
    }
}

/// The only accepted [`Reset::magic`].
pub const RESET_MAGIC: u8 = 0xA5;

/// Bits of [`Hello::reset_cause`]: the ATmega2560's MCUSR at boot
/// (datasheet §12.5.1); the firmware clears MCUSR after reading it.
pub mod reset_cause {
    pub const PORF: u8 = 1 << 0;
    pub const EXTRF: u8 = 1 << 1;
    pub const BORF: u8 = 1 << 2;
    pub const WDRF: u8 = 1 << 3;
    pub const JTRF: u8 = 1 << 4;
    /// Every bit: MCUSR name, value, meaning.
    pub const TABLE: [(&str, u8, &str); 5] = [
        ("PORF", PORF, "Power-on reset."),
        ("EXTRF", EXTRF, "External reset: the RESET pin (on an Arduino, DTR toggled by opening the USB serial port)."),
        ("BORF", BORF, "Brown-out reset."),
        ("WDRF", WDRF, "Watchdog reset: what a Reset command with the right magic causes."),
        ("JTRF", JTRF, "JTAG reset."),
    ];
    /// The firmware's watchdog timeout at `tick_hz` (main.c's WDT_TIMEOUT:
    /// 250 ms at 8 Hz and faster, 2 s below), ns: a main loop that stops
    /// coming round is reset this long after its last `wdt_reset`.
    pub fn watchdog_ns(tick_hz: u32) -> u64 {
        if tick_hz >= 8 {
            250_000_000
        } else {
            2_000_000_000
        }
    }
}

/// Host → firmware commands and what the firmware answers to each:
/// type byte, name, body, answer (docs/protocol.md is generated from it).
pub const COMMANDS: [(u8, &str, &str, &str); 5] = [
    (
        SET_CONFIG,
        "SetConfig",
        "the Config layout (`effective_seq` and `source` are ignored)",
        "If every value is valid: the configuration is used from the next tick on, X and the LiDAR bias table are stored in EEPROM, and a Config frame answers with `effective_seq` = that tick's `seq`, `source` = HOST and `lidar_bias_source` = HOST (DEFAULT when `lidar_bias_n` is 0). If a value is invalid (a non-finite X, a non-positive variance, `profile` > 1, `gyro_bias_n` = 0, a bad bias table or flight parameter): nothing changes, no Config frame, and the next tick frame has status CMD_REJECTED.",
    ),
    (
        StartCalibration::TYPE,
        "StartCalibration",
        "the StartCalibration layout",
        "No immediate answer. While it collects, tick frames have the est flag CALIBRATING (the only sign of progress: there is no progress frame). When every position has `n` samples: a CalResult frame, then (if `ok`) a Config frame with `source` = SIX_POSITION.",
    ),
    (
        Reset::TYPE,
        "Reset",
        "the Reset layout",
        "With `magic` = 0xA5: the firmware flushes its output and a watchdog reset follows within about 15 ms; the board boots again and sends a zero byte, a Hello frame (`reset_cause` has WDRF) and a Config frame (`effective_seq` 0), and tick `seq` restarts at 0. Any other magic is ignored silently: no reset, no status bit.",
    ),
    (
        Inject::TYPE,
        "Inject",
        "the Inject layout",
        "Injection builds (Hello `mode` = 1) only: the firmware runs one step on the values and answers with that step's Tick frame. A sensor build rejects it (status CMD_REJECTED).",
    ),
    (
        GetConfig::TYPE,
        "GetConfig",
        "the GetConfig layout",
        "With `hello` = 1: the Hello frame (`next_seq` = the next tick's `seq`), then as with 0. With `hello` = 0: a Config frame with the configuration in use, `effective_seq` = the next tick's `seq` (it has been in use since the last Config frame). Nothing changes, the board is not reset, the estimator goes on; within `every` ticks a State frame follows, to resume checking from. Any other value: no answer, and the next tick frame has status CMD_REJECTED.",
    ),
];

/// A decoded frame.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Frame {
    Hello(Hello),
    Tick(Tick),
    Config(Config),
    CalResult(CalResult),
    State(State),
    /// Host → firmware.
    SetConfig(Config),
    /// Host → firmware.
    StartCalibration(StartCalibration),
    /// Host → firmware.
    Reset(Reset),
    /// Host → firmware (injection builds).
    Inject(Inject),
    /// Host → firmware.
    GetConfig(GetConfig),
}

/// Every layout, for the header generator and docs.
pub const LAYOUTS: &[wire::LayoutDesc] = &[
    Hello::LAYOUT,
    Tick::LAYOUT,
    Config::LAYOUT,
    CalResult::LAYOUT,
    State::LAYOUT,
    StartCalibration::LAYOUT,
    Reset::LAYOUT,
    Inject::LAYOUT,
    GetConfig::LAYOUT,
];

/// Why a frame could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    #[error("bad COBS encoding at byte {at} of the frame")]
    Cobs { at: usize },
    #[error("frame too short ({len} bytes after COBS decoding; at least 3 needed)")]
    TooShort { len: usize },
    #[error("CRC mismatch: frame says {expected:#06x}, bytes give {computed:#06x}")]
    Crc { expected: u16, computed: u16 },
    #[error("unknown frame type {type_byte:#04x}")]
    UnknownType { type_byte: u8 },
    #[error("{frame} frame body is {got} bytes, layout has {expected}")]
    BadLength { frame: &'static str, expected: usize, got: usize },
    #[error("frame longer than {max} bytes without a delimiter")]
    Overlong { max: usize },
    #[error("firmware is using protocol version {firmware}, this tool supports version {supported}")]
    Version { firmware: u16, supported: u16 },
}

impl Frame {
    /// Decodes one frame's bytes after COBS decoding (type ‖ body ‖ crc).
    pub fn from_raw(raw: &[u8]) -> Result<Frame, FrameError> {
        if raw.len() < 3 {
            return Err(FrameError::TooShort { len: raw.len() });
        }
        let (content, crc_bytes) = raw.split_at(raw.len() - 2);
        let expected = u16::from_le_bytes([crc_bytes[0], crc_bytes[1]]);
        let computed = crc::crc16(content);
        if expected != computed {
            return Err(FrameError::Crc { expected, computed });
        }
        let (type_byte, body) = (content[0], &content[1..]);
        match type_byte {
            Hello::TYPE => {
                // Check the version before the layout: an older or newer
                // firmware's hello has another size, and the version is
                // what the user needs to hear about.
                // A block of another size whose "version" is not a plausible
                // one (below 256) is noise that passed the CRC: corrupt.
                if body.len() >= 2 {
                    let firmware = u16::from_le_bytes([body[0], body[1]]);
                    let plausible = firmware < 256 || body.len() == Hello::LAYOUT.size;
                    if firmware != PROTO_VERSION && plausible {
                        return Err(FrameError::Version { firmware, supported: PROTO_VERSION });
                    }
                }
                Hello::decode(body).map(Frame::Hello)
            }
            Tick::TYPE => Tick::decode(body).map(Frame::Tick),
            Config::TYPE => Config::decode(body).map(Frame::Config),
            CalResult::TYPE => CalResult::decode(body).map(Frame::CalResult),
            State::TYPE => State::decode(body).map(Frame::State),
            SET_CONFIG => Config::decode(body).map(Frame::SetConfig),
            StartCalibration::TYPE => StartCalibration::decode(body).map(Frame::StartCalibration),
            Reset::TYPE => Reset::decode(body).map(Frame::Reset),
            Inject::TYPE => Inject::decode(body).map(Frame::Inject),
            GetConfig::TYPE => GetConfig::decode(body).map(Frame::GetConfig),
            other => Err(FrameError::UnknownType { type_byte: other }),
        }
    }

    /// Encodes a frame as it goes on the wire, delimiter included.
    pub fn to_wire(&self) -> Vec<u8> {
        let mut raw = Vec::with_capacity(MAX_BODY);
        match self {
            Frame::Hello(f) => {
                raw.push(Hello::TYPE);
                f.encode(&mut raw);
            }
            Frame::Tick(f) => {
                raw.push(Tick::TYPE);
                f.encode(&mut raw);
            }
            Frame::Config(f) => {
                raw.push(Config::TYPE);
                f.encode(&mut raw);
            }
            Frame::CalResult(f) => {
                raw.push(CalResult::TYPE);
                f.encode(&mut raw);
            }
            Frame::State(f) => {
                raw.push(State::TYPE);
                f.encode(&mut raw);
            }
            Frame::SetConfig(f) => {
                raw.push(SET_CONFIG);
                f.encode(&mut raw);
            }
            Frame::StartCalibration(f) => {
                raw.push(StartCalibration::TYPE);
                f.encode(&mut raw);
            }
            Frame::Reset(f) => {
                raw.push(Reset::TYPE);
                f.encode(&mut raw);
            }
            Frame::Inject(f) => {
                raw.push(Inject::TYPE);
                f.encode(&mut raw);
            }
            Frame::GetConfig(f) => {
                raw.push(GetConfig::TYPE);
                f.encode(&mut raw);
            }
        }
        let crc = crc::crc16(&raw);
        raw.extend_from_slice(&crc.to_le_bytes());
        let mut out = cobs::encode(&raw);
        out.push(0);
        out
    }
}

impl Tick {
    /// Device `i` (dev:: bit order) was read this tick, successfully
    /// (`health`) or not (a fault bit). A present, working part slower than
    /// the tick is not read every tick: then neither is set, and the frame
    /// keeps its last values (docs/protocol.md, `health`).
    pub fn read(&self, i: usize) -> bool {
        self.health & (1 << i) != 0 || self.faults[i] != 0
    }

    /// The devices whose values the estimator uses this tick: read (`health`)
    /// and not flagged invalid, stale or out of range (main.c does the same).
    pub fn usable(&self) -> u8 {
        let mut h = self.health;
        for (i, f) in self.faults.iter().enumerate() {
            if f & fault::VALUE != 0 {
                h &= !(1u8 << i);
            }
        }
        h
    }
}

impl Hello {
    /// Firmware version as "major.minor.patch".
    pub fn fw_version_string(&self) -> String {
        let [a, b, c] = self.fw_version;
        format!("{a}.{b}.{c}")
    }

    /// Sent again (GetConfig with `hello` = 1, `next_seq` > 0): the same
    /// boot goes on, not a reset.
    pub fn sent_again(&self) -> bool {
        self.next_seq != 0
    }
}
