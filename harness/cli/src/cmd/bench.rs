//! `hil bench`: every performance figure in one run, each beside its
//! target (issue 11). Cycle counts and sizes are exact (simulated CPU, the
//! ELF); wall-clock figures are medians of `--repeats` runs, so run it on
//! an otherwise idle machine. Exit status 1 when a target is missed.

use anyhow::{bail, Context, Result};
use poda_runner::bench::{run_bench, BenchOptions};
use poda_runner::source::SampleSource;
use std::process::ExitCode;

#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  hil bench\n  hil bench --json --repeats 5\n  hil bench --profile 10 --vector vectors/random-flight-3min.mcap"
)]
pub struct Args {
    /// Print one JSON object (the figures, then `targets`).
    #[arg(long)]
    json: bool,
    /// Repetitions of each timed run; the median is reported.
    #[arg(long, default_value_t = 3, value_name = "N")]
    repeats: usize,
    /// Virtual seconds of the hover runs.
    #[arg(long, default_value_t = 60.0, value_name = "S")]
    hover_seconds: f64,
    /// Independent runs in the campaign-throughput figure.
    #[arg(long, default_value_t = 8, value_name = "N")]
    campaign_runs: usize,
    /// Print only the awake profile instead: awake cycles per tick by
    /// firmware function, over a 10 s hover (or --vector) at this tick rate (exact).
    #[arg(long, value_name = "HZ")]
    profile: Option<u32>,
    /// With --profile: this ELF instead of the prebuilt one (built at that rate).
    #[arg(long, value_name = "PATH", requires = "profile")]
    elf: Option<std::path::PathBuf>,
    /// With --profile: over this vector, its whole length, the board booted
    /// with its calibration (as `hil run` boots it), instead of the hover.
    #[arg(long, value_name = "PATH", requires = "profile")]
    vector: Option<std::path::PathBuf>,
}

pub fn main(args: Args) -> Result<ExitCode> {
    if args.repeats == 0 || args.campaign_runs == 0 {
        bail!("--repeats and --campaign-runs must be at least 1");
    }
    if !(args.hover_seconds >= 1.0 && args.hover_seconds <= 3600.0) {
        bail!("--hover-seconds must be between 1 and 3600, got {}", args.hover_seconds);
    }
    if let Some(hz) = args.profile {
        let elf = match args.elf {
            Some(elf) => elf,
            None => poda_runner::firmware::prebuilt(hz)
                .ok_or_else(|| anyhow::anyhow!("--profile {hz}: no prebuilt firmware at {hz} Hz (10, 100, 250)"))?,
        };
        let (profile, over) = match &args.vector {
            None => (poda_runner::bench::awake_profile(&elf, 10.0)?, "10 s hover".to_string()),
            Some(path) => {
                let v = poda_runner::vector::VectorSource::open(path)
                    .with_context(|| format!("--vector {}", path.display()))?;
                let eeprom = v.power_up_eeprom();
                let p = poda_runner::bench::awake_profile_of(&elf, &v, eeprom.as_deref())?;
                (p, format!("{} ({:.1} s)", path.display(), v.duration_ns() as f64 / 1e9))
            }
        };
        if args.json {
            println!("{}", serde_json::to_string_pretty(&profile)?);
        } else {
            let total: f64 = profile.functions.iter().map(|p| p.1).sum();
            println!(
                "awake cycles per tick by function, {over} at {hz} Hz (boot included): {total:.0}; {} ticks, {} overran",
                profile.ticks, profile.overruns
            );
            for (name, c) in &profile.functions {
                println!("  {name:<40} {c:>10.0}");
            }
        }
        return Ok(ExitCode::SUCCESS);
    }
    let opts = BenchOptions { repeats: args.repeats, hover_s: args.hover_seconds, campaign_runs: args.campaign_runs };
    if !args.json {
        eprintln!("hil bench: timing runs (about a minute on 2 cores) ...");
    }
    let report = run_bench(&opts)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.human());
    }
    if report.all_met() {
        Ok(ExitCode::SUCCESS)
    } else {
        let missed: Vec<&str> = report.targets.iter().filter(|t| !t.met).map(|t| t.key).collect();
        eprintln!("error: targets missed: {}", missed.join(", "));
        Ok(ExitCode::from(1))
    }
}
