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
    // Each build: its folder under OUT_DIR, its rate, make's extra arguments,
    // and the environment variable that names its ELF.
    let elf = |dir: &str, hz: u32, extra: &[&str], var: &str| {
        let build = out.join(dir);
        make(&firmware, &build, hz, extra);
        println!("cargo:rustc-env={var}={}", build.join("poda.elf").display());
    };
    for hz in VARIANTS {
        elf(&format!("fw-{hz}hz"), *hz, &[], &format!("PODA_ELF_{hz}HZ"));
    }
    // The injection build (sensor values from host frames), at 10 Hz.
    elf("fw-inject", 10, &["INJECT=1"], "PODA_ELF_INJECT");
    // The watchdog test build (tests/faults.rs): its main loop hangs at
    // tick 50 of its first boot; the watchdog resets it.
    elf("fw-hang", 10, &["EXTRA_CFLAGS=-DPODA_HANG_AT_SEQ=50"], "PODA_ELF_HANG");
    // The same at 100 Hz, hanging at tick 200 (the watchdog against the stall limit).
    elf("fw-hang-100hz", 100, &["EXTRA_CFLAGS=-DPODA_HANG_AT_SEQ=200"], "PODA_ELF_HANG_100HZ");
    // The TWI bound test build (tests/skeleton.rs, tests/faults.rs): every
    // status wait bounded at 3 polls, far below a byte time, so every
    // transaction times out as on a bus held low.
    elf("fw-twi-bound-3", 10, &["EXTRA_CFLAGS=-DTWI_POLL_BOUND=3"], "PODA_ELF_TWI_BOUND_3");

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
