//! The driver's state machine: find the scanner, configure it, stream its scans, and start over
//! with backoff whenever it is lost.
//!
//! A session runs the start-up sequence, then streams:
//!
//! 1. open the line at 9600 baud (the rate after power-on) and ask for the configured rate
//!    (`0x20 0x40` for 38400). No answer: probe 19200, 38400 and 500000 baud with the same
//!    request (a scanner left streaming by an earlier session keeps its rate). After a loss the
//!    last rate that worked is tried first. A scanner left streaming is heard too: a rate that
//!    brings only garbage (two telegrams' worth, none intact) is given up at once, and a NACK
//!    byte after other bytes is passed over, not taken for a refusal.
//! 2. at the configured rate: stop continuous output (`0x20 0x25`, in case it is still on), read
//!    the status (`0x31`) and type (`0x3A`), select 180 degrees at 1 degree (`0x3B`), and when
//!    the units differ from the configured ones or the measuring mode is not 0 (8 m/80 m, the
//!    13-bit ranges it decodes), write both in installation mode (`0x20 0x00` with the
//!    password, `0x74`, `0x77`) and read the status again: a scanner that still reports another
//!    mode is refused with an error naming it;
//! 3. start continuous output (`0x20 0x24`) and publish every `0xB0` scan.
//!
//! The session ends on a read or write error (device lost), a request with no answer, a refused
//! request, or no scan for `scan_timeout_s`. The driver then closes the line and reopens it after
//! the backoff delay, reporting `Degraded` meanwhile. Every wait is measured on the injected
//! clock, so tests drive the whole machine with a simulated one.
//!
//! Scans are stamped with the monotonic time of the read that completed the telegram, minus the
//! line time, at the current rate, of the telegram and of the bytes that came after it in the same
//! read: the bytes of a telegram arrive over its line time (96.9 ms at 38400 baud), and the
//! scanner starts a telegram when the sweep it carries is complete, so that is when the sweep was
//! measured. (A scanner that starts telegrams as soon as the line is free carries a sweep
//! completed up to one mirror revolution, 13.3 ms, before.) A stamp is never earlier than the
//! one before it.

use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use mmae_daemon::Every;
use mmae_ipc::{Clock, NodeStatus, node_names, scan_flags};

use super::config::LaserDriverConfig;
use super::outputs::Outputs;
use super::port::{Connector, Port};
use super::status::{Counters, Phase};
use crate::backoff::Backoff;
use crate::lms200::command::EMULATOR_MARK;
use crate::lms200::command::UNKNOWN_COMMAND_REPLY;
use crate::lms200::scan::SCAN_COMMAND;
use crate::lms200::telegram::{ADDRESS_TO_SCANNER, CRC_LEN, HEADER_LEN, MAX_PAYLOAD_LEN, encode_telegram};
use crate::lms200::{
    BaudRate, Frame, OperatingMode, ParserStats, Reply, ReplyError, Request, Scan, StreamParser, Units, measuring_mode,
};

/// Garbage that ends the wait for a reply early: two of the longest telegrams' worth of bytes
/// without one intact telegram is a scanner streaming at another rate.
const NOISE_BYTES: u64 = 2 * (HEADER_LEN + MAX_PAYLOAD_LEN + CRC_LEN) as u64;
/// How often a wait for a reply looks at the garbage heard.
const NOISE_CHECK_NS: u64 = 50_000_000;

/// Why a session ended.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// Opening, reading or writing the line failed: the device is gone.
    #[error("{what}: {source}")]
    Lost {
        /// What was being done.
        what: String,
        /// The I/O error.
        source: io::Error,
    },
    /// A request got no reply.
    #[error("no reply to {request} at {baud} after {attempts} attempt(s)")]
    NoAnswer {
        /// The request.
        request: String,
        /// The host's rate.
        baud: BaudRate,
        /// Times it was sent.
        attempts: u32,
    },
    /// The scanner answered at none of its rates.
    #[error("the scanner answered at none of 9600, 19200, 38400 and 500000 baud")]
    NotFound,
    /// The scanner refused a request.
    #[error("the scanner refused {request}")]
    Refused {
        /// The request.
        request: String,
    },
    /// A reply did not decode.
    #[error("reply to {request}: {source}")]
    BadReply {
        /// The request.
        request: String,
        /// What was wrong.
        source: ReplyError,
    },
    /// The scanner is in a measuring mode the driver does not decode and did not take mode 0.
    #[error(
        "the scanner measures in mode {mode:#04x} ({}) and did not take mode 0x00 ({}), the only mode whose \
         13-bit ranges this driver decodes",
        measuring_mode::describe(*mode),
        measuring_mode::describe(measuring_mode::STANDARD)
    )]
    MeasuringMode {
        /// The mode it is in.
        mode: u8,
    },
    /// Scans stopped coming.
    #[error("no scan for {seconds:.1} s while streaming")]
    Stalled {
        /// The scan timeout.
        seconds: f64,
    },
    /// Shutdown was requested.
    #[error("shutdown requested")]
    Stop,
}

/// An open line and what was read from it.
struct Line<P> {
    port: P,
    baud: BaudRate,
    parser: StreamParser,
    /// Parser counters already added to the driver's.
    seen: ParserStats,
    /// When the last bytes arrived.
    last_arrival_ns: u64,
}

/// What the scanner said about itself in the current session.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ScannerInfo {
    /// The type string (`0x3A`).
    pub type_string: String,
    /// The system software version (`0x31`).
    pub software_version: String,
    /// The units in force.
    pub units: Units,
    /// Whether the type string marks the emulator.
    pub emulated: bool,
}

/// The laser driver: a connector to the scanner, outputs for scans and status, a clock.
pub struct LaserDriver<K: Connector, O: Outputs, C: Clock> {
    config: LaserDriverConfig,
    target: BaudRate,
    connector: K,
    outputs: O,
    clock: C,
    stop: Arc<AtomicBool>,
    /// Cleared while shutting down, so the last requests are not cut short.
    honour_stop: bool,
    line: Option<Line<K::Port>>,
    counters: Counters,
    logged: Counters,
    status: NodeStatus,
    phase: Phase,
    status_every: Every,
    seq: u64,
    info: ScannerInfo,
    known_baud: Option<BaudRate>,
    backoff: Backoff,
    buf: Vec<u8>,
}

impl<K: Connector, O: Outputs, C: Clock> LaserDriver<K, O, C> {
    /// A driver with a validated configuration; it stops when `stop` is set.
    pub fn new(
        config: LaserDriverConfig,
        connector: K,
        outputs: O,
        clock: C,
        stop: Arc<AtomicBool>,
    ) -> Result<Self, super::config::ConfigError> {
        config.validate()?;
        let target = config.baud_rate()?;
        let now = clock.now_ns();
        let status_every = Every::since(duration_ns(LaserDriverConfig::duration(config.status_period_s)), 0);
        let backoff = Backoff::new(
            LaserDriverConfig::duration(config.reconnect_initial_s),
            LaserDriverConfig::duration(config.reconnect_max_s),
        );
        Ok(Self {
            config,
            target,
            connector,
            outputs,
            clock,
            stop,
            honour_stop: true,
            line: None,
            counters: Counters::default(),
            logged: Counters::default(),
            status: NodeStatus::new(node_names::LASER_DRIVER, std::process::id(), now),
            phase: Phase::Starting,
            status_every,
            seq: 0,
            info: ScannerInfo::default(),
            known_baud: None,
            backoff,
            buf: vec![0u8; 1024],
        })
    }

    /// The counters so far.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Where the driver is.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// What the scanner of the current (or last) session said about itself.
    pub fn scanner(&self) -> &ScannerInfo {
        &self.info
    }

    /// The outputs (for tests that record).
    pub fn outputs(&self) -> &O {
        &self.outputs
    }

    /// Runs until `stop` is set: sessions, with backoff between them. On the way out it stops
    /// continuous output and returns the scanner to 9600 baud (when configured to), then
    /// reports `Stopped`.
    pub fn run(&mut self) -> Counters {
        let now = self.clock.now_ns();
        self.publish_status(now);
        while !self.stop_requested() {
            let now = self.clock.now_ns();
            if !self.backoff.ready(now) {
                self.housekeeping(now);
                let wait = self.backoff.remaining(now).min(Duration::from_millis(50));
                self.connector.sleep(wait);
                continue;
            }
            match self.session() {
                Err(SessionError::Stop) | Ok(()) => break,
                Err(e) => self.lost(e),
            }
        }
        self.shut_down();
        self.counters
    }

    fn stop_requested(&self) -> bool {
        self.honour_stop && self.stop.load(Ordering::Relaxed)
    }

    fn lost(&mut self, error: SessionError) {
        self.line = None;
        let now = self.clock.now_ns();
        self.backoff.failed(now);
        self.counters.failed_attempts += 1;
        let delay = self.backoff.remaining(now);
        if self.phase == Phase::Streaming {
            tracing::warn!("lost the scanner: {error}; reopening in {} ms", delay.as_millis());
        } else {
            tracing::warn!("scanner not ready: {error}; trying again in {} ms", delay.as_millis());
        }
        self.status.set_last_error(&error.to_string());
        self.phase = Phase::Reconnecting;
        self.publish_status(now);
    }

    fn session(&mut self) -> Result<(), SessionError> {
        let port = self
            .connector
            .open(BaudRate::B9600.bits_per_second())
            .map_err(|source| SessionError::Lost { what: "cannot open the scanner's line".into(), source })?;
        tracing::info!("opened {}", port.describe());
        let now = self.clock.now_ns();
        self.line = Some(Line {
            port,
            baud: BaudRate::B9600,
            parser: StreamParser::from_scanner(),
            seen: ParserStats::default(),
            last_arrival_ns: now,
        });
        self.negotiate_rate()?;
        self.configure()?;
        self.backoff.succeeded();
        if self.counters.sessions > 0 {
            self.counters.reconnects += 1;
        }
        self.counters.sessions += 1;
        self.phase = Phase::Streaming;
        self.status.set_last_error("");
        let now = self.clock.now_ns();
        self.publish_status(now);
        self.stream()
    }

    /// Step 1: get both ends to the configured rate.
    fn negotiate_rate(&mut self) -> Result<(), SessionError> {
        let first = self.known_baud.unwrap_or(BaudRate::B9600);
        let candidates = core::iter::once(first).chain(BaudRate::ALL.into_iter().filter(|&b| b != first));
        let request = Request::SwitchMode(OperatingMode::Baud(self.target));
        let timeout = LaserDriverConfig::duration(self.config.reply_timeout_s);
        for (i, baud) in candidates.enumerate() {
            self.set_host_baud(baud)?;
            let attempts = if i == 0 { self.config.attempts } else { 1 };
            match self.exchange(&request, timeout, attempts) {
                Ok(payload) => {
                    self.expect_mode_accepted(&request, &payload)?;
                    self.set_host_baud(self.target)?;
                    self.known_baud = Some(self.target);
                    match (i > 0, baud == self.target) {
                        (true, _) => tracing::info!("scanner found at {baud} by probing; now at {}", self.target),
                        (false, true) => tracing::info!("scanner answers at {baud}"),
                        (false, false) => tracing::info!("scanner switched from {baud} to {}", self.target),
                    }
                    return self.settle();
                }
                Err(SessionError::NoAnswer { .. }) => {
                    tracing::info!("no answer at {baud}");
                }
                Err(e) => return Err(e),
            }
        }
        self.known_baud = None;
        Err(SessionError::NotFound)
    }

    /// Step 2 and 3: variant, units, continuous output.
    fn configure(&mut self) -> Result<(), SessionError> {
        let reply_timeout = LaserDriverConfig::duration(self.config.reply_timeout_s);
        let mode_timeout = LaserDriverConfig::duration(self.config.mode_switch_timeout_s);
        let attempts = self.config.attempts;

        let stop_stream = Request::SwitchMode(OperatingMode::OnRequest);
        let payload = self.exchange(&stop_stream, mode_timeout, attempts)?;
        self.expect_mode_accepted(&stop_stream, &payload)?;

        let payload = self.exchange(&Request::Status, reply_timeout, attempts)?;
        let status = decode(&Request::Status, &payload, |r| r.status_reply())?;
        if status.device_error {
            tracing::warn!("the scanner's status reports a device error");
        }

        let payload = self.exchange(&Request::Type, reply_timeout, attempts)?;
        let type_string = decode(&Request::Type, &payload, |r| Ok(r.type_string()))?;
        let emulated = type_string.contains(EMULATOR_MARK);

        let variant = Request::VARIANT_180_1;
        let payload = self.exchange(&variant, reply_timeout, attempts)?;
        let reply = decode(&variant, &payload, |r| r.variant_reply())?;
        if !reply.accepted || (reply.angle_deg, reply.resolution_cdeg) != (180, 100) {
            return Err(SessionError::Refused { request: variant.to_string() });
        }

        let units = self.config.units;
        if status.units != units || status.measuring_mode != measuring_mode::STANDARD {
            if status.measuring_mode != measuring_mode::STANDARD {
                tracing::warn!(
                    "the scanner is in measuring mode {:#04x} ({}); setting mode 0x00 ({}), the one this driver decodes",
                    status.measuring_mode,
                    measuring_mode::describe(status.measuring_mode),
                    measuring_mode::describe(measuring_mode::STANDARD)
                );
            }
            self.write_config(units, status.measuring_mode)?;
            // What the scanner says it measures now, not what it was asked to.
            let payload = self.exchange(&Request::Status, reply_timeout, attempts)?;
            let now = decode(&Request::Status, &payload, |r| r.status_reply())?;
            if now.measuring_mode != measuring_mode::STANDARD {
                return Err(SessionError::MeasuringMode { mode: now.measuring_mode });
            }
            if now.units != units {
                return Err(SessionError::Refused { request: format!("units {units} (it reports {})", now.units) });
            }
        }

        let start = Request::SwitchMode(OperatingMode::ContinuousAll);
        let payload = self.exchange(&start, mode_timeout, attempts)?;
        self.expect_mode_accepted(&start, &payload)?;

        tracing::info!(
            "{type_string} (software {}) on {}: 180 deg at 1 deg, {units}, continuous output",
            status.software_version,
            self.line.as_ref().map_or_else(String::new, |l| l.port.describe()),
        );
        self.info = ScannerInfo { type_string, software_version: status.software_version, units, emulated };
        Ok(())
    }

    /// Writes the units and measuring mode 0 into the scanner's configuration (installation
    /// mode, read, write); `mode_was` is the measuring mode it reported, for the error.
    fn write_config(&mut self, units: Units, mode_was: u8) -> Result<(), SessionError> {
        let reply_timeout = LaserDriverConfig::duration(self.config.reply_timeout_s);
        let mode_timeout = LaserDriverConfig::duration(self.config.mode_switch_timeout_s);
        let config_timeout = LaserDriverConfig::duration(self.config.config_timeout_s);
        let attempts = self.config.attempts;

        let install = Request::SwitchMode(OperatingMode::INSTALLATION);
        let payload = self.exchange(&install, mode_timeout, attempts)?;
        match self.expect_mode_accepted(&install, &payload) {
            // Without installation mode the measuring mode stays what it is.
            Err(SessionError::Refused { .. }) if mode_was != measuring_mode::STANDARD => {
                return Err(SessionError::MeasuringMode { mode: mode_was });
            }
            other => other?,
        }
        let payload = self.exchange(&Request::ReadConfig, reply_timeout, attempts)?;
        let config = decode(&Request::ReadConfig, &payload, |r| r.config())?;
        let write = Request::WriteConfig(config.with_units(units).with_measuring_mode(measuring_mode::STANDARD));
        let payload = self.exchange(&write, config_timeout, attempts)?;
        let (accepted, now) = decode(&write, &payload, |r| r.config_written())?;
        if now.measuring_mode() != measuring_mode::STANDARD {
            return Err(SessionError::MeasuringMode { mode: if accepted { now.measuring_mode() } else { mode_was } });
        }
        if !accepted || now.units() != Some(units) {
            return Err(SessionError::Refused { request: write.to_string() });
        }
        tracing::info!("scanner configured for {units}, measuring mode 0x00");
        Ok(())
    }

    /// Streams scans until the session ends.
    fn stream(&mut self) -> Result<(), SessionError> {
        let timeout_ns = duration_ns(LaserDriverConfig::duration(self.config.scan_timeout_s));
        let mut last_scan_ns = self.clock.now_ns();
        let mut last_stamp_ns = 0;
        let flags = if self.info.emulated { scan_flags::FROM_EMULATOR } else { 0 };
        loop {
            let frame = self.pump(last_scan_ns.saturating_add(timeout_ns))?;
            let Some(frame) = frame else {
                self.counters.stalls += 1;
                return Err(SessionError::Stalled { seconds: self.config.scan_timeout_s });
            };
            let Frame::Telegram(telegram) = frame else {
                // Nothing was asked: a lone ACK or NACK byte is line noise.
                self.counters.dropped_bytes += 1;
                continue;
            };
            if telegram.command() != SCAN_COMMAND {
                continue;
            }
            // Bytes still held after the telegram came after its end, in the same read.
            let (arrival_ns, baud, after) =
                self.line.as_ref().map_or((0, self.target, 0), |l| (l.last_arrival_ns, l.baud, l.parser.pending()));
            match Scan::decode(&telegram.payload) {
                Ok(scan) => {
                    last_scan_ns = self.clock.now_ns();
                    let line_ns = (baud.line_time_s(telegram.wire_len() + after) * 1e9) as u64;
                    let stamp_ns = arrival_ns.saturating_sub(line_ns).max(last_stamp_ns + 1);
                    last_stamp_ns = stamp_ns;
                    self.seq += 1;
                    let laser = scan.to_laser_scan(stamp_ns, self.seq, flags);
                    match self.outputs.scan(&laser) {
                        Ok(()) => self.counters.scans += 1,
                        Err(e) => {
                            self.counters.publish_errors += 1;
                            if worth_logging(self.counters.publish_errors) {
                                tracing::warn!("cannot publish a scan: {e}");
                            }
                        }
                    }
                }
                Err(e) => {
                    self.counters.decode_errors += 1;
                    if worth_logging(self.counters.decode_errors) {
                        tracing::warn!("scan telegram skipped: {e} ({} so far)", self.counters.decode_errors);
                    }
                }
            }
        }
    }

    /// Sends `request` up to `attempts` times and waits `timeout` each time for its reply;
    /// returns the reply's payload. Scans and other telegrams meanwhile are passed over.
    fn exchange(&mut self, request: &Request, timeout: Duration, attempts: u32) -> Result<Vec<u8>, SessionError> {
        let mut bytes = Vec::new();
        encode_telegram(ADDRESS_TO_SCANNER, &request.payload(), &mut bytes)
            .map_err(|e| SessionError::Lost { what: format!("building {request}"), source: io::Error::other(e) })?;
        let reply_command = request.reply_command();
        'attempts: for _ in 0..attempts {
            self.write(&bytes)?;
            let sent_at = self.heard();
            let telegrams_at = self.telegrams();
            let deadline = self.clock.now_ns().saturating_add(duration_ns(timeout));
            loop {
                let step = self.clock.now_ns().saturating_add(NOISE_CHECK_NS).min(deadline);
                match self.pump(step)? {
                    // Bytes enough for two telegrams and not one intact: a scanner streams at
                    // another rate, so asking again at this one is no use.
                    None if self.telegrams() == telegrams_at && self.heard() - sent_at >= NOISE_BYTES => {
                        break 'attempts;
                    }
                    None if self.clock.now_ns() >= deadline => break,
                    None => {}
                    // The scanner refuses a request with a NACK as its first byte. A 0x15 after
                    // other bytes is a range byte of a scan joined mid-telegram, or noise at
                    // another rate: a scanner left streaming sends plenty, and taking them for
                    // refusals would use up every attempt before the reply could come.
                    Some(Frame::Nack) if self.heard() != sent_at + 1 => {
                        self.counters.dropped_bytes += 1;
                        tracing::debug!("a NACK byte amid other traffic while waiting for {request}: passed over");
                    }
                    Some(Frame::Nack) => {
                        self.counters.nacks += 1;
                        tracing::debug!("NACK for {request}: sending it again");
                        break;
                    }
                    Some(Frame::Ack) => {}
                    Some(Frame::Telegram(t)) if t.command() == reply_command => return Ok(t.payload),
                    Some(Frame::Telegram(t)) if t.command() == UNKNOWN_COMMAND_REPLY => {
                        return Err(SessionError::Refused { request: request.to_string() });
                    }
                    Some(Frame::Telegram(_)) => {}
                }
            }
        }
        let baud = self.line.as_ref().map_or(BaudRate::B9600, |l| l.baud);
        Err(SessionError::NoAnswer { request: request.to_string(), baud, attempts })
    }

    /// Frames and dropped bytes the parser has seen on this line: whatever came between two
    /// moments is their difference.
    fn heard(&self) -> u64 {
        self.line.as_ref().map_or(0, |l| {
            let s = l.parser.stats();
            s.telegrams + s.acks + s.nacks + s.dropped_bytes
        })
    }

    fn telegrams(&self) -> u64 {
        self.line.as_ref().map_or(0, |l| l.parser.stats().telegrams)
    }

    fn expect_mode_accepted(&self, request: &Request, payload: &[u8]) -> Result<(), SessionError> {
        if decode(request, payload, |r| r.mode_accepted())? {
            Ok(())
        } else {
            Err(SessionError::Refused { request: request.to_string() })
        }
    }

    /// The next frame from the line, or `None` once the clock passes `deadline_ns`.
    fn pump(&mut self, deadline_ns: u64) -> Result<Option<Frame>, SessionError> {
        loop {
            if self.stop_requested() {
                return Err(SessionError::Stop);
            }
            let line = self.line_mut()?;
            let frame = line.parser.next_frame();
            self.account();
            if frame.is_some() {
                return Ok(frame);
            }
            let now = self.clock.now_ns();
            if now >= deadline_ns {
                return Ok(None);
            }
            self.housekeeping(now);
            let mut buf = core::mem::take(&mut self.buf);
            let result = self.line_mut()?.port.read(&mut buf);
            self.counters.reads += 1;
            let n = match result {
                Ok(n) => n,
                Err(source) => {
                    self.buf = buf;
                    return Err(SessionError::Lost { what: "reading the scanner".into(), source });
                }
            };
            if n > 0 {
                let now = self.clock.now_ns();
                let line = self.line_mut()?;
                line.last_arrival_ns = now;
                line.parser.push(&buf[..n]);
            }
            self.buf = buf;
        }
    }

    /// Reads and drops whatever comes for `baud_settle_s`: the scanner needs a moment after a
    /// rate change (sicktoolbox waits 250 ms too).
    fn settle(&mut self) -> Result<(), SessionError> {
        let deadline =
            self.clock.now_ns().saturating_add(duration_ns(LaserDriverConfig::duration(self.config.baud_settle_s)));
        while self.pump(deadline)?.is_some() {}
        self.line_mut()?.parser.discard_pending();
        self.account();
        Ok(())
    }

    fn write(&mut self, bytes: &[u8]) -> Result<(), SessionError> {
        self.line_mut()?
            .port
            .write_all(bytes)
            .map_err(|source| SessionError::Lost { what: "writing to the scanner".into(), source })
    }

    fn set_host_baud(&mut self, baud: BaudRate) -> Result<(), SessionError> {
        let line = self.line_mut()?;
        if line.baud != baud {
            line.port
                .set_baud_rate(baud.bits_per_second())
                .map_err(|source| SessionError::Lost { what: format!("setting the line to {baud}"), source })?;
            line.baud = baud;
        }
        // Bytes received at the old rate are garbage now.
        line.parser.discard_pending();
        self.account();
        Ok(())
    }

    fn line_mut(&mut self) -> Result<&mut Line<K::Port>, SessionError> {
        self.line.as_mut().ok_or_else(|| SessionError::Lost {
            what: "using the scanner".into(),
            source: io::Error::new(io::ErrorKind::NotConnected, "the line is closed"),
        })
    }

    /// Adds the parser's new counts to the driver's.
    fn account(&mut self) {
        if let Some(line) = &mut self.line {
            let now = line.parser.stats();
            self.counters.add_parser(line.seen, now);
            line.seen = now;
        }
    }

    /// The watchdog ping and, when due, the status report.
    fn housekeeping(&mut self, now_ns: u64) {
        self.outputs.heartbeat();
        if self.status_every.is_due(now_ns) {
            self.publish_status(now_ns);
        }
    }

    fn publish_status(&mut self, now_ns: u64) {
        let c = self.counters;
        let (dropped, crc) = (c.dropped_bytes - self.logged.dropped_bytes, c.crc_errors - self.logged.crc_errors);
        if dropped > 0 || crc > 0 {
            tracing::warn!(
                "skipped {dropped} bytes ({crc} bad CRCs) since the last report; {} bytes, {} bad CRCs in all",
                c.dropped_bytes,
                c.crc_errors
            );
        }
        self.logged = c;
        c.fill(&mut self.status, now_ns, self.phase, self.info.emulated && self.phase == Phase::Streaming);
        let summary = c.summary(self.phase);
        if self.outputs.status(&self.status, &summary).is_err() {
            self.counters.publish_errors += 1;
        }
        self.status_every.mark(now_ns);
    }

    /// Stops continuous output and returns the scanner to 9600 baud, best effort, then reports
    /// `Stopped`.
    fn shut_down(&mut self) {
        self.honour_stop = false;
        if self.config.restore_on_exit && self.phase == Phase::Streaming && self.line.is_some() {
            let timeout = LaserDriverConfig::duration(self.config.reply_timeout_s);
            let stop_stream = Request::SwitchMode(OperatingMode::OnRequest);
            let stopped = self.exchange(&stop_stream, timeout, 1).is_ok();
            let to_9600 = Request::SwitchMode(OperatingMode::Baud(BaudRate::B9600));
            let back = self.target == BaudRate::B9600
                || (self.exchange(&to_9600, timeout, 1).is_ok() && self.set_host_baud(BaudRate::B9600).is_ok());
            match (stopped, back) {
                (true, true) => tracing::info!("continuous output stopped; scanner back at 9600 baud"),
                _ => tracing::warn!(
                    "could not stop continuous output and restore 9600 baud (stopped: {stopped}, 9600: {back})"
                ),
            }
        }
        self.line = None;
        self.phase = Phase::Stopped;
        let now = self.clock.now_ns();
        self.publish_status(now);
        tracing::info!("terminated; {}", self.counters.summary(self.phase));
    }
}

/// Decodes a reply payload with `f`, naming the request in errors.
fn decode<T>(
    request: &Request,
    payload: &[u8],
    f: impl FnOnce(&Reply<'_>) -> Result<T, ReplyError>,
) -> Result<T, SessionError> {
    Reply::split(payload)
        .and_then(|r| f(&r))
        .map_err(|source| SessionError::BadReply { request: request.to_string(), source })
}

fn duration_ns(d: Duration) -> u64 {
    d.as_nanos().min(u128::from(u64::MAX)) as u64
}

/// Logs the first few of a repeated problem, then ever more rarely.
fn worth_logging(count: u64) -> bool {
    count <= 3 || count.is_power_of_two()
}
