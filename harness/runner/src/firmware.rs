//! Where the firmware ELFs are, and building variants of it on demand.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The firmware source folder (`firmware/` at the top of the repository).
pub fn source_dir() -> &'static Path {
    Path::new(env!("PODA_FIRMWARE_DIR"))
}

/// The ELF the build script made for a tick rate, if it made one.
pub fn prebuilt(tick_hz: u32) -> Option<PathBuf> {
    match tick_hz {
        10 => Some(PathBuf::from(env!("PODA_ELF_10HZ"))),
        100 => Some(PathBuf::from(env!("PODA_ELF_100HZ"))),
        _ => None,
    }
}

/// The default firmware: 10 Hz, as in the paper.
pub fn default_elf() -> PathBuf {
    PathBuf::from(env!("PODA_ELF_10HZ"))
}

/// Why a variant could not be built.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error("cannot run make for the firmware: {0} (is `make` installed? run ci/setup)")]
    Spawn(#[source] std::io::Error),
    #[error("building firmware variant {name:?} failed:\n{log}")]
    Failed { name: String, log: String },
}

/// Builds a firmware variant into `dir` with `make TICK_HZ=… EXTRA_CFLAGS=…`
/// and returns the ELF path. `make` only rebuilds what changed.
pub fn build_variant(dir: &Path, name: &str, tick_hz: u32, extra_cflags: &str) -> Result<PathBuf, BuildError> {
    let build = dir.join(name);
    let output = Command::new("make")
        .arg("-C")
        .arg(source_dir())
        .arg(format!("BUILD={}", build.display()))
        .arg(format!("TICK_HZ={tick_hz}"))
        .arg(format!("EXTRA_CFLAGS={extra_cflags}"))
        .output()
        .map_err(BuildError::Spawn)?;
    if !output.status.success() {
        return Err(BuildError::Failed {
            name: name.to_string(),
            log: format!("{}{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr)),
        });
    }
    Ok(build.join("poda.elf"))
}
