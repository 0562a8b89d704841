//! Shared helpers for the end-to-end tests in tests/: run the real
//! firmware under simavr on the built-in hover scenario.

use poda_devices::Fault;
use poda_runner::synthetic::Hover;
use poda_runner::{firmware, run, RunConfig, RunOutput};

/// Runs the prebuilt firmware at `tick_hz` on a hover of `seconds` virtual
/// seconds, with the given faults.
pub fn run_hover(tick_hz: u32, seconds: f64, faults: &[(&str, Fault)]) -> RunOutput {
    let elf = firmware::prebuilt(tick_hz).expect("prebuilt firmware for this rate");
    let mut config = RunConfig::new(elf, (seconds * 1e9) as u64);
    config.faults = faults.iter().map(|(n, f)| (n.to_string(), *f)).collect();
    let source = Hover { duration_s: seconds, ..Hover::default() };
    match run(&config, &source) {
        Ok(out) => out,
        Err(e) => panic!("run failed: {e}"),
    }
}
