//! What the driver counts, and the [`NodeStatus`] it reports from that.

use mmae_ipc::{LifecycleState, NodeStatus, status_flags};

use crate::lms200::ParserStats;

/// Where the driver is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Looking for the scanner for the first time.
    Starting,
    /// Scans are arriving.
    Streaming,
    /// The scanner was lost; reopening it.
    Reconnecting,
    /// Shut down.
    Stopped,
}

impl Phase {
    /// The lifecycle state reported for the phase.
    pub const fn state(self) -> LifecycleState {
        match self {
            Phase::Starting => LifecycleState::Starting,
            Phase::Streaming => LifecycleState::Running,
            Phase::Reconnecting => LifecycleState::Degraded,
            Phase::Stopped => LifecycleState::Stopped,
        }
    }
}

/// Counters since the driver started.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Scans published.
    pub scans: u64,
    /// Intact telegrams received.
    pub telegrams: u64,
    /// Bytes the parser discarded (garbage, damaged telegrams).
    pub dropped_bytes: u64,
    /// Telegrams with a bad CRC.
    pub crc_errors: u64,
    /// Headers with an impossible length.
    pub bad_lengths: u64,
    /// NACKs in answer to a request (the scanner got it damaged).
    pub nacks: u64,
    /// Scan telegrams that did not decode.
    pub decode_errors: u64,
    /// Scans or reports that could not be published.
    pub publish_errors: u64,
    /// Sessions started after the first (the scanner reopened after a loss).
    pub reconnects: u64,
    /// Sessions that reached continuous output.
    pub sessions: u64,
    /// Sessions that ended in an error: failed starts and lost scanners.
    pub failed_attempts: u64,
    /// Times scans stopped coming while streaming.
    pub stalls: u64,
    /// Reads of the line.
    pub reads: u64,
}

impl Counters {
    /// Errors seen and handled: bad CRCs, NACKs, undecodable scans, failed publishes.
    pub fn faults(&self) -> u64 {
        self.crc_errors + self.nacks + self.decode_errors + self.publish_errors
    }

    /// Adds what a parser counted since `before`. ACK and NACK bytes are not counted here:
    /// only the driver knows whether one answered a request or is line noise.
    pub fn add_parser(&mut self, before: ParserStats, after: ParserStats) {
        self.telegrams += after.telegrams - before.telegrams;
        self.dropped_bytes += after.dropped_bytes - before.dropped_bytes;
        self.crc_errors += after.crc_errors - before.crc_errors;
        self.bad_lengths += after.bad_lengths - before.bad_lengths;
    }

    /// Fills a status report.
    pub fn fill(&self, status: &mut NodeStatus, now_ns: u64, phase: Phase, emulated: bool) {
        status.stamp_ns = now_ns;
        status.seq += 1;
        status.cycles = self.reads;
        status.missed_deadlines = self.stalls;
        status.faults = self.faults();
        status.reconnects = self.reconnects;
        status.dropped_bytes = self.dropped_bytes;
        status.messages_in = self.telegrams;
        status.messages_out = self.scans;
        status.set_state(phase.state());
        let mut flags = 0;
        if phase == Phase::Streaming {
            flags |= status_flags::DEVICE_CONNECTED;
        }
        if emulated {
            flags |= status_flags::EMULATED;
        }
        status.flags = flags;
    }

    /// One line for logs and systemd's STATUS=.
    pub fn summary(&self, phase: Phase) -> String {
        format!(
            "{}: {} scans, {} reconnects, {} dropped bytes, {} CRC errors, {} NACKs, {} bad scans, {} stalls",
            phase.state().name(),
            self.scans,
            self.reconnects,
            self.dropped_bytes,
            self.crc_errors,
            self.nacks,
            self.decode_errors,
            self.stalls
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fills_the_report() {
        let mut c =
            Counters { scans: 5, crc_errors: 2, nacks: 1, reconnects: 3, dropped_bytes: 40, ..Counters::default() };
        c.add_parser(ParserStats::default(), ParserStats { telegrams: 7, dropped_bytes: 2, ..ParserStats::default() });
        let mut status = NodeStatus::new("laser-driver", 1, 0);
        c.fill(&mut status, 10, Phase::Streaming, true);
        assert_eq!((status.faults, status.reconnects, status.dropped_bytes), (3, 3, 42));
        assert_eq!(status.flags, status_flags::DEVICE_CONNECTED | status_flags::EMULATED);
        assert_eq!(status.state(), Ok(LifecycleState::Running));
        c.fill(&mut status, 11, Phase::Reconnecting, false);
        assert_eq!(status.flags, 0);
        assert_eq!(status.state(), Ok(LifecycleState::Degraded));
        assert!(c.summary(Phase::Reconnecting).starts_with("degraded: 5 scans"));
    }
}
