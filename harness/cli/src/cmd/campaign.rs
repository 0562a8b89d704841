//! `hil campaign <scenario|vector>... --seeds 1..N -o DIR`: Monte-Carlo
//! campaigns (poda_runner::campaign). Every input is generated in memory
//! at every seed, run one simulator per thread, checked bit for bit and
//! against its envelope; `DIR/campaign.json` holds every run and the
//! tables (mean, σ, percentiles, worst seed), `DIR/campaign.md` the table
//! in the report's style. `--shard k/N` runs one slice; `hil campaign
//! merge` joins the slices. Exit 0 only when every run was clean.

use crate::progress::{self, Progress};
use anyhow::{bail, Result};
use poda_report::series::RunData;
use poda_runner::campaign::{self, Campaign, Input, Seeds, Shard};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

const EXAMPLES: &str = "Examples:
  hil campaign landing-2min --seeds 1..20 -o out/landing
  hil campaign static-imu takeoff-climb --seeds 1..8 --threads 2 -o out/mc
  hil campaign vectors/landing-150cm.mcap --seeds 1..100 --shard 1/4 -o out/shard-1
  hil campaign merge out/shard-1 out/shard-2 out/shard-3 out/shard-4 -o out/landing-150cm";

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true, after_help = EXAMPLES)]
pub struct Args {
    #[command(subcommand)]
    merge: Option<Sub>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(clap::Subcommand)]
enum Sub {
    /// Join the shards of one campaign (their directories or campaign.json files) into the whole.
    #[command(after_help = "Examples:\n  hil campaign merge out/shard-1 out/shard-2 -o out/whole")]
    Merge(MergeArgs),
}

#[derive(clap::Args)]
struct MergeArgs {
    /// The shards' output directories (or their campaign.json).
    #[arg(required = true, value_name = "DIR")]
    shards: Vec<PathBuf>,
    /// Directory for the merged campaign.json and campaign.md.
    #[arg(short = 'o', long = "out", value_name = "DIR")]
    out: PathBuf,
    /// Print the merged campaign (campaign.json) on stdout instead of the table.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct RunArgs {
    /// Built-in scenarios (`hil gen --list`), scenario TOML files, or vectors
    /// (MCAP) whose metadata carries their scenario.
    #[arg(required = true, value_name = "SCENARIO|VECTOR")]
    inputs: Vec<String>,
    /// Seeds of the sensor noise, both ends included: `1..20` (or one seed).
    #[arg(long, value_name = "FIRST..LAST", value_parser = parse_seeds)]
    seeds: Option<Seeds>,
    /// Worker threads, one simulator each (default: every core).
    #[arg(long, value_name = "K")]
    threads: Option<usize>,
    /// Run only slice K of N (every N-th run from the K-th); `hil campaign merge` joins them.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    shard: Option<Shard>,
    /// Cut every run to this many virtual seconds (default: its scenario's length).
    #[arg(long, value_name = "S", value_parser = crate::cmd::seconds)]
    duration: Option<f64>,
    /// Directory for campaign.json and campaign.md (created if needed).
    #[arg(short = 'o', long = "out", value_name = "DIR")]
    out: Option<PathBuf>,
    // The firmware the runs use (--tick-hz, --elf).
    #[command(flatten)]
    firmware: super::FirmwareArgs,
    /// Print the campaign (campaign.json) on stdout instead of the table.
    #[arg(long)]
    json: bool,
    /// No progress bar.
    #[arg(long, short = 'q')]
    quiet: bool,
}

fn parse_seeds(s: &str) -> Result<Seeds, String> {
    Seeds::parse(s).map_err(|e| e.to_string())
}

fn parse_shard(s: &str) -> Result<Shard, String> {
    Shard::parse(s).map_err(|e| e.to_string())
}

pub fn main(args: Args) -> Result<ExitCode> {
    match args.merge {
        Some(Sub::Merge(m)) => merge(m),
        None => run(args.run),
    }
}

/// The achievable limit of `poda_report` (as `hil run` computes it), so
/// the envelope's `fused_h_limit_ratio` bound is judged in a campaign too.
fn limit_hook(
    scenario: &poda_vectors::scenario::Scenario,
    out: &poda_runner::RunOutput,
    truth: &[poda_vectors::TruthSample],
    acc: &mut poda_runner::accuracy::AccuracyReport,
    envelope: Option<&poda_runner::accuracy::Envelope>,
) -> Result<(), String> {
    RunData::limit_into(scenario, out, truth, acc, envelope).map(|_| ()).map_err(|e| format!("achievable limit: {e}"))
}

fn run(args: RunArgs) -> Result<ExitCode> {
    let (Some(seeds), Some(out)) = (args.seeds, args.out.as_ref()) else {
        bail!("a campaign needs --seeds FIRST..LAST and -o DIR (or: hil campaign merge DIR... -o DIR)");
    };
    let threads = super::threads(args.threads)?;
    let inputs = args.inputs.iter().map(|a| Input::resolve(a)).collect::<Result<Vec<_>, _>>()?;
    let elf = args.firmware.elf()?;
    let total = inputs.len() as u64 * seeds.count();
    let jobs = match args.shard {
        Some(sh) => (0..total as usize).filter(|j| sh.takes(*j)).count() as u64,
        None => total,
    };
    let bar = Progress::bar(progress::wanted(args.json, args.quiet), jobs, "campaign", "runs");
    let on_run = |r: &campaign::RunRecord| {
        bar.inc(1);
        if r.exit_code != 0 {
            bar.set_message(format!("seed {} not clean", r.seed));
        }
    };
    let opts = campaign::Options {
        elf,
        seeds,
        threads,
        shard: args.shard,
        duration_s: args.duration,
        accuracy_hook: Some(&limit_hook),
        on_run: Some(&on_run),
    };
    let started = Instant::now();
    let c = campaign::run_campaign(&inputs, &opts)?;
    let wall = started.elapsed().as_secs_f64();
    bar.finish();
    write(&c, out)?;
    if args.json {
        print!("{}", c.to_json());
    } else {
        print!("{}", poda_report::campaign::campaign_markdown(&c));
        println!(
            "{} runs on {} threads in {wall:.2} s wall ({:.2} runs/s); wrote {}",
            c.runs.len(),
            threads.min(c.runs.len().max(1)),
            c.runs.len() as f64 / wall.max(1e-9),
            out.display()
        );
    }
    Ok(finish(&c))
}

fn merge(args: MergeArgs) -> Result<ExitCode> {
    let parts = args.shards.iter().map(|d| Campaign::read(d)).collect::<Result<Vec<_>, _>>()?;
    let c = campaign::merge(parts)?;
    write(&c, &args.out)?;
    if args.json {
        print!("{}", c.to_json());
    } else {
        print!("{}", poda_report::campaign::campaign_markdown(&c));
        println!("merged {} shards, {} runs; wrote {}", args.shards.len(), c.runs.len(), args.out.display());
    }
    Ok(finish(&c))
}

fn write(c: &Campaign, dir: &Path) -> Result<()> {
    c.write(dir)?;
    let md = dir.join("campaign.md");
    std::fs::write(&md, poda_report::campaign::campaign_markdown(c))
        .map_err(|e| anyhow::anyhow!("{}: {e}", md.display()))?;
    Ok(())
}

/// The exit status: the worst run's; every run that was not clean named
/// on stderr (input, seed, what it found).
fn finish(c: &Campaign) -> ExitCode {
    if c.runs.is_empty() {
        let shard = c.shard.map_or(String::new(), |s| format!(" (shard {s})"));
        eprintln!("error: no run{shard}: nothing was checked");
    }
    let problems = c.problems();
    if !problems.is_empty() {
        eprintln!("error: {} of {} runs not clean:", problems.len(), c.runs.len());
        for p in &problems {
            eprintln!("  {p}");
        }
    }
    ExitCode::from(c.exit_code)
}
