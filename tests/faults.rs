//! Sensor faults through the real firmware under simavr, on the committed
//! landing vector: every fault kind on its device runs to the end with the
//! checker clean (the raw values the firmware reports are exactly those the
//! faulted devices served, the estimates bit-exact with the reference,
//! which leaves out the values the firmware flagged as it does) and no
//! hang; the firmware's fault flag for the kind is raised in exactly the
//! ticks inside its window (± one tick) and nowhere else, and the device
//! is usable again after it.
//! A device missing at boot is found again; a hung main loop is reset by
//! the watchdog and the check goes on.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_devices::FaultSpec;
use poda_proto::{dev, fault, reset_cause};
use poda_runner::vector::VectorSource;
use poda_runner::{firmware, run, RunConfig, RunOutput};
use std::path::Path;

fn landing() -> VectorSource {
    VectorSource::open(&Path::new(env!("CARGO_MANIFEST_DIR")).join("vectors/landing-2min.mcap")).unwrap()
}

/// Firmware `elf` on `source` for `seconds`, booted as `hil run` boots the
/// vector's board (its EEPROM).
fn board_config(source: &VectorSource, elf: std::path::PathBuf, seconds: f64) -> RunConfig {
    let mut config = RunConfig::new(elf, (seconds * 1e9) as u64);
    config.eeprom = source.power_up_eeprom();
    config
}

/// The prebuilt 10 Hz firmware on `source` for `seconds`, booted as `hil run`
/// boots the vector's board, with the faults `specs` (command-line form).
fn run_with(source: &VectorSource, specs: &[&str], seconds: f64) -> RunOutput {
    let mut config = board_config(source, firmware::default_elf(), seconds);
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

/// Ticks (by time, s) in which device `i`'s faults have any of `bits`.
fn flagged(out: &RunOutput, i: usize, bits: u8) -> Vec<f64> {
    out.ticks.iter().filter(|t| t.frame.faults[i] & bits != 0).map(|t| t.t_ns as f64 / 1e9).collect()
}

/// Device `i` is flagged `bits` in every tick of `[start, end)` and in
/// none outside it, give or take one 10 Hz tick at each edge; no other
/// device is flagged at all; from two ticks after `end` (re-initialised,
/// measuring again) the device is usable.
fn assert_flagged_in(out: &RunOutput, i: usize, bits: u8, (start, end): (f64, f64), what: &str) {
    let bad = flagged(out, i, bits);
    for t in out.ticks.iter().map(|t| t.t_ns as f64 / 1e9) {
        let inside = t >= start + 0.1 && t < end - 0.1;
        let outside = t < start - 0.1 || t >= end + 0.1;
        let is_bad = bad.contains(&t);
        assert!(!inside || is_bad, "{what}: not flagged {bits:#04x} at {t:.3} s, inside the window");
        assert!(!outside || !is_bad, "{what}: flagged {bits:#04x} at {t:.3} s, outside the window");
    }
    for t in &out.ticks {
        let at = t.t_ns as f64 / 1e9;
        for (j, f) in t.frame.faults.iter().enumerate() {
            let in_window = j == i && (start - 0.1..end + 0.2).contains(&at);
            assert!(*f == 0 || in_window, "{what}: {} flagged {f:#04x} at {at:.3} s", dev::NAMES[j]);
        }
        if at >= end + 0.2 {
            assert_eq!(t.frame.usable(), dev::ALL, "{what}: {} not usable at {at:.3} s", dev::NAMES[i]);
        }
    }
}

#[test]
fn lidar_busy_30_to_40_is_seen_in_exactly_its_ticks() {
    let source = landing();
    let out = run_with(&source, &["lidar_lite_v3:busy@30..40"], 50.0);
    assert_clean(&out, "busy", 50.0);
    assert_unhealthy_in(&out, dev::LIDAR, 30.0, 40.0, "busy");
    assert_flagged_in(&out, 4, fault::TIMEOUT, (30.0, 40.0), "busy");
    let n = flagged(&out, 4, fault::TIMEOUT).len() as f64;
    assert!((n - 100.0).abs() <= 2.0, "busy: {n} flagged ticks for a 10 s window");
    let listed: Vec<String> = out.bus.faults().iter().map(|f| f.to_string()).collect();
    assert_eq!(listed, ["lidar_lite_v3:busy@30..40"]);
}

/// At 100 Hz a LiDAR stuck busy costs one STATUS poll a tick (its
/// measurement was due 8 ms after the previous read's command, a period
/// before) and is re-initialised only every tick_hz/4 ticks once a
/// re-initialisation did not help; a re-initialising tick does not read it
/// (the measurement its init started is read at the next tick). So no tick
/// runs late: every one of the window's 400 is there, and each is flagged
/// timeout but the re-initialising ones, which report the part re-initialised
/// and not read. Before, the poll bound of a whole period let the loop
/// saturate (a mean step of 90 k cycles in the window) and every
/// re-initialising tick ran late; earlier still, it was re-initialised
/// before every read, and 382 ticks of a 10 s window ran late.
#[test]
fn at_100_hz_a_lidar_stuck_busy_is_not_re_initialised_every_tick_and_no_tick_runs_late() {
    let source = landing();
    let mut config = board_config(&source, firmware::prebuilt(100).unwrap(), 10.0);
    config.faults.push("lidar_lite_v3:busy@4..8".parse::<FaultSpec>().unwrap());
    let out = run(&config, &source).unwrap();
    assert!(out.stall.is_none() && out.check.clean(), "{:#?} {:?}", out.check.first, out.check.errors);
    assert_eq!(out.check.ticks_checked, out.ticks.len() as u64);
    let at = |t: &poda_runner::Received<poda_proto::Tick>| t.t_ns as f64 / 1e9;
    let window: Vec<_> = out.ticks.iter().filter(|t| (4.02..7.98).contains(&at(t))).collect();
    assert_eq!(window.len(), 396, "every tick of the window");
    let late = out.ticks.iter().filter(|t| t.frame.status & poda_proto::status::OVERRUN != 0).count();
    assert_eq!(late, 0, "late ticks");
    let (reinit, read): (Vec<&&poda_runner::Received<poda_proto::Tick>>, Vec<_>) =
        window.iter().partition(|t| t.frame.reinit & dev::LIDAR != 0);
    assert!(read.iter().all(|t| t.frame.faults[4] & fault::TIMEOUT != 0), "every tick it was read in flagged timeout");
    assert!(reinit.iter().all(|t| !t.frame.read(4)), "a re-initialising tick does not read it");
    let every = fault::reprobe_ticks(100) as usize;
    assert!(!reinit.is_empty() && reinit.len() <= 396 / every + 2, "{} re-initialisations", reinit.len());
    // The window's one span of timeout, across the ticks it was not read in.
    let spans = poda_runner::summary::FlagSpans::of(&out.ticks, 4);
    let timeout: Vec<_> = spans.iter().filter(|f| f.flag == "timeout").collect();
    assert_eq!(timeout.len(), 1);
    assert_eq!(timeout[0].spans.len(), 1, "{:?}", timeout[0].spans);
    assert!(out.ticks.iter().filter(|t| at(t) >= 8.05).all(|t| t.frame.usable() & dev::LIDAR != 0), "recovered");
}

/// The fault campaign: every kind on a device that has it, on the landing,
/// a 3 s window from 3 s, 10 Hz: the run stays checkable end to end, the
/// firmware flags what it sees in the window's ticks and only there, and
/// the device is usable again after. The kinds that make the firmware's
/// reads fail clear the device's health bit in the window's ticks, and
/// only there, and the device is re-initialised when it answers again.
/// (noise, bias and spike stay within the devices' ranges: nothing to
/// flag.) Each fault's flags timeline is an insta snapshot
/// (tests/snapshots/faults__campaign__*.snap).
#[test]
fn fault_campaign_every_kind_is_flagged_in_its_window_and_recovers() {
    let source = landing();
    let (start, end, seconds) = (3.0, 6.0, 8.0);
    let cases: [(&str, usize, u8, bool); 26] = [
        ("lidar_lite_v3:nack", 4, fault::NACK, true),
        // The firmware's TWI_NACK_DATA path, and its TWI_BUS_ERROR path
        // (an arbitration loss at the address byte).
        ("bmp280:nack_data", 3, fault::NACK_DATA, true),
        ("itg3205:bus_error", 1, fault::BUS_ERROR, true),
        ("itg3205:absent", 1, fault::NACK, true),
        ("hmc5883l:silent", 2, fault::NACK, true),
        ("lidar_lite_v3:slow,delay_ms=5", 4, fault::NACK, true),
        // Frozen with the ready flag set: it is still set right after the
        // read that repeated the value, where a working part's read has
        // just cleared it.
        ("adxl345:stuck", 0, fault::STALE, false),
        ("itg3205:stuck", 1, fault::STALE, false),
        ("hmc5883l:stuck", 2, fault::STALE, false),
        // STATUS frozen idle: the acquisition command shows no busy.
        ("lidar_lite_v3:stuck", 4, fault::STALE, false),
        ("lidar_lite_v3:dropout", 4, fault::STALE, false),
        // The ready flag cleared by the last read stays clear: stale at once.
        ("hmc5883l:dropout", 2, fault::STALE, false),
        ("adxl345:dropout", 0, fault::STALE, false),
        ("itg3205:dropout", 1, fault::STALE, false),
        // Forced mode: the conversion the last read started is not done,
        // or the one this read starts does not show measuring.
        ("bmp280:stuck", 3, fault::STALE, false),
        ("bmp280:dropout", 3, fault::STALE, false),
        ("adxl345:noise,sigma=2.0", 0, 0, false),
        ("bmp280:bias,step=120", 3, 0, false),
        ("lidar_lite_v3:spike,rate=2,size=80,width_ms=100", 4, 0, false),
        ("itg3205:bias,step=5,axis=z", 1, 0, false),
        ("lidar_lite_v3:busy", 4, fault::TIMEOUT, true),
        ("lidar_lite_v3:invalid", 4, fault::INVALID, false),
        ("bmp280:skipped", 3, fault::INVALID, false),
        ("hmc5883l:overflow", 2, fault::RANGE, false),
        ("adxl345:saturate", 0, fault::RANGE, false),
        ("adxl345:nack", 0, fault::NACK, true),
    ];
    for (kind, i, bits, fails_reads) in cases {
        let (name, params) = kind.split_once(',').map_or((kind, ""), |(k, p)| (k, p));
        let spec = format!("{name}@{start}..{end}{}{params}", if params.is_empty() { "" } else { "," });
        let spec = spec.as_str();
        let out = run_with(&source, &[spec], seconds);
        assert_clean(&out, spec, seconds);
        let bit = 1u8 << i;
        let window_ticks = (end - start) * 10.0;
        if fails_reads {
            let bad = unhealthy(&out, bit);
            assert!(bad.iter().all(|&t| (start - 0.1..end + 0.1).contains(&t)), "{spec}: unhealthy outside: {bad:?}");
            assert!(bad.len() as f64 >= window_ticks - 2.0, "{spec}: only {} unhealthy ticks", bad.len());
            // Re-initialised (its configuration written again) once it answers.
            let reinit: Vec<f64> =
                out.ticks.iter().filter(|t| t.frame.reinit & bit != 0).map(|t| t.t_ns as f64 / 1e9).collect();
            assert!(reinit.iter().any(|t| (end - 0.1..end + 0.2).contains(t)), "{spec}: re-initialised at {reinit:?}");
        } else {
            assert!(out.ticks.iter().all(|t| t.frame.health == dev::ALL), "{spec}: a device unhealthy");
        }
        if bits == 0 {
            assert!(out.ticks.iter().all(|t| t.frame.faults == [0; 5]), "{spec}: a device flagged");
        } else {
            // A stale value is known at once from a ready flag (clear after
            // the read that cleared it: a dropout; still set right after a
            // read that repeated the value: stuck) or from a command not
            // taken or not done (the LiDAR, the BMP280).
            assert_flagged_in(&out, i, bits, (start, end), spec);
        }
        let snapshot = format!("campaign__{}", name.replace(':', "_"));
        insta::assert_snapshot!(snapshot, timeline(spec, &out));
    }
}

/// The stale checks against a board whose crystal is off: its tick drifts
/// across the sensors' sample clocks and the vector's samples, so every
/// phase of a read against a sample comes by (in a simulation at 0 ppm one
/// phase stays for the whole run). Fault-free, no ADXL345, ITG-3205 or
/// HMC5883L tick is flagged stale: a sample that comes during a read's
/// burst, between the flag's read and the data's, or in the ~100 us before
/// a second look is not taken for a missing or a frozen one; nor a BMP280
/// tick but the first at 100 Hz (0.07 s after the boot started its first
/// conversion, 37.5 ms). At 100 Hz the vector's 20 Hz accelerometer and
/// gyro samples repeat on four reads of five, so the second look runs on
/// most reads. The run's verdict counts the ticks the fast or slow clock
/// makes. (Without the emulated ADXL345 keeping a mid-burst sample's
/// DATA_READY, the 100 Hz run at -1000 ppm is flagged stale from 6.9 s.)
#[test]
fn no_stale_false_alarm_at_any_phase_of_the_tick_against_the_sample_clocks() {
    let source = landing();
    let runs = [(10u32, 30.0, -1000), (10, 30.0, 1000), (100, 10.0, -1000), (100, 10.0, 1000)];
    std::thread::scope(|scope| {
        let handles: Vec<_> = runs
            .iter()
            .map(|&(tick_hz, seconds, ppm)| {
                let source = &source;
                scope.spawn(move || {
                    let mut config = board_config(source, firmware::prebuilt(tick_hz).unwrap(), seconds);
                    config.crystal_ppm = ppm;
                    (tick_hz, ppm, run(&config, source))
                })
            })
            .collect();
        for h in handles {
            let (tick_hz, ppm, out) = h.join().unwrap();
            let what = format!("{tick_hz} Hz, crystal {ppm:+} ppm");
            let out = out.unwrap_or_else(|e| panic!("{what}: {e}"));
            assert_eq!(out.mcu_hz, poda_runner::crystal_hz(ppm), "{what}");
            assert!(out.check.clean(), "{what}: {:#?}", out.check.first);
            assert!(out.served_mismatches().is_empty(), "{what}");
            let verdict = poda_runner::verdict::of_run(&out);
            assert_eq!(verdict.exit_code(), 0, "{what}: {verdict:?}");
            // Ticks come at the crystal's rate from the hello on.
            let span_s = (out.virtual_ns - out.hello.t_ns) as f64 / 1e9;
            let due = span_s * f64::from(tick_hz) * (1.0 + f64::from(ppm) * 1e-6);
            assert!((out.ticks.len() as f64 - due).abs() < 3.0, "{what}: {} ticks, {due:.1} due", out.ticks.len());
            for i in [0, 1, 2, 3] {
                let stale: Vec<f64> = flagged(&out, i, fault::STALE).into_iter().filter(|&t| t > 0.1).collect();
                assert!(stale.is_empty(), "{what}: {} flagged stale at {stale:?}", dev::NAMES[i]);
            }
        }
    });
}

/// What the firmware flagged and re-initialised, device by device, as runs
/// of consecutive ticks (their first and last tick times, s).
fn timeline(spec: &str, out: &RunOutput) -> String {
    let s = poda_runner::summary::Summary::of(out, spec.to_string());
    let mut text =
        format!("{spec}: {} ticks, {} checked, {} divergences\n", s.tick_frames, s.ticks_checked, s.divergences);
    for d in &s.devices {
        for f in &d.flagged {
            let spans: Vec<String> = f.spans.iter().map(|[a, b]| format!("{a:.1}-{b:.1}")).collect();
            text += &format!("{:<14} {:<9} {:>3} ticks  {}\n", d.name, f.flag, f.ticks, spans.join(" "));
        }
        if let (Some(first), Some(last)) = (d.reinit_s.first(), d.reinit_s.last()) {
            text += &format!("{:<14} {:<9} {:>3} ticks  {first:.1}-{last:.1}\n", d.name, "reinit", d.reinit_s.len());
        }
        text += &format!("{:<14} {:<9} {:>3} ticks\n", d.name, "usable", d.usable_ticks);
    }
    text
}

/// A device unplugged at power-up and plugged in at 10 s: missing in the
/// hello, flagged MISSING, found by a re-probe, configured and healthy by
/// 11 s; the estimates stay bit-exact throughout.
#[test]
fn a_device_absent_at_boot_is_found_again_and_healthy_by_11_s() {
    let source = landing();
    for (i, name) in dev::NAMES.iter().enumerate() {
        let spec = format!("{name}:absent@0..10");
        let out = run_with(&source, &[spec.as_str()], 12.0);
        assert_clean(&out, &spec, 12.0);
        let bit = 1u8 << i;
        assert_eq!(out.hello.frame.present, dev::ALL & !bit, "{spec}: the hello's present");
        let at = |t: &poda_runner::Received<poda_proto::Tick>| t.t_ns as f64 / 1e9;
        for t in out.ticks.iter().filter(|t| at(t) < 9.9) {
            // Missing; in the ticks a probe was due, the probe's NACK too.
            let f = t.frame.faults[i];
            assert!(f == fault::MISSING || f == fault::MISSING | fault::NACK, "{spec}: {f:#04x} at {:.3} s", at(t));
            assert_eq!(t.frame.present & bit, 0, "{spec}: present at {:.3} s", at(t));
        }
        let found = out.ticks.iter().find(|t| t.frame.reinit & bit != 0).map(at);
        assert!(found.is_some_and(|t| (10.0..10.6).contains(&t)), "{spec}: found at {found:?}");
        for t in out.ticks.iter().filter(|t| at(t) >= 11.0) {
            assert_eq!(t.frame.present, dev::ALL, "{spec}: present at {:.3} s", at(t));
            assert_eq!(t.frame.usable(), dev::ALL, "{spec}: usable at {:.3} s ({:?})", at(t), t.frame.faults);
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

/// At 100 Hz the same: the run waits for the 250 ms watchdog (five tick
/// periods, 50 ms, are not a stall while the watchdog may still fire:
/// verdict::sim_stall_limit_ns), the board boots again and the check
/// resumes, on one clock.
#[test]
fn at_100_hz_the_watchdog_resets_a_hung_loop_before_it_is_called_a_stall() {
    use poda_proto::Frame;
    let elf = firmware::hang_100hz_elf();
    let out = run(&RunConfig::new(elf, 4_000_000_000), &poda_runner::synthetic::Hover::default()).unwrap();
    assert!(out.stall.is_none(), "called a stall before the watchdog fired: {:?}", out.stall);
    assert_eq!(out.resets.len(), 1, "one reset");
    assert_ne!(out.resets[0].frame.reset_cause & reset_cause::WDRF, 0);
    let hello = out.frames.iter().rposition(|f| matches!(f.frame, Frame::Hello(_))).unwrap();
    let (hang, reboot) = (out.frames[hello - 1].t_ns as f64 / 1e9, out.frames[hello].t_ns as f64 / 1e9);
    assert!(reboot > hang + 0.2 && reboot < hang + 0.6, "hung after {hang} s, booted at {reboot} s");
    assert!(out.check.clean(), "{:#?} {:?}", out.check.first, out.check.errors);
    assert_eq!(out.check.ticks_checked, out.ticks.len() as u64, "every tick of both boots checked");
    assert!(out.ticks.len() >= 200 + 150, "{} ticks", out.ticks.len());
}

/// The firmware's TWI_TIMEOUT path: simavr's TWI always completes a byte,
/// so a variant whose status-wait bound is far below one byte time (as on a
/// bus held low) times out on every wait. Nothing passes its ID check at
/// boot; every device is flagged missing, and in the ticks a probe runs
/// (every tick_hz/4 = 2 ticks at 10 Hz), timed out too.
#[test]
fn twi_timeouts_are_flagged_timeout() {
    let elf = firmware::twi_bound_3_elf();
    let out = run(&RunConfig::new(elf, 3_000_000_000), &poda_runner::synthetic::Hover::default()).unwrap();
    assert_eq!(out.hello.frame.present, 0);
    assert!(out.ticks.len() >= 28, "{} ticks", out.ticks.len());
    for t in &out.ticks {
        let probe = t.frame.seq % fault::reprobe_ticks(10) == 0;
        let want = if probe { fault::MISSING | fault::TIMEOUT } else { fault::MISSING };
        assert_eq!(t.frame.faults, [want; 5], "tick {}", t.frame.seq);
        assert_eq!((t.frame.health, t.frame.present, t.frame.reinit), (0, 0, 0), "tick {}", t.frame.seq);
    }
}

/// The test build whose main loop hangs at tick 50 (5 s): the watchdog
/// resets it, the next hello says why (WDRF), the run reports the reset,
/// and the checker starts again from the new boot, every tick checked.
/// The run's clock goes on across the reset (simavr restarts its own
/// counter; the simulator's layer does not): the new boot's frames come
/// after the old ones, about one watchdog period after the hang.
#[test]
fn a_hung_main_loop_is_reset_by_the_watchdog_and_the_check_resumes() {
    use poda_proto::Frame;
    let source = landing();
    let out = run(&board_config(&source, firmware::hang_elf(), 10.0), &source).unwrap();
    // The run stops a firmware silent for 5 tick periods: the reset came sooner.
    assert!(out.stall.is_none(), "the watchdog did not reset it: {:?}", out.stall);
    assert_eq!(out.hello.frame.reset_cause & reset_cause::WDRF, 0, "first boot: {:#04x}", out.hello.frame.reset_cause);
    assert_eq!(out.resets.len(), 1, "one reset");
    let r = &out.resets[0];
    assert_ne!(r.frame.reset_cause & reset_cause::WDRF, 0, "the next hello's reset cause {:#04x}", r.frame.reset_cause);
    let hellos: Vec<usize> =
        out.frames.iter().enumerate().filter(|(_, f)| matches!(f.frame, Frame::Hello(_))).map(|(i, _)| i).collect();
    assert_eq!(hellos.len(), 2);
    let seqs = |frames: &[poda_runner::Received<Frame>]| -> Vec<u32> {
        frames.iter().filter_map(|f| if let Frame::Tick(t) = f.frame { Some(t.seq) } else { None }).collect()
    };
    let before = seqs(&out.frames[..hellos[1]]);
    let after = seqs(&out.frames[hellos[1]..]);
    assert_eq!(before, (0..50).collect::<Vec<u32>>(), "ticks 0 to 49, then the hang");
    assert_eq!(after.first(), Some(&0), "the ticks start again");
    let times: Vec<u64> = out.frames.iter().map(|f| f.t_ns).collect();
    assert!(times.windows(2).all(|w| w[0] <= w[1]), "one timeline across the reset");
    let (hang, reboot) = (out.frames[hellos[1] - 1].t_ns as f64 / 1e9, out.frames[hellos[1]].t_ns as f64 / 1e9);
    // The hang at tick 50's start (about 5.0 s); the 250 ms watchdog, then the boot.
    assert!(hang > 4.9 && reboot > hang + 0.2 && reboot < hang + 0.6, "hung after {hang} s, booted at {reboot} s");
    assert!((reboot - r.t_ns as f64 / 1e9).abs() < 1e-9, "the reset's time is the new hello's");
    assert!(after.len() >= 45, "{} ticks after the reset", after.len());
    assert!(out.check.clean(), "{:#?} {:?}", out.check.first, out.check.errors);
    assert_eq!(out.check.ticks_checked, out.ticks.len() as u64, "every tick of both boots checked");
    let v = poda_runner::verdict::of_run(&out);
    assert!(v.fired(poda_runner::verdict::rule::RESET), "the verdict reports the reset: {}", v.human());
    let summary = poda_runner::summary::Summary::of(&out, "hang".into());
    assert_eq!(summary.resets.len(), 1);
    assert_eq!(summary.resets[0].cause, "WDRF");
    assert!(summary.human().contains("RESET"), "{}", summary.human());
}
