//! Runs the PODA firmware under simavr against the emulated sensors.
//!
//! [`run`] takes a [`RunConfig`] (which ELF, which sample source, which
//! faults, how long), builds the bus of five emulated devices from the
//! source's tracks, runs the simulated ATmega2560, decodes the telemetry as
//! it comes out, and returns a [`RunOutput`]: every frame with the virtual
//! time it arrived, corruption reports, what each device served, and the
//! summary `hil run` prints.

pub mod accuracy;
pub mod bench;
pub mod bridge;
pub mod campaign;
pub mod checker;
pub mod eeprom;
pub mod firmware;
pub mod inject;
pub mod live;
pub mod live_view;
pub use poda_vectors::noise;
pub mod run;
pub mod session;
pub mod source;
pub mod summary;
pub mod synthetic;
pub mod vector;
pub mod verdict;

pub use run::{run, run_observed, Received, RunConfig, RunError, RunOutput};
pub use source::{SampleSource, SourceError, Tracks};
pub use summary::Summary;

/// The simulated part and its clock.
pub const MCU: &str = "atmega2560";
pub const F_CPU: u32 = 16_000_000;

/// The MCU clock of a board whose crystal is off [`F_CPU`] by `ppm` parts
/// per million (rounded to the hertz; `ppm` within ±10 000, 1 %: a quartz
/// crystal is within ±100, a ceramic resonator ±5 000).
pub fn crystal_hz(ppm: i32) -> u32 {
    let ppm = i64::from(ppm.clamp(-10_000, 10_000));
    let hz = i64::from(F_CPU) * (1_000_000 + ppm);
    (hz as f64 / 1e6).round() as u32
}

#[cfg(test)]
mod crystal_tests {
    #[test]
    fn crystal_hz_is_f_cpu_off_by_the_ppm() {
        assert_eq!(super::crystal_hz(0), super::F_CPU);
        assert_eq!(super::crystal_hz(1000), 16_016_000);
        assert_eq!(super::crystal_hz(-250), 15_996_000);
        assert_eq!(super::crystal_hz(1), 16_000_016);
        assert_eq!(super::crystal_hz(99_999), 16_160_000, "clamped to 1 %");
    }
}
