//! The safe simavr layer on small purpose-built programs (compiled here
//! with avr-gcc): loading errors, USART capture, halts as errors with PC and
//! time, and sleep fast-forwarding.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use poda_sim::{Avr, SimError, Stop};
use std::path::PathBuf;
use std::process::Command;

/// Compiles a one-file C program for the ATmega2560 and returns its ELF.
fn build(name: &str, source: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("poda-sim-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let c = dir.join(format!("{name}.c"));
    let elf = dir.join(format!("{name}.elf"));
    std::fs::write(&c, source).expect("write C");
    let out = Command::new("avr-gcc")
        .args(["-mmcu=atmega2560", "-DF_CPU=16000000UL", "-Os", "-o"])
        .arg(&elf)
        .arg(&c)
        .output()
        .expect("avr-gcc (run ci/setup)");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    elf
}

const HELLO: &str = r#"
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/interrupt.h>
int main(void) {
    UCSR0A = _BV(U2X0); UBRR0 = 1; UCSR0B = _BV(TXEN0); UCSR0C = 3 << UCSZ00;
    const char *s = "hello";
    while (*s) { while (!(UCSR0A & _BV(UDRE0))); UDR0 = *s++; }
    while (!(UCSR0A & _BV(TXC0)));
    /* sleep forever with interrupts on: a wake-up never comes */
    set_sleep_mode(SLEEP_MODE_IDLE); sei();
    for (;;) { sleep_enable(); sleep_cpu(); }
}
"#;

const HALT: &str = r#"
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/interrupt.h>
int main(void) { cli(); set_sleep_mode(SLEEP_MODE_PWR_DOWN); sleep_enable(); sleep_cpu(); for (;;); }
"#;

#[test]
fn bindings_match_the_constants_the_layer_uses() {
    assert!(poda_sim::version_check());
}

#[test]
fn a_missing_elf_is_an_error_naming_the_file() {
    let err = Avr::load("atmega2560", 16_000_000, std::path::Path::new("/nonexistent/poda.elf")).unwrap_err();
    assert!(matches!(err, SimError::Elf { .. }));
    assert!(err.to_string().contains("/nonexistent/poda.elf"), "{err}");
}

#[test]
fn a_file_that_is_not_an_elf_is_an_error() {
    let p = std::env::temp_dir().join(format!("poda-sim-garbage-{}.elf", std::process::id()));
    std::fs::write(&p, b"this is not an ELF file at all").unwrap();
    let err = Avr::load("atmega2560", 16_000_000, &p).unwrap_err();
    assert!(matches!(err, SimError::Elf { .. }), "{err:?}");
}

#[test]
fn an_unknown_mcu_is_an_error() {
    let elf = build("hello_mcu", HELLO);
    let err = Avr::load("atmega9999", 16_000_000, &elf).unwrap_err();
    assert_eq!(err, SimError::UnknownMcu("atmega9999".into()));
}

#[test]
fn uart_bytes_are_captured_and_sleep_is_fast_forwarded() {
    let elf = build("hello", HELLO);
    let mut avr = Avr::load("atmega2560", 16_000_000, &elf).unwrap();
    avr.set_uart_timing(true);
    // Ten virtual seconds: the program sleeps nearly all of it. With
    // simavr's default sleep callback this would take ten wall seconds.
    let wall = std::time::Instant::now();
    avr.run_ns(10_000_000_000).unwrap();
    assert!(wall.elapsed().as_secs_f64() < 5.0, "sleep was not fast-forwarded");
    assert_eq!(avr.uart_output(), b"hello");
    assert!(avr.time_ns() >= 10_000_000_000);
    // 1 Mbaud: 16 cycles per bit. simavr counts 11 bits per 8N1 byte (it
    // always adds a parity bit), so 176 cycles = 11 µs per byte, not 10,
    // plus the few cycles of the program's UDRE polling loop.
    let times = avr.take_uart_times();
    assert_eq!(times.len(), 5);
    for w in times.windows(2) {
        let gap = w[1] - w[0];
        assert!((11_000..11_000 + 16 * 62 + 1).contains(&gap), "{gap} ns between bytes: {times:?}");
    }
}

#[test]
fn run_until_times_out_with_the_pc_and_time() {
    let elf = build("hello_timeout", HELLO);
    let mut avr = Avr::load("atmega2560", 16_000_000, &elf).unwrap();
    let err = avr.run_until(50_000_000, "a sixth byte", |a| a.uart_output().len() > 5).unwrap_err();
    match err {
        SimError::TimedOut { ref what, t_ns, .. } => {
            assert_eq!(what, "a sixth byte");
            assert!(t_ns >= 50_000_000);
        }
        other => panic!("expected a time-out, got {other:?}"),
    }
    assert!(err.to_string().contains("a sixth byte"));
}

#[test]
fn stop_condition_ends_the_run_at_that_byte() {
    let elf = build("hello_stop", HELLO);
    let mut avr = Avr::load("atmega2560", 16_000_000, &elf).unwrap();
    let stop = avr.run_for(16_000_000, |a| a.uart_output().len() == 3).unwrap();
    assert_eq!(stop, Stop::Condition);
    assert_eq!(avr.uart_output(), b"hel");
}

#[test]
fn a_halted_cpu_is_an_error_with_pc_and_time() {
    let elf = build("halt", HALT);
    let mut avr = Avr::load("atmega2560", 16_000_000, &elf).unwrap();
    let err = avr.run_ns(1_000_000).unwrap_err();
    let SimError::Halted { pc, cycle, .. } = err else { panic!("expected a halt, got {err:?}") };
    assert!(pc > 0 && cycle > 0);
    assert!(err.to_string().contains("halted"), "{err}");
}

/// Says one byte per boot and lets the watchdog reset it (15 ms).
const WATCHDOG: &str = r#"
#include <avr/io.h>
#include <avr/wdt.h>
int main(void) {
    MCUSR = 0;
    UCSR0A = _BV(U2X0); UBRR0 = 1; UCSR0B = _BV(TXEN0); UCSR0C = 3 << UCSZ00;
    UDR0 = 'b';
    wdt_enable(WDTO_15MS);
    for (;;) {}
}"#;

/// A reset restarts simavr's cycle counter; a run's budget must go on from
/// there, not wait for the old deadline (a burst of the pre-reset uptime).
#[test]
fn a_watchdog_reset_does_not_stretch_the_budget() {
    let elf = build("watchdog", WATCHDOG);
    let mut avr = Avr::load("atmega2560", 16_000_000, &elf).unwrap();
    // 200 ms of budget: about 12 boots of ~16 ms; stop if far more came.
    let stop = avr.run_for(poda_sim::ns_to_cycles(200_000_000, 16_000_000), |a| a.uart_bytes_total() >= 40).unwrap();
    let boots = avr.uart_bytes_total();
    assert_eq!(stop, Stop::Deadline, "{boots} boots in a 200 ms budget");
    assert!((5..=20).contains(&boots), "{boots} boots in 200 ms");
}

/// Endless recursion: the stack runs into .bss; caught there with PC, SP
/// and time, not a SIGSEGV inside simavr.
const RECURSE: &str = r#"
#include <avr/io.h>
volatile char sink[64];
static int __attribute__((noinline)) deep(int n) {
    volatile char pad[16];
    pad[0] = (char)n;
    sink[n & 63] = pad[0];
    return deep(n + 1) + pad[0];
}
int main(void) { return deep(0); }
"#;

#[test]
fn a_stack_overflow_is_an_error_with_pc_sp_and_time() {
    let elf = build("recurse", RECURSE);
    let mut avr = Avr::load("atmega2560", 16_000_000, &elf).unwrap();
    let err = avr.run_for(16_000_000, |_| false).unwrap_err();
    let SimError::StackOverflow { pc, sp, limit, t_ns, .. } = err else {
        panic!("expected a stack overflow, got {err:?}")
    };
    assert!(sp < limit && limit > 0x200 && pc > 0 && t_ns > 0, "{err}");
    assert!(err.to_string().contains("stack overflow"), "{err}");
}

#[test]
fn a_truncated_elf_is_an_error_not_an_exit() {
    let elf = build("hello-cut", HELLO);
    let bytes = std::fs::read(&elf).unwrap();
    let cut = elf.with_extension("cut.elf");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let err = Avr::load("atmega2560", 16_000_000, &cut).unwrap_err();
    assert!(matches!(err, SimError::Elf { .. }) && err.to_string().contains("truncated"), "{err}");
}

/// The stack may not grow into the heap either (avr-libc's __brkval).
const INTO_HEAP: &str = r#"
#include <avr/io.h>
#include <stdlib.h>
volatile char *block;
static int __attribute__((noinline)) deep(int n) {
    volatile char pad[16];
    pad[0] = (char)n;
    return deep(n + 1) + pad[0];
}
int main(void) {
    block = malloc(6000);
    block[0] = 1;
    return deep(0);
}
"#;

#[test]
fn a_stack_running_into_the_heap_is_caught_there() {
    let elf = build("into-heap", INTO_HEAP);
    let mut avr = Avr::load("atmega2560", 16_000_000, &elf).unwrap();
    let err = avr.run_for(16_000_000, |_| false).unwrap_err();
    let SimError::StackOverflow { sp, limit, what, .. } = err else { panic!("expected a stack overflow, got {err:?}") };
    assert_eq!(what, "the heap", "{err}");
    // The heap's end: above .bss by the 6000-byte block.
    assert!(limit > 0x200 + 6000 && sp < limit, "{err}");
}

/// Cycle counts become nanoseconds the same in 64-bit arithmetic (while
/// the product fits) and past it.
#[test]
fn cycle_times_are_exact_on_both_sides_of_the_64_bit_product() {
    let edge = u64::MAX / 1_000_000_000;
    for f in [16_000_000u32, 15_984_000, 16_016_000, 1] {
        for c in [0, 1, 15, 16, 1_000_003, edge - 1, edge, edge + 1, u64::MAX / 2, u64::MAX] {
            let want = (c as u128 * 1_000_000_000 / f as u128) as u64;
            assert_eq!(poda_sim::cycles_to_ns(c, f), want, "{c} cycles at {f} Hz");
        }
    }
}
