//! Injection through a pseudo-terminal: the injection build of the firmware
//! (`make INJECT=1`: no sensors, values from host frames) runs as a virtual
//! board; the host drives it from a vector's tracks one tick at a time and
//! the checker verifies every answer.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_runner::bridge::{serve, BridgeConfig};
use poda_runner::inject::{frames, inject_loop};
use poda_runner::live::{LiveOptions, LiveSession};
use poda_runner::synthetic::Hover;
use poda_runner::{firmware, SampleSource};
use serialport::SerialPort;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

#[test]
fn a_vector_injected_over_the_serial_line_is_computed_and_checked() {
    let (mut master, slave) = serialport::TTYPort::pair().unwrap();
    let path = slave.name().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = stop.clone();
    let board = std::thread::spawn(move || {
        let mut input = master.try_clone_native().unwrap();
        input.set_timeout(Duration::from_millis(0)).ok();
        master.set_timeout(Duration::from_millis(100)).ok();
        let config =
            BridgeConfig { elf: firmware::inject_elf(), duration_ns: Some(600_000_000_000), speed: 0.0, eeprom: None };
        // The bridge's own sensors are unused by the injection build.
        let _ = serve(&config, &Hover { duration_s: 1.0, ..Hover::default() }, &mut master, Some(&mut input), &|| {
            stop2.load(Ordering::Relaxed)
        });
    });
    let tracks = Hover { duration_s: 10.0, seed: 5, ..Hover::default() }.tracks().unwrap();
    let injects = frames(&tracks, 10, 60);
    let opts = LiveOptions {
        name: path.clone(),
        duration: None,
        hello_timeout: Duration::from_secs(10),
        join: true,
        reset: true,
    };
    let mut session = LiveSession::new();
    session.keep_ticks();
    let o = poda_runner::live::runtime()
        .unwrap()
        .block_on(async {
            // tokio-serial on the pty, as `hil board --inject` opens a port.
            let (mut r, mut w) = tokio::io::split(poda_runner::live::open_serial(&path, 1_000_000).unwrap());
            inject_loop(&mut r, &mut w, session, &injects, &opts, &|| false).await
        })
        .unwrap();
    stop.store(true, Ordering::Relaxed);
    board.join().unwrap();
    assert!(o.stream_error.is_none(), "{:?} {:?}", o.stream_error, o.notes);
    assert_eq!(o.session.hello().unwrap().mode, 1, "the injection build says so");
    let stats = o.session.stats();
    assert!(stats.tick_frames >= 60, "{stats:?}");
    // Each tick computed on exactly the values injected for it.
    for (k, (t, i)) in o.session.ticks().iter().zip(&injects).enumerate() {
        assert_eq!(t.seq as usize, k);
        assert_eq!((t.accel, t.gyro, t.gyro_temp, t.mag), (i.accel, i.gyro, i.gyro_temp, i.mag), "tick {k}");
        assert_eq!(
            (t.baro_adc_t, t.baro_adc_p, t.lidar_cm, t.health),
            (i.baro_adc_t, i.baro_adc_p, i.lidar_cm, i.health)
        );
    }
    let report = o.session.finish().unwrap();
    assert!(report.clean(), "{:#?}", report.first);
    assert!(report.ticks_checked >= 60);
}
