//! `hil run`: a vector (MCAP), or the built-in hover at 1.2 m (a generated
//! scenario), through the simulated firmware and the checker; prints a
//! summary with the accuracy against the truth, checks the scenario's
//! accuracy envelope, optionally records the run as MCAP. One verdict
//! (poda_runner::verdict) gives the exit status.

use crate::progress::{self, Progress};
use anyhow::{bail, Context, Result};
use poda_report::limit::LimitSummary;
use poda_report::series::RunData;
use poda_runner::accuracy::{AccuracyReport, Envelope, Truth};
use poda_runner::campaign;
use poda_runner::vector::{compare_replay, RecordExtra, ReplayReport, RunRecorder, VectorSource};
use poda_runner::verdict::{self, rule, Verdict};
use poda_runner::{firmware, run_observed, RunConfig, RunOutput, SampleSource, Summary};
use poda_vectors::calibration::Calibration;
use poda_vectors::scenario::Scenario;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
#[command(after_help = "Examples:
  hil run                                   # the built-in hover at 1.2 m, 30 s
  hil run vectors/landing-2min.mcap --json
  hil run vectors/landing-150cm.mcap --fault lidar_lite_v3:busy@10..12 --record run.mcap
  hil run --detach bmp280 --duration 10 --profile paper
  hil run run.mcap                          # replay a recording, bit for bit")]
pub struct Args {
    /// A vector file (MCAP) to run; without one, the built-in hover at --height.
    vector: Option<PathBuf>,
    /// Print one JSON object instead of the human summary.
    #[arg(long)]
    json: bool,
    /// No progress bar and no notes on stderr (warnings and errors still).
    #[arg(long, short = 'q')]
    quiet: bool,
    /// Virtual seconds to run (default: the vector's length, or 30 s for the hover).
    #[arg(long, value_name = "S", value_parser = crate::cmd::seconds, allow_hyphen_values = true)]
    duration: Option<f64>,
    /// Write the run to this MCAP: the input tracks (a replayable vector),
    /// every telemetry frame, the checker's results and the truth.
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// Tick rate of the prebuilt firmware to use (10, 100 or 250 Hz).
    #[arg(long, default_value_t = PAPER_TICK_HZ, value_name = "HZ")]
    tick_hz: u32,
    /// Run this firmware ELF instead of the prebuilt one.
    #[arg(long, value_name = "PATH")]
    elf: Option<PathBuf>,
    /// The board's crystal off its 16 MHz by this many parts per million
    /// (-10000..=10000): its tick drifts against the sensors' clocks and
    /// the vector's samples, as on a real board (in simulation at 0 their
    /// phases are fixed). A board recording replays at its board's timing
    /// at 0; at another value its replay comparison says what differs.
    #[arg(long, default_value_t = 0, value_name = "PPM", allow_hyphen_values = true,
          value_parser = clap::value_parser!(i32).range(-10_000..=10_000))]
    crystal_ppm: i32,
    /// Hover height of the synthetic scenario, metres.
    #[arg(long, default_value_t = 1.2, value_name = "M")]
    height: f64,
    /// Seed of the synthetic sensor noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Unplug a device for the whole run. Repeatable.
    #[arg(long, value_enum, value_name = "DEVICE")]
    detach: Vec<crate::cmd::Device>,
    /// Make a device stop answering from a virtual time on, e.g. `bmp280=5.0`
    /// (devices: adxl345, itg3205, hmc5883l, bmp280, lidar_lite_v3). Repeatable.
    #[arg(long, value_name = "DEVICE=S", value_parser = crate::cmd::silent_from)]
    silent_from: Vec<(&'static str, f64)>,
    /// A sensor fault on the timeline, added to the vector's own
    /// (docs/faults.md), e.g. `lidar_lite_v3:busy@30..40` or
    /// `adxl345:noise@10..12,sigma=2.0`; times in seconds of virtual time. Repeatable.
    #[arg(long = "fault", value_name = "DEVICE:KIND@START[..END][,PARAM=VALUE]",
          value_parser = crate::cmd::fault_spec, long_help = crate::cmd::fault_help())]
    fault: Vec<poda_devices::FaultSpec>,
    /// The board's EEPROM image (4096 bytes): loaded at power-up (a new,
    /// erased board if the file does not exist yet) and saved at the end,
    /// as a real board keeps its EEPROM (calibration included).
    #[arg(long, value_name = "FILE")]
    eeprom: Option<PathBuf>,
    /// Do not calibrate the board as the vector says (default X, no LiDAR
    /// bias table): a fresh board. Without --eeprom, a vector's board boots
    /// with the vector's calibration in its EEPROM.
    #[arg(long)]
    uncalibrated: bool,
    /// Send a SetConfig at start: the firmware's default configuration (at
    /// --tick-hz, with the board's calibration) with this Config field
    /// changed, e.g. `landing_m=0.4` or `x[10]=0.0078`. Repeatable. The
    /// checker follows it.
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
    scenario: Option<Scenario>,
    truth: Truth,
    envelope: Option<Envelope>,
    recorded_ticks: Vec<poda_proto::Tick>,
    /// The calibration of the vector's board (its metadata), if it has one.
    calibration: Option<Calibration>,
}

fn load(args: &Args) -> Result<Loaded> {
    let source = match &args.vector {
        Some(path) => {
            let v = VectorSource::open(path)?;
            if v.vector.unchecked {
                eprintln!(
                    "warning: {}: the file carries no CRCs (legal MCAP): damage to it cannot be detected",
                    path.display()
                );
            }
            v
        }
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
    let calibration = source.calibration();
    Ok(Loaded { source, scenario_json, scenario, truth, envelope, recorded_ticks, calibration })
}

/// A note when the vector samples the accelerometer or the LiDAR slower
/// than the firmware ticks: the firmware then reads each sample on several
/// ticks (the filters take it as that many measurements), and the
/// vector's `[expect]` envelope was set at the paper's 10 Hz tick (the
/// committed vectors: 20 Hz sensors; lidar-static's 4 Hz LiDAR is the
/// paper's own, at 10 Hz, so the default tick is never noted).
/// The tick the committed vectors' envelopes were set at (`--tick-hz`'s default).
const PAPER_TICK_HZ: u32 = 10;

fn slow_sensors(r: &poda_vectors::scenario::Rates, tick_hz: u32) -> Option<String> {
    if tick_hz <= PAPER_TICK_HZ {
        return None;
    }
    let tick = f64::from(tick_hz);
    // The firmware runs the ADXL345 at 100 Hz: above that, repeats are its own.
    let slow: Vec<String> = [("accelerometer", r.accel_hz, tick.min(100.0)), ("LiDAR", r.lidar_hz, tick)]
        .into_iter()
        .filter(|(_, hz, below)| hz < below)
        .map(|(name, hz, _)| (name, hz))
        .map(|(name, hz)| format!("the {name} at {hz} Hz"))
        .collect();
    (!slow.is_empty()).then(|| {
        format!(
            "it samples {} below the {tick_hz} Hz tick: the firmware reads each sample on several ticks, and the \
             vector's accuracy envelope was set at the paper's {PAPER_TICK_HZ} Hz tick",
            slow.join(" and ")
        )
    })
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
    // An integer field takes an integer (`fl_reinit_n=5`), not the f64 5.0
    // that serde would refuse.
    *slot = if slot.is_u64() || slot.is_i64() {
        if value.fract() != 0.0 || !value.is_finite() {
            bail!("--set {spec:?}: {name} is an integer field; {value} is not an integer");
        }
        serde_json::json!(value as i64)
    } else {
        serde_json::json!(value)
    };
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
/// profile's defaults (or the firmware's) with the board's own calibration
/// (what its EEPROM holds at power-up, so choosing a profile does not
/// uncalibrate it), then the `--set` fields changed.
fn set_config(args: &Args, power_up_eeprom: Option<&[u8]>) -> Result<Option<poda_proto::Frame>> {
    if args.set.is_empty() && args.profile.is_none() {
        return Ok(None);
    }
    let mut c = match args.profile {
        Some(p) => p.config(args.tick_hz),
        None => poda_reference::EstConfig::default_for(1.0 / args.tick_hz as f32)
            .to_wire(0, poda_proto::config_source::HOST),
    };
    poda_runner::eeprom::apply_stored(&mut c, power_up_eeprom);
    for spec in &args.set {
        set_field(&mut c, spec)?;
    }
    Ok(Some(poda_proto::Frame::SetConfig(c)))
}

/// What `hil run` prints about a finished run.
struct Report<'a> {
    summary: &'a Summary,
    out: &'a RunOutput,
    calibration: &'a str,
    replay: Option<&'a ReplayReport>,
    accuracy: Option<&'a AccuracyReport>,
    limit: &'a Limit,
    verdict: &'a Verdict,
}

/// The run's fused height against the achievable limit (`hil report`'s
/// causal f64 filter and smoother that know the generator's noise model).
enum Limit {
    /// No noise model (not a synthetic vector), no height mission or no truth height.
    None,
    Computed(LimitSummary),
    /// The model could not be built from the vector's scenario.
    Failed(String),
}

impl Limit {
    /// Computes the limit of `out` and records its ratio in `accuracy`,
    /// checking the envelope's `fused_h_limit_ratio` bound with it.
    fn of_run(loaded: &Loaded, out: &RunOutput, accuracy: Option<&mut AccuracyReport>) -> Self {
        let (Some(scenario), Some(acc)) = (&loaded.scenario, accuracy) else { return Limit::None };
        match RunData::limit_into(scenario, out, &loaded.source.vector.truth, acc, loaded.envelope.as_ref()) {
            Ok(Some(l)) => Limit::Computed(l),
            Ok(None) => Limit::None,
            Err(e) => Limit::Failed(e.to_string()),
        }
    }

    fn json(&self) -> serde_json::Value {
        match self {
            Limit::None => serde_json::Value::Null,
            Limit::Computed(l) => serde_json::to_value(l).unwrap_or(serde_json::Value::Null),
            Limit::Failed(e) => serde_json::json!({ "error": e }),
        }
    }

    fn human(&self) -> String {
        match self {
            Limit::None => String::new(),
            Limit::Failed(e) => format!("  achievable limit: not computed ({e})\n"),
            Limit::Computed(l) => {
                let mut s = format!(
                    "  achievable limit: fused_h {:.2} cm RMS = {:.2}x the causal limit filter's {:.2} cm (offline smoother {:.2} cm)\n",
                    l.firmware_fused_h_rms_m * 100.0,
                    l.ratio_to_filter,
                    l.limit_filter_rms_m * 100.0,
                    l.limit_smoother_rms_m * 100.0
                );
                if !l.stations.is_empty() {
                    let rows: Vec<String> = l
                        .stations
                        .iter()
                        .map(|st| {
                            format!(
                                "{:.0} {:.2}/{:.2}",
                                st.height_m * 100.0,
                                st.firmware_fused_h_rms_m * 100.0,
                                st.limit_filter_rms_m * 100.0
                            )
                        })
                        .collect();
                    let worst = l.worst_station_ratio().map_or(String::new(), |r| format!("; worst {r:.2}x"));
                    s += &format!(
                        "    at the stations (cm: height firmware/limit filter): {}{worst}\n",
                        rows.join(", ")
                    );
                }
                s
            }
        }
    }
}

/// The summary, the calibration, the accuracy, a replay's comparison and
/// the verdict: JSON or human.
fn print_report(json: bool, r: &Report) -> Result<()> {
    let h = &r.out.hello.frame;
    if json {
        let mut v = serde_json::to_value(r.summary)?;
        v["calibration"] = serde_json::json!({
            "loaded": r.calibration,
            "x_source": source_name(h.calib_source),
            "lidar_bias_source": source_name(h.lidar_bias_source),
        });
        if let Some(rp) = r.replay {
            v["replay"] = serde_json::to_value(rp)?;
        }
        if let Some(a) = r.accuracy {
            v["accuracy"] = serde_json::to_value(&a.accuracy)?;
            v["envelope"] = serde_json::to_value(&a.envelope)?;
            v["limit"] = r.limit.json();
        }
        v["faults"] = serde_json::to_value(r.out.bus.faults())?;
        v["verdict"] = r.verdict.json();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    print!("{}", r.summary.human());
    let faults = r.out.bus.faults();
    if !faults.is_empty() {
        println!("  faults applied: {}", faults.iter().map(|f| f.to_string()).collect::<Vec<_>>().join(", "));
    }
    println!(
        "  calibration: {}; the firmware says X from {}, LiDAR bias table from {}",
        r.calibration,
        source_name(h.calib_source),
        source_name(h.lidar_bias_source)
    );
    if let Some(a) = r.accuracy {
        print!("{}", a.accuracy.human());
        print!("{}", r.limit.human());
        if let Some(e) = &a.envelope {
            print!("{}", e.human());
        }
    }
    if let Some(rp) = r.replay {
        if rp.mismatch_count == 0 && rp.missing == 0 {
            println!("  replay: all {} recorded ticks reproduced bit for bit", rp.compared);
        } else {
            println!(
                "  replay: {} of {} recorded ticks DIFFER, {} not reached",
                rp.mismatch_count, rp.compared, rp.missing
            );
            for m in &rp.mismatches {
                println!("    {m}");
            }
        }
    }
    print!("{}", r.verdict.human());
    Ok(())
}

pub fn main(args: Args) -> Result<ExitCode> {
    if let Some(path) = &args.record {
        let inputs: Vec<&std::path::Path> = args.vector.iter().map(|p| p.as_path()).collect();
        crate::cmd::check_output_path(path, &inputs)?;
    }
    let loaded = load(&args)?;
    if let (Some(s), false) = (&loaded.scenario, args.json || args.quiet) {
        if let Some(w) = slow_sensors(&s.rates, args.tick_hz) {
            eprintln!("warning: {}: {w}", loaded.source.name());
        }
    }
    let (mut config, calibration) = run_config(&args, &loaded)?;
    let power_up_eeprom = config.eeprom.clone();
    config.commands.extend(set_config(&args, power_up_eeprom.as_deref())?.map(|f| (1, f)));
    let power_up_calibration = power_up_eeprom.as_deref().and_then(|ee| {
        poda_runner::eeprom::calibration_of_image(ee, &format!("the run's EEPROM at power-up: {calibration}"))
    });
    let run = execute(&args, &config, &loaded, power_up_calibration.as_ref())?;
    let out = &run.out;
    if let Some(p) = &args.eeprom {
        poda_runner::eeprom::write_file(p, &out.eeprom)?;
        if !args.json && !args.quiet {
            eprintln!("saved the board's EEPROM to {}", p.display());
        }
    }
    let summary = Summary::of(out, loaded.source.name());
    let mut accuracy = (!loaded.truth.samples.is_empty()).then(|| {
        AccuracyReport::of_run(out, &campaign::judged_truth(&loaded.truth, &config.faults), loaded.envelope.as_ref())
    });
    let limit = Limit::of_run(&loaded, out, accuracy.as_mut());
    let mut record_error = run.record_error;
    if let (Some(r), Some(path)) = (run.recorder, &args.record) {
        match r.finish(out, accuracy.as_ref()) {
            Ok(()) if !args.json && !args.quiet => eprintln!("recorded the run to {}", path.display()),
            Ok(()) => {}
            Err(e) => {
                record_error.get_or_insert(e.to_string());
            }
        }
    }
    // A recording: the replay must reproduce the recorded estimates bit for bit.
    let replay = (!loaded.recorded_ticks.is_empty()).then(|| compare_replay(&loaded.recorded_ticks, &out.ticks));
    let verdict = judge(&args, out, replay.as_ref(), accuracy.as_ref(), run.interrupted, record_error);
    let report = Report {
        summary: &summary,
        out,
        calibration: &calibration,
        replay: replay.as_ref(),
        accuracy: accuracy.as_ref(),
        limit: &limit,
        verdict: &verdict,
    };
    print_report(args.json, &report)?;
    if verdict.exit_code() != 0 {
        eprintln!("error: {}", verdict.rules().join(", "));
        for f in &verdict.findings {
            eprintln!("  {f}");
        }
    }
    Ok(ExitCode::from(verdict.exit_code()))
}

/// The run's configuration from the arguments: firmware, duration, faults,
/// and the board's EEPROM at power-up (its own file, the vector's
/// calibration, or none); with a sentence saying which.
fn run_config(args: &Args, loaded: &Loaded) -> Result<(RunConfig, String)> {
    let elf = match &args.elf {
        Some(p) => p.clone(),
        None => firmware::prebuilt(args.tick_hz).with_context(|| {
            format!("no prebuilt firmware at {} Hz (have 10, 100 and 250); build one and pass --elf", args.tick_hz)
        })?,
    };
    let source = &loaded.source;
    let duration_ns = match args.duration {
        Some(d) => (d * 1e9) as u64,
        // A board recording is timed from its hello: allow for the boot.
        None if source.time_origin() == poda_runner::source::TimeOrigin::Hello => source.duration_ns() + 1_000_000_000,
        None => source.duration_ns(),
    };
    let mut config = RunConfig::new(elf, duration_ns);
    config.crystal_ppm = args.crystal_ppm;
    // The vector's faults (its scenario's [[faults]]), then the command line's.
    config
        .faults
        .extend(campaign::scenario_faults(loaded.scenario_json.as_ref(), &source.name()).map_err(anyhow::Error::msg)?);
    config.faults.extend(args.fault.iter().copied());
    for d in &args.detach {
        config.faults.push((d.name().to_string(), poda_devices::Fault::Detached));
    }
    for (name, t) in &args.silent_from {
        config.faults.push((name.to_string(), poda_devices::Fault::SilentFrom((t * 1e9) as u64)));
    }
    let calibration = match (&args.eeprom, &loaded.calibration) {
        (Some(p), _) => {
            config.eeprom = poda_runner::eeprom::read_file(p)?;
            format!("the board's EEPROM ({})", p.display())
        }
        (None, Some(c)) if !args.uncalibrated => {
            config.eeprom = Some(poda_runner::eeprom::calibration_image(c));
            format!("the vector's (X and a {}-point LiDAR bias table, in EEPROM at power-up)", c.lidar_bias.len())
        }
        (None, Some(_)) => "none (--uncalibrated: default X, no LiDAR bias table)".to_string(),
        (None, None) => "none (default X, no LiDAR bias table)".to_string(),
    };
    Ok((config, calibration))
}

/// A finished (or stopped) simulated run and its recording so far.
struct Executed {
    out: RunOutput,
    recorder: Option<RunRecorder>,
    record_error: Option<String>,
    interrupted: bool,
}

/// Runs the firmware, recording as it goes (valid up to the last frame
/// after Ctrl-C, whole chunks readable by a streaming reader after a kill).
fn execute(args: &Args, config: &RunConfig, loaded: &Loaded, calibration: Option<&Calibration>) -> Result<Executed> {
    let source = &loaded.source;
    // Ctrl-C stops the run at the next frame; what ran is checked and recorded.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let s2 = stop.clone();
    let _ = ctrlc::set_handler(move || s2.store(true, std::sync::atomic::Ordering::Relaxed));
    let mut recorder = match &args.record {
        Some(path) => {
            // The faults applied (the vector's and the command line's) go
            // into the recording's scenario, so it replays with them.
            let faults: Vec<_> = config.faults.iter().map(|f| f.entry()).collect();
            let scenario = loaded.scenario_json.clone().map(|mut j| {
                if !faults.is_empty() && j.is_object() {
                    j["faults"] = serde_json::json!(faults);
                }
                j
            });
            let extra = RecordExtra { scenario: scenario.as_ref(), calibration };
            Some(RunRecorder::create(path, &source.name(), &source.tracks()?, &loaded.truth.samples, &extra)?)
        }
        None => None,
    };
    let mut record_error: Option<String> = None;
    let bar = Progress::bar(
        progress::wanted(args.json, args.quiet),
        config.duration_ns.div_ceil(1_000_000_000),
        "run",
        "s virtual",
    );
    let result = run_observed(config, source, &mut |f| {
        bar.set_position(f.t_ns / 1_000_000_000);
        if let Some(r) = recorder.as_mut() {
            if let Err(e) = r.frame(f) {
                record_error.get_or_insert(e.to_string());
            }
        }
        !stop.load(std::sync::atomic::Ordering::Relaxed)
    });
    let out = match result {
        Ok(out) => out,
        Err(e) => {
            if let Some(r) = recorder.take() {
                let _ = r.abandon();
            }
            return Err(e).with_context(|| format!("running {} on {}", config.elf.display(), source.name()));
        }
    };
    bar.finish();
    let interrupted = stop.load(std::sync::atomic::Ordering::Relaxed);
    Ok(Executed { out, recorder, record_error, interrupted })
}

/// The verdict: the run's own rules, the replay, the accuracy envelope,
/// an interruption, a recording that failed.
fn judge(
    args: &Args,
    out: &RunOutput,
    replay: Option<&ReplayReport>,
    accuracy: Option<&AccuracyReport>,
    interrupted: bool,
    record_error: Option<String>,
) -> Verdict {
    let mut verdict = verdict::of_run(out);
    if let Some(r) = replay {
        if r.mismatch_count > 0 {
            verdict.finding(
                rule::REPLAY_MISMATCH,
                format!(
                    "the replay does not reproduce the recording: {} of {} recorded ticks differ; first: {}",
                    r.mismatch_count,
                    r.compared,
                    r.mismatches.first().map(String::as_str).unwrap_or("")
                ),
                serde_json::json!({"mismatch_count": r.mismatch_count, "compared": r.compared}),
            );
        }
        // Unless a shorter --duration was asked for, every recorded tick must be reached.
        if r.missing > 0 && args.duration.is_none() {
            verdict.finding(
                rule::REPLAY_MISMATCH,
                format!("the replay reached {} of {} recorded ticks", r.compared, r.compared + r.missing),
                serde_json::json!({"missing": r.missing, "compared": r.compared}),
            );
        }
    }
    // The scenario's accuracy envelope: each bound exceeded is a finding.
    campaign::envelope_findings(&mut verdict, accuracy);
    if interrupted {
        verdict.could_not_run(
            rule::INTERRUPTED,
            format!("stopped by Ctrl-C at {:.3} s of virtual time, before the end", out.virtual_ns as f64 / 1e9),
            serde_json::json!({"virtual_ns": out.virtual_ns}),
        );
    }
    if let Some(e) = record_error {
        verdict.could_not_run(rule::RECORDING, format!("recording the run: {e}"), serde_json::json!({}));
    }
    verdict
}

/// A config_source:: value as a word.
fn source_name(s: u8) -> &'static str {
    use poda_proto::config_source as cs;
    match s {
        cs::DEFAULT => "default (none)",
        cs::EEPROM => "EEPROM",
        cs::SIX_POSITION => "six-position calibration",
        cs::HOST => "host",
        _ => "unknown",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use poda_vectors::scenario::Rates;

    #[test]
    fn a_vector_whose_sensors_are_slower_than_the_tick_is_noted() {
        let paper = Rates { accel_hz: 20.0, lidar_hz: 20.0, ..Rates::default() };
        assert_eq!(slow_sensors(&paper, 10), None);
        // lidar-static's 4 Hz LiDAR at the default tick: the paper's own rates.
        assert_eq!(slow_sensors(&Rates { lidar_hz: 4.0, ..paper }, 10), None);
        assert!(slow_sensors(&Rates { lidar_hz: 4.0, ..paper }, 20).expect("noted").contains("LiDAR at 4 Hz"));
        let w = slow_sensors(&paper, 100).expect("noted");
        assert!(w.contains("accelerometer at 20 Hz and the LiDAR at 20 Hz below the 100 Hz tick"), "{w}");
        assert_eq!(slow_sensors(&Rates::default(), 100), None);
        assert_eq!(slow_sensors(&Rates::default(), 250), None, "the ADXL345 runs at 100 Hz");
    }
}
