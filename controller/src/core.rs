//! The controller's decision for one step of the network, free of I/O and of time sources:
//! given the step's time and its scan (or none: a missing frame), it cleans the scan, applies
//! the frame-dropout policy, steps the engine and says what to publish. When to step is the
//! [`schedule`](crate::schedule)'s business; the daemon, the evaluation and the deterministic
//! tests drive the same code.

use crate::config::ControllerConfig;
use crate::policy::{Decision, DropoutPolicy};
use mmae_engine::{Engine, Mode};
use mmae_ipc::{ControlMode, LaserScan, VelocityCommand, cmd_flags};

/// Why a tick counts as a missing frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Missing {
    /// No scan arrived since the last tick.
    NoScan,
    /// The scan is the one already used at an earlier tick.
    Repeated,
    /// The scan's stamp is older than `stale_after_s`.
    Stale,
    /// More than `max_invalid_fraction` of its beams are invalid.
    TooManyInvalid,
}

/// Counters of what the core has seen, for the status message and logs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CoreStats {
    /// Ticks.
    pub ticks: u64,
    /// Ticks with a fresh scan.
    pub fresh: u64,
    /// Ticks with no new scan.
    pub no_scan: u64,
    /// Ticks whose newest scan had been used before.
    pub repeated: u64,
    /// Ticks whose scan was stale.
    pub stale: u64,
    /// Ticks whose scan had too many invalid beams.
    pub too_many_invalid: u64,
    /// Invalid beams replaced by the maximum range.
    pub invalid_beams: u64,
    /// Ticks that published a stop for missing data.
    pub stopped: u64,
    /// Ticks that published a degraded command.
    pub degraded: u64,
}

/// What one tick produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickResult {
    /// The command to publish.
    pub command: VelocityCommand,
    /// Why the frame was missing, if it was.
    pub missing: Option<Missing>,
    /// The policy's decision.
    pub decision: Decision,
}

/// The controller's state between ticks.
pub struct ControllerCore {
    engine: Engine,
    policy: DropoutPolicy,
    config: ControllerConfig,
    mode: ControlMode,
    /// The cleaned scan handed to the engine (a fixed buffer, reused every tick).
    clean: [f32; LaserScan::BEAMS],
    last_seq: Option<u64>,
    seq: u64,
    stats: CoreStats,
}

impl ControllerCore {
    /// A core around a loaded engine.
    pub fn new(engine: Engine, config: ControllerConfig) -> Self {
        let mode = match engine.mode() {
            Mode::Zci => ControlMode::Zci,
            Mode::Pgci => ControlMode::Pgci,
            Mode::Smae => ControlMode::Smae,
        };
        Self {
            policy: DropoutPolicy::new(config.dropout),
            engine,
            config,
            mode,
            clean: [0.0; LaserScan::BEAMS],
            last_seq: None,
            seq: 0,
            stats: CoreStats::default(),
        }
    }

    /// The configuration it runs with.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The counters so far.
    pub fn stats(&self) -> &CoreStats {
        &self.stats
    }

    /// The mode commands are tagged with.
    pub fn mode(&self) -> ControlMode {
        self.mode
    }

    /// Whether the policy holds the robot stopped.
    pub fn is_stopped(&self) -> bool {
        self.policy.is_stopped()
    }

    /// A deliberate stop, as sent on shutdown.
    pub fn stop_command(&mut self, now_ns: u64) -> VelocityCommand {
        self.seq += 1;
        VelocityCommand::stop(now_ns, self.seq, self.mode)
    }

    /// Replaces invalid beams by the maximum range; returns how many were invalid.
    ///
    /// A beam with no return (`+INFINITY`: nothing within the sensor's range) is a valid
    /// reading of free space, as the simulator's maximum range is, so it enters as the maximum
    /// and does not count towards the invalid fraction; a corridor seen along its length has
    /// many. NaN (dazzle, device error), negative or finite out-of-range values are invalid.
    fn clean_scan(&mut self, scan: &LaserScan) -> usize {
        // The engine clamps every range to the model's maximum range, the value the simulator
        // reports for no return, so an invalid beam enters as exactly that.
        let max = f32::MAX;
        let mut invalid = 0;
        for (c, &r) in self.clean.iter_mut().zip(&scan.ranges_m) {
            if r.is_finite() && r >= 0.0 && r <= scan.range_max_m {
                *c = r;
            } else {
                *c = max;
                if r != f32::INFINITY {
                    invalid += 1;
                }
            }
        }
        invalid
    }

    /// One step of the network at `now_ns` with the scan of this frame (`None`: missing).
    pub fn tick(&mut self, now_ns: u64, newest: Option<&LaserScan>) -> TickResult {
        self.stats.ticks += 1;
        let stale_ns = (self.config.stale_after_s * 1e9) as u64;
        let missing = match newest {
            None => Some(Missing::NoScan),
            Some(s) if self.last_seq == Some(s.seq) => Some(Missing::Repeated),
            Some(s) if now_ns.saturating_sub(s.stamp_ns) > stale_ns => Some(Missing::Stale),
            Some(s) => {
                let invalid = self.clean_scan(s);
                self.stats.invalid_beams += invalid as u64;
                let too_many = invalid as f32 > self.config.max_invalid_fraction * LaserScan::BEAMS as f32;
                too_many.then_some(Missing::TooManyInvalid)
            }
        };
        if let Some(s) = newest {
            self.last_seq = Some(s.seq);
        }
        match missing {
            None => {
                self.stats.fresh += 1;
                // The scan is clean: every beam finite, non-negative.
                let _ = self.engine.push_scan(&self.clean);
            }
            Some(reason) => {
                match reason {
                    Missing::NoScan => self.stats.no_scan += 1,
                    Missing::Repeated => self.stats.repeated += 1,
                    Missing::Stale => self.stats.stale += 1,
                    Missing::TooManyInvalid => self.stats.too_many_invalid += 1,
                }
                self.engine.push_missing();
            }
        }
        let decision = self.policy.observe(missing.is_none());
        // The engine steps every tick, so that PGCI's fed-back commands stay in step.
        let out = self.engine.step();
        self.seq += 1;
        let mut command = VelocityCommand::new(now_ns, self.seq, 0.0, 0.0, self.mode);
        command.input_stamp_ns = match (missing, newest) {
            (None, Some(s)) => s.stamp_ns,
            _ => 0,
        };
        command.confidence = match (out.confidence, self.config.confidence_threshold) {
            (Some(e), t) if t > 0.0 => 1.0 / (1.0 + e / t),
            _ => f32::NAN,
        };
        if decision.drive {
            command.linear_mps = out.linear_mps;
            command.angular_rps = out.angular_rps;
            if decision.missing_in_window > 0 {
                command.flags |= cmd_flags::DEGRADED;
                self.stats.degraded += 1;
            }
            if out.low_confidence {
                command.flags |= cmd_flags::LOW_CONFIDENCE;
            }
            if out.clamped || out.rejected {
                command.flags |= cmd_flags::CLAMPED;
            }
        } else {
            command.flags |= cmd_flags::STOPPED_NO_DATA;
            self.stats.stopped += 1;
        }
        TickResult { command, missing, decision }
    }
}
