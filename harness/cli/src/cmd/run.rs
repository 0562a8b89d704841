//! `hil run`: a vector (MCAP), or the built-in hover at 1.2 m, through the
//! simulated firmware and the checker; prints a summary, optionally records
//! the run as MCAP.

use anyhow::{bail, Context, Result};
use poda_runner::synthetic::Hover;
use poda_runner::vector::{compare_replay, record_run_of, VectorSource};
use poda_runner::{firmware, run, RunConfig, SampleSource, Summary};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// A vector file (MCAP) to run; without one, the built-in hover at --height.
    vector: Option<PathBuf>,
    /// Print one JSON object instead of the human summary.
    #[arg(long)]
    json: bool,
    /// Virtual seconds to run (default: the vector's length, or 30 s for the hover).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Write the run to this MCAP: the input tracks (a replayable vector),
    /// every telemetry frame, the checker's results and the truth.
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// Tick rate of the prebuilt firmware to use (10 or 100 Hz).
    #[arg(long, default_value_t = 10, value_name = "HZ")]
    tick_hz: u32,
    /// Run this firmware ELF instead of the prebuilt one.
    #[arg(long, value_name = "PATH")]
    elf: Option<PathBuf>,
    /// Hover height of the synthetic scenario, metres.
    #[arg(long, default_value_t = 1.2, value_name = "M")]
    height: f64,
    /// Seed of the synthetic sensor noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Unplug a device for the whole run (adxl345, itg3205, hmc5883l, bmp280, lidar_lite_v3). Repeatable.
    #[arg(long, value_name = "DEVICE")]
    detach: Vec<String>,
    /// Make a device stop answering from a virtual time on, e.g. `bmp280=5.0`. Repeatable.
    #[arg(long, value_name = "DEVICE=S")]
    silent_from: Vec<String>,
}

pub fn main(args: Args) -> Result<ExitCode> {
    if let Some(d) = args.duration {
        if !(d > 0.0 && d.is_finite()) {
            bail!("--duration must be a positive number of seconds, got {d}");
        }
    }
    let elf = match &args.elf {
        Some(p) => p.clone(),
        None => firmware::prebuilt(args.tick_hz).with_context(|| {
            format!("no prebuilt firmware at {} Hz (have 10 and 100); build one and pass --elf", args.tick_hz)
        })?,
    };
    let mut recorded_ticks = Vec::new();
    let mut scenario = None;
    let (source, truth): (Box<dyn SampleSource>, Vec<poda_vectors::TruthSample>) = match &args.vector {
        Some(path) => {
            let v = VectorSource::open(path)?;
            let truth = v.vector.truth.clone();
            recorded_ticks = v.recorded_ticks()?;
            scenario = v.vector.meta.scenario.clone();
            (Box::new(v), truth)
        }
        None => {
            let d = args.duration.unwrap_or(30.0);
            (Box::new(Hover { height_m: args.height, duration_s: d, seed: args.seed, ..Hover::default() }), Vec::new())
        }
    };
    let duration_ns = match args.duration {
        Some(d) => (d * 1e9) as u64,
        // A board recording is timed from its hello: allow for the boot.
        None if source.time_origin() == poda_runner::source::TimeOrigin::Hello => source.duration_ns() + 1_000_000_000,
        None => source.duration_ns(),
    };
    let mut config = RunConfig::new(elf, duration_ns);
    for name in &args.detach {
        config.faults.push((name.clone(), poda_devices::Fault::Detached));
    }
    for spec in &args.silent_from {
        let (name, t) =
            spec.split_once('=').with_context(|| format!("--silent-from {spec:?}: expected DEVICE=SECONDS"))?;
        let t: f64 = t.parse().with_context(|| format!("--silent-from {spec:?}: {t:?} is not a number of seconds"))?;
        config.faults.push((name.to_string(), poda_devices::Fault::SilentFrom((t * 1e9) as u64)));
    }
    let out = run(&config, source.as_ref())
        .with_context(|| format!("running {} on {}", config.elf.display(), source.name()))?;
    let summary = Summary::of(&out, source.name());
    if let Some(path) = &args.record {
        let tracks = source.tracks()?;
        record_run_of(path, &source.name(), scenario, &tracks, &truth, &out)?;
        if !args.json {
            eprintln!("recorded the run to {}", path.display());
        }
    }
    // A recording: the replay must reproduce the recorded estimates bit for bit.
    let replay = (!recorded_ticks.is_empty()).then(|| compare_replay(&recorded_ticks, &out.ticks));
    if args.json {
        let mut v = serde_json::to_value(&summary)?;
        if let Some(r) = &replay {
            v["replay"] = serde_json::to_value(r)?;
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", summary.human());
        if let Some(r) = &replay {
            if r.mismatch_count == 0 && r.missing == 0 {
                println!("  replay: all {} recorded ticks reproduced bit for bit", r.compared);
            } else {
                println!(
                    "  replay: {} of {} recorded ticks DIFFER, {} not reached",
                    r.mismatch_count, r.compared, r.missing
                );
                for m in &r.mismatches {
                    println!("    {m}");
                }
            }
        }
    }
    if replay.as_ref().is_some_and(|r| r.mismatch_count > 0) {
        eprintln!("error: the replay does not reproduce the recording");
        return Ok(ExitCode::from(1));
    }
    let gaps = out.ticks.windows(2).filter(|w| w[1].frame.seq != w[0].frame.seq + 1).count();
    if summary.corrupt_frames > 0 || gaps > 0 || !out.check.clean() || summary.served_mismatches > 0 {
        eprintln!(
            "error: {} corrupt frames, {} gaps in the tick sequence, {} divergences from the reference, {} raw values unlike what the devices served",
            summary.corrupt_frames, gaps, summary.divergences, summary.served_mismatches
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
