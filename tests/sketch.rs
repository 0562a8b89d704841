//! Any ELF a user brings runs against the emulated sensors, not only the
//! PODA firmware: a plain Arduino sketch (tests/sketch/wire_probe.cpp,
//! built from Debian's arduino-core-avr with the Wire library) reads each of
//! the five devices and prints the values; every printed value must be what
//! the emulated device served.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_devices::{
    adxl345::Adxl345, bmp280::Bmp280, hmc5883l::Hmc5883l, itg3205::Itg3205, lidar_lite_v3::LidarLiteV3,
};
use poda_runner::run::platform_bus;
use poda_runner::synthetic::Hover;
use poda_runner::SampleSource;
use poda_sim::Avr;
use std::path::Path;
use std::process::Command;

#[test]
fn an_arduino_wire_sketch_reads_exactly_what_the_devices_served() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    assert!(
        Path::new("/usr/share/arduino/hardware/arduino/avr/libraries/Wire").is_dir(),
        "Debian's arduino-core-avr is missing: run ci/setup"
    );
    let build = Path::new(env!("CARGO_TARGET_TMPDIR")).join("wire-probe");
    let out = Command::new("make")
        .arg("-s")
        .arg("-f")
        .arg(root.join("tests/sketch/Makefile"))
        .arg(format!("BUILD={}", build.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "building the sketch: {}", String::from_utf8_lossy(&out.stderr));

    let mut avr = Avr::load("atmega2560", 16_000_000, &build.join("wire_probe.elf")).unwrap();
    avr.attach_bus(platform_bus(Hover { duration_s: 5.0, ..Hover::default() }.tracks().unwrap()));
    avr.run_until(5_000_000_000, "the sketch's DONE", |a| a.uart_output().ends_with(b"DONE\r\n")).unwrap();
    let text = String::from_utf8(avr.uart_output().to_vec()).unwrap();
    let bus = avr.bus().unwrap();
    let (adxl, itg, hmc, bmp, lidar) = (
        bus.device::<Adxl345>().unwrap().served(),
        bus.device::<Itg3205>().unwrap().served(),
        bus.device::<Hmc5883l>().unwrap().served(),
        bus.device::<Bmp280>().unwrap().served(),
        bus.device::<LidarLiteV3>().unwrap().served(),
    );
    let mut counts = [0usize; 5];
    for line in text.lines() {
        let f: Vec<&str> = line.split(' ').collect();
        let n = |i: usize| f[i].parse::<i64>().unwrap();
        match f[0] {
            "ADXL" => {
                let s = adxl[counts[0]].sample.raw;
                assert_eq!([n(1), n(2), n(3)], s.map(i64::from), "{line}");
                counts[0] += 1;
            }
            "ITG" => {
                let s = itg[counts[1]].sample;
                assert_eq!(
                    [n(1), n(2), n(3), n(4)],
                    [s.temp, s.rate[0], s.rate[1], s.rate[2]].map(i64::from),
                    "{line}"
                );
                counts[1] += 1;
            }
            "HMC" => {
                assert_eq!([n(1), n(2), n(3)], hmc[counts[2]].sample.raw.map(i64::from), "{line}");
                counts[2] += 1;
            }
            "BMP" => {
                let s = bmp[counts[3]].sample;
                assert_eq!([n(1), n(2)], [s.adc_t, s.adc_p].map(i64::from), "{line}");
                counts[3] += 1;
            }
            "LIDAR" => {
                assert_eq!(n(1), i64::from(lidar[counts[4]].sample.distance_cm), "{line}");
                counts[4] += 1;
            }
            "BEGIN" | "DONE" => {}
            other => panic!("unexpected line {other:?} in {text}"),
        }
    }
    assert_eq!(counts, [8; 5], "eight rounds of all five devices:\n{text}");
    assert_eq!(counts, [adxl.len(), itg.len(), hmc.len(), bmp.len(), lidar.len()]);
}
