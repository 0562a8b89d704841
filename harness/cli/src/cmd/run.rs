//! `hil run`: a vector (MCAP), or the built-in hover at 1.2 m (a generated
//! scenario), through the simulated firmware and the checker; prints a
//! summary with the accuracy against the truth, checks the scenario's
//! accuracy envelope, optionally records the run as MCAP.

use anyhow::{bail, Context, Result};
use poda_runner::accuracy::{AccuracyReport, Envelope, EnvelopeVerdict, Truth};
use poda_runner::vector::{compare_replay, record_run_with, RecordExtra, VectorSource};
use poda_runner::{firmware, run, RunConfig, SampleSource, Summary};
use poda_vectors::scenario::Scenario;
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
    /// Send a SetConfig at start: the firmware's default configuration (at
    /// --tick-hz) with this Config field changed, e.g. `landing_m=0.4` or
    /// `x[10]=0.0078`. Repeatable. The checker follows it.
    #[arg(long = "set", value_name = "FIELD=VALUE")]
    set: Vec<String>,
    /// Estimator profile: a SetConfig with that profile's defaults (at --tick-hz)
    /// is sent at the start; the firmware applies it from its first tick on and
    /// the checker's reference follows. Without it the firmware's own
    /// configuration (flight, the default) runs.
    #[arg(long, value_enum, value_name = "PROFILE")]
    profile: Option<Profile>,
}

/// `--profile`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Profile {
    /// The paper's filter read literally, Eqs. (4)-(13).
    Paper,
    /// The well-posed flight filter (the firmware's default).
    Flight,
}

impl Profile {
    /// The SetConfig body: the defaults at this tick rate, with this profile.
    pub fn config(self, tick_hz: u32) -> poda_proto::Config {
        let mut c = poda_reference::EstConfig::default_for(1.0f32 / tick_hz as f32);
        c.profile = match self {
            Profile::Paper => poda_proto::profile::PAPER,
            Profile::Flight => poda_proto::profile::FLIGHT,
        };
        c.to_wire(0, poda_proto::config_source::HOST)
    }
}

/// A vector and what comes with it: truth, scenario, envelope, the
/// recorded ticks of a recording.
struct Loaded {
    source: VectorSource,
    scenario_json: Option<serde_json::Value>,
    truth: Truth,
    envelope: Option<Envelope>,
    recorded_ticks: Vec<poda_proto::Tick>,
}

fn load(args: &Args) -> Result<Loaded> {
    let source = match &args.vector {
        Some(path) => VectorSource::open(path)?,
        None => {
            // The built-in hover: a scenario of the generator, as a vector in memory.
            let d = args.duration.unwrap_or(30.0);
            let s = poda_vectors::scenario::hover(args.height, d)?;
            let g = poda_vectors::generate::generate(&s, args.seed)?;
            let path = PathBuf::from(format!("built-in hover at {} m, seed {}", args.height, args.seed));
            let vector =
                poda_vectors::mcap_format::read_bytes(&poda_vectors::mcap_format::synthetic_bytes(&g)?, &path)?;
            VectorSource { path, vector }
        }
    };
    let at = || source.path.display().to_string();
    let scenario_json = source.vector.meta.scenario.clone();
    let scenario: Option<Scenario> = match &scenario_json {
        Some(j) => {
            Some(serde_json::from_value(j.clone()).with_context(|| format!("{}: the scenario in its metadata", at()))?)
        }
        None => None,
    };
    let envelope = match &scenario_json {
        Some(j) => Envelope::from_scenario_json(j).with_context(|| format!("{}: metadata", at()))?,
        None => None,
    };
    let truth = Truth::new(source.vector.truth.clone(), scenario.as_ref());
    let recorded_ticks = source.recorded_ticks()?;
    Ok(Loaded { source, scenario_json, truth, envelope, recorded_ticks })
}

/// `FIELD=VALUE` or `FIELD[i]=VALUE` applied to a configuration (through
/// its JSON form, so every Config field is settable by its name).
fn set_field(config: &mut poda_proto::Config, spec: &str) -> Result<()> {
    let (lhs, value) = spec.split_once('=').with_context(|| format!("--set {spec:?}: expected FIELD=VALUE"))?;
    let value: f64 = value.trim().parse().with_context(|| format!("--set {spec:?}: {value:?} is not a number"))?;
    let (name, index) = match lhs.split_once('[') {
        Some((n, rest)) => {
            let i = rest.strip_suffix(']').and_then(|i| i.parse::<usize>().ok());
            (n, Some(i.with_context(|| format!("--set {spec:?}: expected FIELD[INDEX]=VALUE"))?))
        }
        None => (lhs, None),
    };
    let mut json = serde_json::to_value(*config)?;
    let known = || json_keys(config).join(", ");
    let slot = json
        .get_mut(name)
        .with_context(|| format!("--set {spec:?}: no Config field {name:?} (fields: {})", known()))?;
    let slot = match index {
        Some(i) => slot.get_mut(i).with_context(|| format!("--set {spec:?}: {name} has no element {i}"))?,
        None => slot,
    };
    *slot = serde_json::json!(value);
    *config = serde_json::from_value(json).with_context(|| format!("--set {spec:?}: not a value for {name}"))?;
    Ok(())
}

fn json_keys(config: &poda_proto::Config) -> Vec<String> {
    match serde_json::to_value(*config) {
        Ok(serde_json::Value::Object(m)) => m.keys().cloned().collect(),
        _ => Vec::new(),
    }
}

/// The SetConfig `--profile` and `--set` send at start, if any: the
/// profile's defaults (or the firmware's), with the `--set` fields changed.
fn set_config(args: &Args) -> Result<Option<poda_proto::Frame>> {
    if args.set.is_empty() && args.profile.is_none() {
        return Ok(None);
    }
    let mut c = match args.profile {
        Some(p) => p.config(args.tick_hz),
        None => poda_reference::EstConfig::default_for(1.0 / args.tick_hz as f32)
            .to_wire(0, poda_proto::config_source::HOST),
    };
    for spec in &args.set {
        set_field(&mut c, spec)?;
    }
    Ok(Some(poda_proto::Frame::SetConfig(c)))
}

/// The summary, the accuracy and a replay's comparison: JSON or human.
fn print_report(
    json: bool,
    summary: &Summary,
    replay: Option<&poda_runner::vector::ReplayReport>,
    accuracy: Option<&AccuracyReport>,
) -> Result<()> {
    if json {
        let mut v = serde_json::to_value(summary)?;
        if let Some(r) = replay {
            v["replay"] = serde_json::to_value(r)?;
        }
        if let Some(a) = accuracy {
            v["accuracy"] = serde_json::to_value(&a.accuracy)?;
            v["envelope"] = serde_json::to_value(&a.envelope)?;
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    print!("{}", summary.human());
    if let Some(a) = accuracy {
        print!("{}", a.human());
    }
    if let Some(r) = replay {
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
    Ok(())
}

/// Exit status 1 when the run exceeds its accuracy envelope (each bound
/// named with the value); None when it meets it or has none.
pub fn envelope_exit(verdict: Option<&EnvelopeVerdict>) -> Option<ExitCode> {
    let v = verdict.filter(|v| !v.met())?;
    for e in &v.exceeded {
        eprintln!("error: accuracy envelope exceeded: {e}");
    }
    Some(ExitCode::from(1))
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
    let Loaded { source, scenario_json, truth, envelope, recorded_ticks } = load(&args)?;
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
    config.commands.extend(set_config(&args)?.map(|f| (1, f)));
    let out =
        run(&config, &source).with_context(|| format!("running {} on {}", config.elf.display(), source.name()))?;
    let summary = Summary::of(&out, source.name());
    let accuracy = (!truth.samples.is_empty()).then(|| AccuracyReport::of_run(&out, &truth, envelope.as_ref()));
    if let Some(path) = &args.record {
        let tracks = source.tracks()?;
        let extra = RecordExtra { scenario: scenario_json.as_ref(), accuracy: accuracy.as_ref() };
        record_run_with(path, &source.name(), &tracks, &truth.samples, &out, &extra)?;
        if !args.json {
            eprintln!("recorded the run to {}", path.display());
        }
    }
    // A recording: the replay must reproduce the recorded estimates bit for bit.
    let replay = (!recorded_ticks.is_empty()).then(|| compare_replay(&recorded_ticks, &out.ticks));
    print_report(args.json, &summary, replay.as_ref(), accuracy.as_ref())?;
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
    if let Some(code) = envelope_exit(accuracy.as_ref().and_then(|a| a.envelope.as_ref())) {
        return Ok(code);
    }
    Ok(ExitCode::SUCCESS)
}
