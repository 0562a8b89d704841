//! `hil calibrate accel|lidar`: the paper's bench procedures (Sections
//! 2.2–2.3) on a board — the simulated one on a vector, or a real one over
//! `--port` — with the result stored in the firmware's configuration and
//! its EEPROM.
//!
//! - `accel`: the host sends StartCalibration; the firmware averages the
//!   six static orientations, solves Eq. (3) for X, uses it and stores it in
//!   EEPROM, and reports it (CalResult).
//! - `lidar`: from the raw LIDAR readings in the tick frames at each static
//!   station (the vector's truth, or distances measured by tape in a TOML
//!   file), the bias table (mean reading − distance, at most 16 points) is
//!   sent with SetConfig; the firmware uses it and stores it in EEPROM.

use anyhow::{bail, Context, Result};
use poda_proto::{dev, Config, Frame, StartCalibration};
use poda_runner::vector::VectorSource;
use poda_runner::{eeprom, run, RunConfig, RunOutput, SampleSource};
use poda_vectors::calibration::{self as cal, Station};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand)]
enum What {
    /// Six-position accelerometer calibration (Eq. 3): X, used and stored in EEPROM by the firmware.
    #[command(
        after_help = "Examples:\n  hil calibrate accel vectors/six-position.mcap --eeprom board.eeprom\n  hil calibrate accel --port /dev/ttyACM0 --n 100"
    )]
    Accel(AccelArgs),
    /// LiDAR bias table from static stations: sent with SetConfig, stored in EEPROM by the firmware.
    #[command(
        after_help = "Examples:\n  hil calibrate lidar vectors/lidar-static.mcap --eeprom board.eeprom\n  hil calibrate lidar --port /dev/ttyACM0 --stations stations.toml --dwell 20"
    )]
    Lidar(LidarArgs),
}

#[derive(clap::Args)]
pub(crate) struct Board {
    /// A vector (MCAP: a six-position / lidar-static vector, or a recorded
    /// run) for the simulated board; without it, --port.
    #[arg(required_unless_present = "port")]
    vector: Option<PathBuf>,
    /// The board's EEPROM image (simulated board): loaded at power-up (a new
    /// board if it does not exist yet) and saved with the calibration.
    #[arg(long, value_name = "FILE", conflicts_with = "port")]
    eeprom: Option<PathBuf>,
    /// A real board on this serial port (the firmware stores the result in its own EEPROM).
    #[arg(long, value_name = "DEVICE")]
    port: Option<String>,
    /// Baud rate of the board's serial line.
    #[arg(long, default_value_t = 1_000_000)]
    baud: u32,
    // The simulated board's firmware (--tick-hz, --elf).
    #[command(flatten)]
    firmware: super::FirmwareArgs,
    /// Print one JSON object instead of the human report.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct AccelArgs {
    #[command(flatten)]
    board: Board,
    /// Samples averaged per position.
    #[arg(long, default_value_t = cal::CAL6_N)]
    n: u16,
    /// Samples an orientation must hold before they count.
    #[arg(long, default_value_t = cal::CAL6_SETTLE)]
    settle: u16,
}

#[derive(clap::Args)]
struct LidarArgs {
    #[command(flatten)]
    board: Board,
    /// Station distances measured by tape (TOML, `[[station]] distance_m = …`);
    /// without it, the vector's truth.
    #[arg(long, value_name = "FILE")]
    stations: Option<PathBuf>,
    /// Seconds of readings per station on a real board (after a 1 s settle).
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    dwell: f64,
}

pub fn main(args: Args) -> Result<ExitCode> {
    match args.what {
        What::Accel(a) => match &a.board.port {
            Some(port) => crate::cmd::calibrate_port::accel(port, &a.board, a.n, a.settle),
            None => accel_sim(&a),
        },
        What::Lidar(a) => {
            let stations = match &a.stations {
                Some(p) => Some(read_stations(p)?),
                None => None,
            };
            match &a.board.port {
                Some(port) => {
                    let Some(st) = stations else {
                        bail!("hil calibrate lidar --port needs --stations FILE: the distances you measured by tape")
                    };
                    crate::cmd::calibrate_port::lidar(port, &a.board, &st, a.dwell)
                }
                None => lidar_sim(&a, stations.as_deref()),
            }
        }
    }
}

impl Board {
    pub(crate) fn baud(&self) -> u32 {
        self.baud
    }
    pub(crate) fn json(&self) -> bool {
        self.json
    }
    fn elf(&self) -> Result<PathBuf> {
        self.firmware.elf()
    }
    fn vector(&self) -> Result<VectorSource> {
        let p = self.vector.as_ref().context("a vector (or --port) is needed")?;
        Ok(VectorSource::open(p)?)
    }
    fn power_up_eeprom(&self) -> Result<Option<Vec<u8>>> {
        Ok(match &self.eeprom {
            Some(p) => eeprom::read_file(p)?,
            None => None,
        })
    }
    fn save_eeprom(&self, image: &[u8]) -> Result<String> {
        Ok(match &self.eeprom {
            Some(p) => {
                eeprom::write_file(p, image)?;
                format!("saved the board's EEPROM to {}", p.display())
            }
            None => "the simulated board's EEPROM was not kept (no --eeprom FILE)".into(),
        })
    }
}

fn run_on(board: &Board, source: &VectorSource, commands: Vec<(u64, Frame)>, ee: Option<Vec<u8>>) -> Result<RunOutput> {
    let duration_ns = match source.time_origin() {
        poda_runner::source::TimeOrigin::Hello => source.duration_ns() + 1_000_000_000,
        poda_runner::source::TimeOrigin::Reset => source.duration_ns(),
    };
    let mut config = RunConfig::new(board.elf()?, duration_ns);
    config.eeprom = ee;
    config.commands = commands;
    let out = run(&config, source).with_context(|| format!("running {} on {}", config.elf.display(), source.name()))?;
    if !out.check.clean() {
        bail!(
            "the firmware diverged from the reference during the calibration run ({} divergences; first: {:?}): not storing a result",
            out.check.divergences,
            out.check.first.first()
        );
    }
    Ok(out)
}

/// Prints X as its 3×4 matrix.
pub(crate) fn print_x(x: &[f32; 12]) {
    println!("  X (Eq. 2, raw counts -> g), rows x y z, columns a_x a_y a_z 1:");
    for i in 0..3 {
        println!("    [{:>13.6e} {:>13.6e} {:>13.6e} {:>13.6e}]", x[4 * i], x[4 * i + 1], x[4 * i + 2], x[4 * i + 3]);
    }
}

/// |X u| − 1 g at each position's mean, mg: how well X maps each position to 1 g.
pub(crate) fn residuals_mg(r: &poda_proto::CalResult) -> [f64; 6] {
    let mut out = [0.0; 6];
    for (p, o) in out.iter_mut().enumerate() {
        let u: Vec<f64> = (0..3).map(|j| f64::from(r.sums[3 * p + j]) / f64::from(r.n.max(1))).collect();
        let a: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| f64::from(r.x[4 * i + j]) * u[j]).sum::<f64>() + f64::from(r.x[4 * i + 3]))
            .collect();
        *o = ((a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt() - 1.0) * 1000.0;
    }
    out
}

pub(crate) const POSITION_NAMES: [&str; 6] = ["+x", "-x", "+y", "-y", "+z", "-z"];

fn accel_sim(a: &AccelArgs) -> Result<ExitCode> {
    let source = a.board.vector()?;
    let start = Frame::StartCalibration(StartCalibration { n: a.n, settle: a.settle });
    let out = run_on(&a.board, &source, vec![(0, start)], a.board.power_up_eeprom()?)?;
    let result = out.frames.iter().find_map(|f| if let Frame::CalResult(r) = &f.frame { Some(r) } else { None });
    let Some(r) = result else {
        // Say which positions fell short: the reference's calib6 on the ticks' raw counts.
        let samples = out.ticks.iter().filter(|t| t.frame.health & dev::ACCEL != 0).map(|t| t.frame.accel);
        let why = match cal::six_position(samples, a.n, a.settle) {
            Err(e) => e.to_string(),
            Ok(_) => "the run ended before the firmware reported".into(),
        };
        bail!("{}: no calibration result from the firmware: {why}", source.path.display());
    };
    if r.ok != 1 {
        bail!("{}: the firmware found Eq. (3) singular (the six positions are not distinct)", source.path.display());
    }
    let stored = eeprom::decode(&out.eeprom);
    if stored.x.map(|x| x.map(f32::to_bits)) != Some(r.x.map(f32::to_bits)) {
        bail!("the firmware reported X but its EEPROM does not hold it");
    }
    let saved = a.board.save_eeprom(&out.eeprom)?;
    let res = residuals_mg(r);
    if a.board.json {
        let v = serde_json::json!({
            "x": r.x, "n": r.n, "positions": POSITION_NAMES, "residual_mg": res,
            "checked_bit_exact": out.check.calibrations_checked, "eeprom": a.board.eeprom,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("six-position calibration on {}", source.name());
        print_x(&r.x);
        println!("  |X u| - 1 g at each position (mg):");
        for (name, e) in POSITION_NAMES.iter().zip(res) {
            println!("    {name} up: {e:+.2}");
        }
        println!(
            "  equal to the reference's calib6 bit for bit ({} calibration checked); the firmware uses X and stored it in EEPROM",
            out.check.calibrations_checked
        );
        println!("  {saved}");
    }
    Ok(ExitCode::SUCCESS)
}

/// A station file: `[[station]]` tables with `distance_m` (or `distance_cm`),
/// optionally `from_s`/`to_s` (seconds from the first tick) when the vector has no truth.
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct StationFile {
    station: Vec<StationEntry>,
}

#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct StationEntry {
    distance_m: Option<f64>,
    distance_cm: Option<f64>,
    pub(crate) from_s: Option<f64>,
    pub(crate) to_s: Option<f64>,
}

impl StationEntry {
    pub(crate) fn distance(&self) -> f64 {
        self.distance_m.or(self.distance_cm.map(|c| c / 100.0)).unwrap_or(0.0)
    }
}

fn read_stations(path: &Path) -> Result<Vec<StationEntry>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let f: StationFile = toml::from_str(&text).with_context(|| format!("{}: not a station file", path.display()))?;
    if f.station.is_empty() {
        bail!("{}: no [[station]] entries", path.display());
    }
    for (k, s) in f.station.iter().enumerate() {
        let where_ = || format!("{}: station {}", path.display(), k + 1);
        match (s.distance_m, s.distance_cm) {
            (Some(_), Some(_)) => bail!("{}: give distance_m or distance_cm, not both", where_()),
            (None, None) => bail!("{}: no distance_m (or distance_cm)", where_()),
            _ => {}
        }
        let d = s.distance();
        if !(d.is_finite() && d > 0.0 && d < 40.0) {
            bail!("{}: distance {d} m is not between 0 and 40 m", where_());
        }
        match (s.from_s, s.to_s) {
            (Some(a), Some(b)) if !(a.is_finite() && b.is_finite() && a >= 0.0 && b > a) => {
                bail!("{}: from_s = {a}, to_s = {b}: need 0 <= from_s < to_s", where_())
            }
            (Some(_), None) | (None, Some(_)) => bail!("{}: give both from_s and to_s, or neither", where_()),
            _ => {}
        }
    }
    Ok(f.station)
}

/// The stations of a simulated run: timed by the vector's truth (or the
/// file's from_s/to_s), distances from the truth or the file.
fn stations_for(source: &VectorSource, file: Option<&[StationEntry]>, first_tick_ns: u64) -> Result<Vec<Station>> {
    let path = source.path.display();
    let from_truth = cal::stations_from_truth(&source.vector.truth);
    let Some(file) = file else {
        if source.vector.truth.is_empty() {
            bail!("{path} has no truth: give the station distances (and times) with --stations FILE");
        }
        if from_truth.is_empty() {
            bail!(
                "{path}: no static stations in the truth (the LIDAR still at one range for {} s or more)",
                cal::MIN_STATION_S
            );
        }
        return Ok(from_truth);
    };
    let timed = file.iter().all(|s| s.from_s.is_some());
    if timed {
        return Ok(file
            .iter()
            .map(|s| Station {
                t0_ns: first_tick_ns + (s.from_s.unwrap_or(0.0) * 1e9) as u64,
                t1_ns: first_tick_ns + (s.to_s.unwrap_or(0.0) * 1e9) as u64,
                distance_m: s.distance(),
            })
            .collect());
    }
    if from_truth.len() != file.len() {
        bail!(
            "{path}: the truth has {} static stations, the station file {} (give from_s/to_s for each station to time them yourself)",
            from_truth.len(),
            file.len()
        );
    }
    Ok(from_truth.iter().zip(file).map(|(t, s)| Station { distance_m: s.distance(), ..*t }).collect())
}

/// The board's configuration with the LiDAR bias table replaced.
pub(crate) fn with_table(c: &Config, table: &[[f32; 2]]) -> Config {
    let mut c = *c;
    c.lidar_bias_n = table.len() as u8;
    c.lidar_bias_at_m = [0.0; 16];
    c.lidar_bias_m = [0.0; 16];
    for (i, [r, b]) in table.iter().enumerate() {
        c.lidar_bias_at_m[i] = *r;
        c.lidar_bias_m[i] = *b;
    }
    c
}

pub(crate) fn table_of(c: &Config) -> Vec<[f32; 2]> {
    (0..usize::from(c.lidar_bias_n).min(16)).map(|i| [c.lidar_bias_at_m[i], c.lidar_bias_m[i]]).collect()
}

/// Prints the stations and the table.
pub(crate) fn print_lidar(stations: &[(f64, f64, usize)], table: &[[f32; 2]]) {
    println!("  station  distance  mean reading  bias   readings");
    for (k, (d, m, n)) in stations.iter().enumerate() {
        println!("  {:>7}  {:>6.1} cm  {:>9.2} cm  {:>+5.2} cm  {n}", k + 1, d * 100.0, m * 100.0, (m - d) * 100.0);
    }
    println!("  bias table sent to the firmware ({} points): reading cm -> bias cm", table.len());
    for [r, b] in table {
        println!("    {:>7.2} -> {:+.2}", r * 100.0, b * 100.0);
    }
}

fn lidar_sim(a: &LidarArgs, file: Option<&[StationEntry]>) -> Result<ExitCode> {
    let source = a.board.vector()?;
    // A station file that cannot fit the vector is an error before the run,
    // not after minutes of it (the stations' times wait for the first tick).
    stations_for(&source, file, 0)?;
    let out = run_on(&a.board, &source, Vec::new(), a.board.power_up_eeprom()?)?;
    let first_tick = out.ticks.first().map_or(0, |t| t.t_ns);
    let stations = stations_for(&source, file, first_tick)?;
    let readings: Vec<(u64, u16)> =
        out.ticks.iter().filter(|t| t.frame.health & dev::LIDAR != 0).map(|t| (t.t_ns, t.frame.lidar_cm)).collect();
    let means = cal::station_means(&readings, &stations).with_context(|| source.path.display().to_string())?;
    let pairs: Vec<(f64, f64)> = means.iter().zip(&stations).map(|(m, s)| (*m, s.distance_m)).collect();
    let table = cal::lidar_table(&pairs)?;
    let Some(current) =
        out.frames.iter().rev().find_map(|f| if let Frame::Config(c) = &f.frame { Some(*c) } else { None })
    else {
        bail!("the firmware sent no configuration frame");
    };
    // A second power-up of the same board: the table goes in with SetConfig;
    // the firmware uses it and stores it in EEPROM.
    let set = with_table(&current, &table);
    let config_out = {
        let mut config = RunConfig::new(a.board.elf()?, 1_500_000_000);
        config.eeprom = Some(out.eeprom.clone());
        config.commands = vec![(0, Frame::SetConfig(set))];
        run(&config, &source).context("sending the table to the firmware")?
    };
    let echoed = config_out
        .frames
        .iter()
        .filter_map(|f| if let Frame::Config(c) = &f.frame { Some(c) } else { None })
        .nth(1)
        .context("the firmware did not confirm the new configuration (rejected?)")?;
    let bits = |t: &[[f32; 2]]| t.iter().map(|p| p.map(f32::to_bits)).collect::<Vec<_>>();
    if bits(&table_of(echoed)) != bits(&table) {
        bail!("the firmware's configuration does not hold the table sent");
    }
    let stored = eeprom::decode(&config_out.eeprom).lidar_bias.map(|t| t.points());
    let want: Vec<(f32, f32)> = table.iter().map(|p| (p[0], p[1])).collect();
    if stored.as_ref().map(|s| s.iter().map(|(a, b)| (a.to_bits(), b.to_bits())).collect::<Vec<_>>())
        != Some(want.iter().map(|(a, b)| (a.to_bits(), b.to_bits())).collect())
    {
        bail!("the firmware did not store the table in its EEPROM");
    }
    let saved = a.board.save_eeprom(&config_out.eeprom)?;
    let counts: Vec<usize> = stations
        .iter()
        .map(|s| {
            let from = s.t0_ns + (cal::STATION_SETTLE_S * 1e9) as u64;
            readings.iter().filter(|(t, c)| *t >= from && *t <= s.t1_ns && *c != cal::LIDAR_INVALID_CM).count()
        })
        .collect();
    let rows: Vec<(f64, f64, usize)> =
        stations.iter().zip(&means).zip(&counts).map(|((s, m), n)| (s.distance_m, *m, *n)).collect();
    if a.board.json {
        let v = serde_json::json!({
            "stations": rows.iter().map(|(d, m, n)| serde_json::json!({"distance_m": d, "mean_reading_m": m, "bias_m": m - d, "readings": n})).collect::<Vec<_>>(),
            "lidar_bias": table, "eeprom": a.board.eeprom,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("LiDAR bias calibration on {} ({} stations)", source.name(), stations.len());
        print_lidar(&rows, &table);
        println!("  the firmware uses the table and stored it in EEPROM");
        println!("  {saved}");
    }
    Ok(ExitCode::SUCCESS)
}
