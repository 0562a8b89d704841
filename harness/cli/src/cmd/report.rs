//! `hil report <run.mcap | vector.mcap>... -o DIR`: the paper's Table 1
//! and figures from our runs, the achievable limit and the GVI field map,
//! as `report.md`, a self-contained `report.html` and PNG + SVG figures.
//!
//! A vector is run first (the firmware under simavr, as `hil run`; the
//! inputs side by side, one simulator per core); a run recording (`hil run
//! --record`) is read as it is. Progress goes to stderr.

use crate::progress::{self, Progress};
use anyhow::{bail, Context, Result};
use poda_proto::Tick;
use poda_report::series::{read_time_ns, RunData};
use poda_runner::accuracy::{self, Truth};
use poda_runner::vector::VectorSource;
use poda_runner::{run, RunConfig, SampleSource};
use poda_vectors::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
#[command(after_help = "Examples:
  hil report vectors/landing-2min.mcap vectors/gvi-1.mcap -o report/
  hil report vectors/landing-2min.mcap --profile paper --profile flight -o report/
  hil run vectors/takeoff-climb.mcap --record takeoff.mcap && hil report takeoff.mcap -o report/")]
pub struct Args {
    /// Vectors (run first) or run recordings (read as they are), MCAP.
    #[arg(required = true, value_name = "RUN_OR_VECTOR")]
    inputs: Vec<PathBuf>,
    /// Directory for report.md, report.html and the figures (created if needed).
    #[arg(short = 'o', long = "out", value_name = "DIR")]
    out: PathBuf,
    // The firmware vectors run on (--tick-hz, --elf).
    #[command(flatten)]
    firmware: super::FirmwareArgs,
    /// Print the report's numbers (limit, maps) as one JSON object on stdout.
    #[arg(long)]
    json: bool,
    /// Run vectors under this estimator profile (as `hil run --profile`);
    /// repeat it (`--profile paper --profile flight`) to put both in the
    /// report side by side. Default: the firmware's own (flight). Recordings
    /// are read as they are.
    #[arg(long, value_enum, value_name = "PROFILE")]
    profile: Vec<super::run::Profile>,
    /// Worker threads, one simulator each (default: every core); the
    /// report is the same for any number.
    #[arg(long, value_name = "K")]
    threads: Option<usize>,
    /// No progress bar and no progress lines on stderr.
    #[arg(long, short = 'q')]
    quiet: bool,
}

fn label_of(path: &Path) -> String {
    path.file_stem().map_or_else(|| path.display().to_string(), |s| s.to_string_lossy().into_owned())
}

/// The scenario in a vector's metadata, if it has one.
fn scenario_of(v: &VectorSource) -> Result<Option<Scenario>> {
    let Some(json) = &v.vector.meta.scenario else { return Ok(None) };
    let s: Scenario = serde_json::from_value(json.clone())
        .with_context(|| format!("{}: the scenario in its metadata does not parse", v.path.display()))?;
    Ok(Some(s))
}

/// One input as the report needs it: a recording read, a vector run.
fn load(
    path: &Path,
    elf: &Path,
    tick_hz: u32,
    profile: Option<super::run::Profile>,
    suffix: bool,
    progress: &mut dyn FnMut(&str),
) -> Result<RunData> {
    let v = VectorSource::open(path)?;
    let scenario = scenario_of(&v)?;
    let recorded = v.recorded_ticks()?;
    let label = match profile {
        Some(p) if suffix && recorded.is_empty() => format!("{}-{}", label_of(path), format!("{p:?}").to_lowercase()),
        _ => label_of(path),
    };
    let truth = Truth::new(v.vector.truth.clone(), scenario.as_ref());
    let options = accuracy::Options::default();
    let run = if !recorded.is_empty() {
        progress(&format!("{label}: reading the recorded run ({} ticks)", recorded.len()));
        let times = v.vector.telemetry.get(poda_runner::vector::TELEMETRY_TOPICS[2]).cloned().unwrap_or_default();
        let ticks: Vec<(u64, Tick)> =
            recorded.into_iter().zip(times).map(|(tk, (t_ns, _))| (read_time_ns(t_ns, &tk), tk)).collect();
        let configs: Vec<poda_proto::Config> = v
            .vector
            .telemetry
            .get(poda_runner::vector::TELEMETRY_TOPICS[1])
            .map(|msgs| msgs.iter().filter_map(|(_, m)| serde_json::from_value(m.clone()).ok()).collect())
            .unwrap_or_default();
        let frames: Vec<Tick> = ticks.iter().map(|(_, t)| *t).collect();
        let times: Vec<u64> = ticks.iter().map(|(t, _)| *t).collect();
        let acc = accuracy::compute(&frames, &times, &truth, &configs, &options);
        RunData {
            label,
            scenario,
            tick_hz: v.vector.meta.extra.get("tick_hz").and_then(|h| h.parse::<f64>().ok()).unwrap_or(10.0),
            ticks,
            truth: v.vector.truth.clone(),
            profile: poda_report::series::profile_of(&configs),
            origin: format!("recording {}", path.display()),
            accuracy: Some(serde_json::to_value(&acc)?),
        }
    } else {
        progress(&format!(
            "{label}: running the firmware under simavr ({:.0} s of virtual time)",
            v.duration_ns() as f64 * 1e-9
        ));
        // As `hil run` does: the vector's board boots calibrated (its
        // metadata), and a profile's SetConfig keeps that calibration.
        let mut config = RunConfig::new(elf.to_path_buf(), v.duration_ns());
        config.eeprom = v.power_up_eeprom();
        if let Some(p) = profile {
            let mut c = p.config(tick_hz);
            poda_runner::eeprom::apply_stored(&mut c, config.eeprom.as_deref());
            config.commands.push((1, poda_proto::Frame::SetConfig(c)));
        }
        let out = run(&config, &v).with_context(|| format!("running {} on {}", elf.display(), v.name()))?;
        if !out.check.clean() {
            bail!(
                "{}: the firmware diverges from the reference ({} divergences): run `hil run {}` for the details",
                path.display(),
                out.check.divergences,
                path.display()
            );
        }
        // The accuracy metrics, and the ticks at the same instants they use.
        let acc = accuracy::of_run(&out, &truth, &options);
        let origin = format!("simulated run of {}", path.display());
        RunData::of_run(label, scenario, &out, v.vector.truth.clone(), &acc, origin)
    };
    if run.ticks.is_empty() {
        bail!("{}: no tick frames", path.display());
    }
    Ok(run)
}

pub fn main(args: Args) -> Result<ExitCode> {
    let elf = args.firmware.elf()?;
    let total = args.inputs.len();
    let profiles: Vec<Option<super::run::Profile>> =
        if args.profile.is_empty() { vec![None] } else { args.profile.iter().copied().map(Some).collect() };
    let bar =
        Progress::bar(progress::wanted(args.json, args.quiet), (total * profiles.len()) as u64, "report", "inputs");
    let log = |line: &str| {
        if !args.quiet {
            bar.println(line);
        }
    };
    let threads = super::threads(args.threads)?;
    // Every (input, profile), in the report's order; run side by side, and
    // the first error in that order is the one reported.
    let jobs: Vec<(usize, Option<super::run::Profile>)> =
        (0..total).flat_map(|i| profiles.iter().map(move |&p| (i, p))).collect();
    let loaded = poda_runner::campaign::parallel_map(jobs.len(), threads, &|j| {
        let (i, p) = jobs[j];
        let mut progress = |m: &str| {
            bar.set_message(m.to_string());
            log(&format!("[{}/{total}] {m}", i + 1));
        };
        let run = load(&args.inputs[i], &elf, args.firmware.tick_hz, p, profiles.len() > 1, &mut progress);
        bar.inc(1);
        run
    })?;
    let mut runs = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    for ((i, _), run) in jobs.iter().zip(loaded) {
        let run = run?;
        // A recording is read once, whatever the profiles.
        if seen.insert((*i, run.label.clone())) {
            runs.push(run);
        }
    }
    let reports = poda_report::write_report(&runs, &args.out, &mut |m| {
        bar.set_message(m.to_string());
        log(&format!("[report] {m}"));
    })
    .with_context(|| format!("writing the report in {}", args.out.display()))?;
    bar.finish();
    let figures: usize = reports.iter().map(|r| r.figures.len()).sum();
    if !args.quiet {
        eprintln!(
            "wrote {} and {} with {figures} figures (PNG and SVG)",
            args.out.join("report.md").display(),
            args.out.join("report.html").display()
        );
    }
    if args.json {
        let v: Vec<serde_json::Value> = reports
            .iter()
            .map(|r| {
                serde_json::json!({
                    "run": r.label, "mission": r.mission, "ticks": r.ticks, "accuracy": r.accuracy,
                    "limit": r.limit, "limit_note": r.limit_note, "maps": r.maps, "map_mcap": r.map_mcap,
                    "figures": r.figures.iter().map(|(f, _)| f.stem.clone()).collect::<Vec<_>>(),
                })
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&serde_json::json!({ "runs": v }))?);
    }
    Ok(ExitCode::SUCCESS)
}
