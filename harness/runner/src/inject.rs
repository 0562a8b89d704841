//! Injection: drive a firmware built with `INJECT=1` (a bare Mega, no
//! sensors) from a vector, one Inject frame per tick, in lock-step with the
//! tick frames it answers, and check every answer against the reference.

use crate::live::{
    self, no_hello, send_reset, LiveError, LiveEvent, LiveOptions, LiveOutcome, LiveSession, RESET_AFTER,
};
use crate::source::Tracks;
use poda_proto::{dev, Frame, Inject};
use std::time::{Duration, Instant};

/// The Inject frames for `n` ticks at `tick_hz`: tick k gets the samples
/// valid at k periods into the vector.
pub fn frames(tracks: &Tracks, tick_hz: u32, n: usize) -> Vec<Inject> {
    let period = 1_000_000_000 / u64::from(tick_hz.max(1));
    (0..n as u64)
        .map(|k| {
            let t = k * period;
            let (a, g, m, b, l) =
                (tracks.accel.at(t), tracks.gyro.at(t), tracks.mag.at(t), tracks.baro.at(t), tracks.lidar.at(t));
            Inject {
                accel: a.raw,
                gyro_temp: g.temp,
                gyro: g.rate,
                mag: m.raw,
                baro_adc_t: b.adc_t,
                baro_adc_p: b.adc_p,
                lidar_cm: l.distance_cm,
                health: dev::ALL,
            }
        })
        .collect()
}

/// What one read of the board's output gave.
enum Input {
    /// The stream ended (a note says when).
    Closed,
    /// Reading failed: the message.
    Failed(String),
    /// This many tick frames (answers) arrived (0 on a timeout).
    Answers(u64),
}

/// One read of the board's output (at most [`crate::live::POLL`]), fed to
/// `session`; a version mismatch is an error, a reset a note.
async fn take_input(
    input: &mut live::Input<'_>,
    buf: &mut [u8],
    session: &mut LiveSession,
    started: Instant,
    opts: &LiveOptions,
    notes: &mut Vec<String>,
) -> Result<Input, LiveError> {
    match live::read_some(input, buf).await {
        live::Read::Closed => {
            notes.push(format!("{}: the stream ended after {:.1} s", opts.name, started.elapsed().as_secs_f64()));
            Ok(Input::Closed)
        }
        live::Read::Bytes(n) => {
            let before = session.stats().tick_frames;
            for e in session.push(&buf[..n], started.elapsed().as_nanos() as u64) {
                match e {
                    LiveEvent::VersionMismatch(error) => {
                        return Err(LiveError::Version { name: opts.name.clone(), error })
                    }
                    LiveEvent::Hello { reset: true, .. } => notes.push(format!("{}: the board reset", opts.name)),
                    LiveEvent::Hello { .. } => {}
                }
            }
            Ok(Input::Answers(session.stats().tick_frames - before))
        }
        live::Read::Idle => Ok(Input::Answers(0)),
        live::Read::Failed(e) => Ok(Input::Failed(format!("{}: {e}", opts.name))),
    }
}

/// Sends `injects` one at a time, each after the board's answer to the one
/// before, feeding everything that comes back to `session`, until all are
/// answered, `stop` says so or `opts.duration` is up. Fails if the board
/// does not say hello (after a reset request) or is not the injection
/// build; a board that stops answering ends the loop with a stream error.
pub async fn inject_loop(
    input: &mut live::Input<'_>,
    output: &mut live::Output<'_>,
    mut session: LiveSession,
    injects: &[Inject],
    opts: &LiveOptions,
    stop: &dyn Fn() -> bool,
) -> Result<LiveOutcome, LiveError> {
    let started = Instant::now();
    let mut notes = Vec::new();
    let mut buf = vec![0u8; 4096];
    let mut next = 0usize;
    let mut answered = 0u64;
    let mut sent_at = Instant::now();
    let mut waiting = false;
    let mut reset_sent = false;
    let mut stream_error = None;
    let mut closed = false;
    let answer_timeout = Duration::from_secs(2);
    while answered < injects.len() as u64 {
        let elapsed = started.elapsed();
        if stop() || opts.duration.is_some_and(|d| elapsed >= d) {
            break;
        }
        if session.hello().is_none() {
            if !reset_sent && elapsed >= RESET_AFTER {
                reset_sent = true;
                if send_reset(output).await {
                    notes.push(format!("{}: no hello: asked the board to reset", opts.name));
                }
            }
            if elapsed >= opts.hello_timeout {
                return Err(no_hello(&session, opts, elapsed, "; is it the injection build (make INJECT=1)?"));
            }
        } else if let Some(h) = session.hello().filter(|h| h.mode != 1) {
            return Err(LiveError::NotInjectBuild { name: opts.name.clone(), mode: h.mode });
        } else if !waiting && next < injects.len() {
            let f = Frame::Inject(injects[next]);
            session.command_sent(&f);
            if let Err(e) = live::send(output, &f).await {
                stream_error = Some(format!("{}: writing inject {next}: {e}", opts.name));
                break;
            }
            next += 1;
            waiting = true;
            sent_at = Instant::now();
        } else if waiting && sent_at.elapsed() > answer_timeout {
            stream_error =
                Some(format!("{}: no tick frame within {answer_timeout:?} of inject {}", opts.name, next - 1));
            break;
        }
        match take_input(input, &mut buf, &mut session, started, opts, &mut notes).await? {
            Input::Closed => {
                closed = true;
                break;
            }
            Input::Failed(e) => {
                stream_error = Some(e);
                break;
            }
            Input::Answers(got) => {
                if got > 0 && session.hello().is_some() {
                    answered += got;
                    waiting = false;
                }
            }
        }
    }
    Ok(LiveOutcome { session, elapsed: started.elapsed(), notes, stream_error, closed, name: opts.name.clone() })
}
