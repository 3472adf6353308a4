//! The SICK LMS200 telegram protocol: framing and CRC, the requests a driver needs, scan
//! telegrams (the emulated scanner is `mmae_emulator::lms200`).
//!
//! - [`crc`]: the CRC-16 of the SICK reference algorithm;
//! - [`telegram`]: framing and a [`StreamParser`] that resynchronises on STX and counts the
//!   bytes it drops;
//! - [`command`]: requests (`0x20`, `0x31`, `0x3A`, `0x3B`, `0x74`, `0x77`, ...) and replies;
//! - [`units`]: millimetre and centimetre mode;
//! - [`scan`]: `0xB0` scans into metres, with the special values as flagged invalid beams;
//!
//! Byte layouts come from the LMS2xx telegram listing as the open drivers implement it:
//! sicktoolbox (`SickLMS2xx.cc`, `SickLMS2xxMessage.cc`, `SickLMS2xxBufferMonitor.cc`), Player's
//! `sicklms200.cc`, and the special-value table of sicktoolbox_wrapper's `sicklms.cpp`. Device
//! units (mm, cm, 1/100 degree) stay inside this module; [`scan::Scan::to_laser_scan`] hands out
//! metres.

pub mod command;
pub mod crc;
pub mod scan;
pub mod telegram;
pub mod units;

pub use command::{BaudRate, Config, OperatingMode, Reply, ReplyError, Request, StatusReply, measuring_mode};
pub use scan::{Code, Scan, ScanError};
pub use telegram::{Frame, ParserStats, StreamParser, Telegram};
pub use units::Units;

/// Feeds arbitrary bytes through both stream parsers and decodes whatever they find as scans
/// and replies, as the fuzz target and its property test do; returns the host parser's counters.
/// It must never panic, whatever the input. `mmae_emulator::lms200::fuzz_parse` adds the
/// emulated scanner's side.
pub fn fuzz_parse(bytes: &[u8]) -> ParserStats {
    let mut host = StreamParser::from_scanner();
    let mut scanner = StreamParser::to_scanner();
    // Uneven chunks, so telegrams split across pushes are exercised too.
    let split = bytes.first().map_or(1, |&b| usize::from(b % 7) + 1);
    for chunk in bytes.chunks(split) {
        host.push(chunk);
        scanner.push(chunk);
        while let Some(frame) = host.next_frame() {
            if let Frame::Telegram(t) = frame {
                let _ = t.to_bytes();
                if let Ok(scan) = Scan::decode(&t.payload) {
                    let laser = scan.to_laser_scan(1, 1, 0);
                    debug_assert!(laser.validate().is_ok());
                }
                if let Ok(reply) = Reply::split(&t.payload) {
                    let _ = reply.type_string();
                    let _ = reply.mode_accepted();
                    let _ = reply.status_reply();
                    let _ = reply.variant_reply();
                    let _ = reply.config();
                    let _ = reply.config_written();
                }
            }
        }
        while let Some(frame) = scanner.next_frame() {
            if let Frame::Telegram(t) = frame {
                let _ = Request::decode(&t.payload);
            }
        }
    }
    host.stats()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fuzz_parse_counts_garbage() {
        let stats = fuzz_parse(&[0x02, 0x80, 0x01, 0x00, 0xB0, 0x00, 0x00, 0xff]);
        assert_eq!(stats.telegrams, 0);
        assert!(stats.dropped_bytes >= 1);
        assert_eq!(fuzz_parse(&[]), ParserStats::default());
        let mut scan = Vec::new();
        scan::encode_scan(&[1.5; scan::BEAMS], Units::Mm, 0, &mut scan);
        let stats = fuzz_parse(&scan);
        assert_eq!((stats.telegrams, stats.dropped_bytes), (1, 0));
    }
}
