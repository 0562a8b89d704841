//! `hil gen`: synthetic vectors from scenarios (the paper's missions ship
//! built in; any TOML scenario file works the same way).

use anyhow::{Context, Result};
use poda_vectors::{generate::generate, mcap_format, scenario};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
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
    let generated = generate(&s, args.seed)?;
    let out = args.output.clone().unwrap_or_else(|| PathBuf::from(format!("{}.mcap", s.name)));
    mcap_format::write_synthetic(&out, &generated)?;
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
