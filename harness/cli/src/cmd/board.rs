//! `hil board` and `hil record`: a flashed board (or a virtual one from
//! `hil sim --pty`) on a serial port, or the ESP8266 bridge over TCP:
//! decode its telemetry live, check every frame against the reference,
//! optionally record it as a vector.

use anyhow::{bail, Context, Result};
use poda_runner::live::{live_loop, LiveOptions, LiveSession, TickRecorder};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Where the board is and how long to listen (shared by `board` and `record`).
#[derive(clap::Args)]
pub struct Conn {
    /// The serial port (e.g. /dev/ttyACM0, or the path `hil sim --pty` printed).
    #[arg(long, value_name = "DEVICE", conflicts_with = "tcp", required_unless_present = "tcp")]
    port: Option<String>,
    /// The ESP8266 Wi-Fi bridge instead of a port: HOST:PORT.
    #[arg(long, value_name = "HOST:PORT")]
    tcp: Option<String>,
    /// Baud rate (the PODA firmware talks at 1000000).
    #[arg(long, default_value_t = 1_000_000)]
    baud: u32,
    /// Stop after this many seconds (default: until Ctrl-C or the port goes away).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Give up when no hello frame has come after this many seconds.
    #[arg(long, default_value_t = 5.0, value_name = "S")]
    hello_timeout: f64,
    /// Print one JSON object at the end instead of the human summary.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    conn: Conn,
    /// Also record the stream to this MCAP (a vector `hil run` replays).
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// Drive an injection build (`make INJECT=1`, a bare Mega) from this
    /// vector: one Inject frame per tick, in lock-step with its answers.
    #[arg(long, value_name = "VECTOR")]
    inject: Option<PathBuf>,
    /// Tick rate the injected samples are taken at.
    #[arg(long, default_value_t = 10, value_name = "HZ")]
    inject_hz: u32,
}

/// `hil record`: the same, with the recording required.
#[derive(clap::Args)]
pub struct RecordArgs {
    #[command(flatten)]
    conn: Conn,
    /// Where to write the recording.
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    output: PathBuf,
}

impl From<RecordArgs> for Args {
    fn from(r: RecordArgs) -> Self {
        Args { conn: r.conn, record: Some(r.output), inject: None, inject_hz: 10 }
    }
}

type Io = (Box<dyn std::io::Read + Send>, Box<dyn std::io::Write + Send>, String);

fn open(args: &Conn) -> Result<Io> {
    if let Some(addr) = &args.tcp {
        let stream = std::net::TcpStream::connect(addr).with_context(|| format!("connecting to {addr}"))?;
        stream.set_read_timeout(Some(Duration::from_millis(100)))?;
        let out = stream.try_clone()?;
        return Ok((Box::new(stream), Box::new(out), format!("tcp {addr}")));
    }
    let Some(port) = &args.port else { bail!("give --port DEVICE or --tcp HOST:PORT") };
    let p = serialport::new(port, args.baud)
        .timeout(Duration::from_millis(100))
        .open()
        .with_context(|| format!("opening serial port {port} at {} baud", args.baud))?;
    let out = p.try_clone().with_context(|| format!("opening {port} for writing"))?;
    Ok((p, Box::new(out), port.clone()))
}

pub fn main(args: Args) -> Result<ExitCode> {
    let (mut input, mut output, name) = open(&args.conn)?;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let s2 = stop.clone();
    let _ = ctrlc::set_handler(move || s2.store(true, std::sync::atomic::Ordering::Relaxed));
    let mut session = LiveSession::new();
    if let Some(path) = &args.record {
        let when = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
        session.record_to(
            TickRecorder::create(path, &format!("{name} (unix time {when})"))
                .with_context(|| format!("creating {}", path.display()))?,
        );
    }
    let opts = LiveOptions {
        name: name.clone(),
        duration: args.conn.duration.map(Duration::from_secs_f64),
        hello_timeout: Duration::from_secs_f64(args.conn.hello_timeout),
    };
    let tty = std::io::stderr().is_terminal() && !args.conn.json;
    let mut progress = |s: &LiveSession, t: f64| {
        if tty {
            eprint!("\r{}\x1b[K", s.status_line(t));
        }
    };
    let outcome = live_loop(
        &mut input,
        Some(&mut output),
        session,
        &opts,
        &|| stop.load(std::sync::atomic::Ordering::Relaxed),
        &mut progress,
    );
    if tty {
        eprintln!();
    }
    let outcome = outcome?;
    for n in &outcome.notes {
        eprintln!("{n}");
    }
    let stats = outcome.session.stats();
    let hello = outcome.session.hello().copied();
    let elapsed = outcome.elapsed.as_secs_f64();
    let report = outcome.session.finish().context("finishing the recording")?;
    if let Some(e) = &outcome.stream_error {
        eprintln!("error: {e}");
    }
    if args.conn.json {
        let v = serde_json::json!({
            "port": name,
            "seconds": elapsed,
            "firmware_version": hello.map(|h| h.fw_version_string()),
            "protocol_version": hello.map(|h| h.proto_version),
            "frames": stats.frames,
            "tick_frames": stats.tick_frames,
            "frames_per_second": if elapsed > 0.0 { stats.tick_frames as f64 / elapsed } else { 0.0 },
            "corrupt_frames": stats.corrupt_frames,
            "resets": stats.resets,
            "missing_ticks": stats.missing_ticks,
            "divergences": report.divergences,
            "ticks_checked": report.ticks_checked,
            "first_divergences": report.first.iter().take(10).collect::<Vec<_>>(),
            "check_errors": report.errors.iter().map(|e| e.to_string()).collect::<Vec<_>>(),
            "devices": poda_proto::dev::NAMES.iter().enumerate().map(|(i, n)| serde_json::json!({
                "name": n,
                "address": poda_proto::dev::ADDRESSES[i],
                "present": hello.is_some_and(|h| h.present & (1 << i) != 0),
                "healthy_ticks": stats.healthy_ticks[i],
            })).collect::<Vec<_>>(),
            "recording": args.record.as_ref().map(|p| p.display().to_string()),
            "stream_error": outcome.stream_error,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("poda-hil board: {name}, {elapsed:.1} s");
        if let Some(h) = hello {
            println!("  firmware {} (protocol {}), {} Hz tick", h.fw_version_string(), h.proto_version, h.tick_hz);
        }
        for (i, n) in poda_proto::dev::NAMES.iter().enumerate() {
            let present = hello.is_some_and(|h| h.present & (1 << i) != 0);
            println!(
                "    {n:<14} {:<8} healthy in {} of {} ticks",
                if present { "present" } else { "MISSING" },
                stats.healthy_ticks[i],
                stats.tick_frames
            );
        }
        println!(
            "  frames {} ({} ticks, {:.1}/s), corrupt {}, resets {}, missing ticks {}",
            stats.frames,
            stats.tick_frames,
            if elapsed > 0.0 { stats.tick_frames as f64 / elapsed } else { 0.0 },
            stats.corrupt_frames,
            stats.resets,
            stats.missing_ticks
        );
        if report.clean() {
            println!("  checker: {} ticks bit-exact against the reference", report.ticks_checked);
        } else {
            println!("  checker: {} DIVERGENT fields over {} ticks", report.divergences, report.ticks_checked);
            for d in report.first.iter().take(10) {
                println!("    {d}");
            }
            for e in &report.errors {
                println!("    {e}");
            }
        }
        if let Some(p) = &args.record {
            println!("  recorded to {}", p.display());
        }
    }
    if outcome.stream_error.is_some() {
        return Ok(ExitCode::from(2));
    }
    Ok(if report.clean() { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
