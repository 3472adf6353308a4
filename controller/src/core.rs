//! The controller's decision for one step of the network, free of I/O and of time sources:
//! given the step's time and its scan (or none: a missing frame), it cleans the scan, applies
//! the frame-dropout policy, steps the engine and says what to publish. When to step is the
//! [`schedule`](crate::schedule)'s business; the daemon, the evaluation and the deterministic
//! tests drive the same code.

use crate::config::ControllerConfig;
use crate::policy::{Decision, DropoutPolicy};
use crate::safety::SafetyGovernor;
use mmae_engine::{Engine, Mode};
use mmae_ipc::{Beam, ControlMode, LaserScan, ScanError, VelocityCommand, cmd_flags};

/// Beams per scan the model takes: the engine refuses a model of any other size, and a
/// [`LaserScan`] always carries exactly this many.
pub const MODEL_BEAMS: usize = mmae_engine::BEAMS;
const _: () = assert!(MODEL_BEAMS == LaserScan::BEAMS);
/// Where the model's first beam points, radians (-90 degrees: the simulator's laser it was
/// trained on, and the LMS200 in its 180-degree mode).
pub const MODEL_ANGLE_MIN_RAD: f32 = LaserScan::LMS200_ANGLE_MIN_RAD;
/// The angle between the model's beams, radians (1 degree, counter-clockwise).
pub const MODEL_ANGLE_INCREMENT_RAD: f32 = LaserScan::LMS200_ANGLE_INCREMENT_RAD;
/// How far a scan's first or last beam may point from the model's, radians (0.1 degree).
pub const MODEL_ANGLE_TOLERANCE_RAD: f32 = 0.1 * core::f32::consts::PI / 180.0;

/// Why a scan is refused before it reaches the network.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ScanRefusal {
    /// [`LaserScan::validate`] failed.
    #[error(transparent)]
    Invalid(#[from] ScanError),
    /// The beams do not point where the model's do.
    #[error(
        "laser scan fields angle_min_rad = {angle_min_rad} and angle_increment_rad = {angle_increment_rad}: \
         the model takes 181 beams from -90 degrees, 1 degree apart"
    )]
    Geometry {
        /// The scan's first beam.
        angle_min_rad: f32,
        /// The scan's beam spacing.
        angle_increment_rad: f32,
    },
    /// Stamped further in the future than `max_future_stamp_s` allows.
    #[error("laser scan field stamp_ns is {ahead_ns} ns in the future (at most {limit_ns} ns allowed)")]
    FutureStamp {
        /// How far ahead of the controller's clock.
        ahead_ns: u64,
        /// The limit.
        limit_ns: u64,
    },
}

/// Checks what the network relies on in a scan, whatever its time: [`LaserScan::validate`]
/// (geometry and range limit usable, `invalid_beams` and its flag matching the ranges, no
/// negative range, no unknown flag, zero padding) and that its beams are the model's
/// ([`MODEL_BEAMS`] from [`MODEL_ANGLE_MIN_RAD`], [`MODEL_ANGLE_INCREMENT_RAD`] apart, within
/// [`MODEL_ANGLE_TOLERANCE_RAD`] at both ends).
pub fn check_scan(scan: &LaserScan) -> Result<(), ScanRefusal> {
    scan.validate()?;
    let last = (MODEL_BEAMS - 1) as f32;
    let first_off = (scan.angle_min_rad - MODEL_ANGLE_MIN_RAD).abs();
    let last_off = (scan.angle_min_rad + last * scan.angle_increment_rad
        - (MODEL_ANGLE_MIN_RAD + last * MODEL_ANGLE_INCREMENT_RAD))
        .abs();
    if !(first_off <= MODEL_ANGLE_TOLERANCE_RAD && last_off <= MODEL_ANGLE_TOLERANCE_RAD) {
        return Err(ScanRefusal::Geometry {
            angle_min_rad: scan.angle_min_rad,
            angle_increment_rad: scan.angle_increment_rad,
        });
    }
    Ok(())
}

/// Refuses a scan stamped more than `limit_ns` after `now_ns`.
pub fn check_stamp(scan: &LaserScan, now_ns: u64, limit_ns: u64) -> Result<(), ScanRefusal> {
    if scan.stamp_ns > now_ns.saturating_add(limit_ns) {
        return Err(ScanRefusal::FutureStamp { ahead_ns: scan.stamp_ns - now_ns, limit_ns });
    }
    Ok(())
}

/// Why a tick counts as a missing frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Missing {
    /// No scan arrived since the last tick.
    NoScan,
    /// The scan is the one already used at an earlier tick.
    Repeated,
    /// The scan's stamp is older than `stale_after_s`.
    Stale,
    /// More than `max_invalid_fraction` of its beams have no measurement.
    TooManyInvalid,
    /// The scan was refused by [`check_scan`] (the daemon's schedule refuses such a scan on
    /// arrival, so only a caller that hands scans to the core directly sees this).
    Malformed,
    /// The scan is stamped more than `max_future_stamp_s` ahead of the step's time.
    FutureStamp,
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
    /// Ticks whose scan had too many beams with no measurement.
    pub too_many_invalid: u64,
    /// Ticks whose scan was refused by [`check_scan`].
    pub malformed: u64,
    /// Ticks whose scan was stamped too far in the future.
    pub future: u64,
    /// Beams with no measurement (NaN, out of range) entered as the maximum range.
    pub unmeasured_beams: u64,
    /// Ticks that published a stop for missing data.
    pub stopped: u64,
    /// Ticks that published a degraded command.
    pub degraded: u64,
    /// Ticks whose linear velocity the safety governor lowered.
    pub safety_limited: u64,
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
    stale_ns: u64,
    max_future_ns: u64,
    last_refusal: Option<ScanRefusal>,
    /// The safety governor, holding the returns of the newest fresh scan and those it remembers.
    safety: SafetyGovernor,
    /// The last command sent (linear, angular) and its tick's time, which the governor's
    /// returns move by until the next tick.
    sent: Option<(f32, f32, u64)>,
}

/// The longest a command moves the robot for the governor's dead reckoning, seconds: the motor
/// bridge's default `command_timeout_s`, after which it stops a robot whose commands stopped.
const COMMAND_HOLDS_S: f64 = 0.25;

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
            mode,
            clean: [0.0; LaserScan::BEAMS],
            last_seq: None,
            seq: 0,
            stats: CoreStats::default(),
            stale_ns: seconds_to_ns(config.stale_after_s),
            max_future_ns: seconds_to_ns(config.max_future_stamp_s),
            last_refusal: None,
            safety: SafetyGovernor::new(config.safety),
            sent: None,
            config,
        }
    }

    /// Why the last scan refused at a tick was refused.
    pub fn last_refusal(&self) -> Option<ScanRefusal> {
        self.last_refusal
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

    /// Enters the scan's beams as the network reads them; returns how many had no measurement.
    ///
    /// What a value means is [`LaserScan::classify`]'s (documented on [`LaserScan`]); how the
    /// network takes each meaning is decided here: a measured range as it is (the engine clamps
    /// it to the model's maximum range), a beam with no return (`+INFINITY`: nothing within the
    /// sensor's range) as the model's maximum range, the value the simulator it was trained on
    /// reports for no return, without counting it (a corridor seen along its length has many),
    /// and a beam with no measurement (NaN, out of range) as the maximum range too, counted
    /// towards `max_invalid_fraction`.
    fn clean_scan(&mut self, scan: &LaserScan) -> usize {
        let max = self.engine.max_range_m();
        let mut unmeasured = 0;
        for (c, &r) in self.clean.iter_mut().zip(&scan.ranges_m) {
            *c = match scan.classify(r) {
                Beam::Range(r) => r,
                Beam::NoReturn => max,
                Beam::NoMeasurement => {
                    unmeasured += 1;
                    max
                }
            };
        }
        unmeasured
    }

    /// One step of the network at `now_ns` with the scan of this frame (`None`: missing).
    pub fn tick(&mut self, now_ns: u64, newest: Option<&LaserScan>) -> TickResult {
        self.stats.ticks += 1;
        if let Some((linear, angular, at_ns)) = self.sent {
            let held_s = (now_ns.saturating_sub(at_ns) as f64 * 1e-9).min(COMMAND_HOLDS_S);
            self.safety.moved(linear, angular, held_s as f32);
        }
        let missing = match newest {
            None => Some(Missing::NoScan),
            Some(s) if self.last_seq == Some(s.seq) => Some(Missing::Repeated),
            Some(s) => match check_scan(s).and_then(|()| check_stamp(s, now_ns, self.max_future_ns)) {
                Err(refusal) => {
                    self.last_refusal = Some(refusal);
                    Some(if matches!(refusal, ScanRefusal::FutureStamp { .. }) {
                        Missing::FutureStamp
                    } else {
                        Missing::Malformed
                    })
                }
                Ok(()) if now_ns.saturating_sub(s.stamp_ns) > self.stale_ns => Some(Missing::Stale),
                Ok(()) => {
                    let unmeasured = self.clean_scan(s);
                    self.stats.unmeasured_beams += unmeasured as u64;
                    let too_many = unmeasured as f32 > self.config.max_invalid_fraction * LaserScan::BEAMS as f32;
                    too_many.then_some(Missing::TooManyInvalid)
                }
            },
        };
        if let Some(s) = newest {
            self.last_seq = Some(s.seq);
        }
        match missing {
            None => {
                self.stats.fresh += 1;
                // The scan is clean: every beam finite, non-negative.
                let _ = self.engine.push_scan(&self.clean);
                if let Some(s) = newest {
                    self.safety.observe(s);
                }
            }
            Some(reason) => {
                match reason {
                    Missing::NoScan => self.stats.no_scan += 1,
                    Missing::Repeated => self.stats.repeated += 1,
                    Missing::Stale => self.stats.stale += 1,
                    Missing::TooManyInvalid => self.stats.too_many_invalid += 1,
                    Missing::Malformed => self.stats.malformed += 1,
                    Missing::FutureStamp => self.stats.future += 1,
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
            // After every other limit, so nothing raises the speed it leaves.
            let governed = self.safety.limit(command.linear_mps, command.angular_rps);
            if governed.limited {
                command.linear_mps = governed.linear_mps;
                command.angular_rps = governed.angular_rps;
                command.flags |= cmd_flags::SAFETY_LIMITED;
                self.stats.safety_limited += 1;
            }
        } else {
            command.flags |= cmd_flags::STOPPED_NO_DATA;
            self.stats.stopped += 1;
        }
        self.sent = Some((command.linear_mps, command.angular_rps, now_ns));
        TickResult { command, missing, decision }
    }
}

/// Seconds of a (validated) configuration as nanoseconds.
pub(crate) fn seconds_to_ns(s: f64) -> u64 {
    // `as` saturates: NaN and negative give 0, too large gives u64::MAX.
    (s * 1e9).round() as u64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safety::SafetyConfig;
    use mmae_engine::EngineConfig;
    use mmae_weights::{Model, ModelKind};

    const MS: u64 = 1_000_000;
    const T: u64 = 10_000 * MS;

    fn core() -> ControllerCore {
        let bytes = mmae_weights::to_bytes(&Model::random(ModelKind::Smae, false, (16, 4, 12), 5)).unwrap();
        ControllerCore::new(Engine::load(&bytes, EngineConfig::new(Mode::Smae)).unwrap(), ControllerConfig::default())
    }

    fn scan(stamp_ns: u64, seq: u64) -> LaserScan {
        let mut s = LaserScan::new_lms200(stamp_ns, seq);
        s.range_max_m = 10.0;
        s.ranges_m.fill(2.0);
        s.recount_invalid();
        s
    }

    #[test]
    fn the_safety_governor_stops_a_command_into_a_wall_keeps_its_turn_and_flags_it() {
        let bytes = mmae_weights::to_bytes(&Model::random(ModelKind::Smae, false, (16, 4, 12), 5)).unwrap();
        let with = |safety: SafetyConfig| {
            let config = ControllerConfig { safety, ..ControllerConfig::default() };
            ControllerCore::new(Engine::load(&bytes, EngineConfig::new(Mode::Smae)).unwrap(), config)
        };
        let (mut governed, mut free) = (with(SafetyConfig::default()), with(SafetyConfig::off()));
        // A wall across the path 0.3 m ahead of the axle: inside the margin ahead of the front,
        // beyond the reach of the front corners (0.299 m) when the robot turns on the spot.
        let wall = |stamp_ns, seq| {
            let mut s = scan(stamp_ns, seq);
            let ahead = 0.3 - SafetyConfig::default().laser_ahead_m;
            for (i, r) in s.ranges_m.iter_mut().enumerate() {
                let cos = (s.angle_min_rad + i as f32 * s.angle_increment_rad).cos();
                *r = if cos * 2.0 > ahead { ahead / cos } else { 2.0 };
            }
            s
        };
        let mut limited = 0;
        for k in 0..10u64 {
            let s = wall(T + k * 100 * MS, k + 1);
            let (g, f) = (governed.tick(T + k * 100 * MS, Some(&s)), free.tick(T + k * 100 * MS, Some(&s)));
            assert_eq!(g.command.angular_rps, f.command.angular_rps);
            if f.command.linear_mps > 0.0 {
                assert_eq!(g.command.linear_mps, 0.0, "tick {k}");
                assert!(g.command.flags & cmd_flags::SAFETY_LIMITED != 0);
                limited += 1;
            }
            assert!(f.command.flags & cmd_flags::SAFETY_LIMITED == 0);
        }
        assert!(limited > 0, "the model never asked to move");
        assert_eq!(governed.stats().safety_limited, limited);
        // In the open it changes nothing.
        let (mut governed, mut free) = (with(SafetyConfig::default()), with(SafetyConfig::off()));
        for k in 0..10u64 {
            let s = scan(T + k * 100 * MS, k + 1);
            let (g, f) =
                (governed.tick(T + k * 100 * MS, Some(&s)).command, free.tick(T + k * 100 * MS, Some(&s)).command);
            assert_eq!((g.linear_mps, g.angular_rps, g.flags), (f.linear_mps, f.angular_rps, f.flags), "tick {k}");
        }
    }

    #[test]
    fn a_scan_failing_validate_or_not_shaped_like_the_model_is_refused_and_counted() {
        let mut c = core();
        let good = scan(T, 1);
        assert_eq!(c.tick(T, Some(&good)).missing, None);

        // invalid_beams no longer matches the ranges.
        let mut bad = scan(T + 100 * MS, 2);
        bad.ranges_m[7] = f32::NAN;
        let r = c.tick(T + 100 * MS, Some(&bad));
        assert_eq!(r.missing, Some(Missing::Malformed));
        assert_eq!(c.last_refusal(), Some(ScanRefusal::Invalid(ScanError::InvalidCount { field: 0, counted: 1 })));
        assert_eq!(r.command.input_stamp_ns, 0);

        // A negative range.
        let mut bad = scan(T + 200 * MS, 3);
        bad.ranges_m[3] = -1.0;
        assert_eq!(c.tick(T + 200 * MS, Some(&bad)).missing, Some(Missing::Malformed));

        // Half a degree apart, or mirrored: not the beams the model was trained on.
        let mut bad = scan(T + 300 * MS, 4);
        bad.angle_increment_rad = 0.5f32.to_radians();
        assert_eq!(c.tick(T + 300 * MS, Some(&bad)).missing, Some(Missing::Malformed));
        let refusal = c.last_refusal().unwrap();
        assert!(matches!(refusal, ScanRefusal::Geometry { .. }));
        assert!(refusal.to_string().contains("angle_increment_rad"), "{refusal}");
        let mut bad = scan(T + 400 * MS, 5);
        bad.angle_min_rad = -bad.angle_min_rad;
        bad.angle_increment_rad = -bad.angle_increment_rad;
        assert_eq!(c.tick(T + 400 * MS, Some(&bad)).missing, Some(Missing::Malformed));
        // Off by a hundredth of a degree is the same beam.
        let mut near = scan(T + 500 * MS, 6);
        near.angle_min_rad += 0.01f32.to_radians();
        assert_eq!(c.tick(T + 500 * MS, Some(&near)).missing, None);

        assert_eq!(c.stats().malformed, 4);
        assert_eq!(c.stats().fresh, 2);
    }

    #[test]
    fn a_scan_stamped_beyond_the_future_limit_is_refused_and_counted() {
        let mut c = core();
        // 50 ms ahead is allowed (clocks of two processes, a stamp taken a little late) ...
        assert_eq!(c.tick(T, Some(&scan(T + 50 * MS, 1))).missing, None);
        // ... 51 ms is not, and neither is one far ahead, which would otherwise never be stale.
        assert_eq!(c.tick(T + 100 * MS, Some(&scan(T + 151 * MS, 2))).missing, Some(Missing::FutureStamp));
        assert_eq!(c.last_refusal(), Some(ScanRefusal::FutureStamp { ahead_ns: 51 * MS, limit_ns: 50 * MS }));
        assert_eq!(c.tick(T + 200 * MS, Some(&scan(u64::MAX, 3))).missing, Some(Missing::FutureStamp));
        assert_eq!(c.stats().future, 2);
    }

    #[test]
    fn no_return_is_the_model_range_without_counting_and_no_measurement_is_counted() {
        let mut c = core();
        let mut s = scan(T, 1);
        s.ranges_m[..60].fill(f32::INFINITY);
        s.ranges_m[60] = f32::NAN;
        s.ranges_m[61] = 12.0; // beyond range_max_m
        s.recount_invalid();
        assert_eq!(c.tick(T, Some(&s)).missing, None);
        assert_eq!(c.stats().unmeasured_beams, 2);
        assert!(c.clean[..62].iter().all(|&r| r == c.engine.max_range_m()));
        assert_eq!(c.clean[62], 2.0);
        // More than 20 % with no measurement: a missing frame.
        let mut s = scan(T + 100 * MS, 2);
        s.ranges_m[..37].fill(f32::NAN);
        s.recount_invalid();
        assert_eq!(c.tick(T + 100 * MS, Some(&s)).missing, Some(Missing::TooManyInvalid));
    }
}
