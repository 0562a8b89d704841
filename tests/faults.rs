//! Sensor faults through the real firmware under simavr, on the committed
//! landing vector: every fault kind on its device runs to the end with the
//! checker clean (the raw values the firmware reports are exactly those the
//! faulted devices served) and no hang, and a read-failure fault shows in
//! the tick frames' health bits in exactly the ticks inside its window
//! (± one tick). What the firmware does about a fault beyond that (fault
//! flags, re-probing, degraded estimation) is issue 10 item 3, not checked
//! here.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_devices::FaultSpec;
use poda_proto::dev;
use poda_runner::vector::VectorSource;
use poda_runner::{firmware, run, RunConfig, RunOutput};
use std::path::Path;

fn landing() -> VectorSource {
    VectorSource::open(&Path::new(env!("CARGO_MANIFEST_DIR")).join("vectors/landing-2min.mcap")).unwrap()
}

/// The prebuilt 10 Hz firmware on `source` for `seconds`, booted as `hil run`
/// boots the vector's board, with the faults `specs` (command-line form).
fn run_with(source: &VectorSource, specs: &[&str], seconds: f64) -> RunOutput {
    let mut config = RunConfig::new(firmware::default_elf(), (seconds * 1e9) as u64);
    config.eeprom = source.power_up_eeprom();
    config.faults.extend(specs.iter().map(|s| s.parse::<FaultSpec>().unwrap()));
    run(&config, source).unwrap_or_else(|e| panic!("{specs:?}: {e}"))
}

/// Ran to the end, every tick checked, nothing diverged, every raw value
/// the firmware reported is one a device served.
fn assert_clean(out: &RunOutput, what: &str, seconds: f64) {
    assert!(out.stall.is_none(), "{what}: the firmware stopped sending frames: {:?}", out.stall);
    assert!(out.virtual_ns as f64 >= (seconds - 0.01) * 1e9, "{what}: stopped at {} ns", out.virtual_ns);
    assert!(out.check.clean(), "{what}: {:#?} {:?}", out.check.first, out.check.errors);
    assert_eq!(out.check.ticks_checked, out.ticks.len() as u64, "{what}: every tick checked");
    assert!(out.ticks.len() as f64 >= (seconds - 1.0) * 10.0, "{what}: {} ticks", out.ticks.len());
    let served = out.served_mismatches();
    assert!(served.is_empty(), "{what}: {served:?}");
}

/// Ticks (by time, s) whose health lacks `bit`.
fn unhealthy(out: &RunOutput, bit: u8) -> Vec<f64> {
    out.ticks.iter().filter(|t| t.frame.health & bit == 0).map(|t| t.t_ns as f64 / 1e9).collect()
}

/// The health bit is clear in exactly the ticks of `[start, end)`, give or
/// take one 10 Hz tick at each edge.
fn assert_unhealthy_in(out: &RunOutput, bit: u8, start: f64, end: f64, what: &str) {
    let bad = unhealthy(out, bit);
    for t in out.ticks.iter().map(|t| t.t_ns as f64 / 1e9) {
        let inside = t >= start + 0.1 && t < end - 0.1;
        let outside = t < start - 0.1 || t >= end + 0.1;
        let is_bad = bad.contains(&t);
        assert!(!inside || is_bad, "{what}: healthy at {t:.3} s, inside the window");
        assert!(!outside || !is_bad, "{what}: unhealthy at {t:.3} s, outside the window");
    }
    let n = bad.len() as f64;
    assert!(((end - start) * 10.0 - n).abs() <= 2.0, "{what}: {n} unhealthy ticks for a {} s window", end - start);
}

#[test]
fn lidar_busy_30_to_40_is_seen_in_exactly_its_ticks() {
    let source = landing();
    let out = run_with(&source, &["lidar_lite_v3:busy@30..40"], 50.0);
    assert_clean(&out, "busy", 50.0);
    assert_unhealthy_in(&out, dev::LIDAR, 30.0, 40.0, "busy");
    let listed: Vec<String> = out.bus.faults().iter().map(|f| f.to_string()).collect();
    assert_eq!(listed, ["lidar_lite_v3:busy@30..40"]);
}

/// Every kind on a device that has it: the run stays checkable end to end.
/// The kinds that make the firmware's reads fail clear the device's health
/// bit in the window's ticks, and only there.
#[test]
fn every_fault_kind_keeps_the_check_clean() {
    let source = landing();
    let cases: [(&str, Option<u8>); 17] = [
        ("lidar_lite_v3:nack@30..40", Some(dev::LIDAR)),
        ("bmp280:nack_data@30..40", Some(dev::BARO)),
        ("itg3205:absent@30..40", Some(dev::GYRO)),
        ("hmc5883l:silent@30..40", Some(dev::MAG)),
        ("lidar_lite_v3:slow@30..40,delay_ms=5", Some(dev::LIDAR)),
        ("adxl345:stuck@30..40", None),
        ("hmc5883l:dropout@30..40", None),
        ("adxl345:noise@30..40,sigma=2.0", None),
        ("bmp280:bias@30..40,step=120", None),
        ("lidar_lite_v3:spike@30..40,rate=2,size=80,width_ms=100", None),
        ("itg3205:bias@30..40,step=5,axis=z", None),
        ("lidar_lite_v3:busy@30..40", Some(dev::LIDAR)),
        ("lidar_lite_v3:invalid@30..40", None),
        ("bmp280:skipped@30..40", None),
        ("hmc5883l:overflow@30..40", None),
        ("adxl345:saturate@30..40", None),
        ("adxl345:nack@30..40", Some(dev::ACCEL)),
    ];
    for (spec, fails_reads) in cases {
        let out = run_with(&source, &[spec], 42.0);
        assert_clean(&out, spec, 42.0);
        match fails_reads {
            Some(bit) => {
                let bad = unhealthy(&out, bit);
                assert!(bad.iter().all(|&t| (29.9..40.1).contains(&t)), "{spec}: unhealthy outside: {bad:?}");
                assert!(bad.len() >= 95, "{spec}: only {} unhealthy ticks", bad.len());
            }
            None => assert!(out.ticks.iter().all(|t| t.frame.health == dev::ALL), "{spec}: a device unhealthy"),
        }
    }
}

#[test]
fn the_same_seed_gives_the_same_run() {
    let source = landing();
    let a = run_with(&source, &["adxl345:noise@5..8,sigma=1.5,seed=3"], 9.0);
    let b = run_with(&source, &["adxl345:noise@5..8,sigma=1.5,seed=3"], 9.0);
    let c = run_with(&source, &["adxl345:noise@5..8,sigma=1.5,seed=4"], 9.0);
    assert_clean(&a, "noise", 9.0);
    assert_eq!(a.uart, b.uart, "the same telemetry bytes");
    assert_ne!(a.uart, c.uart, "another seed, other noise");
    let clean = run_with(&source, &[], 9.0);
    let before = |o: &RunOutput| o.ticks.iter().filter(|t| t.t_ns < 5_000_000_000).map(|t| t.frame).collect::<Vec<_>>();
    assert_eq!(before(&a), before(&clean), "nothing changes before the window");
}
