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
