//! `hil report`: the paper's Table 1 and figures from our runs, the
//! achievable limit, and the field map of the GVI flights (issue 8, items
//! 5–7; docs/accuracy.md).
//!
//! - [`limit`]: the host-side f64 filter and smoother that know the
//!   generator's noise model: the best height error reachable.
//! - [`series`]: a run's ticks beside the truth at the same instants.
//! - [`figures`]: line charts and maps drawn with plotters, as PNG and SVG.
//! - [`mapping`]: the 2.5-D height grid of a GVI flight, the plate's edges
//!   and height recovered, and their errors against the world file.
//! - [`document`]: the Markdown file and the self-contained HTML page.

pub mod assemble;
pub mod campaign;
pub mod document;
pub mod figures;
pub mod limit;
pub mod mapping;
pub mod series;

pub use assemble::write_report;
pub use series::RunData;

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{path}: {source}")]
    Io { path: std::path::PathBuf, source: std::io::Error },
    #[error("figure {name}: {reason}")]
    Draw { name: String, reason: String },
    #[error(
        "font {path}: {reason} (the figures' text is drawn with DejaVu Sans: `apt-get install fonts-dejavu-core`, or set PODA_REPORT_FONT to a .ttf file)"
    )]
    Font { path: String, reason: String },
    #[error("{run}: {reason}")]
    Data { run: String, reason: String },
}
