//! The frame-dropout policy: when a missing scan only degrades the command, and when the robot
//! must stop.
//!
//! Every control tick either has a fresh scan or is a missing frame. The policy keeps the last
//! five ticks (the network's window) and decides:
//!
//! - more than `max_missing_in_window` missing frames in the window, or the newest frame missing
//!   more than `max_newest_missing_in_a_row` times in a row: stop (publish zero velocity flagged
//!   STOPPED_NO_DATA);
//! - once stopped (and at start-up, when the window holds no data yet), drive again once the
//!   window has been acceptable (neither condition above) for [`RESUME_TICKS`] ticks in a row,
//!   so a robot that lost its laser for a moment does not start and stop on every scan, and a
//!   stream that loses the odd scan (one in five, say) still drives, degraded;
//! - otherwise drive; a command computed from a window with a missing frame is DEGRADED.

use serde::{Deserialize, Serialize};

/// Frames in the network's window.
pub const WINDOW: usize = 5;

/// Acceptable ticks in a row after which a stopped robot drives again. At start-up the window
/// is first acceptable at its third fresh frame, so the first command that moves the robot
/// comes with the fifth fresh scan, when the window is full.
pub const RESUME_TICKS: usize = 3;

/// Thresholds of the policy.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DropoutConfig {
    /// More missing frames than this in the window stop the robot (frames).
    pub max_missing_in_window: usize,
    /// The newest frame missing more often than this in a row stops the robot (ticks).
    pub max_newest_missing_in_a_row: usize,
}

impl Default for DropoutConfig {
    fn default() -> Self {
        Self { max_missing_in_window: 2, max_newest_missing_in_a_row: 1 }
    }
}

/// What the policy decided for one tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decision {
    /// Whether the network's command may go to the motors (else: stop).
    pub drive: bool,
    /// Missing frames in the window, this tick's included.
    pub missing_in_window: usize,
}

/// The policy's state.
#[derive(Debug, Clone)]
pub struct DropoutPolicy {
    config: DropoutConfig,
    /// Missing flags of the last WINDOW ticks, a ring; `next` is the slot of the next tick.
    missing: [bool; WINDOW],
    next: usize,
    newest_missing_run: usize,
    acceptable_run: usize,
    stopped: bool,
}

impl DropoutPolicy {
    /// A policy at start-up: no data yet (every frame of the window missing), so stopped.
    pub fn new(config: DropoutConfig) -> Self {
        Self { config, missing: [true; WINDOW], next: 0, newest_missing_run: 0, acceptable_run: 0, stopped: true }
    }

    /// Whether the robot is held stopped.
    pub fn is_stopped(&self) -> bool {
        self.stopped
    }

    /// Records this tick (`fresh`: a fresh, valid scan arrived) and decides.
    pub fn observe(&mut self, fresh: bool) -> Decision {
        self.missing[self.next] = !fresh;
        self.next = (self.next + 1) % WINDOW;
        self.newest_missing_run = if fresh { 0 } else { self.newest_missing_run + 1 };
        let missing_in_window = self.missing.iter().filter(|&&m| m).count();
        let unacceptable = missing_in_window > self.config.max_missing_in_window
            || self.newest_missing_run > self.config.max_newest_missing_in_a_row;
        self.acceptable_run = if unacceptable { 0 } else { self.acceptable_run + 1 };
        if self.stopped {
            if self.acceptable_run >= RESUME_TICKS {
                self.stopped = false;
            }
        } else if unacceptable {
            self.stopped = true;
        }
        Decision { drive: !self.stopped, missing_in_window }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(pattern: &str) -> String {
        // 'f' fresh, 'm' missing; output 'D' drive, 'd' drive degraded, 'S' stopped.
        let mut p = DropoutPolicy::new(DropoutConfig::default());
        pattern
            .chars()
            .map(|c| {
                let d = p.observe(c == 'f');
                match (d.drive, d.missing_in_window) {
                    (false, _) => 'S',
                    (true, 0) => 'D',
                    (true, _) => 'd',
                }
            })
            .collect()
    }

    #[test]
    fn starts_stopped_until_a_full_window() {
        assert_eq!(run("ffffff"), "SSSSDD");
    }

    #[test]
    fn a_stream_that_loses_one_scan_in_five_drives_degraded() {
        assert_eq!(run("ffffmffffmffffm"), "SSSSddddddddddd");
    }

    #[test]
    fn three_lost_in_every_five_never_drives() {
        assert_eq!(run("mmmffmmmffmmmffmmmff"), "SSSSSSSSSSSSSSSSSSSS");
    }

    #[test]
    fn one_missing_frame_degrades_for_a_window() {
        assert_eq!(run("fffffmffffff"), "SSSSDdddddDD");
    }

    #[test]
    fn newest_missing_twice_in_a_row_stops() {
        // Stopped at the second miss; acceptable again from the next fresh frame, so driving
        // (degraded, two frames still missing in the window) three ticks later.
        assert_eq!(run("fffffmmfffff"), "SSSSDdSSSddD");
    }

    #[test]
    fn three_missing_in_the_window_stop() {
        // m f m f m: never twice in a row, but three in the window.
        assert_eq!(run("fffffmfmfmffffff"), "SSSSDddddSSSddDD");
    }

    #[test]
    fn resume_needs_three_acceptable_ticks_in_a_row() {
        // After the stop, each new miss pair restarts the count.
        assert_eq!(run("fffffmmffmmfffffff"), "SSSSDdSSSSSSSddDDD");
    }
}
