//! An emulated LMS200: answers the telegrams a driver sends and streams the sweeps of its
//! mirror, on a line that keeps the scanner's own time.
//!
//! The model is the scanner's side of the line, without I/O or a clock of its own: the caller
//! hands it the host's bytes and the time, and takes from it the bytes that are on the line by
//! then ([`transmit`](Lms200Emulator::transmit)). It behaves as a real LMS200 does in the ways a
//! driver must cope with:
//!
//! - after power-on it talks at 9600 baud and sends nothing unasked;
//! - every byte it sends takes its line time (10 bits at the current rate): a 181-value scan
//!   telegram (372 bytes) is 96.9 ms on the line at 38400 baud and 7.4 ms at 500 kBd;
//! - garbage before an STX is skipped; a telegram with a bad CRC gets NACK (`0x15`); a good one
//!   gets ACK (`0x06`) and then its reply; an unknown command gets reply `0x92`;
//! - a rate change (`0x20 0x40`..) is answered at the old rate and takes effect once the reply
//!   is on the line;
//! - the mirror turns at 75 Hz: sweep `k` is complete at `k / 75` s, and a telegram can only
//!   carry a complete sweep, once. In continuous mode (`0x20 0x24`) a telegram starts either at
//!   the first sweep completed after the line is free ([`OutputTiming::NextSweep`], the
//!   default: 8 sweeps a telegram, 9.375 scans/s at 38400 baud) or as soon as the line is free,
//!   with the newest sweep ([`OutputTiming::FreeLine`]: 10.32 scans/s at 38400 baud); at 500
//!   kBd both send every sweep, 75 scans/s. A sweep's measurement time is its completion, which
//!   in next-sweep timing is also when its telegram starts;
//! - the measuring mode (configuration block D) is kept as written; only mode `0x00` (8 m/80 m,
//!   fields A, B and dazzle) is emulated, so a unit left in another mode reports it, streams
//!   nothing until it is set back, and accepts mode `0x00` in installation mode;
//! - rate, mode and configuration survive the host going away; only
//!   [`reset`](Lms200Emulator::reset) (a power cycle) brings it back to 9600 baud, not streaming.
//!
//! Its type string ends in `(mmae emulator)`, which is how a driver can tell it apart.

use core::fmt;
use core::str::FromStr;

use mmae_driver_bridge::lms200::command::{
    BaudRate, CONFIG_LEN, Config, INSTALLATION_PASSWORD, OperatingMode, Request, STATUS_DATA_LEN, StatusReply,
    UNKNOWN_COMMAND_REPLY, measuring_mode,
};
use mmae_driver_bridge::lms200::scan::{BEAMS, encode_scan};
use mmae_driver_bridge::lms200::telegram::{ACK, ADDRESS_FROM_SCANNER, Frame, NACK, StreamParser, encode_telegram};
use crate::transmitter::Transmitter;
use mmae_driver_bridge::lms200::units::Units;

/// The type string the emulator reports to `0x3A`.
pub const EMULATOR_TYPE: &str = "LMS200;30106 (mmae emulator)";
pub use mmae_driver_bridge::lms200::command::EMULATOR_MARK;
/// The system software version in the emulator's status reply.
const SOFTWARE_VERSION: &[u8; 7] = b"V02.30 ";
/// Mirror revolutions per second: one sweep each.
pub const MIRROR_HZ: f64 = 75.0;
/// The status byte of every reply: no error.
const STATUS_OK: u8 = 0x00;

/// When a scan telegram starts in continuous mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OutputTiming {
    /// At the first sweep completed after the line is free.
    #[default]
    NextSweep,
    /// As soon as the line is free, with the newest complete sweep not sent yet.
    FreeLine,
}

impl OutputTiming {
    /// The name on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            OutputTiming::NextSweep => "next-sweep",
            OutputTiming::FreeLine => "free-line",
        }
    }
}

impl fmt::Display for OutputTiming {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for OutputTiming {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "next-sweep" => Ok(OutputTiming::NextSweep),
            "free-line" => Ok(OutputTiming::FreeLine),
            other => Err(format!("unknown LMS200 output timing {other:?}: expected next-sweep or free-line")),
        }
    }
}

/// One sweep of the mirror and when its telegram starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sweep {
    /// Sweeps since power-on.
    pub index: u64,
    /// When the sweep was complete: its measurement time, seconds.
    pub measured_s: f64,
    /// When its telegram starts on the line, seconds.
    pub start_s: f64,
}

/// A scan telegram put on the line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SentScan {
    /// The sweep it carries.
    pub sweep: Sweep,
    /// When its last byte is on the line, seconds.
    pub end_s: f64,
    /// The rate it is sent at.
    pub baud: u32,
}

/// The emulated scanner.
#[derive(Debug, Clone)]
pub struct Lms200Emulator {
    parser: StreamParser,
    line: Transmitter,
    baud: BaudRate,
    /// A rate change answered but not in force yet, and when it takes effect.
    pending_baud: Option<(BaudRate, f64)>,
    timing: OutputTiming,
    mode: u8,
    config: Config,
    password: [u8; 8],
    angle_deg: u16,
    resolution_cdeg: u16,
    /// The newest sweep sent; none since streaming began.
    last_sweep_sent: Option<u64>,
    /// No telegram starts before this (continuous mode began then).
    streaming_since_s: f64,
    scans_sent: u64,
    nacks_sent: u64,
}

impl Default for Lms200Emulator {
    fn default() -> Self {
        Self::new()
    }
}

impl Lms200Emulator {
    /// Powered on: 9600 baud, not streaming, millimetres, 180 degrees at 1 degree, measuring
    /// mode 0, next-sweep output timing.
    pub fn new() -> Self {
        Self::with_timing(OutputTiming::default())
    }

    /// As [`new`](Self::new), with the given output timing.
    pub fn with_timing(timing: OutputTiming) -> Self {
        Self {
            parser: StreamParser::to_scanner(),
            line: Transmitter::new(),
            baud: BaudRate::B9600,
            pending_baud: None,
            timing,
            mode: OperatingMode::OnRequest.byte(),
            config: Config::emulator_default(),
            password: INSTALLATION_PASSWORD,
            angle_deg: 180,
            resolution_cdeg: 100,
            last_sweep_sent: None,
            streaming_since_s: 0.0,
            scans_sent: 0,
            nacks_sent: 0,
        }
    }

    /// The same scanner with its configuration in another measuring mode (as a unit left so by
    /// other software).
    pub fn with_measuring_mode(mut self, mode: u8) -> Self {
        self.config = self.config.with_measuring_mode(mode);
        self
    }

    /// The same scanner with another installation password (a unit whose owner changed it):
    /// its configuration cannot be written with the standard one.
    pub fn with_installation_password(mut self, password: [u8; 8]) -> Self {
        self.password = password;
        self
    }

    /// Power cycle: back to 9600 baud and not streaming, nothing on the line; the configuration
    /// (units, measuring mode) is kept, as it is in the scanner's EEPROM.
    pub fn reset(&mut self, now_s: f64) {
        self.parser = StreamParser::to_scanner();
        self.line.clear(now_s);
        self.baud = BaudRate::B9600;
        self.pending_baud = None;
        self.mode = OperatingMode::OnRequest.byte();
    }

    /// Bytes from the host at `now_s`; replies (ACK and the reply telegram, or NACK for a bad
    /// CRC) are queued on the line. Garbage before an STX is skipped.
    pub fn receive(&mut self, bytes: &[u8], now_s: f64) {
        self.settle_baud(now_s);
        self.parser.push(bytes);
        let mut out = Vec::new();
        loop {
            let crc_errors = self.parser.stats().crc_errors;
            let frame = self.parser.next_frame();
            let bad = self.parser.stats().crc_errors - crc_errors;
            out.extend(std::iter::repeat_n(NACK, bad as usize));
            self.nacks_sent += bad;
            match frame {
                Some(Frame::Telegram(telegram)) => self.answer(&telegram.payload, now_s, &mut out),
                Some(Frame::Ack | Frame::Nack) => {}
                None => break,
            }
        }
        if !out.is_empty() {
            self.queue(&out, now_s);
        }
    }

    /// Puts `bytes` on the line at the rate in force when they start.
    fn queue(&mut self, bytes: &[u8], earliest_s: f64) -> (f64, f64, u32) {
        let start = self.line.free_at_s(earliest_s);
        let baud = self.baud_at(start).bits_per_second();
        let (start, end) = self.line.send(bytes, baud, start);
        (start, end, baud)
    }

    /// Appends to `out` the bytes on the line by `now_s`.
    pub fn transmit(&mut self, now_s: f64, out: &mut Vec<u8>) {
        self.transmit_with_rate(now_s, |bytes, _| out.extend_from_slice(bytes));
    }

    /// Hands the bytes on the line by `now_s` to `f`, with the rate each was sent at.
    pub fn transmit_with_rate(&mut self, now_s: f64, f: impl FnMut(&[u8], u32)) {
        self.settle_baud(now_s);
        self.line.take_due_with_rate(now_s, f);
    }

    /// Whether nothing is on its way out (every byte queued has been transmitted).
    pub fn line_idle(&self) -> bool {
        self.line.busy_until_s().is_none()
    }

    /// When the telegram on the line now ends (a caller that wakes then hands its last byte
    /// over on time), or the next scan telegram starts, whichever comes first.
    pub fn next_event_s(&self, now_s: f64) -> Option<f64> {
        let scan = self.next_sweep(now_s).map(|s| s.start_s);
        match (self.line.current_end_s(), scan) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// The rate the scanner talks at, as of the last call that carried the time: right after
    /// answering a rate change it is still the old rate.
    pub fn baud_rate(&self) -> u32 {
        self.baud.bits_per_second()
    }

    /// The rate in force at `t_s`.
    fn baud_at(&self, t_s: f64) -> BaudRate {
        match self.pending_baud {
            Some((baud, at_s)) if t_s >= at_s => baud,
            _ => self.baud,
        }
    }

    /// Puts an answered rate change in force once its reply is on the line.
    fn settle_baud(&mut self, now_s: f64) {
        self.baud = self.baud_at(now_s);
        if self.pending_baud.is_some_and(|(_, at_s)| now_s >= at_s) {
            self.pending_baud = None;
        }
    }

    /// Whether it is in continuous mode.
    pub fn is_streaming(&self) -> bool {
        self.mode == OperatingMode::ContinuousAll.byte()
    }

    /// When telegrams start in continuous mode.
    pub fn timing(&self) -> OutputTiming {
        self.timing
    }

    /// The unit of the range values.
    pub fn units(&self) -> Units {
        self.config.units().unwrap_or_default()
    }

    /// The measuring mode of the configuration.
    pub fn measuring_mode(&self) -> u8 {
        self.config.measuring_mode()
    }

    /// Scan telegrams sent so far.
    pub fn scans_sent(&self) -> u64 {
        self.scans_sent
    }

    /// NACKs sent so far (telegrams with a bad CRC).
    pub fn nacks_sent(&self) -> u64 {
        self.nacks_sent
    }

    /// The sweep the next scan telegram carries and when it starts, as the line stands at
    /// `now_s`; `None` when not streaming (or in a measuring mode not emulated).
    pub fn next_sweep(&self, now_s: f64) -> Option<Sweep> {
        if !self.is_streaming() || self.measuring_mode() != measuring_mode::STANDARD {
            return None;
        }
        // After a stall of the caller, start from the present rather than send a backlog.
        let free = self.line.free_at_s(self.streaming_since_s.max(now_s - 1.0 / MIRROR_HZ));
        let completed_at = |k: u64| k as f64 / MIRROR_HZ;
        let first_unsent = self.last_sweep_sent.map_or(0, |k| k + 1);
        // Sweeps complete at k / 75 s; the small slack keeps a start computed from a sweep time
        // on that sweep.
        let (index, start_s) = match self.timing {
            OutputTiming::NextSweep => {
                let k = ((free * MIRROR_HZ) - 1e-9).ceil().max(0.0) as u64;
                let k = k.max(first_unsent);
                (k, completed_at(k))
            }
            OutputTiming::FreeLine => {
                let start = free.max(completed_at(first_unsent));
                (((start * MIRROR_HZ) + 1e-9).floor().max(first_unsent as f64) as u64, start)
            }
        };
        Some(Sweep { index, measured_s: completed_at(index), start_s })
    }

    /// Encodes the sweep `sweep` (metres; INFINITY = no return, NaN = invalid) as a `0xB0`
    /// telegram in the current units and puts it on the line at its start.
    pub fn send_scan(&mut self, sweep: Sweep, ranges_m: &[f32; BEAMS]) -> SentScan {
        let mut bytes = Vec::with_capacity(mmae_driver_bridge::lms200::scan::SCAN_TELEGRAM_LEN);
        encode_scan(ranges_m, self.units(), STATUS_OK, &mut bytes);
        self.send_scan_bytes(sweep, &bytes)
    }

    /// Puts `bytes` on the line in place of the sweep's telegram, as [`send_scan`] would: a
    /// test's way of sending a damaged telegram or one with garbage after it.
    ///
    /// [`send_scan`]: Self::send_scan
    pub fn send_scan_bytes(&mut self, sweep: Sweep, bytes: &[u8]) -> SentScan {
        let (start_s, end_s, baud) = self.queue(bytes, sweep.start_s);
        self.scans_sent += 1;
        self.last_sweep_sent = Some(sweep.index);
        SentScan { sweep: Sweep { start_s, ..sweep }, end_s, baud }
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
                    OperatingMode::Installation { password } => password == self.password,
                    _ => true,
                };
                let start = out.len();
                reply(code, &[if accepted { 0x00 } else { 0x01 }], out);
                if accepted {
                    match mode {
                        OperatingMode::Baud(baud) => {
                            // The ACK and the reply go out at the old rate first, after whatever
                            // is on the line already.
                            let begin = self.line.free_at_s(now_s);
                            let on_line = self.baud_at(begin).line_time_s(out.len() - start + 1);
                            self.pending_baud = Some((baud, begin + on_line));
                        }
                        OperatingMode::ContinuousAll => {
                            if !self.is_streaming() {
                                self.last_sweep_sent = None;
                            }
                            self.mode = mode.byte();
                            // The first scan follows the reply and the next complete sweep.
                            let begin = self.line.free_at_s(now_s);
                            self.streaming_since_s = begin + self.baud_at(begin).line_time_s(out.len() + 1);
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
                    && config.measuring_mode() == measuring_mode::STANDARD;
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

/// The laser fuzz entry point with the scanner's side: arbitrary bytes through the driver's
/// parsers ([`mmae_driver_bridge::lms200::fuzz_parse`]) and then into an emulator as a host
/// would send them; returns the host parser's counters. It must never panic, whatever the input.
pub fn fuzz_parse(bytes: &[u8]) -> mmae_driver_bridge::lms200::ParserStats {
    let stats = mmae_driver_bridge::lms200::fuzz_parse(bytes);
    let mut emulator = Lms200Emulator::new();
    emulator.receive(bytes, 0.0);
    let mut out = Vec::new();
    emulator.transmit(f64::MAX, &mut out);
    stats
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmae_driver_bridge::lms200::command::Reply;
    use mmae_driver_bridge::lms200::scan::{SCAN_TELEGRAM_LEN, Scan};
    use mmae_driver_bridge::lms200::telegram::{ADDRESS_TO_SCANNER, Telegram};

    /// Sends `request` at `now_s` and returns what is on the line once the reply is out.
    fn request(lms: &mut Lms200Emulator, request: Request, now_s: f64) -> Vec<Frame> {
        let mut bytes = Vec::new();
        encode_telegram(ADDRESS_TO_SCANNER, &request.payload(), &mut bytes).unwrap();
        lms.receive(&bytes, now_s);
        let mut out = Vec::new();
        lms.transmit(now_s + 0.5, &mut out);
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

    /// A scanner streaming at `baud` with `timing` from t = 1 s.
    fn streaming(baud: BaudRate, timing: OutputTiming) -> Lms200Emulator {
        let mut lms = Lms200Emulator::with_timing(timing);
        if baud != BaudRate::B9600 {
            request(&mut lms, Request::SwitchMode(OperatingMode::Baud(baud)), 0.0);
        }
        lms.transmit(0.9, &mut Vec::new());
        let mut bytes = Vec::new();
        encode_telegram(ADDRESS_TO_SCANNER, &Request::SwitchMode(OperatingMode::ContinuousAll).payload(), &mut bytes)
            .unwrap();
        lms.receive(&bytes, 1.0);
        lms
    }

    /// Steps the scanner in 1 ms steps until `until_s`, as the emulator does; the telegrams sent.
    fn run(lms: &mut Lms200Emulator, until_s: f64) -> Vec<SentScan> {
        let mut sent = Vec::new();
        let mut t = 1.0;
        while t < until_s {
            while let Some(sweep) = lms.next_sweep(t).filter(|s| s.start_s <= t) {
                sent.push(lms.send_scan(sweep, &[2.0; BEAMS]));
            }
            lms.transmit(t, &mut Vec::new());
            t += 0.001;
        }
        sent
    }

    #[test]
    fn answers_the_start_up_sequence() {
        let mut lms = Lms200Emulator::new();
        assert_eq!(lms.baud_rate(), 9600);
        let frames = request(&mut lms, Request::SwitchMode(OperatingMode::Baud(BaudRate::B38400)), 0.0);
        let t = reply_of(&frames);
        assert_eq!(t.payload, [0xA0, 0x00, 0x00]);
        // ACK and the 9-byte reply take 10.4 ms at 9600 baud; then the rate changes.
        let mut lms = Lms200Emulator::new();
        let mut bytes = Vec::new();
        encode_telegram(
            ADDRESS_TO_SCANNER,
            &Request::SwitchMode(OperatingMode::Baud(BaudRate::B38400)).payload(),
            &mut bytes,
        )
        .unwrap();
        lms.receive(&bytes, 0.0);
        let mut out = Vec::new();
        lms.transmit(0.010, &mut out);
        assert_eq!((lms.baud_rate(), out.len()), (9600, 9));
        lms.transmit(0.0105, &mut out);
        assert_eq!((lms.baud_rate(), out.len()), (38400, 10));

        let frames = request(&mut lms, Request::Status, 0.1);
        let status = Reply::split(&reply_of(&frames).payload).unwrap().status_reply().unwrap();
        assert_eq!((status.angle_deg, status.resolution_cdeg, status.units), (180, 100, Units::Mm));
        assert_eq!((status.software_version.as_str(), status.measuring_mode), ("V02.30", 0));

        let frames = request(&mut lms, Request::Type, 0.7);
        assert_eq!(Reply::split(&reply_of(&frames).payload).unwrap().type_string(), EMULATOR_TYPE);

        let frames = request(&mut lms, Request::VARIANT_180_1, 1.3);
        assert!(Reply::split(&reply_of(&frames).payload).unwrap().variant_reply().unwrap().accepted);
        assert_eq!(lms.next_sweep(1.9), None);
    }

    #[test]
    fn a_scan_arrives_over_its_line_time() {
        let mut lms = streaming(BaudRate::B38400, OutputTiming::NextSweep);
        // The reply to 0x20 0x24 is on the line by 1.0029 s; the next sweep is complete at
        // 76 / 75 s, and its telegram starts then.
        let sweep = lms.next_sweep(1.0).unwrap();
        assert_eq!(sweep.index, 76);
        assert!((sweep.start_s - 76.0 / 75.0).abs() < 1e-12 && sweep.measured_s == sweep.start_s);
        let mut ranges = [2.0f32; BEAMS];
        ranges[0] = f32::INFINITY;
        let sent = lms.send_scan(sweep, &ranges);
        assert!((sent.end_s - sweep.start_s - 0.096875).abs() < 1e-9, "{sent:?}");
        let mut out = Vec::new();
        lms.transmit(sweep.start_s, &mut out);
        let before = out.len();
        lms.transmit(sweep.start_s + 0.05, &mut out);
        assert_eq!(out.len() - before, (0.05 * 3840.0) as usize, "half the telegram after 50 ms");
        lms.transmit(sent.end_s - 1e-4, &mut out);
        assert_eq!(out.len() - before, SCAN_TELEGRAM_LEN - 1);
        lms.transmit(sent.end_s, &mut out);
        let mut parser = StreamParser::from_scanner();
        parser.push(&out[before..]);
        let Some(Frame::Telegram(t)) = parser.next_frame() else { panic!() };
        let scan = Scan::decode(&t.payload).unwrap();
        assert_eq!(scan.range_m(0), f32::INFINITY);
        assert!((scan.range_m(1) - 2.0).abs() < 1e-6);
    }

    #[test]
    fn at_38400_baud_next_sweep_gives_9_375_and_free_line_10_32_scans_a_second() {
        let mut lms = streaming(BaudRate::B38400, OutputTiming::NextSweep);
        let sent = run(&mut lms, 11.0);
        let gaps: Vec<u64> = sent.windows(2).map(|w| w[1].sweep.index - w[0].sweep.index).collect();
        assert!(gaps.iter().all(|&g| g == 8), "{gaps:?}");
        assert!((sent.len() as f64 - 10.0 * 9.375).abs() <= 1.0, "{}", sent.len());
        assert!(sent.iter().all(|s| s.sweep.start_s == s.sweep.measured_s && s.baud == 38400));

        let mut lms = streaming(BaudRate::B38400, OutputTiming::FreeLine);
        let sent = run(&mut lms, 11.0);
        let starts: Vec<f64> = sent.windows(2).map(|w| w[1].sweep.start_s - w[0].sweep.start_s).collect();
        assert!(starts.iter().all(|&d| (d - 0.096875).abs() < 1e-9), "{starts:?}");
        assert!((sent.len() as f64 - 10.0 / 0.096875).abs() <= 1.0, "{}", sent.len());
        // The sweep carried is the newest complete one, up to one revolution old.
        for s in &sent {
            let age = s.sweep.start_s - s.sweep.measured_s;
            assert!((0.0..1.0 / MIRROR_HZ + 1e-9).contains(&age), "{s:?}");
        }
    }

    #[test]
    fn at_500k_every_sweep_goes_out() {
        for timing in [OutputTiming::NextSweep, OutputTiming::FreeLine] {
            let mut lms = streaming(BaudRate::B500k, timing);
            let sent = run(&mut lms, 3.0);
            assert!(sent.windows(2).all(|w| w[1].sweep.index == w[0].sweep.index + 1), "{timing}");
            assert!((sent.len() as f64 - 2.0 * 75.0).abs() <= 1.0, "{timing}: {}", sent.len());
            assert!(sent.iter().all(|s| (s.end_s - s.sweep.start_s - 372.0 * 10.0 / 500_000.0).abs() < 1e-9));
        }
    }

    #[test]
    fn changes_units_in_installation_mode_only() {
        let mut lms = Lms200Emulator::new();
        let config = Config::emulator_default().with_units(Units::Cm);
        let frames = request(&mut lms, Request::WriteConfig(config), 0.0);
        let (accepted, _) = Reply::split(&reply_of(&frames).payload).unwrap().config_written().unwrap();
        assert!(!accepted);
        let wrong = Request::SwitchMode(OperatingMode::Installation { password: *b"WRONG_PW" });
        assert_eq!(reply_of(&request(&mut lms, wrong, 1.0)).payload, [0xA0, 0x01, 0x00]);
        request(&mut lms, Request::SwitchMode(OperatingMode::INSTALLATION), 2.0);
        let frames = request(&mut lms, Request::WriteConfig(config), 3.0);
        let (accepted, now) = Reply::split(&reply_of(&frames).payload).unwrap().config_written().unwrap();
        assert!(accepted);
        assert_eq!(now.units(), Some(Units::Cm));
        assert_eq!(lms.units(), Units::Cm);
    }

    #[test]
    fn a_unit_in_another_measuring_mode_says_so_streams_nothing_and_takes_mode_0() {
        let mut lms = Lms200Emulator::new().with_measuring_mode(0x04);
        let frames = request(&mut lms, Request::Status, 0.0);
        let status = Reply::split(&reply_of(&frames).payload).unwrap().status_reply().unwrap();
        assert_eq!(status.measuring_mode, 0x04);
        request(&mut lms, Request::SwitchMode(OperatingMode::ContinuousAll), 1.0);
        assert_eq!(lms.next_sweep(1.5), None);
        request(&mut lms, Request::SwitchMode(OperatingMode::INSTALLATION), 2.0);
        let frames = request(&mut lms, Request::ReadConfig, 3.0);
        let config = Reply::split(&reply_of(&frames).payload).unwrap().config().unwrap();
        assert_eq!(config.measuring_mode(), 0x04);
        let mut standard = config;
        standard.0[Config::MEASURING_MODE] = measuring_mode::STANDARD;
        let frames = request(&mut lms, Request::WriteConfig(standard), 4.0);
        let (accepted, now) = Reply::split(&reply_of(&frames).payload).unwrap().config_written().unwrap();
        assert!(accepted && now.measuring_mode() == 0);
        request(&mut lms, Request::SwitchMode(OperatingMode::ContinuousAll), 5.0);
        assert!(lms.next_sweep(5.5).is_some());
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
        lms.receive(&bytes, 0.0);
        let mut out = Vec::new();
        lms.transmit(1.0, &mut out);
        assert_eq!(out, [NACK]);
        out.clear();
        lms.receive(&status, 1.0);
        lms.transmit(2.0, &mut out);
        assert_eq!(out[0], ACK);
        assert_eq!(lms.nacks_sent(), 1);
        let frames = request(&mut lms, Request::Errors, 2.0);
        assert_eq!(reply_of(&frames).payload, [0xB2, 0x00]);
        let mut unknown = Vec::new();
        encode_telegram(ADDRESS_TO_SCANNER, &[0x66], &mut unknown).unwrap();
        out.clear();
        lms.receive(&unknown, 3.0);
        lms.transmit(4.0, &mut out);
        assert_eq!(&out[..6], &[ACK, 0x02, 0x80, 0x02, 0x00, UNKNOWN_COMMAND_REPLY]);
    }

    #[test]
    fn keeps_rate_and_stream_until_reset() {
        let mut lms = streaming(BaudRate::B500k, OutputTiming::NextSweep);
        lms.transmit(1.1, &mut Vec::new());
        assert!(lms.is_streaming() && lms.baud_rate() == 500_000);
        lms.reset(2.0);
        assert!(!lms.is_streaming());
        assert_eq!(lms.baud_rate(), 9600);
    }
}
