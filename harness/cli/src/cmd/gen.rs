//! `hil gen`: synthetic vectors from scenarios (the paper's missions ship
//! built in; any TOML scenario file works the same way).

use crate::progress::{self, Progress};
use anyhow::{Context, Result};
use poda_vectors::{generate::generate, mcap_format, scenario};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
#[command(after_help = "Examples:
  hil gen --list
  hil gen landing-2min --seed 7 -o landing-seed7.mcap
  hil gen landing-2min --show > my-landing.toml    # edit, then: hil gen my-landing.toml")]
pub struct Args {
    /// List the built-in scenarios.
    #[arg(long, conflicts_with = "scenario")]
    list: bool,
    /// A built-in scenario name, or a scenario TOML file.
    #[arg(required_unless_present = "list")]
    scenario: Option<String>,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output file (default: <scenario name>.mcap).
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    output: Option<PathBuf>,
    /// Print the scenario with every parameter filled in (TOML) instead of generating.
    #[arg(long)]
    show: bool,
    /// No progress spinner and no summary line on stderr.
    #[arg(long, short = 'q')]
    quiet: bool,
}

pub fn main(args: Args) -> Result<ExitCode> {
    if args.list {
        for (name, _) in scenario::builtin() {
            let s = scenario::find(name)?;
            println!("{name:<20} {:>7.1} s  {}", s.length_s(), s.description.lines().next().unwrap_or(""));
        }
        return Ok(ExitCode::SUCCESS);
    }
    let Some(which) = &args.scenario else { return Ok(ExitCode::from(2)) };
    let s = scenario::find(which)?;
    if args.show {
        print!("{}", s.to_toml().context("writing the scenario as TOML")?);
        return Ok(ExitCode::SUCCESS);
    }
    let out = args.output.clone().unwrap_or_else(|| PathBuf::from(format!("{}.mcap", s.name)));
    let spinner =
        Progress::spinner(progress::wanted(false, args.quiet), &format!("gen {} (seed {})", s.name, args.seed));
    spinner.set_message("generating the tracks");
    let generated = generate(&s, args.seed)?;
    spinner.set_message(format!("writing {}", out.display()));
    mcap_format::write_synthetic(&out, &generated)?;
    spinner.finish();
    if args.quiet {
        return Ok(ExitCode::SUCCESS);
    }
    let t = &generated.tracks;
    eprintln!(
        "wrote {} ({} s, seed {}): {} accel, {} gyro, {} mag, {} baro, {} lidar samples, {} truth",
        out.display(),
        s.length_s(),
        args.seed,
        t.accel.len(),
        t.gyro.len(),
        t.mag.len(),
        t.baro.len(),
        t.lidar.len(),
        generated.truth.len()
    );
    Ok(ExitCode::SUCCESS)
}
