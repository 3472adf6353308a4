//! ARCOS packet framing in both directions, and a stream parser that finds packets in a byte
//! stream with garbage in it.
//!
//! A packet is `0xFA 0xFB`, a byte count (the body plus the two checksum bytes), the body (the
//! command number or packet type, then its arguments) and the [`checksum`] of the body, high
//! byte first. References: ARIA `ArRobotPacket::finalizePacket` and
//! `ArRobotPacketReceiver::receivePacket`, p2os `P2OSPacket::Build`, the Pioneer 3 Operations
//! Manual ("client command packet protocol").
//!
//! Byte numbers in errors count from the first header byte (`0xFA` is byte 0, the byte count
//! byte 2, the command or type byte 3, the first argument byte 4).

use super::checksum::checksum;

/// First header byte.
pub const HEADER_0: u8 = 0xFA;
/// Second header byte.
pub const HEADER_1: u8 = 0xFB;
/// Smallest byte count: a command byte and the two checksum bytes.
pub const MIN_BYTE_COUNT: u8 = 3;
/// Largest byte count accepted. ARIA's receiver notes that the protocol's packets are at most
/// 200 bytes; AMRISim warns about any SIP longer than that.
pub const MAX_BYTE_COUNT: u8 = 200;
/// Most argument bytes a packet can carry.
pub const MAX_DATA_LEN: usize = MAX_BYTE_COUNT as usize - 3;
/// Longest packet on the wire.
pub const MAX_PACKET_LEN: usize = 3 + MAX_BYTE_COUNT as usize;

/// A packet with a valid checksum: the command number (client to robot) or packet type (robot to
/// client), and the argument bytes after it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Packet<'a> {
    /// Command number or packet type (byte 3).
    pub id: u8,
    /// The bytes after the id, without the checksum (from byte 4).
    pub data: &'a [u8],
}

/// A packet that could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    /// More argument bytes than fit in one packet.
    #[error("ARCOS packet 0x{id:02X}: {len} argument bytes, at most {MAX_DATA_LEN} fit in a packet")]
    TooLong {
        /// Command or packet type.
        id: u8,
        /// Argument bytes given.
        len: usize,
    },
}

/// Appends the packet `id` with argument bytes `data` to `out`.
pub fn encode(id: u8, data: &[u8], out: &mut Vec<u8>) -> Result<(), EncodeError> {
    if data.len() > MAX_DATA_LEN {
        return Err(EncodeError::TooLong { id, len: data.len() });
    }
    let start = out.len();
    out.extend_from_slice(&[HEADER_0, HEADER_1, (data.len() + 3) as u8, id]);
    out.extend_from_slice(data);
    let sum = checksum(&out[start + 3..]);
    out.extend_from_slice(&sum.to_be_bytes());
    Ok(())
}

/// A framing error the stream parser found and skipped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The byte count after a header is outside 3..=200.
    #[error(
        "ARCOS packet: byte 2 (byte count) is {count}, must be {MIN_BYTE_COUNT}..={MAX_BYTE_COUNT}; resynchronising"
    )]
    BadByteCount {
        /// The byte count found.
        count: u8,
    },
    /// The checksum bytes do not match the body.
    #[error(
        "ARCOS packet 0x{id:02X} ({len} bytes): checksum bytes {byte_hi}-{byte_lo} are 0x{found:04X}, the body sums to 0x{expected:04X}; resynchronising"
    )]
    BadChecksum {
        /// Command or packet type byte of the rejected packet.
        id: u8,
        /// Length of the rejected packet on the wire.
        len: usize,
        /// Byte number of the checksum's high byte.
        byte_hi: usize,
        /// Byte number of the checksum's low byte.
        byte_lo: usize,
        /// Checksum computed from the body.
        expected: u16,
        /// Checksum in the packet.
        found: u16,
    },
}

/// What a [`PacketParser`] has seen since it was made.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ParserStats {
    /// Bytes fed in.
    pub bytes: u64,
    /// Packets with a valid checksum delivered.
    pub packets: u64,
    /// Bytes discarded while looking for a packet (before a header, or of a rejected packet).
    pub dropped_bytes: u64,
    /// Packets rejected for their checksum.
    pub checksum_errors: u64,
    /// Headers followed by an impossible byte count.
    pub byte_count_errors: u64,
}

const BUF_LEN: usize = 2 * MAX_PACKET_LEN;

/// Finds packets in a byte stream.
///
/// Bytes before a header are skipped (a robot may see a modem string, a client may see the tail
/// of a packet it came in on). A header followed by an impossible byte count, or a packet whose
/// checksum does not match, is rejected by dropping only its first byte and searching again
/// from the next, so a garbage `0xFA 0xFB` never swallows the real packets after it (ARIA skips
/// the whole claimed length instead). Every byte fed in ends up in exactly one of: a delivered
/// packet, [`ParserStats::dropped_bytes`], or [`pending`](Self::pending).
///
/// Fixed-size buffer, no allocation.
#[derive(Debug, Clone)]
pub struct PacketParser {
    buf: [u8; BUF_LEN],
    start: usize,
    end: usize,
    stats: ParserStats,
}

impl Default for PacketParser {
    fn default() -> Self {
        Self::new()
    }
}

impl PacketParser {
    /// An empty parser.
    pub fn new() -> Self {
        Self { buf: [0; BUF_LEN], start: 0, end: 0, stats: ParserStats::default() }
    }

    /// Counters since the parser was made.
    pub fn stats(&self) -> ParserStats {
        self.stats
    }

    /// Bytes held back: the start of a packet not complete yet.
    pub fn pending(&self) -> usize {
        self.end - self.start
    }

    /// Forgets the bytes held back (a new connection starts clean); they count as dropped.
    pub fn clear(&mut self) {
        self.stats.dropped_bytes += self.pending() as u64;
        self.start = 0;
        self.end = 0;
    }

    /// Feeds bytes and calls `on_packet` for every packet completed by them, in order, and for
    /// every framing error skipped on the way.
    pub fn feed(&mut self, mut bytes: &[u8], mut on_packet: impl FnMut(Result<Packet<'_>, FrameError>)) {
        self.stats.bytes += bytes.len() as u64;
        while !bytes.is_empty() {
            if self.start > 0 {
                self.buf.copy_within(self.start..self.end, 0);
                self.end -= self.start;
                self.start = 0;
            }
            let n = (BUF_LEN - self.end).min(bytes.len());
            self.buf[self.end..self.end + n].copy_from_slice(&bytes[..n]);
            self.end += n;
            bytes = &bytes[n..];
            self.process(&mut on_packet);
        }
    }

    fn drop_front(&mut self, n: usize) {
        self.start += n;
        self.stats.dropped_bytes += n as u64;
    }

    fn process(&mut self, on_packet: &mut impl FnMut(Result<Packet<'_>, FrameError>)) {
        loop {
            let avail = &self.buf[self.start..self.end];
            let header = avail.windows(2).position(|w| w == [HEADER_0, HEADER_1]);
            match header {
                Some(0) => {}
                Some(pos) => {
                    self.drop_front(pos);
                    continue;
                }
                None => {
                    // Keep a trailing 0xFA: it may be the first half of the next header.
                    let keep = usize::from(avail.last() == Some(&HEADER_0));
                    self.drop_front(avail.len() - keep);
                    return;
                }
            }
            if avail.len() < 3 {
                return;
            }
            let count = avail[2];
            if !(MIN_BYTE_COUNT..=MAX_BYTE_COUNT).contains(&count) {
                self.stats.byte_count_errors += 1;
                on_packet(Err(FrameError::BadByteCount { count }));
                self.drop_front(1);
                continue;
            }
            let len = 3 + count as usize;
            if avail.len() < len {
                return;
            }
            let body = &avail[3..len - 2];
            let found = u16::from_be_bytes([avail[len - 2], avail[len - 1]]);
            let expected = checksum(body);
            if expected == found {
                on_packet(Ok(Packet { id: body[0], data: &body[1..] }));
                self.stats.packets += 1;
                self.start += len;
            } else {
                self.stats.checksum_errors += 1;
                on_packet(Err(FrameError::BadChecksum {
                    id: body[0],
                    len,
                    byte_hi: len - 2,
                    byte_lo: len - 1,
                    expected,
                    found,
                }));
                self.drop_front(1);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_all(parser: &mut PacketParser, bytes: &[u8]) -> (Vec<(u8, Vec<u8>)>, Vec<FrameError>) {
        let mut packets = Vec::new();
        let mut errors = Vec::new();
        parser.feed(bytes, |r| match r {
            Ok(p) => packets.push((p.id, p.data.to_vec())),
            Err(e) => errors.push(e),
        });
        (packets, errors)
    }

    #[test]
    fn encodes_vel_200_as_in_the_manual() {
        let mut out = Vec::new();
        encode(11, &[0x3B, 0xC8, 0x00], &mut out).unwrap();
        assert_eq!(out, [0xFA, 0xFB, 0x06, 0x0B, 0x3B, 0xC8, 0x00, 0xD3, 0x3B]);
        let err = encode(1, &[0; MAX_DATA_LEN + 1], &mut out).unwrap_err();
        assert!(err.to_string().contains("198 argument bytes"), "{err}");
    }

    #[test]
    fn skips_a_modem_string_and_splits_across_feeds() {
        let mut parser = PacketParser::new();
        let mut stream = b"WMS2\r".to_vec();
        stream.extend_from_slice(&[0xFA, 0xFB, 0x03, 0x00, 0x00, 0x00]);
        stream.extend_from_slice(&[0xFA, 0xFB, 0x06, 0x0B, 0x3B, 0xC8, 0x00, 0xD3, 0x3B]);
        let (a, _) = parse_all(&mut parser, &stream[..9]);
        assert!(a.is_empty());
        assert_eq!(parser.pending(), 4);
        let (b, errors) = parse_all(&mut parser, &stream[9..]);
        assert!(errors.is_empty());
        assert_eq!(b, vec![(0, vec![]), (11, vec![0x3B, 0xC8, 0x00])]);
        let s = parser.stats();
        assert_eq!((s.packets, s.dropped_bytes, s.bytes), (2, 5, stream.len() as u64));
    }

    #[test]
    fn bad_checksum_is_named_and_the_next_packet_survives() {
        let mut parser = PacketParser::new();
        // A corrupted VEL whose byte count would swallow the following SYNC1.
        let stream = [0xFA, 0xFB, 0x06, 0x0B, 0x3B, 0xC8, 0x01, 0xD3, 0x3B, 0xFA, 0xFB, 0x03, 0x01, 0x00, 0x01];
        let (packets, errors) = parse_all(&mut parser, &stream);
        assert_eq!(packets, vec![(1, vec![])]);
        let text = errors[0].to_string();
        assert!(text.contains("0x0B") && text.contains("checksum bytes 7-8") && text.contains("0xD33C"), "{text}");
        assert_eq!(parser.stats().checksum_errors, 1);
        assert_eq!(parser.stats().dropped_bytes, 9);
    }

    #[test]
    fn impossible_byte_count_resynchronises() {
        let mut parser = PacketParser::new();
        let stream = [0xFA, 0xFB, 0x02, 0xFA, 0xFB, 0x03, 0x02, 0x00, 0x02];
        let (packets, errors) = parse_all(&mut parser, &stream);
        assert_eq!(packets, vec![(2, vec![])]);
        assert_eq!(errors, vec![FrameError::BadByteCount { count: 2 }]);
        assert!(errors[0].to_string().contains("byte 2 (byte count) is 2"));
        let mut p2 = PacketParser::new();
        let (_, e2) = parse_all(&mut p2, &[0xFA, 0xFB, 201]);
        assert_eq!(e2, vec![FrameError::BadByteCount { count: 201 }]);
    }

    #[test]
    fn longest_packet_round_trips_byte_by_byte() {
        let data: Vec<u8> = (0..MAX_DATA_LEN as u32).map(|i| (i * 7) as u8).collect();
        let mut wire = Vec::new();
        encode(0x32, &data, &mut wire).unwrap();
        assert_eq!(wire.len(), MAX_PACKET_LEN);
        let mut parser = PacketParser::new();
        let mut got = Vec::new();
        for b in &wire {
            parser.feed(std::slice::from_ref(b), |r| got.push(r.map(|p| (p.id, p.data.to_vec()))));
        }
        assert_eq!(got, vec![Ok((0x32, data))]);
        parser.clear();
        assert_eq!(parser.pending(), 0);
    }
}
