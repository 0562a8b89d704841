//! Builds the PODA firmware with avr-gcc (`make -C firmware`) into OUT_DIR,
//! once per tick-rate variant, so `cargo build`/`test`/`run` need no manual
//! step and rebuild the ELF when a C file changes.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Tick-rate variants built ahead of time (with the test builds below;
/// `poda_runner::firmware::build_patched` builds patched copies on demand).
const VARIANTS: &[u32] = &[10, 100, 250];

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let firmware = manifest.join("../../firmware").canonicalize().expect("firmware/ beside harness/");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    println!("cargo:rerun-if-changed={}", firmware.join("src").display());
    println!("cargo:rerun-if-changed={}", firmware.join("include").display());
    println!("cargo:rerun-if-changed={}", firmware.join("Makefile").display());
    println!("cargo:rustc-env=PODA_FIRMWARE_DIR={}", firmware.display());

    if Command::new("avr-gcc").arg("--version").output().is_err() {
        panic!(
            "\n\navr-gcc was not found: the PODA firmware cannot be built.\n\
             Install the AVR toolchain with `ci/setup` (Debian: gcc-avr binutils-avr avr-libc make).\n\n"
        );
    }
    for hz in VARIANTS {
        let build = out.join(format!("fw-{hz}hz"));
        make(&firmware, &build, *hz, &[]);
        println!("cargo:rustc-env=PODA_ELF_{hz}HZ={}", build.join("poda.elf").display());
    }
    // The injection build (sensor values from host frames), at 10 Hz.
    let build = out.join("fw-inject");
    make(&firmware, &build, 10, &["INJECT=1"]);
    println!("cargo:rustc-env=PODA_ELF_INJECT={}", build.join("poda.elf").display());

    // The watchdog test build (tests/faults.rs): its main loop hangs at
    // tick 50 of its first boot; the watchdog resets it.
    let build = out.join("fw-hang");
    make(&firmware, &build, 10, &["EXTRA_CFLAGS=-DPODA_HANG_AT_SEQ=50"]);
    println!("cargo:rustc-env=PODA_ELF_HANG={}", build.join("poda.elf").display());
    // The same at 100 Hz, hanging at tick 200 (the watchdog against the stall limit).
    let build = out.join("fw-hang-100hz");
    make(&firmware, &build, 100, &["EXTRA_CFLAGS=-DPODA_HANG_AT_SEQ=200"]);
    println!("cargo:rustc-env=PODA_ELF_HANG_100HZ={}", build.join("poda.elf").display());
    // The TWI bound test build (tests/skeleton.rs, tests/faults.rs): every
    // status wait bounded at 3 polls, far below a byte time, so every
    // transaction times out as on a bus held low.
    let build = out.join("fw-twi-bound-3");
    make(&firmware, &build, 10, &["EXTRA_CFLAGS=-DTWI_POLL_BOUND=3"]);
    println!("cargo:rustc-env=PODA_ELF_TWI_BOUND_3={}", build.join("poda.elf").display());

    // The float conformance program (firmware/conformance, checked by tests/float_conformance).
    println!("cargo:rerun-if-changed={}", firmware.join("conformance").display());
    let build = out.join("fw-conformance");
    make_conformance(&firmware, &build);
    println!("cargo:rustc-env=PODA_FLOATCONF_ELF={}", build.join("floatconf.elf").display());
}

fn make(firmware: &Path, build: &Path, hz: u32, extra: &[&str]) {
    let output = Command::new("make")
        .arg("-C")
        .arg(firmware)
        .arg(format!("BUILD={}", build.display()))
        .arg(format!("TICK_HZ={hz}"))
        .args(extra)
        .output()
        .expect("running make");
    if !output.status.success() {
        panic!(
            "\n\nbuilding the firmware ({hz} Hz) failed:\n{}\n{}\n",
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr)
        );
    }
}

fn make_conformance(firmware: &Path, build: &Path) {
    let output = Command::new("make")
        .arg("-C")
        .arg(firmware)
        .arg(format!("BUILD={}", build.display()))
        .arg("conformance")
        .output()
        .expect("running make");
    if !output.status.success() {
        panic!(
            "\n\nbuilding the float conformance program failed:\n{}\n{}\n",
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr)
        );
    }
}
