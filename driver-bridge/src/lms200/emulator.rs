//! An emulated LMS200: answers the telegrams a driver sends and streams scans it is given.
//!
//! The model is the scanner's side of the line, without I/O or a clock of its own: the caller
//! hands it the host's bytes and the time, and writes what it produces to the line. It behaves
//! as a real LMS200 does in the ways a driver must cope with:
//!
//! - after power-on it talks at 9600 baud and sends nothing unasked;
//! - garbage before an STX is skipped; a telegram with a bad CRC gets NACK (`0x15`); a good one
//!   gets ACK (`0x06`) and then its reply; an unknown command gets reply `0x92`;
//! - a rate change (`0x20 0x40`..) is answered at the old rate and takes effect once the reply
//!   is on the line: [`baud_rate`](Lms200Emulator::baud_rate) reports the new rate from the
//!   first call of `receive`, `scan_due` or `send_scan` at or after the reply's line time;
//! - in continuous mode (`0x20 0x24`) it sends one `0xB0` telegram each time the line is free
//!   again, at most at the mirror's 75 Hz: about 10 Hz at 38400 baud (372 bytes of 10 bits);
//! - rate and mode survive the host going away; only [`reset`](Lms200Emulator::reset) (a power
//!   cycle) brings it back to 9600 baud, not streaming.
//!
//! Its type string ends in `(mmae emulator)`, which is how a driver can tell it apart.

use super::command::{
    BaudRate, CONFIG_LEN, Config, INSTALLATION_PASSWORD, OperatingMode, Request, STATUS_DATA_LEN, StatusReply,
    UNKNOWN_COMMAND_REPLY,
};
use super::scan::{BEAMS, SCAN_TELEGRAM_LEN, encode_scan};
use super::telegram::{ACK, ADDRESS_FROM_SCANNER, Frame, NACK, StreamParser, encode_telegram};
use super::units::Units;
use core::cell::Cell;

/// The type string the emulator reports to `0x3A`.
pub const EMULATOR_TYPE: &str = "LMS200;30106 (mmae emulator)";
/// What a driver looks for in the type string to know it talks to the emulator.
pub const EMULATOR_MARK: &str = "(mmae emulator)";
/// The system software version in the emulator's status reply.
const SOFTWARE_VERSION: &[u8; 7] = b"V02.30 ";
/// Mirror revolutions per second: no more scans than this.
const MIRROR_HZ: f64 = 75.0;
/// The status byte of every reply: no error.
const STATUS_OK: u8 = 0x00;

/// The emulated scanner.
#[derive(Debug, Clone)]
pub struct Lms200Emulator {
    parser: StreamParser,
    // Cells: the switch is due by time, and `scan_due` (which sees the time) is `&self`.
    baud: Cell<BaudRate>,
    /// A rate change answered but not in force yet, and when it takes effect.
    pending_baud: Cell<Option<(BaudRate, f64)>>,
    mode: u8,
    config: Config,
    angle_deg: u16,
    resolution_cdeg: u16,
    /// Time the last scan telegram went out (or continuous mode began).
    last_scan_s: f64,
    scans_sent: u64,
    nacks_sent: u64,
}

impl Default for Lms200Emulator {
    fn default() -> Self {
        Self::new()
    }
}

impl Lms200Emulator {
    /// Powered on: 9600 baud, not streaming, millimetres, 180 degrees at 1 degree.
    pub fn new() -> Self {
        Self {
            parser: StreamParser::to_scanner(),
            baud: Cell::new(BaudRate::B9600),
            pending_baud: Cell::new(None),
            mode: OperatingMode::OnRequest.byte(),
            config: Config::emulator_default(),
            angle_deg: 180,
            resolution_cdeg: 100,
            last_scan_s: 0.0,
            scans_sent: 0,
            nacks_sent: 0,
        }
    }

    /// Power cycle: back to 9600 baud and not streaming; the configuration (units) is kept, as
    /// it is in the scanner's EEPROM.
    pub fn reset(&mut self) {
        self.parser = StreamParser::to_scanner();
        self.baud.set(BaudRate::B9600);
        self.pending_baud.set(None);
        self.mode = OperatingMode::OnRequest.byte();
    }

    /// Bytes from the host; replies (ACK and the reply telegram, or NACK for a bad CRC) are
    /// appended to `out`. Garbage before an STX is skipped.
    ///
    /// Replies are at the rate the request came at; the answer to a rate change is followed by
    /// the change once it is on the line (see the module documentation).
    pub fn receive(&mut self, bytes: &[u8], now_s: f64, out: &mut Vec<u8>) {
        self.settle_baud(now_s);
        self.parser.push(bytes);
        loop {
            let crc_errors = self.parser.stats().crc_errors;
            let frame = self.parser.next_frame();
            for _ in crc_errors..self.parser.stats().crc_errors {
                out.push(NACK);
                self.nacks_sent += 1;
            }
            match frame {
                Some(Frame::Telegram(telegram)) => self.answer(&telegram.payload, now_s, out),
                Some(Frame::Ack | Frame::Nack) => {}
                None => break,
            }
        }
    }

    /// The rate the scanner talks at, as of the last call that carried the time (`receive`,
    /// `scan_due`, `send_scan`): right after answering a rate change it is still the old rate,
    /// so a caller that checks the rate after `receive` still delivers that reply.
    pub fn baud_rate(&self) -> u32 {
        self.baud.get().bits_per_second()
    }

    /// Puts an answered rate change in force once its reply is on the line.
    fn settle_baud(&self, now_s: f64) {
        if let Some((baud, at_s)) = self.pending_baud.get()
            && now_s >= at_s
        {
            self.baud.set(baud);
            self.pending_baud.set(None);
        }
    }

    /// Whether it is in continuous mode.
    pub fn is_streaming(&self) -> bool {
        self.mode == OperatingMode::ContinuousAll.byte()
    }

    /// The unit of the range values.
    pub fn units(&self) -> Units {
        self.config.units().unwrap_or_default()
    }

    /// Scan telegrams sent so far.
    pub fn scans_sent(&self) -> u64 {
        self.scans_sent
    }

    /// NACKs sent so far (telegrams with a bad CRC).
    pub fn nacks_sent(&self) -> u64 {
        self.nacks_sent
    }

    /// Seconds between scan telegrams at the current rate: the line time of one telegram, but
    /// no less than one mirror revolution.
    pub fn scan_period_s(&self) -> f64 {
        self.baud.get().line_time_s(SCAN_TELEGRAM_LEN).max(1.0 / MIRROR_HZ)
    }

    /// In continuous mode, and the line is free again since the last scan telegram.
    pub fn scan_due(&self, now_s: f64) -> bool {
        self.settle_baud(now_s);
        self.is_streaming() && now_s - self.last_scan_s >= self.scan_period_s()
    }

    /// Encodes one sweep (metres; INFINITY = no return, NaN = invalid) as a `0xB0` telegram in
    /// the current units into `out`.
    pub fn send_scan(&mut self, ranges_m: &[f32; BEAMS], now_s: f64, out: &mut Vec<u8>) {
        self.settle_baud(now_s);
        encode_scan(ranges_m, self.units(), STATUS_OK, out);
        self.scans_sent += 1;
        // Keep the cadence when called on time; after a gap start over from now, no burst.
        let period = self.scan_period_s();
        self.last_scan_s = if now_s - self.last_scan_s < 2.0 * period {
            (self.last_scan_s + period).max(now_s - period)
        } else {
            now_s
        };
    }

    fn answer(&mut self, payload: &[u8], now_s: f64, out: &mut Vec<u8>) {
        out.push(ACK);
        let Ok(request) = Request::decode(payload) else {
            return reply(UNKNOWN_COMMAND_REPLY, &[], out);
        };
        let code = request.reply_command();
        match request {
            Request::SwitchMode(mode) => {
                let accepted = match mode {
                    OperatingMode::Installation { password } => password == INSTALLATION_PASSWORD,
                    _ => true,
                };
                let start = out.len();
                reply(code, &[if accepted { 0x00 } else { 0x01 }], out);
                if accepted {
                    match mode {
                        OperatingMode::Baud(baud) => {
                            // The ACK and the reply go out at the old rate first.
                            let on_line_s = self.baud.get().line_time_s(out.len() - start + 1);
                            self.pending_baud.set(Some((baud, now_s + on_line_s)));
                        }
                        OperatingMode::ContinuousAll => {
                            self.mode = mode.byte();
                            // The first scan follows once the reply is out and a sweep is done.
                            self.last_scan_s = now_s;
                        }
                        _ => self.mode = mode.byte(),
                    }
                }
            }
            Request::Status => reply(code, &self.status_data(), out),
            Request::Errors => reply(code, &[], out),
            Request::Type => reply(code, EMULATOR_TYPE.as_bytes(), out),
            Request::Variant { angle_deg, resolution_cdeg } => {
                // Only the 181-beam variant is emulated.
                let accepted = (angle_deg, resolution_cdeg) == (180, 100);
                let mut data = vec![u8::from(accepted)];
                data.extend_from_slice(&self.angle_deg.to_le_bytes());
                data.extend_from_slice(&self.resolution_cdeg.to_le_bytes());
                reply(code, &data, out);
            }
            Request::ReadConfig => reply(code, &self.config.0, out),
            Request::WriteConfig(config) => {
                let accepted = self.mode == OperatingMode::INSTALLATION.byte()
                    && config.units().is_some()
                    && config.measuring_mode() == 0x00;
                if accepted {
                    self.config = config;
                }
                let mut data = Vec::with_capacity(1 + CONFIG_LEN);
                data.push(u8::from(accepted));
                data.extend_from_slice(&self.config.0);
                reply(code, &data, out);
            }
        }
    }

    fn status_data(&self) -> [u8; STATUS_DATA_LEN] {
        let mut d = [0u8; STATUS_DATA_LEN];
        d[StatusReply::SOFTWARE_VERSION].copy_from_slice(SOFTWARE_VERSION);
        d[StatusReply::OPERATING_MODE] = self.mode;
        d[StatusReply::MEASURING_MODE] = self.config.measuring_mode();
        d[StatusReply::ANGLE..StatusReply::ANGLE + 2].copy_from_slice(&self.angle_deg.to_le_bytes());
        d[StatusReply::RESOLUTION..StatusReply::RESOLUTION + 2].copy_from_slice(&self.resolution_cdeg.to_le_bytes());
        d[StatusReply::UNITS] = self.units().config_byte();
        d[StatusReply::LASER_ON] = 1;
        d
    }
}

fn reply(command: u8, data: &[u8], out: &mut Vec<u8>) {
    let mut payload = Vec::with_capacity(data.len() + 2);
    payload.push(command);
    payload.extend_from_slice(data);
    payload.push(STATUS_OK);
    // Every reply here is far below the length limit.
    let _ = encode_telegram(ADDRESS_FROM_SCANNER, &payload, out);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lms200::command::Reply;
    use crate::lms200::scan::Scan;
    use crate::lms200::telegram::{ADDRESS_TO_SCANNER, Telegram};

    fn request(emulator: &mut Lms200Emulator, request: Request, now_s: f64) -> Vec<Frame> {
        let mut bytes = Vec::new();
        encode_telegram(ADDRESS_TO_SCANNER, &request.payload(), &mut bytes).unwrap();
        let mut out = Vec::new();
        emulator.receive(&bytes, now_s, &mut out);
        let mut parser = StreamParser::from_scanner();
        parser.push(&out);
        std::iter::from_fn(|| parser.next_frame()).collect()
    }

    fn reply_of(frames: &[Frame]) -> &Telegram {
        match frames {
            [Frame::Ack, Frame::Telegram(t)] => t,
            other => panic!("expected ACK and a reply, got {other:?}"),
        }
    }

    #[test]
    fn answers_the_start_up_sequence() {
        let mut lms = Lms200Emulator::new();
        assert_eq!(lms.baud_rate(), 9600);
        let frames = request(&mut lms, Request::SwitchMode(OperatingMode::Baud(BaudRate::B38400)), 0.0);
        let t = reply_of(&frames);
        assert_eq!(t.payload, [0xA0, 0x00, 0x00]);
        // ACK and the 9-byte reply take 10.4 ms at 9600 baud; then the rate changes.
        assert!(!lms.scan_due(0.010));
        assert_eq!(lms.baud_rate(), 9600);
        assert!(!lms.scan_due(0.011));
        assert_eq!(lms.baud_rate(), 38400);

        let frames = request(&mut lms, Request::Status, 0.1);
        let status = Reply::split(&reply_of(&frames).payload).unwrap().status_reply().unwrap();
        assert_eq!((status.angle_deg, status.resolution_cdeg, status.units), (180, 100, Units::Mm));
        assert_eq!(status.software_version, "V02.30");

        let frames = request(&mut lms, Request::Type, 0.2);
        assert_eq!(Reply::split(&reply_of(&frames).payload).unwrap().type_string(), EMULATOR_TYPE);

        let frames = request(&mut lms, Request::VARIANT_180_1, 0.3);
        assert!(Reply::split(&reply_of(&frames).payload).unwrap().variant_reply().unwrap().accepted);

        assert!(!lms.scan_due(0.4));
        request(&mut lms, Request::SwitchMode(OperatingMode::ContinuousAll), 0.4);
        assert!(lms.is_streaming());
        assert!(!lms.scan_due(0.45));
        assert!(lms.scan_due(0.4 + 0.0969));
        let mut out = Vec::new();
        let mut ranges = [2.0f32; BEAMS];
        ranges[0] = f32::INFINITY;
        lms.send_scan(&ranges, 0.5, &mut out);
        assert_eq!(out.len(), SCAN_TELEGRAM_LEN);
        let mut parser = StreamParser::from_scanner();
        parser.push(&out);
        let Some(Frame::Telegram(t)) = parser.next_frame() else { panic!() };
        let scan = Scan::decode(&t.payload).unwrap();
        assert_eq!(scan.range_m(0), f32::INFINITY);
        assert!((scan.range_m(1) - 2.0).abs() < 1e-6);
    }

    #[test]
    fn changes_units_in_installation_mode_only() {
        let mut lms = Lms200Emulator::new();
        let config = Config::emulator_default().with_units(Units::Cm);
        let frames = request(&mut lms, Request::WriteConfig(config), 0.0);
        let (accepted, _) = Reply::split(&reply_of(&frames).payload).unwrap().config_written().unwrap();
        assert!(!accepted);
        let wrong = Request::SwitchMode(OperatingMode::Installation { password: *b"WRONG_PW" });
        assert_eq!(reply_of(&request(&mut lms, wrong, 0.0)).payload, [0xA0, 0x01, 0x00]);
        request(&mut lms, Request::SwitchMode(OperatingMode::INSTALLATION), 0.0);
        let frames = request(&mut lms, Request::WriteConfig(config), 0.0);
        let (accepted, now) = Reply::split(&reply_of(&frames).payload).unwrap().config_written().unwrap();
        assert!(accepted);
        assert_eq!(now.units(), Some(Units::Cm));
        assert_eq!(lms.units(), Units::Cm);
    }

    #[test]
    fn nacks_bad_crcs_and_skips_garbage() {
        let mut lms = Lms200Emulator::new();
        let mut bytes = vec![0x55, 0xAA, 0x13];
        let mut status = Vec::new();
        encode_telegram(ADDRESS_TO_SCANNER, &[0x31], &mut status).unwrap();
        let mut bad = status.clone();
        *bad.last_mut().unwrap() ^= 1;
        bytes.extend(&bad);
        let mut out = Vec::new();
        lms.receive(&bytes, 0.0, &mut out);
        assert_eq!(out, [NACK]);
        out.clear();
        lms.receive(&status, 0.0, &mut out);
        assert_eq!(out[0], ACK);
        assert_eq!(lms.nacks_sent(), 1);
        let frames = request(&mut lms, Request::Errors, 0.0);
        assert_eq!(reply_of(&frames).payload, [0xB2, 0x00]);
        let mut unknown = Vec::new();
        encode_telegram(ADDRESS_TO_SCANNER, &[0x66], &mut unknown).unwrap();
        out.clear();
        lms.receive(&unknown, 0.0, &mut out);
        assert_eq!(&out[..6], &[ACK, 0x02, 0x80, 0x02, 0x00, UNKNOWN_COMMAND_REPLY]);
    }

    #[test]
    fn keeps_rate_and_stream_until_reset() {
        let mut lms = Lms200Emulator::new();
        request(&mut lms, Request::SwitchMode(OperatingMode::Baud(BaudRate::B500k)), 0.0);
        request(&mut lms, Request::SwitchMode(OperatingMode::ContinuousAll), 0.1);
        assert!((lms.scan_period_s() - 1.0 / 75.0).abs() < 1e-12, "the mirror limits at 500k");
        assert!(lms.is_streaming() && lms.baud_rate() == 500_000);
        lms.reset();
        assert!(!lms.is_streaming());
        assert_eq!(lms.baud_rate(), 9600);
        assert!((lms.scan_period_s() - 0.3875).abs() < 1e-9);
    }
}
