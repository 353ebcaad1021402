//! Framing: `COBS(version | seq | postcard payload | CRC-32) 0x00`.
//!
//! The raw (unstuffed) frame is
//!
//! | bytes | field |
//! |---|---|
//! | 1 | protocol version |
//! | 4 | sequence number, little endian |
//! | n | postcard-encoded [`Request`](super::Request) or [`Response`](super::Response) |
//! | 4 | CRC-32/ISO-HDLC of everything before it, little endian |
//!
//! It is COBS-stuffed (so it contains no zero byte) and terminated by one `0x00`. The raw frame
//! is at most [`MAX_RAW_LEN`] bytes, so the frame on the wire, delimiter included, is at most
//! [`MAX_FRAME_LEN`] bytes. A sender may put an extra `0x00` before a frame to flush whatever
//! garbage the receiver holds; empty frames are ignored.

use super::crc::crc32;
use serde::Serialize;

/// Longest raw (unstuffed) frame: header, payload and CRC.
pub const MAX_RAW_LEN: usize = 254;
/// Longest frame on the wire, COBS overhead and the delimiter included.
pub const MAX_FRAME_LEN: usize = MAX_RAW_LEN + 2;
/// Header length: version byte and sequence number.
pub const HEADER_LEN: usize = 5;
/// Trailer length: the CRC-32.
pub const CRC_LEN: usize = 4;
/// Longest postcard payload.
pub const MAX_PAYLOAD_LEN: usize = MAX_RAW_LEN - HEADER_LEN - CRC_LEN;

/// Why a frame could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncodeError {
    /// The message does not fit in [`MAX_PAYLOAD_LEN`] bytes.
    TooLarge,
    /// The output buffer is shorter than the frame.
    BufferTooSmall,
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            EncodeError::TooLarge => write!(f, "message longer than {MAX_PAYLOAD_LEN} bytes"),
            EncodeError::BufferTooSmall => write!(f, "output buffer too small for the frame"),
        }
    }
}

/// COBS-stuff `raw` into `out` and append the `0x00` delimiter; returns the bytes written.
pub fn cobs_encode(raw: &[u8], out: &mut [u8]) -> Result<usize, EncodeError> {
    // One code byte per started block of 254 data bytes, plus the delimiter.
    let need = raw.len() + raw.len().div_ceil(254).max(1) + 1;
    if out.len() < need {
        return Err(EncodeError::BufferTooSmall);
    }
    let mut code_at = 0usize;
    let mut w = 1usize;
    let mut code = 1u8;
    for (i, &b) in raw.iter().enumerate() {
        if b == 0 {
            if let Some(c) = out.get_mut(code_at) {
                *c = code;
            }
            code_at = w;
            w += 1;
            code = 1;
        } else {
            if let Some(o) = out.get_mut(w) {
                *o = b;
            }
            w += 1;
            code += 1;
            // A full block; a last full block needs no empty successor.
            if code == 0xFF && i + 1 < raw.len() {
                if let Some(c) = out.get_mut(code_at) {
                    *c = code;
                }
                code_at = w;
                w += 1;
                code = 1;
            }
        }
    }
    if let Some(c) = out.get_mut(code_at) {
        *c = code;
    }
    if let Some(o) = out.get_mut(w) {
        *o = 0;
    }
    Ok(w + 1)
}

/// Encode `msg` with `version` and `seq` into a complete wire frame in `out` (delimiter
/// included); returns its length. Uses no heap: the raw frame is built on the stack.
pub fn encode_frame<M: Serialize>(
    version: u8,
    seq: u32,
    msg: &M,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    let mut raw = [0u8; MAX_RAW_LEN];
    raw[0] = version;
    raw[1..HEADER_LEN].copy_from_slice(&seq.to_le_bytes());
    let n = postcard::to_slice(msg, &mut raw[HEADER_LEN..MAX_RAW_LEN - CRC_LEN])
        .map_err(|_| EncodeError::TooLarge)?
        .len();
    let body = HEADER_LEN + n;
    let crc = crc32(&raw[..body]);
    raw[body..body + CRC_LEN].copy_from_slice(&crc.to_le_bytes());
    cobs_encode(&raw[..body + CRC_LEN], out)
}

/// A frame that passed the checksum: header fields and the still-encoded payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame<'a> {
    /// Protocol version byte.
    pub version: u8,
    /// Sequence number.
    pub seq: u32,
    /// Postcard payload (decode it with [`decode_payload`]).
    pub payload: &'a [u8],
}

/// Why bytes between two delimiters were dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecodeError {
    /// More than [`MAX_RAW_LEN`] decoded bytes without a delimiter; the rest up to the next
    /// `0x00` is skipped.
    Oversize,
    /// The COBS encoding is broken (the frame ends inside a block): a truncated frame or
    /// garbage.
    Cobs,
    /// Too short to hold a header and a CRC.
    TooShort,
    /// The checksum does not match: corrupted in transit.
    Crc,
}

impl core::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DecodeError::Oversize => write!(f, "frame longer than {MAX_RAW_LEN} bytes"),
            DecodeError::Cobs => write!(f, "broken COBS encoding (truncated frame?)"),
            DecodeError::TooShort => write!(f, "frame too short for header and CRC"),
            DecodeError::Crc => write!(f, "CRC mismatch"),
        }
    }
}

/// Decode a postcard payload completely (trailing bytes are an error).
pub fn decode_payload<'de, M: serde::Deserialize<'de>>(payload: &'de [u8]) -> Option<M> {
    match postcard::take_from_bytes::<M>(payload) {
        Ok((m, [])) => Some(m),
        _ => None,
    }
}

/// What one call of [`FrameDecoder::feed`] found.
#[derive(Debug, PartialEq, Eq)]
pub enum Event<'a> {
    /// An intact frame.
    Frame(Frame<'a>),
    /// Bytes that were dropped, and why.
    Dropped(DecodeError),
}

/// Streaming frame decoder: accepts arbitrary byte chunks, resynchronises on the next `0x00`
/// after garbage, rejects frames longer than [`MAX_RAW_LEN`], never panics, and does O(1) work
/// per input byte with a fixed 254-byte buffer.
///
/// ```
/// use protograsp::wire::{encode_frame, Event, FrameDecoder, Request, MAX_FRAME_LEN};
/// let mut buf = [0u8; MAX_FRAME_LEN];
/// let n = encode_frame(1, 7, &Request::GetState, &mut buf).unwrap();
/// let mut dec = FrameDecoder::new();
/// let mut seqs = Vec::new();
/// // Garbage, then the frame split in two chunks.
/// for chunk in [&[1u8, 2, 3, 0][..], &buf[..3], &buf[3..n]] {
///     dec.feed_all(chunk, |ev| if let Event::Frame(f) = ev { seqs.push(f.seq) });
/// }
/// assert_eq!(seqs, [7]);
/// ```
#[derive(Debug, Clone)]
pub struct FrameDecoder {
    buf: [u8; MAX_RAW_LEN],
    len: usize,
    /// Data bytes left in the current COBS block.
    left: u8,
    /// Code byte of the current block (0 before the first one).
    code: u8,
    /// Skipping to the next delimiter after an oversize frame.
    skipping: bool,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameDecoder {
    /// An empty decoder.
    pub const fn new() -> Self {
        FrameDecoder {
            buf: [0; MAX_RAW_LEN],
            len: 0,
            left: 0,
            code: 0,
            skipping: false,
        }
    }

    /// Forget any partial frame.
    pub fn reset(&mut self) {
        self.len = 0;
        self.left = 0;
        self.code = 0;
        self.skipping = false;
    }

    /// True when some bytes of an unfinished frame are buffered.
    pub fn is_mid_frame(&self) -> bool {
        self.code != 0 || self.skipping
    }

    fn push(&mut self, b: u8) -> bool {
        match self.buf.get_mut(self.len) {
            Some(slot) => {
                *slot = b;
                self.len += 1;
                true
            }
            None => false,
        }
    }

    /// Check the frame that a delimiter just ended; on success returns its raw length.
    fn end(&mut self) -> Option<Result<usize, DecodeError>> {
        let skipping = self.skipping;
        let started = self.code != 0;
        let complete = self.left == 0;
        let len = self.len;
        self.reset();
        if skipping || !started {
            // The oversize error was already reported; empty frames are flush markers.
            return None;
        }
        if !complete {
            return Some(Err(DecodeError::Cobs));
        }
        if len < HEADER_LEN + CRC_LEN {
            return Some(Err(DecodeError::TooShort));
        }
        let body = len - CRC_LEN;
        let (data, tail) = self.buf[..len].split_at(body);
        let mut crc = [0u8; 4];
        crc.copy_from_slice(tail);
        if crc32(data) != u32::from_le_bytes(crc) {
            return Some(Err(DecodeError::Crc));
        }
        Some(Ok(len))
    }

    fn frame(&self, len: usize) -> Frame<'_> {
        let body = len.saturating_sub(CRC_LEN).max(HEADER_LEN);
        let mut seq = [0u8; 4];
        seq.copy_from_slice(&self.buf[1..HEADER_LEN]);
        Frame {
            version: self.buf[0],
            seq: u32::from_le_bytes(seq),
            payload: self.buf.get(HEADER_LEN..body).unwrap_or(&[]),
        }
    }

    /// Consume bytes from `input` up to and including the first event (or all of it).
    /// Returns how many bytes were consumed and the event, if any; call again with the rest.
    pub fn feed<'s>(&'s mut self, input: &[u8]) -> (usize, Option<Event<'s>>) {
        let n = input.len();
        let mut i = 0usize;
        while i < n {
            if self.skipping {
                // After an oversize frame: drop everything up to and including the delimiter.
                match input[i..].iter().position(|&b| b == 0) {
                    Some(p) => {
                        i += p + 1;
                        self.reset();
                        continue;
                    }
                    None => return (n, None),
                }
            }
            if self.left > 0 {
                // Copy a run of data bytes in one go.
                let rest = &input[i..];
                let k = usize::from(self.left).min(rest.len());
                let run = &rest[..k];
                let z = run.iter().position(|&b| b == 0).unwrap_or(k);
                if z > 0 {
                    let end = self.len + z;
                    if end > MAX_RAW_LEN {
                        self.skipping = true;
                        return (i + z, Some(Event::Dropped(DecodeError::Oversize)));
                    }
                    self.buf[self.len..end].copy_from_slice(&run[..z]);
                    self.len = end;
                    // z <= left <= 255, so this cannot underflow.
                    self.left -= z as u8;
                    i += z;
                    continue;
                }
                // A delimiter inside a block: handled below as a truncated frame.
            }
            let b = input[i];
            i += 1;
            if b == 0 {
                match self.end() {
                    None => continue,
                    Some(Err(e)) => return (i, Some(Event::Dropped(e))),
                    Some(Ok(len)) => return (i, Some(Event::Frame(self.frame(len)))),
                }
            }
            // A code byte; the block before it ends with an implicit zero unless it was full.
            if self.code != 0 && self.code != 0xFF && !self.push(0) {
                self.skipping = true;
                return (i, Some(Event::Dropped(DecodeError::Oversize)));
            }
            self.code = b;
            self.left = b - 1;
        }
        (n, None)
    }

    /// Feed all of `input`, calling `on_event` for every event in order.
    pub fn feed_all(&mut self, mut input: &[u8], mut on_event: impl FnMut(Event<'_>)) {
        while !input.is_empty() {
            let (used, ev) = self.feed(input);
            if let Some(ev) = ev {
                on_event(ev);
            }
            input = input.get(used..).unwrap_or(&[]);
        }
    }
}
