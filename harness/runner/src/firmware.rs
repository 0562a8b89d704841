//! Where the firmware ELFs are, and building patched copies of it on demand.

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
        250 => Some(PathBuf::from(env!("PODA_ELF_250HZ"))),
        _ => None,
    }
}

/// The watchdog test build (10 Hz, `PODA_HANG_AT_SEQ=50`): its main loop
/// hangs at tick 50 unless the boot was a watchdog reset.
pub fn hang_elf() -> PathBuf {
    PathBuf::from(env!("PODA_ELF_HANG"))
}

/// [`hang_elf`] at 100 Hz, hanging at tick 200.
pub fn hang_100hz_elf() -> PathBuf {
    PathBuf::from(env!("PODA_ELF_HANG_100HZ"))
}

/// The TWI bound test build (10 Hz, `TWI_POLL_BOUND=3`): every status wait
/// times out, as on a bus held low.
pub fn twi_bound_3_elf() -> PathBuf {
    PathBuf::from(env!("PODA_ELF_TWI_BOUND_3"))
}

/// The injection build (10 Hz): sensor values come from the host's Inject
/// frames instead of the I²C bus (`make INJECT=1`).
pub fn inject_elf() -> PathBuf {
    PathBuf::from(env!("PODA_ELF_INJECT"))
}

/// The float conformance program (firmware/conformance/floatconf.c, built
/// with the firmware's flags; checked by tests/float_conformance).
pub fn floatconf_elf() -> PathBuf {
    PathBuf::from(env!("PODA_FLOATCONF_ELF"))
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

/// One text replacement in a firmware source file, for a patched variant.
#[derive(Debug, Clone)]
pub struct Patch<'a> {
    /// Path under `firmware/`, e.g. "src/estimator/fusion.c".
    pub file: &'a str,
    pub from: &'a str,
    pub to: &'a str,
}

/// Why a patched variant could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PatchError {
    #[error("copying the firmware sources to {dir}: {source}")]
    Copy { dir: PathBuf, source: std::io::Error },
    #[error("patch for {file}: the text {from:?} is not in the file")]
    NotFound { file: String, from: String },
    #[error(transparent)]
    Build(#[from] BuildError),
}

/// Copies a tree, each file keeping its modification time (so `make` sees a
/// copied source as old as the original, and a copied object as new as its).
fn copy_tree(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for entry in std::fs::read_dir(from)? {
        let entry = entry?;
        let target = to.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            if entry.file_name() != "build" {
                copy_tree(&entry.path(), &target)?;
            }
        } else {
            std::fs::copy(entry.path(), &target)?;
            let modified = entry.metadata()?.modified()?;
            std::fs::File::options().write(true).open(&target)?.set_modified(modified)?;
        }
    }
    Ok(())
}

/// Copies the firmware sources to `dir/name/src`, applies `patches`, and
/// builds that copy (the real sources are not touched). Used to show the
/// checker catches a deliberate change, e.g. one ulp in one stage.
///
/// At a rate the build script built (10, 100, 250 Hz), the copy's build
/// starts from that build's objects (the same flags): the sources keep
/// their times and the objects theirs, so `make` compiles only the patched
/// files and links.
pub fn build_patched(dir: &Path, name: &str, tick_hz: u32, patches: &[Patch]) -> Result<PathBuf, PatchError> {
    let tree = dir.join(name).join("src");
    copy_tree(source_dir(), &tree).map_err(|source| PatchError::Copy { dir: tree.clone(), source })?;
    let build = dir.join(name).join("build");
    if let Some(prebuilt) = prebuilt(tick_hz).as_deref().and_then(Path::parent) {
        std::fs::create_dir_all(&build).map_err(|source| PatchError::Copy { dir: build.clone(), source })?;
        for part in ["cflags", "obj"] {
            let (from, to) = (prebuilt.join(part), build.join(part));
            let copied = if from.is_dir() {
                copy_tree(&from, &to)
            } else {
                std::fs::copy(&from, &to).and_then(|_| {
                    let modified = std::fs::metadata(&from)?.modified()?;
                    std::fs::File::options().write(true).open(&to)?.set_modified(modified)
                })
            };
            copied.map_err(|source| PatchError::Copy { dir: to, source })?;
        }
    }
    for p in patches {
        let path = tree.join(p.file);
        let text = std::fs::read_to_string(&path).map_err(|source| PatchError::Copy { dir: path.clone(), source })?;
        if !text.contains(p.from) {
            return Err(PatchError::NotFound { file: p.file.to_string(), from: p.from.to_string() });
        }
        std::fs::write(&path, text.replacen(p.from, p.to, 1))
            .map_err(|source| PatchError::Copy { dir: path, source })?;
    }
    make(&tree, &build, tick_hz)?;
    Ok(build.join("poda.elf"))
}

/// `make` of the firmware at `src` into `build`, with the default flags
/// (the build script's for that rate).
fn make(src: &Path, build: &Path, tick_hz: u32) -> Result<(), BuildError> {
    let output = Command::new("make")
        .arg("-C")
        .arg(src)
        .arg(format!("BUILD={}", build.display()))
        .arg(format!("TICK_HZ={tick_hz}"))
        .output()
        .map_err(BuildError::Spawn)?;
    if !output.status.success() {
        return Err(BuildError::Failed {
            name: build.display().to_string(),
            log: format!("{}{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr)),
        });
    }
    Ok(())
}
