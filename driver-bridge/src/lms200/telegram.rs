//! Telegram framing and the stream parser that finds telegrams in a byte stream.
//!
//! Every telegram, in either direction, is (LMS2xx telegram listing, "telegram structure";
//! sicktoolbox `SickLMS2xxMessage::BuildMessage`):
//!
//! | bytes | content |
//! |---|---|
//! | 1 | STX `0x02` |
//! | 1 | address: `0x00` to the scanner, `0x80` from it |
//! | 2 | length `n` of the payload, little-endian |
//! | `n` | payload: command byte, data, and in replies from the scanner a status byte last |
//! | 2 | CRC-16 over STX..payload ([`crc16`]), little-endian |
//!
//! The scanner answers a good request with the single byte ACK `0x06` and then its reply
//! telegram, whose command is the request's plus `0x80`; a request with a bad CRC gets NACK
//! `0x15`. In continuous mode it sends scan telegrams (`0xB0`) unasked.

use core::fmt;

use super::crc::crc16;

/// Start of every telegram.
pub const STX: u8 = 0x02;
/// Sent by the scanner for a request it received intact.
pub const ACK: u8 = 0x06;
/// Sent by the scanner for a request with a bad CRC.
pub const NACK: u8 = 0x15;
/// Address byte of telegrams from the host to the scanner.
pub const ADDRESS_TO_SCANNER: u8 = 0x00;
/// Address byte of telegrams from the scanner to the host.
pub const ADDRESS_FROM_SCANNER: u8 = 0x80;
/// STX, address and length.
pub const HEADER_LEN: usize = 4;
/// The CRC after the payload.
pub const CRC_LEN: usize = 2;
/// Longest payload a telegram carries (sicktoolbox `SICK_LMS_2XX_MSG_PAYLOAD_MAX_LEN`); a
/// longer length field is a damaged header.
pub const MAX_PAYLOAD_LEN: usize = 812;
/// Longest telegram on the wire.
pub const MAX_TELEGRAM_LEN: usize = HEADER_LEN + MAX_PAYLOAD_LEN + CRC_LEN;

/// A telegram that cannot be built, naming what is wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The payload is empty (there must be at least the command byte).
    #[error("telegram payload is empty: it needs at least the command byte")]
    EmptyPayload,
    /// The payload is longer than [`MAX_PAYLOAD_LEN`].
    #[error("telegram payload is {len} bytes, more than the {MAX_PAYLOAD_LEN} the length field allows")]
    PayloadTooLong {
        /// The payload length.
        len: usize,
    },
}

/// Writes a complete telegram (header, payload, CRC) to `out`.
pub fn encode_telegram(address: u8, payload: &[u8], out: &mut Vec<u8>) -> Result<(), FrameError> {
    if payload.is_empty() {
        return Err(FrameError::EmptyPayload);
    }
    if payload.len() > MAX_PAYLOAD_LEN {
        return Err(FrameError::PayloadTooLong { len: payload.len() });
    }
    let start = out.len();
    out.push(STX);
    out.push(address);
    // At most 812, so it fits.
    out.extend_from_slice(&(payload.len() as u16).to_le_bytes());
    out.extend_from_slice(payload);
    let crc = crc16(&out[start..]);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(())
}

/// Bytes on the wire of a telegram with a payload of `payload_len` bytes.
pub const fn telegram_len(payload_len: usize) -> usize {
    HEADER_LEN + payload_len + CRC_LEN
}

/// A telegram found intact in the stream (its CRC checked).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Telegram {
    /// The address byte.
    pub address: u8,
    /// Command, data and (from the scanner) status.
    pub payload: Vec<u8>,
}

impl Telegram {
    /// The command byte (0 for a telegram built by hand with an empty payload).
    pub fn command(&self) -> u8 {
        self.payload.first().copied().unwrap_or(0)
    }

    /// Bytes on the wire.
    pub fn wire_len(&self) -> usize {
        telegram_len(self.payload.len())
    }

    /// The telegram's bytes on the wire.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.wire_len());
        // A parsed or built telegram always has a payload of a valid length.
        let _ = encode_telegram(self.address, &self.payload, &mut out);
        out
    }
}

/// What the parser found next in the stream.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Frame {
    /// An ACK byte between telegrams.
    Ack,
    /// A NACK byte between telegrams.
    Nack,
    /// An intact telegram.
    Telegram(Telegram),
}

/// What the parser has seen, counted from its creation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ParserStats {
    /// Intact telegrams returned.
    pub telegrams: u64,
    /// ACK bytes returned.
    pub acks: u64,
    /// NACK bytes returned.
    pub nacks: u64,
    /// Bytes discarded while resynchronising: garbage, damaged telegrams, false starts.
    pub dropped_bytes: u64,
    /// Complete telegrams whose CRC did not match.
    pub crc_errors: u64,
    /// Headers whose length field was 0 or more than [`MAX_PAYLOAD_LEN`].
    pub bad_lengths: u64,
}

/// Finds telegrams for one address in a byte stream that may hold garbage, cut telegrams and
/// damaged bytes.
///
/// Bytes are pushed as they arrive and frames taken out with [`next_frame`](Self::next_frame).
/// A telegram starts at STX followed by the expected address; a start whose length field is
/// impossible or whose CRC fails is a false start, and the search resumes one byte after its
/// STX, so a real telegram that began inside a damaged one is still found. Every byte that ends
/// up in no telegram (and is no ACK/NACK, when those are wanted) counts as dropped.
///
/// A damaged length field can make a false start look like the beginning of a long telegram;
/// rather than wait for bytes that may never come, the parser gives up on it as soon as a
/// complete intact telegram starts later in the buffer.
#[derive(Debug, Clone)]
pub struct StreamParser {
    address: u8,
    acks: bool,
    buf: Vec<u8>,
    /// Bytes before `start` are consumed.
    start: usize,
    stats: ParserStats,
}

impl StreamParser {
    /// A parser for telegrams with `address`; ACK/NACK bytes between telegrams are returned as
    /// frames when `acks` is set (the host's side), dropped otherwise (the scanner's side).
    pub fn new(address: u8, acks: bool) -> Self {
        Self { address, acks, buf: Vec::with_capacity(2 * MAX_TELEGRAM_LEN), start: 0, stats: ParserStats::default() }
    }

    /// The host's parser: telegrams from the scanner, with ACK/NACK.
    pub fn from_scanner() -> Self {
        Self::new(ADDRESS_FROM_SCANNER, true)
    }

    /// The scanner's parser: telegrams from the host.
    pub fn to_scanner() -> Self {
        Self::new(ADDRESS_TO_SCANNER, false)
    }

    /// Adds bytes that arrived.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.start > 0 && self.start >= self.buf.len() / 2 {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// The counters.
    pub fn stats(&self) -> ParserStats {
        self.stats
    }

    /// Bytes held that belong to no frame yet (a telegram still arriving, or undecided).
    pub fn pending(&self) -> usize {
        self.buf.len() - self.start
    }

    /// Discards what is held (after a rate change or a reconnect); the bytes count as dropped.
    pub fn discard_pending(&mut self) {
        self.stats.dropped_bytes += self.pending() as u64;
        self.buf.clear();
        self.start = 0;
    }

    /// The next frame, or `None` until more bytes arrive.
    pub fn next_frame(&mut self) -> Option<Frame> {
        loop {
            let rest = &self.buf[self.start..];
            let &first = rest.first()?;
            if first == STX {
                match self.candidate(self.start) {
                    Candidate::Complete(total) => {
                        let payload = self.buf[self.start + HEADER_LEN..self.start + total - CRC_LEN].to_vec();
                        self.start += total;
                        self.stats.telegrams += 1;
                        return Some(Frame::Telegram(Telegram { address: self.address, payload }));
                    }
                    Candidate::Incomplete => match self.later_complete(self.start + 1) {
                        Some(at) => self.drop_to(at),
                        None => return None,
                    },
                    Candidate::BadCrc => {
                        self.stats.crc_errors += 1;
                        self.drop_to(self.start + 1);
                    }
                    Candidate::BadLength => {
                        self.stats.bad_lengths += 1;
                        self.drop_to(self.start + 1);
                    }
                    Candidate::OtherAddress => self.drop_to(self.start + 1),
                }
            } else if self.acks && (first == ACK || first == NACK) {
                self.start += 1;
                return Some(if first == ACK {
                    self.stats.acks += 1;
                    Frame::Ack
                } else {
                    self.stats.nacks += 1;
                    Frame::Nack
                });
            } else {
                // Skip to the next STX (or ACK/NACK) in one step.
                let skip = rest.iter().position(|&b| b == STX || (self.acks && (b == ACK || b == NACK)));
                let to = skip.map_or(self.buf.len(), |k| self.start + k);
                self.drop_to(to);
            }
        }
    }

    fn drop_to(&mut self, to: usize) {
        self.stats.dropped_bytes += (to - self.start) as u64;
        self.start = to;
    }

    /// Judges a telegram starting (with STX) at `at`.
    fn candidate(&self, at: usize) -> Candidate {
        let rest = &self.buf[at..];
        if rest.len() < 2 {
            return Candidate::Incomplete;
        }
        if rest[1] != self.address {
            return Candidate::OtherAddress;
        }
        if rest.len() < HEADER_LEN {
            return Candidate::Incomplete;
        }
        let len = usize::from(u16::from_le_bytes([rest[2], rest[3]]));
        if len == 0 || len > MAX_PAYLOAD_LEN {
            return Candidate::BadLength;
        }
        let total = telegram_len(len);
        if rest.len() < total {
            return Candidate::Incomplete;
        }
        let crc = u16::from_le_bytes([rest[total - 2], rest[total - 1]]);
        if crc16(&rest[..total - CRC_LEN]) == crc { Candidate::Complete(total) } else { Candidate::BadCrc }
    }

    /// The first position at or after `from` where a complete intact telegram starts.
    fn later_complete(&self, from: usize) -> Option<usize> {
        (from..self.buf.len())
            .filter(|&i| self.buf[i] == STX)
            .find(|&i| matches!(self.candidate(i), Candidate::Complete(_)))
    }
}

enum Candidate {
    Complete(usize),
    Incomplete,
    BadCrc,
    BadLength,
    OtherAddress,
}

/// Formats bytes as space-separated hex, for logs and errors.
pub struct Hex<'a>(pub &'a [u8]);

impl fmt::Display for Hex<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, b) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str(" ")?;
            }
            write!(f, "{b:02x}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn telegram(address: u8, payload: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        encode_telegram(address, payload, &mut out).unwrap();
        out
    }

    fn frames(parser: &mut StreamParser) -> Vec<Frame> {
        std::iter::from_fn(|| parser.next_frame()).collect()
    }

    #[test]
    fn encodes_the_reference_telegram() {
        assert_eq!(telegram(ADDRESS_TO_SCANNER, &[0x20, 0x24]), [0x02, 0x00, 0x02, 0x00, 0x20, 0x24, 0x34, 0x08]);
        assert_eq!(encode_telegram(0, &[], &mut Vec::new()), Err(FrameError::EmptyPayload));
        let long = vec![0u8; MAX_PAYLOAD_LEN + 1];
        assert_eq!(encode_telegram(0, &long, &mut Vec::new()), Err(FrameError::PayloadTooLong { len: 813 }));
    }

    #[test]
    fn finds_telegrams_split_across_pushes_with_acks() {
        let mut bytes = vec![ACK];
        bytes.extend(telegram(ADDRESS_FROM_SCANNER, &[0xBA, b'L', b'M', b'S', 0x10]));
        let mut parser = StreamParser::from_scanner();
        for chunk in bytes.chunks(3) {
            parser.push(chunk);
        }
        let got = frames(&mut parser);
        assert_eq!(got.len(), 2);
        assert_eq!(got[0], Frame::Ack);
        let Frame::Telegram(t) = &got[1] else { panic!("{got:?}") };
        assert_eq!(t.command(), 0xBA);
        assert_eq!(t.payload, [0xBA, b'L', b'M', b'S', 0x10]);
        assert_eq!(parser.stats().dropped_bytes, 0);
        assert_eq!(parser.pending(), 0);
    }

    #[test]
    fn resynchronises_after_garbage_and_a_damaged_telegram() {
        let good = telegram(ADDRESS_FROM_SCANNER, &[0xA0, 0x00, 0x10]);
        let mut damaged = good.clone();
        damaged[5] ^= 0x40;
        let mut bytes = vec![0xff, 0x02, 0x7f, 0x33];
        bytes.extend(&damaged);
        bytes.extend(&good);
        let mut parser = StreamParser::from_scanner();
        parser.push(&bytes);
        let got = frames(&mut parser);
        assert_eq!(got, [Frame::Telegram(Telegram { address: 0x80, payload: vec![0xA0, 0x00, 0x10] })]);
        let stats = parser.stats();
        assert_eq!(stats.crc_errors, 1);
        assert_eq!(stats.dropped_bytes, (4 + damaged.len()) as u64);
    }

    #[test]
    fn a_false_long_header_does_not_hold_back_a_later_telegram() {
        // STX, the right address and a length of 700: a false start that would wait for 706 bytes.
        let mut bytes = vec![0x02, 0x80, 0xbc, 0x02, 0x11];
        let good = telegram(ADDRESS_FROM_SCANNER, &[0xB1, 0x00]);
        bytes.extend(&good);
        let mut parser = StreamParser::from_scanner();
        parser.push(&bytes);
        let got = frames(&mut parser);
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(parser.stats().dropped_bytes, 5);
    }

    #[test]
    fn scanner_side_ignores_other_addresses_and_acks() {
        let mut bytes = telegram(ADDRESS_FROM_SCANNER, &[0xB0, 0x00]);
        bytes.push(ACK);
        bytes.extend(telegram(ADDRESS_TO_SCANNER, &[0x31]));
        let mut parser = StreamParser::to_scanner();
        parser.push(&bytes);
        let got = frames(&mut parser);
        assert_eq!(got.len(), 1);
        let Frame::Telegram(t) = &got[0] else { panic!() };
        assert_eq!(t.command(), 0x31);
    }

    #[test]
    fn bad_lengths_are_counted() {
        let mut parser = StreamParser::from_scanner();
        parser.push(&[0x02, 0x80, 0x00, 0x00, 0x02, 0x80, 0xff, 0xff]);
        assert_eq!(parser.next_frame(), None);
        assert_eq!(parser.stats().bad_lengths, 2);
        parser.discard_pending();
        assert_eq!(parser.stats().dropped_bytes, 8);
        assert_eq!(Hex(&[0x02, 0xab]).to_string(), "02 ab");
    }
}
