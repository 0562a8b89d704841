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
    /// Tick rate of the prebuilt firmware to simulate (10, 100 or 250 Hz).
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
                format!("no prebuilt firmware at {} Hz (have 10, 100 and 250); build one and pass --elf", self.tick_hz)
            }),
        }
    }
}

/// Checks that a recording can be written there before anything runs.
/// `--threads K`: K worker threads, one simulator each; every core when
/// not given.
pub fn threads(arg: Option<usize>) -> anyhow::Result<usize> {
    match arg {
        Some(0) => anyhow::bail!("--threads must be at least 1"),
        Some(k) => Ok(k),
        None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
    }
}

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

/// A device of the platform, for `--detach` and friends: clap lists the
/// names in `--help` and suggests one on a typo. The names are
/// `poda_devices::fault_spec::DEVICES`' (a test keeps them in step).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Device {
    #[value(name = "adxl345")]
    Adxl345,
    #[value(name = "itg3205")]
    Itg3205,
    #[value(name = "hmc5883l")]
    Hmc5883l,
    #[value(name = "bmp280")]
    Bmp280,
    #[value(name = "lidar_lite_v3")]
    LidarLiteV3,
}

impl Device {
    /// The device's name on the bus (as poda_devices names it).
    pub fn name(self) -> &'static str {
        poda_devices::fault_spec::DEVICES[self as usize].name
    }
}

/// The candidate closest to `word` by edit distance, if it is close enough
/// to be a typo of it.
pub fn suggest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    fn distance(a: &str, b: &str) -> usize {
        let b: Vec<char> = b.chars().collect();
        let mut row: Vec<usize> = (0..=b.len()).collect();
        for (i, ca) in a.chars().enumerate() {
            let mut prev = row[0];
            row[0] = i + 1;
            for (j, cb) in b.iter().enumerate() {
                let cur = row[j + 1];
                row[j + 1] = (prev + usize::from(ca != *cb)).min(row[j] + 1).min(row[j + 1] + 1);
                prev = cur;
            }
        }
        row[b.len()]
    }
    let limit = (word.chars().count() / 3).max(2);
    candidates
        .into_iter()
        .map(|c| (distance(word, c), c))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

fn did_you_mean(word: &str, candidates: &[&str]) -> String {
    match suggest(word, candidates.iter().copied()) {
        Some(s) => format!(" (did you mean {s:?}?)"),
        None => String::new(),
    }
}

fn device_names() -> Vec<&'static str> {
    poda_devices::fault_spec::DEVICES.iter().map(|d| d.name).collect()
}

/// The fault kinds a device has: the generic ones, then its own.
fn kinds_of(dev: &poda_devices::fault_spec::DeviceInfo) -> Vec<&'static str> {
    poda_devices::FaultKind::GENERIC.iter().copied().chain(dev.specific.iter().map(|s| s.name())).collect()
}

/// A device name on the command line: a typo gets a suggestion and the list.
pub fn device_name(name: &str) -> Result<&'static str, String> {
    let names = device_names();
    names
        .iter()
        .copied()
        .find(|n| *n == name)
        .ok_or_else(|| format!("unknown device {name:?}{} (devices: {})", did_you_mean(name, &names), names.join(", ")))
}

/// `--fault DEVICE:KIND@START[..END][,PARAM=VALUE]` (parsed by
/// poda_devices' `FaultSpec`), with a suggestion for a misspelt device or kind.
pub fn fault_spec(text: &str) -> Result<poda_devices::FaultSpec, String> {
    if let Some((device, rest)) = text.split_once(':') {
        let name = device_name(device.trim())?;
        let kind = rest.split_once('@').map_or(rest, |(k, _)| k).trim();
        let dev = poda_devices::fault_spec::device_info(name).ok_or("device without info")?;
        let kinds = kinds_of(dev);
        if !kinds.contains(&kind) {
            return Err(format!(
                "unknown fault kind {kind:?} for {name}{} (its kinds: {})",
                did_you_mean(kind, &kinds),
                kinds.join(", ")
            ));
        }
    }
    text.parse::<poda_devices::FaultSpec>().map_err(|e| e.to_string())
}

/// The long help of `--fault`: the form, the devices and their kinds.
pub fn fault_help() -> String {
    let generic = poda_devices::FaultKind::GENERIC.join(", ");
    let mut s = String::from(
        "A sensor fault on the timeline, added to the vector's own (docs/faults.md): \
         DEVICE:KIND@START[..END][,PARAM=VALUE...], times in seconds of virtual time, e.g. \
         `lidar_lite_v3:busy@30..40` or `adxl345:noise@10..12,sigma=2.0`. Repeatable.\n\n",
    );
    s += &format!("Kinds on every device: {generic}.\nDevices and their own kinds:\n");
    for d in &poda_devices::fault_spec::DEVICES {
        let own: Vec<&str> = d.specific.iter().map(|k| k.name()).collect();
        s += &format!("  {:<14} {}\n", d.name, if own.is_empty() { "-".to_string() } else { own.join(", ") });
    }
    s
}

/// `--silent-from DEVICE=S`.
pub fn silent_from(spec: &str) -> Result<(&'static str, f64), String> {
    let (name, t) = spec.split_once('=').ok_or_else(|| format!("{spec:?}: expected DEVICE=SECONDS"))?;
    let name = device_name(name.trim())?;
    let t: f64 = t.trim().parse().map_err(|_| format!("{spec:?}: {t:?} is not a number of seconds"))?;
    if !(t.is_finite() && (0.0..=1e9).contains(&t)) {
        return Err(format!("{spec:?}: the time must be 0 or more seconds (and finite)"));
    }
    Ok((name, t))
}

/// Tells the user where the live view is.
pub fn live_view_started(view: &poda_runner::live_view::LiveView) {
    eprintln!("live view: {} (Foxglove: Open connection, Foxglove WebSocket)", view.url());
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    #[test]
    fn device_values_are_the_platforms_devices_in_order() {
        let values: Vec<String> =
            Device::value_variants().iter().map(|d| d.to_possible_value().unwrap().get_name().to_string()).collect();
        assert_eq!(values, device_names());
        assert!(Device::value_variants().iter().all(|d| d.to_possible_value().unwrap().get_name() == d.name()));
    }

    #[test]
    fn typos_get_suggestions() {
        assert_eq!(suggest("adxl354", device_names()), Some("adxl345"));
        assert_eq!(suggest("lidar_lite", device_names()), Some("lidar_lite_v3"));
        assert_eq!(suggest("zzzz", device_names()), None);
        let e = fault_spec("lidar_lite_v3:bsy@1..2").unwrap_err();
        assert!(e.contains("did you mean \"busy\"") && e.contains("its kinds: nack"), "{e}");
        let e = fault_spec("bmp820:nack@1").unwrap_err();
        assert!(e.contains("did you mean \"bmp280\"") && e.contains("devices: adxl345"), "{e}");
        assert!(fault_spec("adxl345:noise@10..12,sigma=2.0").is_ok());
        let e = silent_from("itg3250=5").unwrap_err();
        assert!(e.contains("did you mean \"itg3205\""), "{e}");
        assert_eq!(silent_from("bmp280=5.5").unwrap(), ("bmp280", 5.5));
    }
}
