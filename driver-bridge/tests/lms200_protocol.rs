//! The LMS200 protocol against known byte sequences, round trips, and properties of the stream
//! parser on damaged streams.

use mmae_driver_bridge::lms200::command::{BaudRate, OperatingMode, Request};
use mmae_driver_bridge::lms200::crc::crc16;
use mmae_driver_bridge::lms200::scan::{self, BEAMS, Scan, encode_scan};
use mmae_driver_bridge::lms200::telegram::{
    ACK, ADDRESS_FROM_SCANNER, ADDRESS_TO_SCANNER, Frame, MAX_PAYLOAD_LEN, NACK, STX, StreamParser, encode_telegram,
};
use mmae_driver_bridge::lms200::{Units, fuzz_parse};
use proptest::prelude::*;

fn request_bytes(request: Request) -> Vec<u8> {
    let mut out = Vec::new();
    encode_telegram(ADDRESS_TO_SCANNER, &request.payload(), &mut out).unwrap();
    out
}

fn frames(parser: &mut StreamParser) -> Vec<Frame> {
    std::iter::from_fn(|| parser.next_frame()).collect()
}

/// Telegrams whose bytes are fixed by the references: the continuous-output telegram,
/// and the status request. Both check the CRC byte order (low byte first) too.
#[test]
fn lms200_known_telegrams() {
    assert_eq!(
        request_bytes(Request::SwitchMode(OperatingMode::ContinuousAll)),
        [0x02, 0x00, 0x02, 0x00, 0x20, 0x24, 0x34, 0x08]
    );
    assert_eq!(request_bytes(Request::Status), [0x02, 0x00, 0x01, 0x00, 0x31, 0x15, 0x12]);
    // Every known telegram checks out: recomputing its CRC over header and payload gives its
    // last two bytes.
    for bytes in
        [[0x02, 0x00, 0x02, 0x00, 0x20, 0x24, 0x34, 0x08].as_slice(), &[0x02, 0x00, 0x01, 0x00, 0x31, 0x15, 0x12]]
    {
        let n = bytes.len();
        assert_eq!(crc16(&bytes[..n - 2]).to_le_bytes(), [bytes[n - 2], bytes[n - 1]]);
    }
    // The rate changes of the telegram listing: 0x20 with 0x40 (38400), 0x41, 0x42, 0x48.
    for (baud, mode) in
        [(BaudRate::B38400, 0x40), (BaudRate::B19200, 0x41), (BaudRate::B9600, 0x42), (BaudRate::B500k, 0x48)]
    {
        let bytes = request_bytes(Request::SwitchMode(OperatingMode::Baud(baud)));
        assert_eq!(&bytes[..6], &[0x02, 0x00, 0x02, 0x00, 0x20, mode]);
        assert_eq!(crc16(&bytes[..6]).to_le_bytes(), [bytes[6], bytes[7]]);
    }
    // Stop continuous output (Player's RequestLaserStopStream) and the 180/1 variant.
    assert_eq!(
        &request_bytes(Request::SwitchMode(OperatingMode::OnRequest))[..6],
        &[0x02, 0x00, 0x02, 0x00, 0x20, 0x25]
    );
    assert_eq!(&request_bytes(Request::VARIANT_180_1)[..9], &[0x02, 0x00, 0x05, 0x00, 0x3B, 0xB4, 0x00, 0x64, 0x00]);
}

/// A 0xB0 telegram built byte by byte decodes to the right metres and flags.
#[test]
fn lms200_hand_built_scan_telegram() {
    let mut payload = vec![0xB0, 0xB5, 0x40]; // 181 values, units bits 01: mm
    for i in 0..BEAMS {
        let value: u16 = match i {
            0 => 8183,   // beyond range
            90 => 8190,  // dazzled
            180 => 8191, // not valid
            _ => 500 + i as u16,
        };
        payload.extend_from_slice(&value.to_le_bytes());
    }
    payload.push(0x00);
    let mut bytes = Vec::new();
    encode_telegram(ADDRESS_FROM_SCANNER, &payload, &mut bytes).unwrap();
    assert_eq!(bytes.len(), 372);
    assert_eq!(&bytes[..5], &[0x02, 0x80, 0x6E, 0x01, 0xB0]);

    let mut parser = StreamParser::from_scanner();
    parser.push(&bytes);
    let found = frames(&mut parser);
    let [Frame::Telegram(t)] = found.as_slice() else { panic!("one telegram expected, got {found:?}") };
    let scan = Scan::decode(&t.payload).unwrap();
    let laser = scan.to_laser_scan(1, 1, 0);
    assert_eq!(laser.ranges_m[0], f32::INFINITY);
    assert!(laser.ranges_m[90].is_nan() && laser.ranges_m[180].is_nan());
    assert!((laser.ranges_m[1] - 0.501).abs() < 1e-6);
    assert_eq!(laser.invalid_beams, 3);
    laser.validate().unwrap();
}

fn range_strategy() -> impl Strategy<Value = f32> {
    prop_oneof![
        8 => 0.0f32..8.18,
        1 => Just(f32::INFINITY),
        1 => Just(f32::NAN),
    ]
}

fn ranges_strategy() -> impl Strategy<Value = [f32; BEAMS]> {
    proptest::collection::vec(range_strategy(), BEAMS).prop_map(|v| v.try_into().unwrap())
}

fn telegram_strategy() -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(any::<u8>(), 1..=64).prop_map(|payload| {
        let mut out = Vec::new();
        encode_telegram(ADDRESS_FROM_SCANNER, &payload, &mut out).unwrap();
        out
    })
}

/// Garbage that holds no STX, ACK or NACK byte: nothing in it can start a frame.
fn garbage_strategy() -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(any::<u8>().prop_filter("no frame start", |b| ![STX, ACK, NACK].contains(b)), 0..40)
}

proptest! {
    #[test]
    fn lms200_telegram_round_trip(address in any::<u8>(), payload in proptest::collection::vec(any::<u8>(), 1..=MAX_PAYLOAD_LEN)) {
        let mut bytes = Vec::new();
        encode_telegram(address, &payload, &mut bytes).unwrap();
        let mut parser = StreamParser::new(address, false);
        parser.push(&bytes);
        prop_assert_eq!(parser.next_frame(), Some(Frame::Telegram(mmae_driver_bridge::lms200::Telegram { address, payload })));
        prop_assert_eq!(parser.stats().dropped_bytes, 0);
    }

    #[test]
    fn lms200_scan_round_trip(ranges in ranges_strategy(), cm in any::<bool>(), status in any::<u8>()) {
        let units = if cm { Units::Cm } else { Units::Mm };
        let mut bytes = Vec::new();
        encode_scan(&ranges, units, status, &mut bytes);
        let mut parser = StreamParser::from_scanner();
        parser.push(&bytes);
        let Some(Frame::Telegram(t)) = parser.next_frame() else { panic!("no telegram") };
        let scan = Scan::decode(&t.payload).unwrap();
        prop_assert_eq!(scan.units, units);
        prop_assert_eq!(scan.status, status);
        let step = units.metres_per_count();
        for (i, (&sent, got)) in ranges.iter().zip(scan.ranges_m()).enumerate() {
            if sent.is_nan() {
                prop_assert!(got.is_nan(), "beam {}: NaN became {}", i, got);
            } else if sent.is_infinite() || sent / step >= 8182.5 {
                prop_assert_eq!(got, f32::INFINITY, "beam {}", i);
            } else {
                prop_assert!((got - sent).abs() <= step * 0.5 + 1e-5, "beam {}: {} became {}", i, sent, got);
            }
        }
        // Encoding the decoded scan gives the same bytes again.
        let mut again = Vec::new();
        encode_scan(&scan.ranges_m(), units, status, &mut again);
        prop_assert_eq!(again, bytes);
    }

    /// Telegrams with garbage between them are all found, and exactly the garbage is dropped.
    #[test]
    fn lms200_parser_resynchronises_after_garbage(
        parts in proptest::collection::vec((garbage_strategy(), telegram_strategy()), 1..8),
        chunk in 1usize..50,
    ) {
        let mut stream = Vec::new();
        let mut garbage_len = 0;
        for (garbage, telegram) in &parts {
            garbage_len += garbage.len();
            stream.extend(garbage);
            stream.extend(telegram);
        }
        let mut parser = StreamParser::from_scanner();
        let mut found = Vec::new();
        for piece in stream.chunks(chunk) {
            parser.push(piece);
            found.extend(frames(&mut parser));
        }
        prop_assert_eq!(found.len(), parts.len());
        for (frame, (_, telegram)) in found.iter().zip(&parts) {
            let Frame::Telegram(t) = frame else { panic!("{frame:?}") };
            prop_assert_eq!(&t.to_bytes(), telegram);
        }
        prop_assert_eq!(parser.stats().dropped_bytes, garbage_len as u64);
        prop_assert_eq!(parser.pending(), 0);
    }

    /// A bit flipped in one telegram's payload or CRC loses that telegram only; the CRC error
    /// is counted and its bytes are skipped.
    #[test]
    fn lms200_parser_skips_a_corrupted_telegram(
        telegrams in proptest::collection::vec(telegram_strategy(), 2..6),
        which in any::<prop::sample::Index>(),
        position in any::<prop::sample::Index>(),
        bit in 0u8..8,
    ) {
        let victim = which.index(telegrams.len());
        let mut stream = Vec::new();
        for (i, t) in telegrams.iter().enumerate() {
            let mut t = t.clone();
            if i == victim {
                // Past the 4 header bytes: a flip there always breaks the CRC.
                let at = 4 + position.index(t.len() - 4);
                t[at] ^= 1 << bit;
            }
            stream.extend(t);
        }
        let mut parser = StreamParser::from_scanner();
        parser.push(&stream);
        let found: Vec<Vec<u8>> = frames(&mut parser)
            .into_iter()
            .filter_map(|f| match f { Frame::Telegram(t) => Some(t.to_bytes()), _ => None })
            .collect();
        let expected: Vec<Vec<u8>> = telegrams.iter().enumerate().filter(|(i, _)| *i != victim).map(|(_, t)| t.clone()).collect();
        prop_assert_eq!(found, expected);
        prop_assert!(parser.stats().crc_errors >= 1);
        // Its bytes are dropped, read as stray ACK/NACK bytes, or (a false start at the very end)
        // still held.
        let s = parser.stats();
        prop_assert!(s.dropped_bytes + s.acks + s.nacks + parser.pending() as u64 >= telegrams[victim].len() as u64);
    }

    /// Whatever the bytes, every one of them is accounted for: in a telegram, an ACK/NACK,
    /// dropped, or still pending.
    #[test]
    fn lms200_parser_accounts_for_every_byte(bytes in proptest::collection::vec(any::<u8>(), 0..2000), chunk in 1usize..400) {
        let mut parser = StreamParser::from_scanner();
        let mut in_telegrams = 0u64;
        for piece in bytes.chunks(chunk) {
            parser.push(piece);
            for frame in frames(&mut parser) {
                if let Frame::Telegram(t) = frame {
                    in_telegrams += t.wire_len() as u64;
                }
            }
        }
        let s = parser.stats();
        prop_assert_eq!(in_telegrams + s.acks + s.nacks + s.dropped_bytes + parser.pending() as u64, bytes.len() as u64);
    }

    /// The fuzz target's function on random bytes: no panic.
    #[test]
    fn lms200_fuzz_parse_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..3000)) {
        let stats = fuzz_parse(&bytes);
        prop_assert!(stats.dropped_bytes <= bytes.len() as u64);
    }

    /// Random bytes with real telegrams spliced in: no panic, and the telegrams after the last
    /// garbage are found.
    #[test]
    fn lms200_fuzz_parse_on_spliced_telegrams(garbage in proptest::collection::vec(any::<u8>(), 0..500), ranges in ranges_strategy()) {
        let mut bytes = garbage;
        encode_scan(&ranges, Units::Mm, 0, &mut bytes);
        encode_scan(&ranges, Units::Mm, 0, &mut bytes);
        let stats = fuzz_parse(&bytes);
        prop_assert!(stats.telegrams >= 1);
    }
}

#[test]
fn lms200_scan_code_table() {
    use scan::Code;
    assert_eq!(Code::of(8183), Some(Code::BeyondRange));
    assert_eq!(Code::of(8186), Some(Code::ChannelError));
    assert_eq!(Code::of(8187), Some(Code::LowSignalToNoise));
    assert_eq!(Code::of(8189), Some(Code::Overflow));
    assert_eq!(Code::of(8190), Some(Code::Dazzled));
    assert_eq!(Code::of(8191), Some(Code::NotValid));
    assert_eq!(Code::of(8184), Some(Code::Unlisted(8184)));
    assert_eq!(Code::of(8182), None);
}
