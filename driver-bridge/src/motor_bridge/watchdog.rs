//! The command watchdog: whether the newest velocity command may still drive the robot.
//!
//! A command drives only while it is fresh: it arrived less than the timeout ago and its own
//! stamp is less than the timeout old (a command that sat in a queue, or that a stalled
//! controller computed long ago, is stale even if it arrives now). A deliberate stop, a
//! non-finite velocity, and a controller found dead also stop the robot. The watchdog only
//! decides; times come from the caller's clock, so tests step it.

use mmae_ipc::VelocityCommand;

/// Why the robot is held stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// No command has arrived since the bridge started.
    NoCommand,
    /// The newest command arrived too long ago.
    StaleArrival {
        /// Time since it arrived, ns.
        age_ns: u64,
    },
    /// The newest command's stamp is too old.
    StaleStamp {
        /// Age of its stamp, ns.
        age_ns: u64,
    },
    /// The controller's iceoryx2 node was found dead (or gone) and nothing has arrived since.
    ControllerDead,
    /// The command asks for a stop (or its velocity is not finite).
    StopRequested,
}

impl StopReason {
    /// Whether the watchdog (missing or stale input) rather than the command stops the robot.
    pub fn is_watchdog(self) -> bool {
        !matches!(self, StopReason::StopRequested)
    }

    /// A short description for logs.
    pub fn describe(self) -> String {
        self.to_string()
    }
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::NoCommand => f.write_str("no command received yet"),
            StopReason::StaleArrival { age_ns } => write!(f, "no command for {} ms", age_ns / 1_000_000),
            StopReason::StaleStamp { age_ns } => write!(f, "newest command stamped {} ms ago", age_ns / 1_000_000),
            StopReason::ControllerDead => f.write_str("the controller's node is dead or gone"),
            StopReason::StopRequested => f.write_str("stop requested"),
        }
    }
}

/// What the robot should do now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Decision {
    /// Drive at this velocity (m/s, rad/s), before limits.
    Drive {
        /// Forward velocity, m/s.
        linear_mps: f64,
        /// Rotational velocity, rad/s.
        angular_rps: f64,
    },
    /// Hold the robot stopped.
    Stop(StopReason),
}

impl Decision {
    /// The velocity to command: the drive velocity, or zero.
    pub fn velocity(&self) -> (f64, f64) {
        match *self {
            Decision::Drive { linear_mps, angular_rps } => (linear_mps, angular_rps),
            Decision::Stop(_) => (0.0, 0.0),
        }
    }

    /// Whether the watchdog holds the robot stopped.
    pub fn watchdog_stopped(&self) -> bool {
        matches!(self, Decision::Stop(r) if r.is_watchdog())
    }
}

#[derive(Debug, Clone, Copy)]
struct Latest {
    linear_mps: f64,
    angular_rps: f64,
    demands_stop: bool,
    stamp_ns: u64,
    arrival_ns: u64,
}

/// Tracks the newest command and the controller's liveness.
#[derive(Debug, Clone)]
pub struct CommandWatchdog {
    timeout_ns: u64,
    latest: Option<Latest>,
    dead_seen_ns: Option<u64>,
}

impl CommandWatchdog {
    /// A watchdog that lets a command drive for `timeout_ns` after its stamp and its arrival.
    pub fn new(timeout_ns: u64) -> Self {
        Self { timeout_ns, latest: None, dead_seen_ns: None }
    }

    /// Records a command that arrived at `now_ns`.
    pub fn on_command(&mut self, cmd: &VelocityCommand, now_ns: u64) {
        self.latest = Some(Latest {
            linear_mps: f64::from(cmd.linear_mps),
            angular_rps: f64::from(cmd.angular_rps),
            demands_stop: cmd.demands_stop(),
            stamp_ns: cmd.stamp_ns,
            arrival_ns: now_ns,
        });
    }

    /// Records that the controller's node was found dead or gone at `now_ns`: only commands
    /// arriving later (from a live publisher, a restarted controller or teleop) drive again.
    pub fn controller_dead(&mut self, now_ns: u64) {
        self.dead_seen_ns = Some(now_ns);
    }

    /// When the newest command arrived.
    pub fn last_arrival_ns(&self) -> Option<u64> {
        self.latest.map(|l| l.arrival_ns)
    }

    /// What to do at `now_ns`.
    pub fn decide(&self, now_ns: u64) -> Decision {
        let Some(l) = self.latest else { return Decision::Stop(StopReason::NoCommand) };
        if self.dead_seen_ns.is_some_and(|dead| l.arrival_ns <= dead) {
            return Decision::Stop(StopReason::ControllerDead);
        }
        let arrival_age = now_ns.saturating_sub(l.arrival_ns);
        if arrival_age > self.timeout_ns {
            return Decision::Stop(StopReason::StaleArrival { age_ns: arrival_age });
        }
        // A stamp of 0 means the publisher gave none; arrival alone decides then.
        let stamp_age = now_ns.saturating_sub(l.stamp_ns);
        if l.stamp_ns != 0 && stamp_age > self.timeout_ns {
            return Decision::Stop(StopReason::StaleStamp { age_ns: stamp_age });
        }
        if l.demands_stop {
            return Decision::Stop(StopReason::StopRequested);
        }
        Decision::Drive { linear_mps: l.linear_mps, angular_rps: l.angular_rps }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmae_ipc::clock::{Clock, SimClock};
    use mmae_ipc::{ControlMode, cmd_flags};

    const MS: u64 = 1_000_000;

    fn cmd(stamp_ns: u64, v: f32) -> VelocityCommand {
        VelocityCommand::new(stamp_ns, 1, v, 0.1, ControlMode::Smae)
    }

    #[test]
    fn stale_by_arrival_then_resumes_on_a_fresh_command() {
        let clock = SimClock::new(1_000 * MS);
        let mut w = CommandWatchdog::new(250 * MS);
        assert_eq!(w.decide(clock.now_ns()), Decision::Stop(StopReason::NoCommand));
        w.on_command(&cmd(clock.now_ns(), 0.3), clock.now_ns());
        clock.advance(250 * MS);
        assert_eq!(
            w.decide(clock.now_ns()),
            Decision::Drive { linear_mps: f64::from(0.3f32), angular_rps: f64::from(0.1f32) }
        );
        clock.advance(1);
        let d = w.decide(clock.now_ns());
        assert_eq!(d, Decision::Stop(StopReason::StaleArrival { age_ns: 250 * MS + 1 }));
        assert!(d.watchdog_stopped() && d.velocity() == (0.0, 0.0));
        w.on_command(&cmd(clock.now_ns(), 0.2), clock.now_ns());
        assert!(matches!(w.decide(clock.now_ns()), Decision::Drive { .. }));
    }

    #[test]
    fn stale_by_stamp_even_when_just_arrived() {
        let clock = SimClock::new(10_000 * MS);
        let mut w = CommandWatchdog::new(250 * MS);
        w.on_command(&cmd(clock.now_ns() - 300 * MS, 0.3), clock.now_ns());
        assert_eq!(w.decide(clock.now_ns()), Decision::Stop(StopReason::StaleStamp { age_ns: 300 * MS }));
        // No stamp: arrival decides.
        w.on_command(&cmd(0, 0.3), clock.now_ns());
        assert!(matches!(w.decide(clock.now_ns()), Decision::Drive { .. }));
        // A stamp from the future is not stale by stamp; arrival still bounds it.
        w.on_command(&cmd(clock.now_ns() + 5_000 * MS, 0.3), clock.now_ns());
        assert!(matches!(w.decide(clock.now_ns()), Decision::Drive { .. }));
        clock.advance(300 * MS);
        assert!(matches!(w.decide(clock.now_ns()), Decision::Stop(StopReason::StaleArrival { .. })));
    }

    #[test]
    fn dead_controller_stops_until_something_arrives_after() {
        let clock = SimClock::new(MS);
        let mut w = CommandWatchdog::new(250 * MS);
        w.on_command(&cmd(clock.now_ns(), 0.3), clock.now_ns());
        clock.advance(50 * MS);
        w.controller_dead(clock.now_ns());
        let d = w.decide(clock.now_ns());
        assert_eq!(d, Decision::Stop(StopReason::ControllerDead));
        assert!(d.watchdog_stopped());
        clock.advance(10 * MS);
        w.on_command(&cmd(clock.now_ns(), 0.1), clock.now_ns());
        assert!(matches!(w.decide(clock.now_ns()), Decision::Drive { .. }));
    }

    #[test]
    fn stop_flag_and_nan_stop_without_being_watchdog_stops() {
        let mut w = CommandWatchdog::new(250 * MS);
        let mut stop = cmd(MS, 0.3);
        stop.flags = cmd_flags::STOP;
        w.on_command(&stop, MS);
        let d = w.decide(2 * MS);
        assert_eq!(d, Decision::Stop(StopReason::StopRequested));
        assert!(!d.watchdog_stopped());
        w.on_command(&cmd(MS, f32::NAN), MS);
        assert_eq!(w.decide(2 * MS), Decision::Stop(StopReason::StopRequested));
        assert_eq!(StopReason::StaleArrival { age_ns: 300 * MS }.describe(), "no command for 300 ms");
    }
}
