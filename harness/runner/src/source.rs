//! Sample sources: where the emulated devices' data comes from.
//!
//! A source gives one [`Track`] per sensor (DESIGN.md §2). The built-in
//! synthetic hover ([`crate::synthetic::Hover`]) is one; the MCAP vector
//! reader is another.

use poda_devices::Nanos;
pub use poda_devices::Tracks;

/// Why a source could not produce its tracks.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    #[error("{source_name}: {message}")]
    Invalid { source_name: String, message: String },
}

/// Where a source's time 0 is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TimeOrigin {
    /// At reset (synthetic vectors).
    #[default]
    Reset,
    /// At the hello frame (a board recording: its samples are timed from
    /// the board's hello, so a replay lines them up with the simulated
    /// firmware's own hello).
    Hello,
}

/// Something that provides sensor tracks for a run.
pub trait SampleSource {
    /// Where the tracks' time 0 is.
    fn time_origin(&self) -> TimeOrigin {
        TimeOrigin::Reset
    }
    /// A short human name ("hover at 1.20 m", a file name, …).
    fn name(&self) -> String;
    /// How long the data lasts.
    fn duration_ns(&self) -> Nanos;
    /// The tracks to serve.
    fn tracks(&self) -> Result<Tracks, SourceError>;
}
