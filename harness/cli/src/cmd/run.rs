//! `hil run`: a vector (MCAP), or the built-in hover at 1.2 m, through the
//! simulated firmware and the checker; prints a summary, optionally records
//! the run as MCAP.

use anyhow::{bail, Context, Result};
use poda_runner::synthetic::Hover;
use poda_runner::vector::{compare_replay, RunRecorder, VectorSource};
use poda_runner::verdict::{self, rule};
use poda_runner::{firmware, run_observed, RunConfig, SampleSource, Summary};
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
    #[arg(long, value_name = "S", value_parser = crate::cmd::seconds, allow_hyphen_values = true)]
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

pub fn main(args: Args) -> Result<ExitCode> {
    if let Some(path) = &args.record {
        let inputs: Vec<&std::path::Path> = args.vector.iter().map(|p| p.as_path()).collect();
        crate::cmd::check_output_path(path, &inputs)?;
    }
    let elf = match &args.elf {
        Some(p) => p.clone(),
        None => firmware::prebuilt(args.tick_hz).with_context(|| {
            format!("no prebuilt firmware at {} Hz (have 10 and 100); build one and pass --elf", args.tick_hz)
        })?,
    };
    let mut recorded_ticks = Vec::new();
    let mut vector_calibration = None;
    let (source, truth): (Box<dyn SampleSource>, Vec<poda_vectors::TruthSample>) = match &args.vector {
        Some(path) => {
            let v = VectorSource::open(path)?;
            let truth = v.vector.truth.clone();
            recorded_ticks = v.recorded_ticks()?;
            vector_calibration = v.calibration();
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
        if !(t.is_finite() && (0.0..=1e9).contains(&t)) {
            bail!("--silent-from {spec:?}: the time must be 0 or more seconds (and finite)");
        }
        config.faults.push((name.to_string(), poda_devices::Fault::SilentFrom((t * 1e9) as u64)));
    }
    let calibration = match (&args.eeprom, &vector_calibration) {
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
    let power_up_eeprom = config.eeprom.clone();
    if let Some(p) = args.profile {
        // The profile's defaults with the board's own calibration (what its
        // EEPROM holds), so choosing a profile does not uncalibrate it.
        let mut c = p.config(args.tick_hz);
        let stored = power_up_eeprom.as_deref().map(poda_runner::eeprom::decode).unwrap_or_default();
        if let Some(x) = stored.x {
            c.x = x;
        }
        if let Some(t) = stored.lidar_bias {
            c.lidar_bias_n = t.n;
            c.lidar_bias_at_m = t.at_m;
            c.lidar_bias_m = t.bias_m;
        }
        config.commands.push((1, poda_proto::Frame::SetConfig(c)));
    }
    // Ctrl-C stops the run at the next frame; what ran is checked and recorded.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let s2 = stop.clone();
    let _ = ctrlc::set_handler(move || s2.store(true, std::sync::atomic::Ordering::Relaxed));
    // The recording is written as the run goes: valid up to the last frame
    // after Ctrl-C, whole chunks readable by a streaming reader after a kill.
    let power_up_calibration = power_up_eeprom.as_deref().and_then(|ee| {
        poda_runner::eeprom::calibration_of_image(ee, &format!("the run's EEPROM at power-up: {calibration}"))
    });
    let mut recorder = match &args.record {
        Some(path) => {
            Some(RunRecorder::create(path, &source.name(), &source.tracks()?, &truth, power_up_calibration.as_ref())?)
        }
        None => None,
    };
    let mut record_error: Option<String> = None;
    let result = run_observed(&config, source.as_ref(), &mut |f| {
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
    let interrupted = stop.load(std::sync::atomic::Ordering::Relaxed);
    if let Some(p) = &args.eeprom {
        poda_runner::eeprom::write_file(p, &out.eeprom)?;
        if !args.json {
            eprintln!("saved the board's EEPROM to {}", p.display());
        }
    }
    let summary = Summary::of(&out, source.name());
    if let (Some(r), Some(path)) = (recorder.take(), &args.record) {
        match r.finish(&out) {
            Ok(()) if !args.json => eprintln!("recorded the run to {}", path.display()),
            Ok(()) => {}
            Err(e) => {
                record_error.get_or_insert(e.to_string());
            }
        }
    }
    // A recording: the replay must reproduce the recorded estimates bit for bit.
    let replay = (!recorded_ticks.is_empty()).then(|| compare_replay(&recorded_ticks, &out.ticks));
    let mut verdict = verdict::of_run(&out);
    if let Some(r) = &replay {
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
    if args.json {
        let mut v = serde_json::to_value(&summary)?;
        v["calibration"] = serde_json::json!({
            "loaded": calibration,
            "x_source": source_name(out.hello.frame.calib_source),
            "lidar_bias_source": source_name(out.hello.frame.lidar_bias_source),
        });
        if let Some(r) = &replay {
            v["replay"] = serde_json::to_value(r)?;
        }
        v["verdict"] = verdict.json();
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", summary.human());
        let h = &out.hello.frame;
        println!(
            "  calibration: {calibration}; the firmware says X from {}, LiDAR bias table from {}",
            source_name(h.calib_source),
            source_name(h.lidar_bias_source)
        );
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
        print!("{}", verdict.human());
    }
    if verdict.exit_code() != 0 {
        eprintln!("error: {}", verdict.rules().join(", "));
        for f in &verdict.findings {
            eprintln!("  {f}");
        }
    }
    Ok(ExitCode::from(verdict.exit_code()))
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
