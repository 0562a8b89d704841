//! `hil board` and `hil record`: a flashed board (or a virtual one from
//! `hil sim --pty`) on a serial port, or the ESP8266 bridge over TCP:
//! decode its telemetry live, check every frame against the reference,
//! optionally record it as a vector.

use anyhow::{bail, Context, Result};
use poda_runner::checker::CheckReport;
use poda_runner::inject::{frames, inject_loop};
use poda_runner::live::{
    self, live_loop, Input, LiveError, LiveOptions, LiveOutcome, LiveSession, LiveStats, Output, TickRecorder,
};
use poda_runner::vector::VectorSource;
use poda_runner::verdict::{self, rule, Verdict};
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
    #[arg(long, value_name = "S", value_parser = crate::cmd::seconds, allow_hyphen_values = true)]
    duration: Option<f64>,
    /// Give up when no hello frame has come after this many seconds.
    #[arg(long, default_value_t = 5.0, value_name = "S", value_parser = crate::cmd::seconds, allow_hyphen_values = true)]
    hello_timeout: f64,
    /// Print one JSON object at the end instead of the human summary.
    #[arg(long)]
    json: bool,
    /// Accept lost frames the check resumed from: with it, ticks missing
    /// from the sequence are not a finding when every gap was followed by a
    /// State frame the check resumed from (each gap is still reported).
    /// Without it, any lost tick makes the verdict exit 1.
    #[arg(long)]
    allow_gaps: bool,
    /// Stream every decoded frame, the estimate's pose and the check's
    /// counters to Foxglove as they come: a Foxglove WebSocket server
    /// (foxglove.sdk.v1) on ADDR (default 127.0.0.1:8765; port 0 picks
    /// a free one; the URL is printed on stderr). docs/foxglove.md.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = poda_runner::live_view::DEFAULT_ADDR)]
    live: Option<String>,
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
    #[arg(long, default_value_t = 10, value_name = "HZ", value_parser = clap::value_parser!(u32).range(1..=1000))]
    inject_hz: u32,
    /// Never ask the board to reset (a board in flight): one running when
    /// the port opened is asked for its hello (GetConfig) and joined as it
    /// runs, again every 1.5 s while none comes; without a hello by
    /// --hello-timeout the session ends with that error. Not with --record
    /// (a recording starts at a boot) or --inject.
    #[arg(long, conflicts_with_all = ["record", "inject"])]
    no_reset: bool,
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
        Args { conn: r.conn, record: Some(r.output), inject: None, inject_hz: 10, no_reset: false }
    }
}

/// The board's byte streams: tokio-serial for a port, a tokio TCP socket
/// for the bridge, each split into its reading and writing halves.
struct Io {
    input: Box<Input<'static>>,
    output: Box<Output<'static>>,
    name: String,
}

/// How long a TCP connection to the bridge may take.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(10);

/// Opens the port or connects to the bridge (inside the runtime).
async fn open(args: &Conn) -> Result<Io> {
    if let Some(addr) = &args.tcp {
        let connect = tokio::time::timeout(CONNECT_TIMEOUT, tokio::net::TcpStream::connect(addr));
        let stream = match connect.await {
            Ok(r) => r.with_context(|| format!("connecting to {addr}"))?,
            Err(_) => bail!(
                "connecting to {addr}: no answer in {} s (is the bridge powered and on this network?)",
                CONNECT_TIMEOUT.as_secs()
            ),
        };
        stream.set_nodelay(true).ok();
        let (r, w) = stream.into_split();
        return Ok(Io { input: Box::new(r), output: Box::new(w), name: format!("tcp {addr}") });
    }
    let Some(port) = &args.port else { bail!("give --port DEVICE or --tcp HOST:PORT") };
    let p = live::open_serial(port, args.baud)
        .with_context(|| format!("opening serial port {port} at {} baud", args.baud))?;
    let (r, w) = tokio::io::split(p);
    Ok(Io { input: Box::new(r), output: Box::new(w), name: port.clone() })
}

/// The vector's samples as Inject frames, one per tick at `hz`, for the
/// vector's length (or `--duration`).
fn injects(path: &std::path::Path, hz: u32, duration: Option<f64>) -> Result<Vec<poda_proto::Inject>> {
    use poda_runner::SampleSource;
    let v = VectorSource::open(path)?;
    let tracks = v.tracks()?;
    let len_s = v.duration_ns() as f64 / 1e9;
    let secs = duration.map_or(len_s, |d| d.min(len_s));
    let n = (secs * f64::from(hz)).floor() as usize;
    if n == 0 {
        bail!("{}: the vector is {len_s:.3} s long: not one tick at {hz} Hz to inject", path.display());
    }
    Ok(frames(&tracks, hz, n))
}

pub fn main(args: Args) -> Result<ExitCode> {
    if let Some(path) = &args.record {
        let inputs: Vec<&std::path::Path> = args.inject.iter().map(|p| p.as_path()).collect();
        crate::cmd::check_output_path(path, &inputs)?;
    }
    let injects = match &args.inject {
        Some(path) => Some(injects(path, args.inject_hz, args.conn.duration)?),
        None => None,
    };
    // The handler first: a Ctrl-C while connecting ends the session with its verdict.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let s2 = stop.clone();
    let _ = ctrlc::set_handler(move || s2.store(true, std::sync::atomic::Ordering::Relaxed));
    let should_stop = || stop.load(std::sync::atomic::Ordering::Relaxed);
    let rt = live::runtime().context("starting the tokio runtime")?;
    let tty = std::io::stderr().is_terminal() && !args.conn.json;
    let mut progress = |s: &LiveSession, t: f64| {
        if tty {
            eprint!("\r{}\x1b[K", s.status_line(t));
        }
    };
    let (outcome, opts) = rt.block_on(async {
        let Io { mut input, mut output, name } = open(&args.conn).await?;
        let session = session(&args, &name).await?;
        let opts = LiveOptions {
            name: name.clone(),
            duration: args.conn.duration.map(Duration::from_secs_f64),
            hello_timeout: Duration::from_secs_f64(args.conn.hello_timeout),
            // A recording starts at a boot (its replay boots the firmware):
            // a running board is reset for it, and joined otherwise.
            join: args.record.is_none(),
            reset: !args.no_reset,
        };
        let outcome = match &injects {
            Some(injects) => inject_loop(&mut *input, &mut *output, session, injects, &opts, &should_stop).await,
            None => live_loop(&mut *input, Some(&mut *output), session, &opts, &should_stop, &mut progress).await,
        };
        anyhow::Ok((outcome, opts))
    })?;
    if tty {
        eprintln!();
    }
    let outcome = match outcome {
        Ok(o) => o,
        Err(e @ LiveError::NoHello { .. }) => return no_hello_verdict(&e, args.conn.json),
        Err(e) => return Err(e.into()),
    };
    for n in &outcome.notes {
        eprintln!("{n}");
    }
    let mut verdict = verdict::of_live(&outcome, injects.is_none());
    gap_verdict(&mut verdict, &outcome, args.conn.allow_gaps);
    if let Some(injects) = &injects {
        let interrupted = should_stop() || opts.duration.is_some();
        few_answers(&mut verdict, &outcome, injects.len(), interrupted);
    }
    let ended = Ended::of(outcome, &mut verdict);
    if args.conn.json {
        print_json(&args, &ended, &verdict, injects.as_ref().map(Vec::len))?;
    } else {
        print_human(&args, &ended, &verdict);
    }
    if verdict.exit_code() != 0 {
        eprintln!("error: {}", verdict.rules().join(", "));
        for f in &verdict.findings {
            eprintln!("  {f}");
        }
    }
    Ok(ExitCode::from(verdict.exit_code()))
}

/// The live session, recording to `--record` if asked, streaming to a live
/// view on the board path's runtime if `--live`.
async fn session(args: &Args, name: &str) -> Result<LiveSession> {
    let mut session = LiveSession::new();
    if let Some(path) = &args.record {
        let when = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
        session.record_to(
            TickRecorder::create(path, &format!("{name} (unix time {when})"))
                .with_context(|| format!("creating {}", path.display()))?,
        );
    }
    if let Some(addr) = &args.conn.live {
        let view = poda_runner::live_view::LiveView::start_async(addr, name).await?;
        crate::cmd::live_view_started(&view);
        session.publish_to(Box::new(view));
    }
    Ok(session)
}

/// An injection session must see every inject answered, unless it was
/// cut short (Ctrl-C, `--duration`, the stream failed).
fn few_answers(verdict: &mut Verdict, outcome: &LiveOutcome, injected: usize, interrupted: bool) {
    let got = outcome.session.stats().tick_frames;
    if outcome.stream_error.is_none() && !interrupted && got < injected as u64 {
        verdict.finding(
            rule::FEW_TICKS,
            format!("{}: {got} ticks answered of {injected} injected", outcome.name),
            serde_json::json!({"ticks": got, "injected": injected}),
        );
    }
}

/// Gaps (docs/architecture.md, "Resuming after lost frames"): ticks
/// missing from the sequence are a finding (exit 1) unless `--allow-gaps`
/// and the check resumed after every gap (the session's count of missing
/// ticks since the hello all in the checker's gaps, none out of order). A
/// gap not resumed is a finding whatever the flag says. So is a boot whose
/// Config frame was lost, unless `--allow-gaps` and checking started again
/// after it (the session asked the board to reset).
fn gap_verdict(verdict: &mut Verdict, outcome: &LiveOutcome, allow: bool) {
    let (report, s) = (outcome.session.check(), outcome.session.stats());
    if allow && report.lost_configs.iter().all(|l| l.recovered) {
        verdict.findings.retain(|f| f.data.get(verdict::LOST_CONFIG).is_none());
    }
    if !report.gaps_resumed() {
        for g in report.unresumed_gaps() {
            verdict.finding(
                rule::UNCHECKABLE,
                format!("{}: {g}", outcome.name),
                serde_json::to_value(g).unwrap_or_default(),
            );
        }
    } else if allow && s.out_of_order_ticks == 0 && report.ticks_lost == s.missing_ticks - s.missing_before_hello {
        verdict.findings.retain(|f| f.rule != rule::MISSING_TICKS);
    }
}

/// A finished session, for the report.
struct Ended {
    name: String,
    elapsed: f64,
    stats: LiveStats,
    hello: Option<poda_proto::Hello>,
    report: CheckReport,
    stream_error: Option<String>,
}

impl Ended {
    /// Ends the session (and its recording: a failure to finish it is a finding).
    fn of(outcome: LiveOutcome, verdict: &mut Verdict) -> Self {
        let stats = outcome.session.stats();
        let hello = outcome.session.hello().copied();
        let report = match outcome.session.finish() {
            Ok(r) => r,
            Err(e) => {
                verdict.could_not_run(rule::RECORDING, format!("finishing the recording: {e}"), serde_json::json!({}));
                CheckReport::default()
            }
        };
        Ended {
            name: outcome.name,
            elapsed: outcome.elapsed.as_secs_f64(),
            stats,
            hello,
            report,
            stream_error: outcome.stream_error,
        }
    }

    fn fps(&self) -> f64 {
        if self.elapsed > 0.0 {
            self.stats.tick_frames as f64 / self.elapsed
        } else {
            0.0
        }
    }

    fn present(&self, i: usize) -> bool {
        self.hello.is_some_and(|h| h.present & (1 << i) != 0)
    }
}

/// `--json`: one object.
fn print_json(args: &Args, e: &Ended, verdict: &Verdict, injected: Option<usize>) -> Result<()> {
    let (stats, report, hello) = (&e.stats, &e.report, e.hello);
    let v = serde_json::json!({
        "port": e.name,
        "seconds": e.elapsed,
        "firmware_version": hello.map(|h| h.fw_version_string()),
        "protocol_version": hello.map(|h| h.proto_version),
        "frames": stats.frames,
        "tick_frames": stats.tick_frames,
        "frames_per_second": e.fps(),
        "corrupt_frames": stats.corrupt_frames,
        "resets": stats.resets,
        "joined_at": stats.joined_at,
        "missing_ticks": stats.missing_ticks,
        "missing_before_hello": stats.missing_before_hello,
        "divergences": report.divergences,
        "ticks_received": report.ticks_received,
        "ticks_checked": report.ticks_checked,
        "ticks_unchecked": report.ticks_unchecked,
        "ticks_lost": report.ticks_lost,
        "checked_fraction": report.checked_fraction(),
        "gaps": report.gaps,
        "lost_configs": report.lost_configs,
        "states_checked": report.states_checked,
        "allow_gaps": args.conn.allow_gaps,
        "first_divergences": report.first.iter().take(10).collect::<Vec<_>>(),
        "check_errors": report.errors.iter().map(|e| e.to_string()).collect::<Vec<_>>(),
        "devices": poda_proto::dev::NAMES.iter().enumerate().map(|(i, n)| serde_json::json!({
            "name": n,
            "address": poda_proto::dev::ADDRESSES[i],
            "present": e.present(i),
            "healthy_ticks": stats.healthy_ticks[i],
        })).collect::<Vec<_>>(),
        "recording": args.record.as_ref().map(|p| p.display().to_string()),
        "stream_error": e.stream_error,
        "injected": injected,
        "verdict": verdict.json(),
    });
    println!("{}", serde_json::to_string_pretty(&v)?);
    Ok(())
}

/// The human summary.
fn print_human(args: &Args, e: &Ended, verdict: &Verdict) {
    let (stats, report) = (&e.stats, &e.report);
    println!("poda-hil board: {}, {:.1} s", e.name, e.elapsed);
    if let Some(h) = e.hello {
        println!("  firmware {} (protocol {}), {} Hz tick", h.fw_version_string(), h.proto_version, h.tick_hz);
    }
    for (i, n) in poda_proto::dev::NAMES.iter().enumerate() {
        println!(
            "    {n:<14} {:<8} healthy in {} of {} ticks",
            if e.present(i) { "present" } else { "MISSING" },
            stats.healthy_ticks[i],
            stats.tick_frames
        );
    }
    println!(
        "  frames {} ({} ticks, {:.1}/s), corrupt {}, resets {}, missing ticks {}",
        stats.frames,
        stats.tick_frames,
        e.fps(),
        stats.corrupt_frames,
        stats.resets,
        stats.missing_ticks
    );
    if let Some(k) = stats.joined_at {
        println!("  joined the running board at tick {k} (its hello sent again: no reset)");
    }
    if !report.gaps.is_empty() {
        println!(
            "  gaps: {} ({} ticks lost), {} of {} received ticks checked ({:.1} %), {} unchecked until a State frame",
            report.gaps.len(),
            report.ticks_lost,
            report.ticks_checked,
            report.ticks_received,
            100.0 * report.checked_fraction().unwrap_or(0.0),
            report.ticks_unchecked
        );
        for g in report.gaps.iter().take(20) {
            println!("    {g}");
        }
        if report.gaps.len() > 20 {
            println!("    ... {} more in --json", report.gaps.len() - 20);
        }
    }
    for l in &report.lost_configs {
        println!("  {l}");
    }
    if report.divergences == 0 && report.errors.is_empty() {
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
    print!("{}", verdict.human());
}

/// No hello came in time: nothing was checked (exit 1), and the message
/// says what did arrive and the likeliest reason.
fn no_hello_verdict(e: &LiveError, json: bool) -> Result<ExitCode> {
    let mut verdict = Verdict::new(0);
    if let LiveError::NoHello { bytes, corrupt, ticks, .. } = e {
        verdict.finding(
            rule::NO_HELLO,
            e.to_string(),
            serde_json::json!({"bytes": bytes, "corrupt_frames": corrupt, "tick_frames": ticks}),
        );
        if *corrupt > 0 {
            verdict.finding(
                rule::CORRUPT_FRAMES,
                format!("{corrupt} corrupt blocks on the line"),
                serde_json::json!({"corrupt_frames": corrupt}),
            );
        }
    }
    verdict.close();
    if json {
        println!("{}", serde_json::to_string_pretty(&serde_json::json!({ "verdict": verdict.json() }))?);
    } else {
        print!("{}", verdict.human());
    }
    eprintln!("error: {e}");
    Ok(ExitCode::from(verdict.exit_code()))
}
