//! A virtual board: the simulated firmware with its USART0 bridged to a
//! byte stream (a pseudo-terminal, a file, stdout), paced to wall time, so
//! any serial tool talks to it as to a real board.

use crate::run::{platform_bus, RunError};
use crate::source::SampleSource;
use crate::F_CPU;
use poda_devices::Nanos;
use std::io::{ErrorKind, Read, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How to run the virtual board.
#[derive(Debug, Clone)]
pub struct BridgeConfig {
    pub elf: PathBuf,
    /// Virtual seconds to run (None: until the output closes).
    pub duration_ns: Option<Nanos>,
    /// Virtual seconds per wall second: 1.0 is a real board's pace; 0 runs
    /// as fast as the reader takes the bytes.
    pub speed: f64,
    /// EEPROM contents at power-up (None: erased, a new board).
    pub eeprom: Option<Vec<u8>>,
}

/// How the bridge ended.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeEnd {
    pub virtual_ns: Nanos,
    pub bytes_out: u64,
    pub bytes_in: u64,
    /// The output side went away (the terminal was closed).
    pub output_closed: bool,
    /// EEPROM contents when it stopped (what the board keeps).
    pub eeprom: Vec<u8>,
}

/// Why the bridge stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error(transparent)]
    Run(#[from] RunError),
    #[error("writing the board's output: {0}")]
    Output(std::io::Error),
}

/// Runs the firmware on `source`, writing its USART0 bytes to `out` and
/// feeding `input` (if any; reads must not block for long: a port with a
/// short timeout) to its receiver. `stop` is polled between slices.
pub fn serve(
    config: &BridgeConfig,
    source: &dyn SampleSource,
    out: &mut dyn Write,
    mut input: Option<&mut dyn Read>,
    stop: &dyn Fn() -> bool,
) -> Result<BridgeEnd, BridgeError> {
    let bus = platform_bus(crate::run::aligned_tracks(&config.elf, source, config.eeprom.as_deref())?);
    let mut avr = crate::run::power_up(&config.elf, bus, config.eeprom.as_deref(), F_CPU)?;
    let mut anchor = (Instant::now(), 0u64);
    let slice = poda_sim::ns_to_cycles(2_000_000, avr.frequency()); // 2 ms of virtual time
    let (mut bytes_out, mut bytes_in) = (0u64, 0u64);
    let mut buf = [0u8; 512];
    let mut output_closed = false;
    loop {
        if stop() || config.duration_ns.is_some_and(|d| avr.time_ns() >= d) {
            break;
        }
        avr.run_for(slice, |_| false).map_err(RunError::from)?;
        let bytes = avr.take_uart_output();
        let Some(written) = write_out(out, &bytes, stop)? else {
            output_closed = true;
            break;
        };
        if !bytes.is_empty() {
            bytes_out += written as u64;
            let _ = out.flush();
        }
        if let Some(inp) = input.as_deref_mut() {
            match inp.read(&mut buf) {
                Ok(n) if n > 0 => {
                    bytes_in += n as u64;
                    avr.uart_send(&buf[..n]);
                }
                _ => {}
            }
        }
        if config.speed > 0.0 {
            pace(&mut anchor, avr.time_ns(), config.speed);
        }
    }
    Ok(BridgeEnd { virtual_ns: avr.time_ns(), bytes_out, bytes_in, output_closed, eeprom: avr.eeprom() })
}

/// Writes the board's bytes out; how many went (fewer if `stop` said so
/// while the output was full), or None when the output was closed. A full
/// pty or pipe holds the simulation back, as a real UART holds back
/// nothing: the reader sets the pace then.
fn write_out(out: &mut dyn Write, bytes: &[u8], stop: &dyn Fn() -> bool) -> Result<Option<usize>, BridgeError> {
    let mut off = 0;
    while off < bytes.len() {
        match out.write(&bytes[off..]) {
            Ok(n) => off += n,
            Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted) => {
                if stop() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            Err(e) if matches!(e.kind(), ErrorKind::BrokenPipe) => return Ok(None),
            Err(e) => return Err(BridgeError::Output(e)),
        }
    }
    Ok(Some(off))
}

/// Holds virtual time to `speed` × wall time, paced from an anchor (wall,
/// virtual); after a stall (nobody reading the pty), the pace starts again
/// rather than racing to catch up.
fn pace(anchor: &mut (Instant, Nanos), now_ns: Nanos, speed: f64) {
    if now_ns < anchor.1 {
        // The MCU reset: its clock starts again from zero.
        *anchor = (Instant::now(), now_ns);
    }
    let due = Duration::from_secs_f64((now_ns - anchor.1) as f64 / 1e9 / speed);
    let since = anchor.0.elapsed();
    if let Some(wait) = due.checked_sub(since) {
        std::thread::sleep(wait);
    } else if since - due > Duration::from_millis(50) {
        *anchor = (std::time::Instant::now(), now_ns);
    }
}

/// A lossy line: passes a board's bytes through to `inner` but drops every
/// `every`-th frame whole (its bytes and its delimiter), as a Wi-Fi bridge
/// that loses a packet does, and the frames listed by number
/// ([`DropFrames::and_frames`]: a loss at a chosen place, such as the
/// Config frame after a hello); the zero bytes between frames are kept.
/// Frames are counted from 1 at the first non-zero byte after a delimiter,
/// so the board's leading sync zero is not one.
#[derive(Debug)]
pub struct DropFrames<W> {
    inner: W,
    /// 0: none dropped by count.
    every: u64,
    /// Frame numbers dropped besides, ascending.
    listed: Vec<u64>,
    /// Frames begun so far.
    frames: u64,
    /// Bytes of the current frame so far.
    in_frame: usize,
    dropping: bool,
    /// Bytes kept but not yet taken by `inner` (a full pty).
    held: Vec<u8>,
    /// Frames dropped so far.
    pub dropped: u64,
}

impl<W: Write> DropFrames<W> {
    /// Drops frames `every`, 2·`every`, ... (1 drops them all; 0 none).
    pub fn new(inner: W, every: u64) -> Self {
        DropFrames {
            inner,
            every,
            listed: Vec::new(),
            frames: 0,
            in_frame: 0,
            dropping: false,
            held: Vec::new(),
            dropped: 0,
        }
    }

    /// Drops these frames too (numbered from 1).
    pub fn and_frames(mut self, frames: &[u64]) -> Self {
        self.listed = frames.to_vec();
        self.listed.sort_unstable();
        self
    }

    fn drops(&self, frame: u64) -> bool {
        (self.every > 0 && frame.is_multiple_of(self.every)) || self.listed.binary_search(&frame).is_ok()
    }

    /// The bytes of `data` that go on: those of the frames not dropped.
    fn filter(&mut self, data: &[u8]) -> Vec<u8> {
        let mut out = Vec::with_capacity(data.len());
        for &b in data {
            if b != 0 {
                if self.in_frame == 0 {
                    self.frames += 1;
                    self.dropping = self.drops(self.frames);
                    if self.dropping {
                        self.dropped += 1;
                    }
                }
                self.in_frame += 1;
            } else {
                let ended_dropped = self.in_frame > 0 && self.dropping;
                self.in_frame = 0;
                self.dropping = false;
                if ended_dropped {
                    continue;
                }
            }
            if !self.dropping {
                out.push(b);
            }
        }
        out
    }
}

impl<W: Write> DropFrames<W> {
    /// Writes what is held back; an error (a full pty: WouldBlock) leaves the rest held.
    fn drain(&mut self) -> std::io::Result<()> {
        while !self.held.is_empty() {
            match self.inner.write(&self.held) {
                Ok(0) => return Err(ErrorKind::WriteZero.into()),
                Ok(n) => {
                    self.held.drain(..n);
                }
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }
}

impl<W: Write> Write for DropFrames<W> {
    /// Takes all of `data` once what was held back has gone out (the
    /// dropped part is gone, the rest is written or held for the next
    /// call); an error from the line takes nothing.
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        self.drain()?;
        let kept = self.filter(data);
        self.held = kept;
        match self.drain() {
            Ok(()) => Ok(data.len()),
            Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted) => {
                Ok(data.len())
            }
            Err(e) => Err(e),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.drain()?;
        self.inner.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::DropFrames;
    use poda_proto::{Decoder, Event, Frame, Tick};
    use std::io::Write;

    /// Tick frames 0..n on the wire, after the board's leading sync zero.
    fn ticks_on_the_wire(n: u32) -> Vec<u8> {
        let mut wire = vec![0u8];
        for seq in 0..n {
            wire.extend(Frame::Tick(Tick { seq, ..Tick::default() }).to_wire());
        }
        wire
    }

    /// The sequence numbers of the ticks that went on, all decoding.
    fn ticks_kept(out: &DropFrames<Vec<u8>>) -> Vec<u32> {
        let mut d = Decoder::new();
        d.push(&out.inner);
        let seqs = d
            .by_ref()
            .map(|e| match e {
                Event::Frame(Frame::Tick(t)) => t.seq,
                other => panic!("{other:?}"),
            })
            .collect();
        assert_eq!(d.stats().corrupt_frames, 0);
        seqs
    }

    #[test]
    fn every_nth_frame_is_dropped_whole_and_the_rest_decode() {
        let wire = ticks_on_the_wire(20);
        let mut out = DropFrames::new(Vec::new(), 5);
        // In odd pieces, as the simulation hands them over.
        for piece in wire.chunks(7) {
            out.write_all(piece).unwrap();
        }
        assert_eq!(out.dropped, 4);
        let expected: Vec<u32> = (0..20).filter(|s| (s + 1) % 5 != 0).collect();
        assert_eq!(ticks_kept(&out), expected);
    }

    #[test]
    fn listed_frames_are_dropped_by_number() {
        let mut out = DropFrames::new(Vec::new(), 0).and_frames(&[5, 2]);
        out.write_all(&ticks_on_the_wire(6)).unwrap();
        assert_eq!((ticks_kept(&out), out.dropped), (vec![0, 2, 3, 5], 2));
    }
}
