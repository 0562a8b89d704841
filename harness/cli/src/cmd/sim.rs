//! `hil sim`: a virtual board. The PODA firmware (or any ELF) runs under
//! simavr against the emulated sensors, with USART0 on a pseudo-terminal
//! (its path printed) or streamed raw to a file or stdout, at a real board's
//! pace, so any serial tool talks to it as to a real board.

use anyhow::{bail, Context, Result};
use poda_runner::bridge::{serve, BridgeConfig, DropFrames};
use poda_runner::synthetic::builtin_hover;
use poda_runner::vector::VectorSource;
use poda_runner::{firmware, SampleSource};
use serialport::SerialPort;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

#[derive(clap::Args)]
pub struct Args {
    /// A vector (MCAP) for the emulated sensors; without one, the built-in hover at 1.2 m (as `hil run`).
    vector: Option<PathBuf>,
    /// The firmware to run (default: the PODA firmware at --tick-hz).
    #[arg(long, value_name = "PATH")]
    elf: Option<PathBuf>,
    #[arg(long, default_value_t = 10, value_name = "HZ")]
    tick_hz: u32,
    /// USART0 on a new pseudo-terminal; its path is printed on stdout.
    #[arg(long, conflicts_with = "uart_out", required_unless_present = "uart_out")]
    pty: bool,
    /// USART0 output streamed raw to FILE, or `-` for stdout.
    #[arg(long, value_name = "FILE|-")]
    uart_out: Option<String>,
    /// Virtual seconds per wall second (1 = a real board; 0 = as fast as the reader takes it).
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    speed: f64,
    /// Stop after this many virtual seconds (default: the vector's length, or 600 s of hover).
    #[arg(long, value_name = "S", value_parser = crate::cmd::seconds, allow_hyphen_values = true)]
    duration: Option<f64>,
    /// The board's EEPROM image (4096 bytes): loaded at power-up (a new,
    /// erased board if the file does not exist yet) and saved when the
    /// virtual board stops, as a real board keeps its EEPROM.
    #[arg(long, value_name = "FILE")]
    eeprom: Option<PathBuf>,
    /// Without --eeprom, a vector's board (the built-in hover's too) boots with the vector's
    /// calibration in its EEPROM; this boots a fresh board instead.
    #[arg(long)]
    uncalibrated: bool,
    /// A lossy line: drop every N-th frame the board sends, whole (N ≥ 2), as a
    /// Wi-Fi bridge that loses packets does; for trying `hil board`'s resume
    /// after gaps (docs/architecture.md).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(2..))]
    drop_every: Option<u64>,
    /// A lossy line that loses the K-th frame the board sends (from 1: the
    /// first hello is 1, its Config frame 2), whole. Repeatable; with or
    /// without --drop-every.
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u64).range(1..))]
    drop_frame: Vec<u64>,
    /// Also stream what the board sends, decoded and checked, to Foxglove:
    /// a Foxglove WebSocket server on ADDR (default 127.0.0.1:8765; port 0
    /// picks a free one; the URL is printed on stderr). docs/foxglove.md.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = poda_runner::live_view::DEFAULT_ADDR)]
    live: Option<String>,
}

/// The board's output, also decoded and checked by a session that feeds the
/// live view, at the moment it is written (before a lossy line drops any).
struct LiveTee<'a> {
    inner: &'a mut dyn Write,
    session: poda_runner::session::Session,
    started: std::time::Instant,
}

impl Write for LiveTee<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.session.push(&buf[..n], self.started.elapsed().as_nanos() as u64);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Serves the board on `out`, through a lossy line and a live view when asked.
fn serve_on(
    args: &Args,
    config: &BridgeConfig,
    source: &VectorSource,
    out: &mut dyn Write,
    input: Option<&mut dyn std::io::Read>,
    stop: &dyn Fn() -> bool,
) -> Result<poda_runner::bridge::BridgeEnd> {
    let mut lossy;
    let line: &mut dyn Write = if args.drop_every.is_some() || !args.drop_frame.is_empty() {
        lossy = DropFrames::new(out, args.drop_every.unwrap_or(0)).and_frames(&args.drop_frame);
        &mut lossy
    } else {
        out
    };
    let end = match &args.live {
        Some(addr) => {
            let mut session = poda_runner::session::Session::new();
            let world = source.vector.meta.world();
            let view =
                poda_runner::live_view::LiveView::start(addr, "hil sim", Some((source.vector.truth.clone(), &world)))?;
            crate::cmd::live_view_started(&view);
            session.publish_to(Box::new(view));
            let mut tee = LiveTee { inner: line, session, started: std::time::Instant::now() };
            serve(config, source, &mut tee, input, stop)?
        }
        None => serve(config, source, line, input, stop)?,
    };
    Ok(end)
}

pub fn main(args: Args) -> Result<ExitCode> {
    // 0 is "as fast as the reader takes it"; otherwise at least one
    // thousandth of real time (slower would hold a tick for minutes).
    if !(args.speed.is_finite() && (args.speed == 0.0 || (1e-3..=1e6).contains(&args.speed))) {
        bail!("--speed must be 0 (as fast as possible) or between 0.001 and 1000000 virtual seconds per wall second, got {}", args.speed);
    }
    let elf = match &args.elf {
        Some(p) => p.clone(),
        None => firmware::prebuilt(args.tick_hz)
            .with_context(|| format!("no prebuilt firmware at {} Hz (have 10, 100 and 250)", args.tick_hz))?,
    };
    // The built-in hover is a vector like any other (the one `hil run` uses):
    // its tracks are made up front, ten minutes unless asked for more.
    let source = match &args.vector {
        Some(p) => VectorSource::open(p)?,
        None => builtin_hover(1.2, args.duration.unwrap_or(600.0), 1)?,
    };
    let calibration = source.calibration().filter(|_| !args.uncalibrated);
    let default_len = Some(source.duration_ns());
    let eeprom = match &args.eeprom {
        Some(p) => poda_runner::eeprom::read_file(p)?,
        None => calibration.as_ref().map(poda_runner::eeprom::calibration_image),
    };
    let config = BridgeConfig {
        elf,
        duration_ns: args.duration.map(|d| (d * 1e9) as u64).or(default_len),
        speed: args.speed,
        eeprom,
    };
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let _ = ctrlc::set_handler(move || s2.store(true, Ordering::Relaxed));
    let should_stop = || stop.load(Ordering::Relaxed);
    let end = if args.pty {
        let (mut master, slave) = serialport::TTYPort::pair().context("creating a pseudo-terminal")?;
        let path = slave.name().unwrap_or_default();
        println!("{path}");
        std::io::stdout().flush().ok();
        eprintln!("virtual board on {path} (Ctrl-C to stop)");
        let mut input = master.try_clone_native().context("cloning the pty")?;
        input.set_timeout(Duration::from_millis(0)).ok();
        master.set_timeout(Duration::from_millis(100)).ok();
        let end = serve_on(&args, &config, &source, &mut master, Some(&mut input), &should_stop);
        drop(slave);
        end?
    } else {
        let mut out: Box<dyn Write> = match args.uart_out.as_deref() {
            Some("-") | None => Box::new(std::io::stdout().lock()),
            Some(file) => Box::new(std::fs::File::create(file).with_context(|| format!("creating {file}"))?),
        };
        serve_on(&args, &config, &source, &mut out, None, &should_stop)?
    };
    if let Some(p) = &args.eeprom {
        poda_runner::eeprom::write_file(p, &end.eeprom)?;
        eprintln!("saved the board's EEPROM to {}", p.display());
    }
    eprintln!(
        "virtual board stopped after {:.1} s of virtual time ({} bytes out, {} in){}",
        end.virtual_ns as f64 / 1e9,
        end.bytes_out,
        end.bytes_in,
        if end.output_closed { ", the output was closed" } else { "" }
    );
    Ok(ExitCode::SUCCESS)
}
