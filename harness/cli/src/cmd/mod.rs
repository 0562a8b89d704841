//! One module per `hil` subcommand.
pub mod bench;
pub mod board;
pub mod calibrate;
pub mod calibrate_port;
pub mod campaign;
pub mod completions;
pub mod flash;
pub mod gen;
pub mod report;
pub mod run;
pub mod sim;

/// A clap value parser for a span of seconds: a positive finite number
/// (small enough for `Duration`), so a bad value is a usage error, not a panic.
pub fn seconds(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|_| format!("{s:?} is not a number of seconds"))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(format!("{s:?}: must be a positive number of seconds"));
    }
    if v > 1e9 {
        return Err(format!("{s:?}: more than 10^9 seconds (about 32 years)"));
    }
    Ok(v)
}

/// Which firmware a simulated board runs: `--tick-hz` picks a prebuilt one,
/// `--elf` any other.
#[derive(clap::Args)]
pub struct FirmwareArgs {
    /// Tick rate of the prebuilt firmware to simulate (10 or 100 Hz).
    #[arg(long, default_value_t = 10, value_name = "HZ")]
    pub tick_hz: u32,
    /// Simulate this firmware ELF instead of the prebuilt one.
    #[arg(long, value_name = "PATH")]
    pub elf: Option<std::path::PathBuf>,
}

impl FirmwareArgs {
    /// The ELF: `--elf` if given, else the prebuilt one at `--tick-hz` (an
    /// error says which rates there are and what to do).
    pub fn elf(&self) -> anyhow::Result<std::path::PathBuf> {
        use anyhow::Context;
        match &self.elf {
            Some(p) => Ok(p.clone()),
            None => poda_runner::firmware::prebuilt(self.tick_hz).with_context(|| {
                format!("no prebuilt firmware at {} Hz (have 10 and 100); build one and pass --elf", self.tick_hz)
            }),
        }
    }
}

/// Checks that a recording can be written there before anything runs.
pub fn check_output_path(path: &std::path::Path, inputs: &[&std::path::Path]) -> anyhow::Result<()> {
    let same = |a: &std::path::Path, b: &std::path::Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    };
    for i in inputs {
        if same(path, i) {
            anyhow::bail!("{}: refusing to record onto the input vector {}", path.display(), i.display());
        }
    }
    if path.is_dir() {
        anyhow::bail!("{}: is a directory, not a file to record to", path.display());
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => std::path::Path::new("."),
    };
    if !parent.is_dir() {
        anyhow::bail!("{}: the directory {} does not exist", path.display(), parent.display());
    }
    Ok(())
}
