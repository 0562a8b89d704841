//! Float conformance under simavr: the program firmware/conformance/floatconf.c
//! (built by the runner's build script with the firmware's flags) computes
//! f32 +, -, *, /, a*b+c, sqrtf, int<->float conversions, <, >, negation and
//! fabsf on pseudo-random operands on the simulated ATmega2560; the host
//! regenerates the operands and checks every result bit for bit against
//! Rust f32 (the `conformance` module beside this file). A toolchain change that breaks
//! "AVR float == host f32" (shared/DESIGN.md §4) fails here.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod conformance;

use conformance::OPS;

#[test]
fn avr_f32_matches_host_f32_bit_for_bit() {
    let (cap, report) = match conformance::run(&poda_runner::firmware::floatconf_elf()) {
        Ok(r) => r,
        Err(e) => panic!("float conformance run failed: {e}"),
    };
    println!("{report}");
    println!(
        "{} bytes, {} cycles ({:.3} s virtual), {:.2} s wall",
        cap.bytes.len(),
        cap.cycles,
        cap.cycles as f64 / f64::from(poda_runner::F_CPU),
        cap.wall.as_secs_f64()
    );

    for (stats, &(op, n)) in report.ops.iter().zip(&OPS) {
        assert_eq!((stats.op, stats.cases), (op, u32::from(n)));
    }
    assert!(report.cases() >= 50_000, "{} cases", report.cases());
    assert!(
        report.mismatches.is_empty(),
        "{} of {} cases differ between avr-gcc/avr-libc and Rust f32:\n{}",
        report.mismatches.len(),
        report.cases(),
        report.listing(40)
    );
}
