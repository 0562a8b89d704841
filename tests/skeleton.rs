//! End to end: the PODA firmware (firmware/, built by the runner's build
//! script) on a simulated ATmega2560 under simavr, reading the five emulated
//! I²C devices, with the telemetry decoded on the host. Scenario: the
//! built-in hover at 1.2 m (poda_runner::synthetic::Hover).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_devices::{
    adxl345::Adxl345, bmp280::Bmp280, bmp280::Calibration, hmc5883l::Hmc5883l, itg3205::Itg3205,
    lidar_lite_v3::LidarLiteV3, Fault,
};
use poda_hil::run_hover;
use poda_proto::{dev, status};

#[test]
fn hello_names_all_five_devices_with_their_ids() {
    let out = run_hover(10, 1.0, &[]);
    let h = &out.hello.frame;
    assert_eq!(h.proto_version, poda_proto::PROTO_VERSION);
    assert_eq!(h.present, dev::ALL, "present bits {:#04x}", h.present);
    assert_eq!(h.adxl_devid, 0xE5);
    assert_eq!(h.itg_whoami & 0x7E, 0x68);
    assert_eq!(&h.hmc_id, b"H43");
    assert_eq!(h.bmp_id, 0x58);
    assert_eq!(h.lidar_status, 0x20);
    assert_eq!(h.bmp_calib, Calibration::default().to_bytes());
    assert_eq!((h.f_cpu, h.baud, h.tick_hz), (16_000_000, 1_000_000, 10));
    assert_eq!(out.decoder.corrupt_frames, 0);
    assert_eq!(h.boot_twi_timeouts, 0);
}

#[test]
fn every_raw_value_is_exactly_what_the_emulators_served() {
    let out = run_hover(10, 12.5, &[]);
    let ticks: Vec<_> = out.ticks.iter().map(|t| &t.frame).collect();
    assert!(ticks.len() >= 120, "{} ticks", ticks.len());
    assert_eq!(out.decoder.corrupt_frames, 0);

    let accel = out.bus.device::<Adxl345>().expect("adxl345").served();
    let gyro = out.bus.device::<Itg3205>().expect("itg3205").served();
    let mag = out.bus.device::<Hmc5883l>().expect("hmc5883l").served();
    let baro = out.bus.device::<Bmp280>().expect("bmp280").served();
    let lidar = out.bus.device::<LidarLiteV3>().expect("lidar").served();
    // One data read per device per tick; the last tick's reads may have
    // happened with its frame still in the UART when the run stopped.
    for (name, n) in
        [("accel", accel.len()), ("gyro", gyro.len()), ("mag", mag.len()), ("baro", baro.len()), ("lidar", lidar.len())]
    {
        assert!(n == ticks.len() || n == ticks.len() + 1, "{name}: {n} reads for {} ticks", ticks.len());
    }
    let calib = Calibration::default();
    for (k, t) in ticks.iter().enumerate() {
        assert_eq!(t.seq as usize, k);
        assert_eq!(t.health, dev::ALL, "tick {k} health");
        assert_eq!(t.status & status::TWI_TIMEOUT, 0, "tick {k}");
        assert_eq!(t.accel, accel[k].sample.raw, "tick {k} accel");
        assert_eq!((t.gyro_temp, t.gyro), (gyro[k].sample.temp, gyro[k].sample.rate), "tick {k} gyro");
        assert_eq!(t.mag, mag[k].sample.raw, "tick {k} mag");
        assert_eq!((t.baro_adc_t, t.baro_adc_p), (baro[k].sample.adc_t, baro[k].sample.adc_p), "tick {k} baro");
        assert_eq!(t.lidar_cm, lidar[k].sample.distance_cm, "tick {k} lidar");
        // The firmware's integer compensation equals the datasheet routine.
        let (t_fine, t_centi) = calib.compensate_t(t.baro_adc_t);
        assert_eq!(t.baro_t_centi, t_centi, "tick {k} temperature");
        assert_eq!(t.baro_p_pa, calib.compensate_p(t.baro_adc_p, t_fine), "tick {k} pressure");
    }
    // The runner's own check (what `hil run` reports) agrees, and catches a
    // single changed count.
    assert_eq!(out.served_mismatches(), Vec::<String>::new());
    let mut tampered = out;
    tampered.ticks[57].frame.accel[1] += 1;
    let found = tampered.served_mismatches();
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(found[0].starts_with("tick 57: accel"), "{found:?}");
    let ticks: Vec<_> = tampered.ticks.iter().map(|t| &t.frame).collect();
    // The values vary (noise), so equality is not a coincidence of constants.
    let distinct: std::collections::BTreeSet<_> = ticks.iter().map(|t| t.accel).collect();
    assert!(distinct.len() > ticks.len() / 2, "{} distinct accel triples", distinct.len());
}

fn check_tick_period(tick_hz: u32, seconds: f64) {
    let out = run_hover(tick_hz, seconds, &[]);
    let period_ns = 1_000_000_000u64 / tick_hz as u64;
    let ticks = &out.ticks;
    // After boot (sensor start-up waits, then the hello frame), one frame per period.
    let after_boot = (seconds * 1e9) as u64 - out.hello.t_ns;
    let expected = (after_boot / period_ns) as usize;
    assert!(
        ticks.len() + 1 >= expected && ticks.len() <= expected + 1,
        "{} ticks in the {after_boot} ns after the hello at {tick_hz} Hz",
        ticks.len()
    );
    for w in ticks.windows(2) {
        // The firmware's own tick time advances by exactly one period...
        assert_eq!(w[1].frame.t_us - w[0].frame.t_us, (period_ns / 1000) as u32);
        assert_eq!(w[1].frame.status & status::OVERRUN, 0);
    }
    // ...and so does virtual time: frame k's last byte leaves at its tick
    // (first tick + k periods) plus its step's cycles (which the frame
    // reports) plus the transmit time of the frame, which varies only by the
    // few bytes COBS adds.
    let step_ns = |t: &poda_runner::Received<poda_proto::Tick>| t.frame.step_cycles as u64 * 1_000 / 16;
    let t0 = ticks[0].t_ns - step_ns(&ticks[0]);
    for (k, t) in ticks.iter().enumerate() {
        let start = t.t_ns - step_ns(t);
        let offset = start as i64 - (t0 + k as u64 * period_ns) as i64;
        assert!(offset.abs() < 50_000, "tick {k} at {tick_hz} Hz starts {offset} ns off its slot");
    }
    let span = ticks.last().map(|t| t.t_ns - step_ns(t) - t0).unwrap_or(0);
    let mean = span as f64 / (ticks.len() - 1) as f64;
    assert!((mean - period_ns as f64).abs() < 1_000.0, "mean period {mean} ns at {tick_hz} Hz");
}

#[test]
fn tick_period_matches_10_hz() {
    check_tick_period(10, 10.0);
}

#[test]
fn tick_period_matches_100_hz() {
    check_tick_period(100, 3.0);
}

#[test]
fn a_detached_device_is_reported_missing_and_frames_keep_coming() {
    let out = run_hover(10, 3.0, &[("bmp280", Fault::Detached)]);
    let h = &out.hello.frame;
    assert_eq!(h.present, dev::ALL & !dev::BARO);
    assert_eq!(h.bmp_id, 0);
    assert!(out.ticks.len() >= 28, "{} ticks", out.ticks.len());
    for t in &out.ticks {
        assert_eq!(t.frame.health, dev::ALL & !dev::BARO);
    }
}

#[test]
fn a_device_that_stops_answering_is_flagged_without_a_hang() {
    let silent_at = 2_000_000_000;
    let out = run_hover(
        10,
        5.0,
        &[("lidar_lite_v3", Fault::SilentFrom(silent_at)), ("hmc5883l", Fault::SilentFrom(silent_at))],
    );
    assert_eq!(out.hello.frame.present, dev::ALL);
    assert!(out.ticks.len() >= 48, "{} ticks in 5 s", out.ticks.len());
    let (mut before, mut after) = (0, 0);
    for t in &out.ticks {
        if t.t_ns < silent_at {
            assert_eq!(t.frame.health, dev::ALL, "seq {} before the fault", t.frame.seq);
            before += 1;
        } else if t.t_ns > silent_at + 200_000_000 {
            assert_eq!(t.frame.health, dev::ALL & !dev::LIDAR & !dev::MAG, "seq {} after the fault", t.frame.seq);
            assert_eq!(t.frame.status & status::OVERRUN, 0);
            after += 1;
        }
    }
    assert!(before > 10 && after > 20, "{before} ticks before, {after} after");
}

#[test]
fn two_runs_give_byte_identical_telemetry() {
    let a = run_hover(10, 4.0, &[]);
    let b = run_hover(10, 4.0, &[]);
    assert!(a.uart.len() > 1000);
    assert_eq!(a.uart, b.uart);
    assert_eq!(a.cycles, b.cycles);
}

#[test]
fn twi_waits_are_bounded_so_a_stuck_bus_cannot_hang_the_loop() {
    // simavr's TWI always completes, so to exercise the bound, build a
    // variant whose bound is far below one byte time: every status wait
    // then times out, as on a bus held low. The firmware must reset the
    // TWI, flag the timeouts and keep ticking.
    let elf = poda_runner::firmware::twi_bound_3_elf();
    let config = poda_runner::RunConfig::new(elf, 3_000_000_000);
    let out = poda_runner::run(&config, &poda_runner::synthetic::Hover { duration_s: 3.0, ..Default::default() })
        .expect("the firmware still boots and reports");
    assert_eq!(out.hello.frame.present, 0, "no device can pass its ID check");
    assert!(out.hello.frame.boot_twi_timeouts >= 5, "{} timeouts at boot", out.hello.frame.boot_twi_timeouts);
    assert!(out.ticks.len() >= 28, "{} ticks in 3 s", out.ticks.len());
    // Nothing is read (nothing present), so nothing times out per tick; the
    // boot probes did, and the loop kept its period.
    for w in out.ticks.windows(2) {
        assert_eq!(w[1].frame.t_us - w[0].frame.t_us, 100_000);
    }
}
