//! Push-style frame decoder: feed it bytes as they arrive (simulated UART,
//! serial port, TCP), take frames and corruption reports out. The same code
//! serves every transport.

use crate::{cobs, Frame, FrameError, MAX_BODY};

/// Largest COBS block that can hold a valid frame.
pub const MAX_ENCODED: usize = MAX_BODY + 3 + MAX_BODY / 254 + 2;

/// Something the decoder found in the stream.
// A frame (the Config frame, with its LIDAR bias table, is ~300 bytes) is
// moved once from the decoder to its consumer; boxing it would allocate per
// frame for no gain.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A frame whose CRC and layout check out.
    Frame(Frame),
    /// Bytes between two delimiters that are not a valid frame. `offset` is
    /// the stream offset of the block's first byte.
    Corrupt { error: FrameError, offset: u64, len: usize },
}

/// Counters over the whole stream.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct DecoderStats {
    pub bytes: u64,
    pub frames: u64,
    pub corrupt_frames: u64,
    /// Bytes skipped before the first delimiter of a stream joined mid-way.
    pub skipped_bytes: u64,
}

/// The decoder. See the module docs.
#[derive(Debug)]
pub struct Decoder {
    block: Vec<u8>,
    block_start: u64,
    overlong: bool,
    /// True until the first delimiter when joining a stream mid-way.
    syncing: bool,
    scratch: Vec<u8>,
    stats: DecoderStats,
    pending: std::collections::VecDeque<Event>,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// A decoder for a stream seen from its very first byte (a simulated
    /// board from reset): anything before the first delimiter is a frame.
    pub fn new() -> Self {
        Self {
            block: Vec::with_capacity(MAX_ENCODED),
            block_start: 0,
            overlong: false,
            syncing: false,
            scratch: Vec::with_capacity(MAX_ENCODED),
            stats: DecoderStats::default(),
            pending: Default::default(),
        }
    }

    /// A decoder for a stream joined mid-way (a serial port opened while
    /// the board runs): bytes before the first delimiter are skipped, not
    /// counted as corrupt.
    pub fn mid_stream() -> Self {
        Self { syncing: true, ..Self::new() }
    }

    /// Feeds bytes; decoded events queue up for [`Decoder::next_event`].
    pub fn push(&mut self, data: &[u8]) {
        for &b in data {
            let offset = self.stats.bytes;
            self.stats.bytes += 1;
            if b != 0 {
                if self.block.is_empty() {
                    self.block_start = offset;
                }
                if self.block.len() < MAX_ENCODED {
                    self.block.push(b);
                } else {
                    self.overlong = true;
                }
                continue;
            }
            self.end_block();
        }
    }

    fn end_block(&mut self) {
        if self.syncing {
            self.syncing = false;
            self.stats.skipped_bytes += self.block.len() as u64;
            self.block.clear();
            self.overlong = false;
            return;
        }
        if self.block.is_empty() {
            return; // consecutive delimiters are idle fill
        }
        let offset = self.block_start;
        let len = self.block.len();
        let result = if self.overlong {
            Err(FrameError::Overlong { max: MAX_ENCODED })
        } else {
            match cobs::decode(&self.block, &mut self.scratch) {
                Ok(()) => Frame::from_raw(&self.scratch),
                Err(at) => Err(FrameError::Cobs { at }),
            }
        };
        self.block.clear();
        self.overlong = false;
        match result {
            Ok(frame) => {
                self.stats.frames += 1;
                self.pending.push_back(Event::Frame(frame));
            }
            Err(error) => {
                self.stats.corrupt_frames += 1;
                self.pending.push_back(Event::Corrupt { error, offset, len });
            }
        }
    }

    /// The next decoded event, if any.
    pub fn next_event(&mut self) -> Option<Event> {
        self.pending.pop_front()
    }

    /// Bytes received since the last delimiter (a frame still arriving).
    pub fn partial_len(&self) -> usize {
        self.block.len()
    }

    pub fn stats(&self) -> DecoderStats {
        self.stats
    }
}

impl Iterator for Decoder {
    type Item = Event;
    fn next(&mut self) -> Option<Event> {
        self.next_event()
    }
}
