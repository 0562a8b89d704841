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

/// Something that provides sensor tracks for a run.
pub trait SampleSource {
    /// A short human name ("hover at 1.20 m", a file name, …).
    fn name(&self) -> String;
    /// How long the data lasts.
    fn duration_ns(&self) -> Nanos;
    /// The tracks to serve.
    fn tracks(&self) -> Result<Tracks, SourceError>;
}
