//! The client side of an ARCOS connection as a state machine without I/O: bytes and the time
//! go in, bytes to send and events come out, so the handshake is tested against the emulator
//! in-process and on a simulated clock.
//!
//! The handshake follows ARIA's `ArRobot::asyncConnectHandler`: SYNC0, SYNC1, SYNC2, each sent
//! after the robot echoed the one before; the SYNC2 reply carries the robot's name, class and
//! subclass. Any other packet meanwhile (a late echo, bytes an earlier session left on the
//! line) is passed over, and a step whose echo does not come in time starts over at SYNC0.
//! Then OPEN, and once the first SIP arrives CONFIG (optional) and ENABLE 1. A robot still
//! open from an earlier session answers the syncs with SIPs (SYNC0 is a PULSE to it): it is
//! sent CLOSE, again for every SIP, until the SIPs stop, and the handshake starts over.
//!
//! On a serial line, a CONFIGpac that offers AUTOBAUD makes it switch the line to
//! `switch_to_baud` as ARIA does: HOSTBAUD, then the caller changes its own rate
//! ([`Event::SetBaud`], 10 ms later, as ARIA waits) and a PULSE goes out; if no packet comes
//! at the new rate within
//! `switch_baud_timeout_s`, it goes back to the old rate.

use crate::arcos::command::{self, Command, id};
use crate::arcos::config_packet::{ConfigPacket, ConfigPacketError, TYPE_CONFIG};
use crate::arcos::packet::{FrameError, Packet, PacketParser, ParserStats};
use crate::arcos::sim::{LaserPacket, SimPacketError, SimStat, TYPE_SIMSTAT};
use crate::arcos::sip::{self, SipError, StandardSip};

use super::config::ConnectionConfig;

/// The packet type a robot sends after a reset (ARIA drops the connection on it).
const TYPE_RESET: u8 = 0xFF;
/// Fewest nanoseconds between repeated CLOSEs to a robot left open.
const CLOSE_REPEAT_NS: u64 = 100_000_000;
/// Longest time spent closing a robot left open.
const CLOSE_GIVE_UP_NS: u64 = 3_000_000_000;
/// OPEN is sent this many times at most.
const OPEN_ATTEMPTS: u32 = 3;

/// What the robot said about itself in its SYNC2 reply.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RobotIdentity {
    /// Robot name (`mmae-emulator`, `AMRISim`, or the name set in the robot's FLASH).
    pub name: String,
    /// Robot class, `Pioneer`.
    pub class: String,
    /// Subclass, `p3dx` or `p3dx-sh`.
    pub subclass: String,
}

impl RobotIdentity {
    /// Reads the NUL-terminated strings of a SYNC2 reply; missing ones are empty.
    pub fn parse(data: &[u8]) -> Self {
        let mut parts = data.split(|&b| b == 0).map(|s| String::from_utf8_lossy(s).into_owned());
        RobotIdentity {
            name: parts.next().unwrap_or_default(),
            class: parts.next().unwrap_or_default(),
            subclass: parts.next().unwrap_or_default(),
        }
    }

    /// Whether the robot is a simulator or emulator rather than a real controller (asked for
    /// every SIP, so it allocates nothing).
    pub fn is_emulated(&self) -> bool {
        let has =
            |word: &str| self.name.as_bytes().windows(word.len()).any(|w| w.eq_ignore_ascii_case(word.as_bytes()));
        self.name == crate::arcos::sim::EMULATOR_NAME || has("mobilesim") || has("amrisim")
    }
}

/// Where the connection is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Not started, or failed; the caller reopens the link.
    Idle,
    /// Waiting for the echo of SYNC`step` (SYNC2: the identity).
    Syncing {
        /// Sync number sent last.
        step: u8,
    },
    /// Closing a robot that was still open.
    ClosingOld,
    /// OPEN sent, waiting for the first SIP.
    Opening,
    /// SIPs flow; commands are obeyed.
    Open,
}

/// Why a connection attempt or an open connection ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failure {
    /// The robot did not complete the handshake.
    NoAnswer {
        /// Sync attempts made.
        attempts: u32,
    },
    /// A robot left open kept sending SIPs after CLOSE.
    CouldNotClose,
    /// No SIP came after OPEN.
    NotOpened,
    /// The SIPs stopped.
    SipTimeout {
        /// Time since the last SIP, ms.
        silent_ms: u64,
    },
    /// The robot reset itself.
    RobotReset,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::NoAnswer { attempts } => write!(f, "no answer to the sync handshake after {attempts} attempts"),
            Failure::CouldNotClose => f.write_str("the robot kept sending SIPs after CLOSE"),
            Failure::NotOpened => f.write_str("no SIP after OPEN"),
            Failure::SipTimeout { silent_ms } => write!(f, "no SIP for {silent_ms} ms"),
            Failure::RobotReset => f.write_str("the robot reset itself"),
        }
    }
}

/// Something the caller acts on or logs.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// The robot was still open from an earlier session; CLOSE sent.
    StillOpen,
    /// The handshake is done: the SYNC2 reply.
    Identified(RobotIdentity),
    /// The first SIP after OPEN arrived.
    Opened,
    /// A standard SIP.
    Sip(StandardSip),
    /// The CONFIGpac.
    Config(ConfigPacket),
    /// The connection ended; the caller reopens the link.
    Failed(Failure),
    /// Bytes skipped by the parser.
    Frame(FrameError),
    /// A SIP that did not decode.
    BadSip(SipError),
    /// A CONFIGpac that did not decode.
    BadConfig(ConfigPacketError),
    /// A laser packet of a simulator (0x60 or 0x61): part of a sweep.
    SimLaser(LaserPacket),
    /// A SIMSTAT packet of a simulator: the robot's true pose.
    SimStat(SimStat),
    /// A simulator packet that did not decode.
    BadSimPacket(SimPacketError),
    /// The caller must set its serial line to this rate, after writing what is queued (the
    /// HOSTBAUD), then send a PULSE.
    SetBaud {
        /// The new rate.
        baud: u32,
        /// Whether this goes back to the old rate after no packet came at the new one.
        reverting: bool,
    },
    /// Two syncs went unanswered on a serial line: a robot may still be open at another rate
    /// from an earlier session (HOSTBAUD lasts until it closes). The caller sends CLOSE at each
    /// of [`HOST_BAUD_RATES`](id::HOST_BAUD_RATES) and returns to the line's rate, as ARIA does.
    CloseAtEveryRate,
    /// A packet arrived at the rate switched to.
    BaudSwitched {
        /// The rate.
        baud: u32,
    },
}

/// A HOSTBAUD sent: the line changes [`HOSTBAUD_SETTLE_NS`] later (`changed`), then the first
/// packet at the new rate is awaited.
#[derive(Debug, Clone, Copy)]
struct Switch {
    from: u32,
    to: u32,
    since_ns: u64,
    changed: bool,
}

/// Time between HOSTBAUD and changing the host's own rate, so the command is through the
/// robot's port first (ARIA waits 10 ms too).
const HOSTBAUD_SETTLE_NS: u64 = 10_000_000;

#[derive(Debug, Clone)]
struct State {
    config: ConnectionConfig,
    phase: Phase,
    phase_since_ns: u64,
    sent_ns: u64,
    sync_attempts: u32,
    open_attempts: u32,
    last_sip_ns: u64,
    last_close_ns: u64,
    last_sip_moving: bool,
    /// The serial line's rate; `None` on TCP.
    line_baud: Option<u32>,
    switch: Option<Switch>,
}

/// One ARCOS connection from the client side.
#[derive(Debug, Clone)]
pub struct Connection {
    parser: PacketParser,
    state: State,
}

fn ns(seconds: f64) -> u64 {
    (seconds * 1e9) as u64
}

impl Connection {
    /// An idle connection.
    pub fn new(config: ConnectionConfig) -> Self {
        Self {
            parser: PacketParser::new(),
            state: State {
                config,
                phase: Phase::Idle,
                phase_since_ns: 0,
                sent_ns: 0,
                sync_attempts: 0,
                open_attempts: 0,
                last_sip_ns: 0,
                last_close_ns: 0,
                last_sip_moving: false,
                line_baud: None,
                switch: None,
            },
        }
    }

    /// Starts the handshake on a freshly opened link (a serial line at `line_baud`, or TCP:
    /// `None`): sends SYNC0.
    pub fn start(&mut self, now_ns: u64, line_baud: Option<u32>, out: &mut Vec<u8>) {
        self.parser.clear();
        let s = &mut self.state;
        s.sync_attempts = 0;
        s.last_sip_moving = false;
        s.line_baud = line_baud;
        s.switch = None;
        s.restart_sync(now_ns, out);
    }

    /// The serial line's rate as the connection has set it (`None` on TCP).
    pub fn line_baud(&self) -> Option<u32> {
        self.state.line_baud
    }

    /// Handles bytes from the robot.
    pub fn receive(&mut self, bytes: &[u8], now_ns: u64, out: &mut Vec<u8>, events: &mut Vec<Event>) {
        let s = &mut self.state;
        self.parser.feed(bytes, |result| match result {
            Ok(packet) => s.handle(packet, now_ns, out, events),
            Err(e) => events.push(Event::Frame(e)),
        });
    }

    /// Handles the passing of time: resends, timeouts.
    pub fn poll(&mut self, now_ns: u64, out: &mut Vec<u8>, events: &mut Vec<Event>) {
        self.state.poll(now_ns, out, events);
    }

    /// Forgets the connection (the link is gone).
    pub fn drop_link(&mut self) {
        self.state.phase = Phase::Idle;
    }

    /// Appends VEL and RVEL, if the connection is open.
    pub fn send_velocity(&self, vel_mmps: i16, rvel_dps: i16, out: &mut Vec<u8>) {
        if self.is_open() {
            command::encode_int(id::VEL, vel_mmps.into(), out);
            command::encode_int(id::RVEL, rvel_dps.into(), out);
        }
    }

    /// Appends PULSE, if the connection is open.
    pub fn send_pulse(&self, out: &mut Vec<u8>) {
        if self.is_open() {
            command::encode_bare(id::PULSE, out);
        }
    }

    /// Ends the session as ARIA does on exit: VEL 0, RVEL 0, ENABLE 0, CLOSE (the motion
    /// commands only if open; CLOSE whenever the robot may be open, so none is left open).
    pub fn close(&mut self, out: &mut Vec<u8>) {
        let s = &mut self.state;
        if s.phase == Phase::Open {
            command::encode_int(id::VEL, 0, out);
            command::encode_int(id::RVEL, 0, out);
            command::encode_int(id::ENABLE, 0, out);
        }
        if matches!(s.phase, Phase::Open | Phase::Opening | Phase::ClosingOld) {
            command::encode_bare(id::CLOSE, out);
        }
        s.phase = Phase::Idle;
    }

    /// The phase.
    pub fn phase(&self) -> Phase {
        self.state.phase
    }

    /// Whether SIPs flow and commands are obeyed.
    pub fn is_open(&self) -> bool {
        self.state.phase == Phase::Open
    }

    /// Whether the last SIP was of type 0x33 (robot moving).
    pub fn robot_moving(&self) -> bool {
        self.state.last_sip_moving
    }

    /// The parser's counters (over every connection made with this value).
    pub fn parser_stats(&self) -> ParserStats {
        self.parser.stats()
    }
}

impl State {
    fn set_phase(&mut self, phase: Phase, now_ns: u64) {
        self.phase = phase;
        self.phase_since_ns = now_ns;
    }

    fn send_sync(&mut self, step: u8, now_ns: u64, out: &mut Vec<u8>) {
        command::encode_bare(step, out);
        self.sent_ns = now_ns;
        self.set_phase(Phase::Syncing { step }, now_ns);
    }

    fn restart_sync(&mut self, now_ns: u64, out: &mut Vec<u8>) {
        self.sync_attempts += 1;
        self.send_sync(id::SYNC0, now_ns, out);
    }

    fn fail(&mut self, failure: Failure, now_ns: u64, events: &mut Vec<Event>) {
        self.set_phase(Phase::Idle, now_ns);
        events.push(Event::Failed(failure));
    }

    fn close_old(&mut self, now_ns: u64, out: &mut Vec<u8>) {
        command::encode_bare(id::CLOSE, out);
        self.last_close_ns = now_ns;
    }

    fn handle(&mut self, packet: Packet<'_>, now_ns: u64, out: &mut Vec<u8>, events: &mut Vec<Event>) {
        let is_sip = sip::is_standard_sip(packet.id);
        if let Some(switch) = self.switch.take_if(|s| s.changed) {
            events.push(Event::BaudSwitched { baud: switch.to });
        }
        match self.phase {
            Phase::Idle => {}
            Phase::Syncing { step } => {
                if is_sip {
                    events.push(Event::StillOpen);
                    self.close_old(now_ns, out);
                    self.last_sip_ns = now_ns;
                    self.set_phase(Phase::ClosingOld, now_ns);
                } else if packet.id == step && step < id::SYNC2 {
                    self.send_sync(step + 1, now_ns, out);
                } else if packet.id == step {
                    events.push(Event::Identified(RobotIdentity::parse(packet.data)));
                    let _ = Command::Open.encode(out);
                    self.open_attempts = 1;
                    self.set_phase(Phase::Opening, now_ns);
                }
                // Anything else (a late echo of a SYNC sent twice, a CONFIGpac or other bytes
                // an earlier session left on the line) is passed over: the step's timeout
                // starts over if the echo never comes. Starting over at once kept a second
                // SYNC0 in flight whose echo restarted the handshake again, for ever.
            }
            Phase::ClosingOld => {
                if is_sip {
                    self.last_sip_ns = now_ns;
                    if now_ns.saturating_sub(self.last_close_ns) >= CLOSE_REPEAT_NS {
                        self.close_old(now_ns, out);
                    }
                }
            }
            Phase::Opening | Phase::Open => {
                if packet.id == TYPE_RESET {
                    self.fail(Failure::RobotReset, now_ns, events);
                } else if is_sip {
                    if self.phase == Phase::Opening {
                        self.set_phase(Phase::Open, now_ns);
                        events.push(Event::Opened);
                        if self.config.request_config {
                            let _ = Command::Config.encode(out);
                        }
                        if self.config.enable_motors {
                            let _ = Command::Enable(true).encode(out);
                        }
                    }
                    self.last_sip_ns = now_ns;
                    match StandardSip::decode(packet) {
                        Ok(s) => {
                            self.last_sip_moving = s.moving;
                            events.push(Event::Sip(s));
                        }
                        Err(e) => events.push(Event::BadSip(e)),
                    }
                } else if packet.id == TYPE_CONFIG {
                    match ConfigPacket::decode(packet) {
                        Ok(c) => {
                            let autobaud = c.autobaud;
                            events.push(Event::Config(c));
                            if autobaud {
                                self.switch_baud(now_ns, out);
                            }
                        }
                        Err(e) => events.push(Event::BadConfig(e)),
                    }
                } else if self.phase == Phase::Open && LaserPacket::is_laser(packet.id) {
                    events.push(LaserPacket::decode(packet).map_or_else(Event::BadSimPacket, Event::SimLaser));
                } else if self.phase == Phase::Open && packet.id == TYPE_SIMSTAT {
                    events.push(SimStat::decode(packet).map_or_else(Event::BadSimPacket, Event::SimStat));
                }
            }
        }
    }

    /// Sends HOSTBAUD for `switch_to_baud` if the line is serial and slower; the line follows
    /// from [`poll`](Self::poll).
    fn switch_baud(&mut self, now_ns: u64, out: &mut Vec<u8>) {
        let to = self.config.switch_to_baud;
        let Some(from) = self.line_baud else { return };
        let Some(index) = id::HOST_BAUD_RATES.iter().position(|&r| r == to) else { return };
        if to <= from {
            return;
        }
        command::encode_int(id::HOSTBAUD, index as i32, out);
        self.switch = Some(Switch { from, to, since_ns: now_ns, changed: false });
    }

    fn poll(&mut self, now_ns: u64, out: &mut Vec<u8>, events: &mut Vec<Event>) {
        let c = self.config;
        match self.switch {
            Some(mut switch) if !switch.changed && now_ns.saturating_sub(switch.since_ns) >= HOSTBAUD_SETTLE_NS => {
                switch.changed = true;
                switch.since_ns = now_ns;
                self.switch = Some(switch);
                self.line_baud = Some(switch.to);
                events.push(Event::SetBaud { baud: switch.to, reverting: false });
            }
            Some(switch) if switch.changed && now_ns.saturating_sub(switch.since_ns) > ns(c.switch_baud_timeout_s) => {
                // The robot did not answer at the new rate: as ARIA, back to the old one.
                self.switch = None;
                self.line_baud = Some(switch.from);
                events.push(Event::SetBaud { baud: switch.from, reverting: true });
            }
            _ => {}
        }
        match self.phase {
            Phase::Idle => {}
            Phase::Syncing { .. } => {
                if now_ns.saturating_sub(self.sent_ns) > ns(c.sync_timeout_s) {
                    if self.sync_attempts >= c.max_sync_attempts {
                        let attempts = self.sync_attempts;
                        self.fail(Failure::NoAnswer { attempts }, now_ns, events);
                    } else {
                        if self.sync_attempts == 2 && self.line_baud.is_some() {
                            events.push(Event::CloseAtEveryRate);
                        }
                        self.restart_sync(now_ns, out);
                    }
                }
            }
            Phase::ClosingOld => {
                if now_ns.saturating_sub(self.last_sip_ns) > ns(c.close_settle_s) {
                    self.sync_attempts = 0;
                    self.restart_sync(now_ns, out);
                } else if now_ns.saturating_sub(self.phase_since_ns) > CLOSE_GIVE_UP_NS {
                    self.fail(Failure::CouldNotClose, now_ns, events);
                }
            }
            Phase::Opening => {
                if now_ns.saturating_sub(self.phase_since_ns) > ns(c.open_timeout_s) {
                    if self.open_attempts >= OPEN_ATTEMPTS {
                        self.fail(Failure::NotOpened, now_ns, events);
                    } else {
                        self.open_attempts += 1;
                        let _ = Command::Open.encode(out);
                        self.phase_since_ns = now_ns;
                    }
                }
            }
            Phase::Open => {
                let silent = now_ns.saturating_sub(self.last_sip_ns);
                if silent > ns(c.sip_timeout_s) {
                    self.fail(Failure::SipTimeout { silent_ms: silent / 1_000_000 }, now_ns, events);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn silence_fails_the_handshake() {
        let mut conn = Connection::new(ConnectionConfig::default());
        let (mut out, mut events) = (Vec::new(), Vec::new());
        conn.start(0, None, &mut out);
        assert_eq!(out, [0xFA, 0xFB, 0x03, 0x00, 0x00, 0x00]);
        let mut t = 0;
        while conn.phase() != Phase::Idle {
            t += 10 * MS;
            conn.poll(t, &mut out, &mut events);
        }
        assert_eq!(events, vec![Event::Failed(Failure::NoAnswer { attempts: 8 })]);
        assert!(t > 8 * 500 * MS && t < 8 * 520 * MS, "{t}");
    }

    #[test]
    fn identity_tolerates_missing_strings() {
        assert_eq!(RobotIdentity::parse(b"AMRISim\0Pioneer\0p3dx\0").subclass, "p3dx");
        assert!(RobotIdentity::parse(b"AMRISim\0Pioneer\0p3dx\0").is_emulated());
        assert!(RobotIdentity::parse(b"MobileSim-0.9\0Pioneer\0p3dx\0").is_emulated());
        assert!(RobotIdentity::parse(b"my amrisim\0Pioneer\0p3dx\0").is_emulated());
        let partial = RobotIdentity::parse(b"robot");
        assert_eq!((partial.name.as_str(), partial.class.as_str()), ("robot", ""));
        assert!(!partial.is_emulated());
    }
}
