//! Live checking of a board's telemetry (DESIGN.md §7): bytes from a
//! serial port, a TCP bridge or a pseudo-terminal go through the same
//! decoder and checker as a simulated run, and can be recorded as a vector
//! that the simulated firmware replays bit for bit.
//!
//! The session ([`LiveSession`], `crate::session::Session`) is the one a
//! simulated run uses too; this module reads a byte stream into it.

use poda_proto::{Frame, FrameError};
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};

/// The live path's names for the one session type (crate::session).
pub use crate::session::{Session as LiveSession, SessionEvent as LiveEvent, SessionStats as LiveStats};
pub use crate::vector::TickRecorder;

/// Options of a live loop over a byte stream.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// What the stream is ("/dev/ttyACM0", "tcp 192.168.4.1:2323"), for messages.
    pub name: String,
    /// Stop after this long (None: until the stream ends or `stop`).
    pub duration: Option<std::time::Duration>,
    /// Give up if no hello frame has come by then.
    pub hello_timeout: std::time::Duration,
    /// A board running when the port opened (no hello) is joined as it
    /// runs (GetConfig with hello) before it is reset; false where the
    /// session must start at a boot (a recording, whose replay boots the
    /// simulated firmware): then it is reset.
    pub join: bool,
    /// The board may be asked to reset (false: a board in flight; it is
    /// then only asked for its hello, again after each [`RESET_AFTER`]).
    pub reset: bool,
}

/// How a live loop ended.
#[derive(Debug)]
pub struct LiveOutcome {
    pub session: LiveSession,
    pub elapsed: std::time::Duration,
    /// Messages for the user, in order (resets, the end of the stream).
    pub notes: Vec<String>,
    /// The stream failed (unplugged, connection lost), after this much.
    pub stream_error: Option<String>,
    /// The stream ended (end of file, the TCP peer closed the connection).
    pub closed: bool,
    /// What the stream was (LiveOptions::name).
    pub name: String,
}

/// Why a live loop could not go on at all.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("{name}: {error}")]
    Version { name: String, error: FrameError },
    #[error(
        "{name}: no hello frame in {secs:.1} s ({bytes} bytes, {corrupt} corrupt blocks, {ticks} tick frames){hint}"
    )]
    NoHello { name: String, secs: f64, bytes: u64, corrupt: u64, ticks: u64, hint: String },
    #[error("{name}: the board runs the sensor build (hello mode {mode}), not the injection build: flash it with `hil flash --inject`")]
    NotInjectBuild { name: String, mode: u8 },
}

/// The error for a stream that sent no hello in time, with the likeliest
/// reason given what did arrive (`extra` adds a hint of the caller's).
pub fn no_hello(session: &LiveSession, opts: &LiveOptions, elapsed: std::time::Duration, extra: &str) -> LiveError {
    let s = session.stats();
    let hint = if s.corrupt_frames > 0 && s.frames == 0 {
        "; only garbage arrived: is the baud rate right? (the PODA firmware talks at 1000000 baud)"
    } else if s.tick_frames > 0 {
        "; the board is running but its hello was missed: reset it (opening the port usually does)"
    } else if s.bytes == 0 {
        "; nothing arrived: is the board powered, flashed and on this port?"
    } else {
        ""
    };
    LiveError::NoHello {
        name: opts.name.clone(),
        secs: elapsed.as_secs_f64(),
        bytes: s.bytes,
        corrupt: s.corrupt_frames,
        ticks: s.tick_frames,
        hint: format!("{hint}{extra}"),
    }
}

/// The board path's byte streams (tokio-serial, a TCP socket, a pipe in
/// tests): read and written asynchronously, so the live check, the
/// injection pacing and the Foxglove WebSocket server share one runtime.
pub type Input<'a> = dyn AsyncRead + Unpin + Send + 'a;
/// The board path's command stream (see [`Input`]).
pub type Output<'a> = dyn AsyncWrite + Unpin + Send + 'a;

/// How long one read waits before the loop looks at its clocks (stop,
/// duration, hello and answer deadlines) again.
pub const POLL: std::time::Duration = std::time::Duration::from_millis(100);

/// The tokio runtime the board path runs on (`hil board`, `hil record`,
/// the tests): two workers, I/O and timers enabled. The live view's
/// WebSocket server runs on it too (`LiveView::start_async`).
pub fn runtime() -> std::io::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()
}

/// Opens a serial port (a board, or the pty `hil sim --pty` printed) with
/// tokio-serial, for the board path. Needs a tokio runtime context.
pub fn open_serial(port: &str, baud: u32) -> std::io::Result<tokio_serial::SerialStream> {
    use tokio_serial::SerialPortBuilderExt;
    tokio_serial::new(port, baud).open_native_async().map_err(std::io::Error::from)
}

/// What one read gave, within [`POLL`].
pub(crate) enum Read {
    /// End of stream.
    Closed,
    /// This many bytes (in the buffer).
    Bytes(usize),
    /// Nothing came in time (or the read was interrupted).
    Idle,
    /// The stream failed.
    Failed(std::io::Error),
}

/// One read of `input`, waiting at most [`POLL`].
pub(crate) async fn read_some(input: &mut Input<'_>, buf: &mut [u8]) -> Read {
    use std::io::ErrorKind;
    match tokio::time::timeout(POLL, input.read(buf)).await {
        Err(_) => Read::Idle,
        Ok(Ok(0)) => Read::Closed,
        Ok(Ok(n)) => Read::Bytes(n),
        Ok(Err(e)) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted) => {
            Read::Idle
        }
        Ok(Err(e)) => Read::Failed(e),
    }
}

/// Writes a command frame and flushes it.
pub(crate) async fn send(out: &mut Output<'_>, f: &Frame) -> std::io::Result<()> {
    out.write_all(&f.to_wire()).await?;
    out.flush().await
}

/// Sends the reset command (true if it could be written).
pub async fn send_reset(out: &mut Output<'_>) -> bool {
    send(out, &Frame::Reset(poda_proto::Reset { magic: poda_proto::RESET_MAGIC })).await.is_ok()
}

/// Asks the board for its Config frame again (a GetConfig command).
/// With `hello`, the Hello frame first (a board that was running when the
/// port opened: it goes on, not reset).
pub async fn send_get_config(out: &mut Output<'_>, hello: bool) -> bool {
    send(out, &Frame::GetConfig(poda_proto::GetConfig { hello: u8::from(hello) })).await.is_ok()
}

/// Feeds bytes that arrived `elapsed` after opening; a board that reset is
/// a note for the user, another protocol version the end.
fn push(
    session: &mut LiveSession,
    bytes: &[u8],
    elapsed: std::time::Duration,
    opts: &LiveOptions,
) -> Result<Vec<String>, LiveError> {
    let mut notes = Vec::new();
    for e in session.push(bytes, elapsed.as_nanos() as u64) {
        match e {
            LiveEvent::Hello { hello, reset: true } => notes.push(format!(
                "{}: the board reset at {:.1} s (a new hello: firmware {}, reset cause {:#04x}); checking resumed from it",
                opts.name,
                elapsed.as_secs_f64(),
                hello.fw_version_string(),
                hello.reset_cause
            )),
            LiveEvent::Hello { hello, .. } if hello.sent_again() => notes.push(format!(
                "{}: joined the running board at tick {} (its hello sent again, firmware {}: no reset); checking starts from its next State frame",
                opts.name,
                hello.next_seq,
                hello.fw_version_string()
            )),
            LiveEvent::Hello { .. } => {}
            LiveEvent::VersionMismatch(error) => return Err(LiveError::Version { name: opts.name.clone(), error }),
        }
    }
    Ok(notes)
}

/// When no hello has come this long after opening, the host asks the
/// board for it (GetConfig with `hello`: a board already running when the
/// port opened, a virtual board, goes on); when none has come this long
/// after that, or after the last reset it asked for, it asks the board to
/// reset (a firmware that did not answer, a hello lost on the line).
pub const RESET_AFTER: std::time::Duration = std::time::Duration::from_millis(1500);

/// At most this many resets a session, for a missed hello.
pub const MAX_RESETS: u32 = 3;

/// At most this many GetConfig commands a session, for boots whose Config
/// frame was lost (the reference cannot start without it): one as soon as
/// a boot's ticks come without it, again after each [`RESET_AFTER`] while
/// none has come (the command or its answer lost on the line too).
pub const MAX_CONFIG_ASKS: u32 = 5;

/// Reads `input` (a serial port, a TCP stream) into a live session until
/// the duration is up, the stream ends or fails, or `stop` says so (looked
/// at every [`POLL`]). If no hello has come after [`RESET_AFTER`] and
/// `output` is given, the board is asked for its hello (a real Arduino
/// resets when the port opens; a board that did not, or a virtual one, is
/// joined as it runs; not with `opts.join` false), and if none has come
/// [`RESET_AFTER`] later, a reset command is sent, again after each
/// [`RESET_AFTER`] without one, [`MAX_RESETS`] in all (with `opts.reset`
/// false, never: the hello is asked for again instead); and
/// when the ticks of a boot come without its Config frame (lost on a lossy
/// line), so nothing could be checked, a GetConfig command asks for it
/// (the board goes on, not reset: it may be flying), [`MAX_CONFIG_ASKS`]
/// in all. `progress` is called about twice a second.
pub async fn live_loop(
    input: &mut Input<'_>,
    mut output: Option<&mut Output<'_>>,
    mut session: LiveSession,
    opts: &LiveOptions,
    stop: &dyn Fn() -> bool,
    progress: &mut dyn FnMut(&LiveSession, f64),
) -> Result<LiveOutcome, LiveError> {
    let started = std::time::Instant::now();
    let mut buf = vec![0u8; 4096];
    let mut notes = Vec::new();
    let mut stream_error = None;
    let mut last_progress = 0.0f64;
    // Hellos asked for, resets asked for, and when the last of either was;
    // Config frames asked for, when the last was, and the boot it was for.
    let (mut hello_asks, mut resets, mut last_try) = (0u32, 0u32, std::time::Duration::ZERO);
    // Once before a reset, or as often as a missing Config frame where the
    // board may not be reset.
    let max_hello_asks = if opts.reset { 1 } else { MAX_CONFIG_ASKS };
    let (mut asks, mut last_ask, mut asked_boot) = (0u32, std::time::Duration::ZERO, 0u64);
    let mut closed = false;
    loop {
        let elapsed = started.elapsed();
        if let Some(out) = output.as_deref_mut() {
            let no_hello = session.hello().is_none() && elapsed >= last_try + RESET_AFTER;
            if no_hello && opts.join && hello_asks < max_hello_asks {
                hello_asks += 1;
                last_try = elapsed;
                if send_get_config(out, true).await {
                    notes.push(format!(
                        "{}: no hello after {:.1} s: asked the board for it (GetConfig: a running board goes on, not reset)",
                        opts.name,
                        elapsed.as_secs_f64()
                    ));
                }
            } else if no_hello && opts.reset && resets < MAX_RESETS {
                resets += 1;
                last_try = elapsed;
                if send_reset(out).await {
                    notes.push(format!(
                        "{}: no hello after {:.1} s: asked the board to reset",
                        opts.name,
                        elapsed.as_secs_f64()
                    ));
                }
            }
            let boot = || u64::from(session.hello().is_some()) + session.stats().resets;
            if asks < MAX_CONFIG_ASKS
                && session.config_missing()
                && (boot() > asked_boot || elapsed >= last_ask + RESET_AFTER)
            {
                asks += 1;
                (last_ask, asked_boot) = (elapsed, boot());
                if send_get_config(out, false).await {
                    notes.push(format!(
                        "{}: ticks of the boot at {:.1} s came without its Config frame (lost on the line), so the reference cannot start: asked the board for it (GetConfig)",
                        opts.name,
                        session.stats().boot_ns.unwrap_or(0) as f64 / 1e9
                    ));
                }
            }
        }
        if stop() || opts.duration.is_some_and(|d| elapsed >= d) {
            break;
        }
        if session.hello().is_none() && elapsed >= opts.hello_timeout {
            return Err(no_hello(&session, opts, elapsed, ""));
        }
        match read_some(input, &mut buf).await {
            Read::Closed => {
                notes.push(format!("{}: the stream ended after {:.1} s", opts.name, elapsed.as_secs_f64()));
                closed = true;
                break;
            }
            Read::Bytes(n) => notes.extend(push(&mut session, &buf[..n], started.elapsed(), opts)?),
            Read::Idle => {}
            Read::Failed(e) => {
                stream_error = Some(format!(
                    "{}: the port went away after {:.1} s ({e}); the recording is kept up to the last frame",
                    opts.name,
                    elapsed.as_secs_f64()
                ));
                break;
            }
        }
        let t = started.elapsed().as_secs_f64();
        if t - last_progress >= 0.5 {
            last_progress = t;
            progress(&session, t);
        }
    }
    Ok(LiveOutcome { session, elapsed: started.elapsed(), notes, stream_error, closed, name: opts.name.clone() })
}
