//! Every fault kind at the bus level: what a master reads inside the window
//! and outside it, driven the way the firmware's drivers drive the devices.

use crate::fault::{Kind, Specific, Window};
use crate::testutil::*;
use crate::{
    adxl345, bmp280, hmc5883l, lidar_lite_v3, ms, AccelSample, Adxl345, BaroSample, Bmp280, Bus, Calibration, Fault,
    Hmc5883l, LidarLiteV3, LidarSample, MagSample, Nanos, Track,
};

const ACC: u8 = adxl345::DEFAULT_ADDRESS;
const LIDAR: u8 = lidar_lite_v3::DEFAULT_ADDRESS;
const MAG: u8 = hmc5883l::DEFAULT_ADDRESS;
const BARO: u8 = bmp280::DEFAULT_ADDRESS;

fn window(kind: Kind, start_ms: u64, end_ms: u64) -> Window {
    Window { kind, start_ns: ms(start_ms), end_ns: Some(ms(end_ms)) }
}

/// An ADXL345 at 1 ms samples of (100 + k, −50, 256) counts, measuring at
/// full resolution ±16 g, with `faults`.
fn accel(faults: &[Window]) -> Bus {
    let track = Track::new((0..1000u64).map(|k| (ms(k), AccelSample { raw: [100 + k as i16, -50, 256] })).collect())
        .expect("valid track");
    let mut bus = Bus::new();
    bus.attach(Adxl345::new(track));
    for w in faults {
        bus.add_fault("adxl345", *w).expect("an ADXL345 fault");
    }
    assert!(write_regs(&mut bus, ACC, adxl345::reg::DATA_FORMAT, &[0x0B], 0));
    assert!(write_regs(&mut bus, ACC, adxl345::reg::BW_RATE, &[0x0F], 0), "3200 Hz");
    assert!(write_regs(&mut bus, ACC, adxl345::reg::POWER_CTL, &[0x08], 0));
    bus
}

fn accel_read(bus: &mut Bus, t: Nanos) -> [i16; 3] {
    let b = read_regs(bus, ACC, adxl345::reg::DATAX0, 6, t);
    if b.len() < 6 {
        return [0; 3];
    }
    [0, 2, 4].map(|i| i16::from_le_bytes([b[i], b[i + 1]]))
}

fn int_source(bus: &mut Bus, t: Nanos) -> u8 {
    read_regs(bus, ACC, adxl345::reg::INT_SOURCE, 1, t)[0]
}

/// A LIDAR-Lite v3 whose track is 200 cm, with `faults`.
fn lidar(faults: &[Window]) -> Bus {
    let mut bus = Bus::new();
    bus.attach(LidarLiteV3::new(Track::constant(LidarSample { distance_cm: 200 })));
    for w in faults {
        bus.add_fault("lidar_lite_v3", *w).expect("a LIDAR fault");
    }
    bus
}

/// The PODA driver's lidar_read at `t`: STATUS, then (idle) the distance,
/// then the next measurement command. None when the device is still busy.
fn lidar_tick(bus: &mut Bus, t: Nanos) -> (u8, Option<u16>) {
    let status = read_regs(bus, LIDAR, lidar_lite_v3::reg::STATUS, 1, t)[0];
    let cm = (status & lidar_lite_v3::STATUS_BUSY == 0).then(|| {
        let b = read_regs(bus, LIDAR, 0x8F, 2, t);
        u16::from_be_bytes([b[0], b[1]])
    });
    write_regs(bus, LIDAR, lidar_lite_v3::reg::ACQ_COMMAND, &[0x04], t);
    (status, cm)
}

#[test]
fn nack_refuses_the_address_and_keeps_the_state() {
    let mut bus = accel(&[window(Kind::Nack, 10, 20)]);
    assert!(probe(&mut bus, ACC, ms(9)));
    assert!(!probe(&mut bus, ACC, ms(10)));
    assert!(!write_regs(&mut bus, ACC, adxl345::reg::POWER_CTL, &[0x00], ms(15)), "a write in the window fails");
    assert_eq!(read_regs(&mut bus, ACC, adxl345::reg::DEVID, 1, ms(19)), vec![0xFF], "the pull-ups");
    assert!(probe(&mut bus, ACC, ms(20)));
    // Still measuring (the configuration survived, the refused write did nothing).
    assert_eq!(accel_read(&mut bus, ms(30)), [130, -50, 256]);
}

#[test]
fn nack_data_acks_the_address_and_refuses_the_bytes() {
    let mut bus = accel(&[window(Kind::NackData, 10, 20)]);
    assert!(probe(&mut bus, ACC, ms(10)), "the address is ACKed");
    assert!(!write_regs(&mut bus, ACC, adxl345::reg::POWER_CTL, &[0x00], ms(11)), "the register byte is NACKed");
    assert_eq!(read_raw(&mut bus, ACC, 2, ms(12)), vec![0xFF, 0xFF], "nobody drives the bus");
    let served = bus.device::<Adxl345>().map(|d| d.served().len());
    assert_eq!(accel_read(&mut bus, ms(20)), [120, -50, 256], "measuring still");
    assert_eq!(bus.device::<Adxl345>().map(|d| d.served().len()), served.map(|n| n + 1));
}

#[test]
fn bus_error_loses_the_starts_to_its_device_in_its_window_and_leaves_the_device_alone() {
    let mut bus = accel(&[window(Kind::BusError, 10, 20)]);
    assert!(!bus.start_lost(ACC << 1, ms(9)));
    assert!(bus.start_lost(ACC << 1, ms(10)), "SLA+W");
    assert!(bus.start_lost((ACC << 1) | 1, ms(19)), "SLA+R");
    assert!(!bus.start_lost(MAG << 1, ms(15)), "another address");
    assert!(!bus.start_lost(ACC << 1, ms(20)));
    // The device was never addressed: measuring still, its configuration kept.
    assert_eq!(accel_read(&mut bus, ms(20)), [120, -50, 256]);
}

#[test]
fn absent_comes_back_in_its_power_on_state() {
    let mut bus = accel(&[window(Kind::Absent, 10, 20)]);
    assert_eq!(accel_read(&mut bus, ms(5)), [105, -50, 256]);
    assert!(!probe(&mut bus, ACC, ms(10)));
    assert_eq!(read_regs(&mut bus, ACC, adxl345::reg::DEVID, 1, ms(15)), vec![0xFF]);
    assert!(probe(&mut bus, ACC, ms(20)), "plugged back in");
    assert_eq!(read_regs(&mut bus, ACC, adxl345::reg::POWER_CTL, 1, ms(20)), vec![0], "power-on: standby");
    assert_eq!(read_regs(&mut bus, ACC, adxl345::reg::DATA_FORMAT, 1, ms(20)), vec![0]);
    assert_eq!(accel_read(&mut bus, ms(21)), [0, 0, 0], "standby reads 0 until configured again");
    assert!(write_regs(&mut bus, ACC, adxl345::reg::POWER_CTL, &[0x08], ms(22)));
    assert!(write_regs(&mut bus, ACC, adxl345::reg::DATA_FORMAT, &[0x01], ms(22)));
    assert_eq!(accel_read(&mut bus, ms(25)), [125 >> 1, -50 >> 1, 256 >> 1], "10-bit ±4 g, as configured again");
    // The counters went on counting across the absence.
    assert!(bus.device::<Adxl345>().is_some_and(|d| d.stats().read_transactions >= 4));
}

#[test]
fn detached_is_absent_from_the_start() {
    let mut bus = Bus::new();
    bus.attach(LidarLiteV3::new(Track::constant(LidarSample { distance_cm: 7 })));
    assert!(bus.set_fault("lidar_lite_v3", Fault::Detached));
    assert_eq!(bus.faults().len(), 1);
    assert_eq!(bus.faults()[0].to_string(), "lidar_lite_v3:absent@0");
    assert!(!probe(&mut bus, LIDAR, 0));
    assert!(!probe(&mut bus, LIDAR, u64::MAX));
    assert!(bus.set_fault("lidar_lite_v3", Fault::None));
    assert!(probe(&mut bus, LIDAR, 0));
    assert!(bus.faults().is_empty());
}

#[test]
fn silent_cuts_a_transaction_under_way_and_keeps_the_state() {
    let mut bus = accel(&[window(Kind::Silent, 10, 20)]);
    // A read burst that starts before the window and runs into it.
    assert!(bus.start(ACC << 1, ms(9)));
    assert!(bus.write(adxl345::reg::DATAX0, ms(9)));
    assert!(bus.start(ACC << 1 | 1, ms(9)));
    assert_eq!(bus.read(true, ms(10)), 0xFF, "silent from 10 ms");
    bus.stop(ms(10));
    assert!(!probe(&mut bus, ACC, ms(19)));
    assert_eq!(accel_read(&mut bus, ms(20)), [120, -50, 256], "still configured");
}

#[test]
fn slow_answers_only_after_its_delay() {
    let slow = Kind::Slow { delay_ns: ms(2) };
    let mut bus = accel(&[window(slow, 10, 50)]);
    assert!(!probe(&mut bus, ACC, ms(10)), "the first attempt");
    assert!(!probe(&mut bus, ACC, ms(11)), "1 ms later: still too early");
    assert!(probe(&mut bus, ACC, ms(12)), "2 ms after the first attempt");
    assert!(!probe(&mut bus, ACC, ms(20)), "each transaction is late again");
    // A register read is two transactions: the pointer write, 2 ms after
    // the probe, is answered; the read straight after it is late again.
    assert_eq!(accel_read(&mut bus, ms(22)), [-1, -1, -1], "the pull-ups");
    assert_eq!(read_raw(&mut bus, ACC, 2, ms(24)), vec![124, 0], "answered 2 ms later, from the pointer set at 22 ms");
    assert!(probe(&mut bus, ACC, ms(50)), "on time after the window");
}

#[test]
fn stuck_freezes_every_register() {
    let mut bus = accel(&[window(Kind::Stuck, 10, 20)]);
    assert_eq!(accel_read(&mut bus, ms(9)), [109, -50, 256]);
    let dr = int_source(&mut bus, ms(9) + 500_000);
    assert_eq!(dr & adxl345::INT_DATA_READY, adxl345::INT_DATA_READY, "a new sample since the read");
    assert_eq!(accel_read(&mut bus, ms(15)), [109, -50, 256], "frozen at the last value");
    assert_eq!(int_source(&mut bus, ms(15)) & adxl345::INT_DATA_READY, adxl345::INT_DATA_READY, "not cleared");
    assert!(write_regs(&mut bus, ACC, adxl345::reg::POWER_CTL, &[0x00], ms(16)), "ACKed…");
    assert_eq!(read_regs(&mut bus, ACC, adxl345::reg::POWER_CTL, 1, ms(16)), vec![0x08], "…and dropped");
    assert_eq!(accel_read(&mut bus, ms(20)), [120, -50, 256], "alive again");
    let served: Vec<i16> =
        bus.device::<Adxl345>().map(|d| d.served().iter().map(|s| s.sample.raw[0]).collect()).unwrap_or_default();
    assert_eq!(served, vec![109, 109, 120], "the served log has what was read");
}

#[test]
fn dropout_stops_new_samples_but_takes_configuration() {
    let mut bus = accel(&[window(Kind::Dropout, 10, 20)]);
    assert_eq!(accel_read(&mut bus, ms(9)), [109, -50, 256], "the last fresh sample");
    // 3200 Hz: an ODR tick between 9 ms and the window's start set
    // DATA_READY (the registers froze as they were at 10 ms).
    assert_eq!(int_source(&mut bus, ms(15)) & adxl345::INT_DATA_READY, adxl345::INT_DATA_READY, "set before");
    assert_eq!(accel_read(&mut bus, ms(15)), [109, -50, 256], "stale");
    assert_eq!(int_source(&mut bus, ms(16)) & adxl345::INT_DATA_READY, 0, "no data ready in the window");
    assert!(write_regs(&mut bus, ACC, adxl345::reg::DATA_FORMAT, &[0x08], ms(16)));
    assert_eq!(read_regs(&mut bus, ACC, adxl345::reg::DATA_FORMAT, 1, ms(16)), vec![0x08], "taken");
    assert_eq!(int_source(&mut bus, ms(20)) & adxl345::INT_DATA_READY, adxl345::INT_DATA_READY, "back");
    assert_eq!(accel_read(&mut bus, ms(20)), [120, -50, 256]);
}

/// The PODA driver's read: one burst from INT_SOURCE through DATAZ1, so
/// DATA_READY comes with the sample it describes; the burst logs one
/// served sample (at its DATAX0 byte) and clears DATA_READY, which a
/// dropout then leaves clear.
#[test]
fn a_burst_from_int_source_reads_data_ready_with_its_sample() {
    let mut bus = accel(&[window(Kind::Dropout, 10, 20)]);
    let burst = |bus: &mut Bus, t| {
        let b = read_regs(bus, ACC, adxl345::reg::INT_SOURCE, 8, t);
        (b[0] & adxl345::INT_DATA_READY != 0, i16::from_le_bytes([b[2], b[3]]))
    };
    assert_eq!(burst(&mut bus, ms(5)), (true, 105));
    assert_eq!(burst(&mut bus, ms(9)), (true, 109), "new samples every ms");
    // An ODR tick (3200 Hz) came between 9 ms and the window's start.
    assert_eq!(burst(&mut bus, ms(12)), (true, 109), "the sample as it was at the window's start");
    assert_eq!(burst(&mut bus, ms(13)), (false, 109), "the dropout: nothing new since the last read");
    assert_eq!(burst(&mut bus, ms(15)), (false, 109));
    assert_eq!(burst(&mut bus, ms(21)), (true, 121), "back");
    let served: Vec<i16> =
        bus.device::<Adxl345>().map(|d| d.served().iter().map(|s| s.sample.raw[0]).collect()).unwrap_or_default();
    assert_eq!(served, vec![105, 109, 109, 109, 109, 121], "one served sample per burst");
}

#[test]
fn bias_is_a_step_in_m_s2() {
    let g = Kind::Bias { step: 9.80665, axis: Some(2) };
    let mut bus = accel(&[window(g, 10, 20)]);
    assert_eq!(accel_read(&mut bus, ms(9)), [109, -50, 256]);
    assert_eq!(accel_read(&mut bus, ms(10)), [110, -50, 512], "+1 g on z: +256 counts");
    assert_eq!(accel_read(&mut bus, ms(20)), [120, -50, 256]);
}

#[test]
fn noise_is_seeded_and_only_in_its_window() {
    let noise = |seed| Kind::Noise { sigma: 0.5, axis: None, seed };
    let read_all = |bus: &mut Bus| (0..40u64).map(|k| accel_read(bus, ms(k))).collect::<Vec<_>>();
    let a = read_all(&mut accel(&[window(noise(1), 10, 30)]));
    let b = read_all(&mut accel(&[window(noise(1), 10, 30)]));
    let c = read_all(&mut accel(&[window(noise(2), 10, 30)]));
    assert_eq!(a, b, "same seed, same bytes");
    assert_ne!(a, c, "another seed, other noise");
    for (k, v) in a.iter().enumerate() {
        let clean = [100 + k as i16, -50, 256];
        if (10..30).contains(&k) {
            // σ = 0.5 m/s² is 13 counts; ±6σ bounds it.
            assert!(v.iter().zip(clean).all(|(x, y)| (x - y).abs() <= 79), "{k}: {v:?}");
        } else {
            assert_eq!(*v, clean, "{k}: outside the window");
        }
    }
    let noisy = a[10..30].iter().zip(10..).filter(|(v, k)| **v != [100 + *k as i16, -50, 256]).count();
    assert!(noisy >= 15, "{noisy} of 20 reads noisy");
}

#[test]
fn spikes_are_single_outliers() {
    let spike = Kind::Spike { rate_hz: 20.0, size: 50.0, width_ns: ms(3), axis: None, seed: 4 };
    let mut bus = lidar(&[window(spike, 100, 1100)]);
    let mut outliers = 0;
    for k in 0..300u64 {
        let t = ms(5 * k);
        let (_, cm) = lidar_tick(&mut bus, t);
        match cm {
            Some(250) => {
                assert!((100..1105).contains(&(5 * k)), "{t}: an outlier outside the window");
                outliers += 1;
            }
            Some(200) | Some(0) => {}
            other => panic!("{other:?} at {t}"),
        }
    }
    // 20 spikes of 3 ms, read every 5 ms: most of them are seen, each once or so.
    assert!((8..=30).contains(&outliers), "{outliers} outliers");
}

#[test]
fn lidar_busy_never_clears_in_the_window() {
    let mut bus = lidar(&[window(Kind::Specific(Specific::Busy), 100, 200)]);
    write_regs(&mut bus, LIDAR, lidar_lite_v3::reg::ACQ_COMMAND, &[0x04], ms(90));
    assert_eq!(lidar_tick(&mut bus, ms(95)), (0x20, Some(200)));
    for t in [100, 150, 199] {
        assert_eq!(lidar_tick(&mut bus, ms(t)), (0x21, None), "{t} ms");
    }
    // The command of the 199 ms tick completes 4.5 ms later, after the window.
    assert_eq!(lidar_tick(&mut bus, ms(200)), (0x21, None));
    assert_eq!(lidar_tick(&mut bus, ms(205)), (0x20, Some(200)), "clear again");
}

#[test]
fn lidar_invalid_reads_one_centimetre() {
    let mut bus = lidar(&[window(Kind::Specific(Specific::Invalid), 100, 200)]);
    write_regs(&mut bus, LIDAR, lidar_lite_v3::reg::ACQ_COMMAND, &[0x04], ms(90));
    assert_eq!(lidar_tick(&mut bus, ms(99)), (0x20, Some(200)));
    let (status, cm) = lidar_tick(&mut bus, ms(110));
    assert_eq!((status, cm), (0x20 | lidar_lite_v3::STATUS_INVALID, Some(1)), "the measurement ended at 103.5 ms");
    assert_eq!(read_regs(&mut bus, LIDAR, lidar_lite_v3::reg::SIGNAL_STRENGTH, 1, ms(110)), vec![5]);
    // The 110 ms command ended in the window too; the 210 ms one after it.
    assert_eq!(lidar_tick(&mut bus, ms(210)), (0x20 | lidar_lite_v3::STATUS_INVALID, Some(1)));
    assert_eq!(lidar_tick(&mut bus, ms(220)), (0x20, Some(200)));
}

#[test]
fn bmp280_skipped_and_bias_in_pascals() {
    let cal = Calibration::DATASHEET;
    let sample = cal.invert(2500, 100_000);
    let mut bus = Bus::new();
    bus.attach(Bmp280::new(Track::constant(sample)));
    bus.add_fault("bmp280", window(Kind::Specific(Specific::Skipped), 100, 200)).expect("a BMP280 fault");
    bus.add_fault("bmp280", window(Kind::Bias { step: 120.0, axis: None }, 300, 400)).expect("a BMP280 fault");
    assert!(write_raw(&mut bus, BARO, &[bmp280::reg::CTRL_MEAS, 0x27], ms(3)), "normal mode, x1/x1");
    let read = |bus: &mut Bus, t| {
        let b = read_regs(bus, BARO, bmp280::reg::PRESS_MSB, 6, ms(t));
        BaroSample { adc_p: bmp280::decode_adc([b[0], b[1], b[2]]), adc_t: bmp280::decode_adc([b[3], b[4], b[5]]) }
    };
    let pa = |s: BaroSample| cal.compensate_p(s.adc_p, cal.compensate_t(s.adc_t).0);
    assert_eq!(read(&mut bus, 90), sample);
    let skipped = read(&mut bus, 150);
    assert_eq!((skipped.adc_p, skipped.adc_t), (bmp280::SKIPPED, sample.adc_t), "pressure skipped, temperature kept");
    assert_eq!(read(&mut bus, 250), sample);
    assert_eq!(pa(read(&mut bus, 350)), 100_120, "+120 Pa through the calibration");
    assert_eq!(read(&mut bus, 450), sample);
}

#[test]
fn hmc5883l_overflow_reads_minus_4096() {
    let mut bus = Bus::new();
    bus.attach(Hmc5883l::new(Track::constant(MagSample { raw: [100, -200, 300] })));
    bus.add_fault("hmc5883l", window(Kind::Specific(Specific::Overflow), 100, 200)).expect("an HMC5883L fault");
    bus.add_fault("hmc5883l", window(Kind::Bias { step: 0.5, axis: Some(0) }, 300, 400)).expect("a bias");
    write_regs(&mut bus, MAG, hmc5883l::reg::CRA, &[0x18], 0); // 75 Hz
    write_regs(&mut bus, MAG, hmc5883l::reg::MR, &[0x00], 0);
    let read = |bus: &mut Bus, t| {
        let b = read_regs(bus, MAG, hmc5883l::reg::DATA_X_MSB, 6, ms(t));
        let w = |i: usize| i16::from_be_bytes([b[i], b[i + 1]]);
        [w(0), w(4), w(2)]
    };
    assert_eq!(read(&mut bus, 90), [100, -200, 300]);
    assert_eq!(read(&mut bus, 150), [hmc5883l::OVERFLOW; 3]);
    assert_eq!(read(&mut bus, 250), [100, -200, 300]);
    assert_eq!(read(&mut bus, 350), [100 + 545, -200, 300], "+0.5 Ga on x at 1090 LSB/Ga");
}

#[test]
fn adxl345_saturate_reads_the_end_of_the_range() {
    let mut bus = accel(&[window(Kind::Specific(Specific::Saturate), 10, 20)]);
    assert_eq!(accel_read(&mut bus, ms(15)), [4095, -4096, 4095], "±16 g full resolution");
    assert!(write_regs(&mut bus, ACC, adxl345::reg::DATA_FORMAT, &[0x00], ms(16)));
    assert_eq!(accel_read(&mut bus, ms(17)), [511, -512, 511], "10-bit ±2 g");
    assert_eq!(accel_read(&mut bus, ms(20)), [120, -50, 256], "10-bit ±2 g: 256 LSB/g as at full resolution");
}

#[test]
fn kinds_a_device_lacks_are_refused() {
    let mut bus = accel(&[]);
    let busy = window(Kind::Specific(Specific::Busy), 0, 1);
    let e = bus.add_fault("adxl345", busy).expect_err("no busy flag on an ADXL345");
    assert!(e.to_string().contains("adxl345 has no busy fault"), "{e}");
    assert!(bus.add_fault("nosuch", busy).is_err());
}
