//! Velocity and acceleration limits between the command and the robot.
//!
//! Velocities are clamped to the configured maxima. Speeding up is limited to the configured
//! accelerations; slowing down, stopping and the slowing half of a reversal happen at once (the
//! firmware's own deceleration then applies), so a limit never delays a stop.

use super::config::LimitsConfig;

/// A velocity after the limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limited {
    /// Forward velocity, m/s.
    pub linear_mps: f64,
    /// Rotational velocity, rad/s.
    pub angular_rps: f64,
    /// A maximum cut the request down (acceleration limiting does not count).
    pub clamped: bool,
}

/// Applies [`LimitsConfig`] cycle by cycle.
#[derive(Debug, Clone)]
pub struct VelocityLimiter {
    limits: LimitsConfig,
    last: (f64, f64),
}

fn step(last: f64, target: f64, max_increase: f64) -> f64 {
    // Reversal: drop to zero at once, then speed up the other way.
    let from = if last * target < 0.0 { 0.0 } else { last };
    if target.abs() <= from.abs() { target } else { from + (target - from).clamp(-max_increase, max_increase) }
}

impl VelocityLimiter {
    /// A limiter starting at rest.
    pub fn new(limits: LimitsConfig) -> Self {
        Self { limits, last: (0.0, 0.0) }
    }

    /// The velocity to send for `target` (m/s, rad/s), `dt_s` after the previous one.
    /// Non-finite requests count as zero.
    pub fn apply(&mut self, target: (f64, f64), dt_s: f64) -> Limited {
        let l = &self.limits;
        let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
        let (v, w) = (finite(target.0), finite(target.1));
        let cv = v.clamp(-l.max_linear_mps, l.max_linear_mps);
        let cw = w.clamp(-l.max_angular_rps, l.max_angular_rps);
        let dt = if dt_s.is_finite() { dt_s.max(0.0) } else { 0.0 };
        let linear = step(self.last.0, cv, l.max_linear_accel_mps2 * dt);
        let angular = step(self.last.1, cw, l.max_angular_accel_rps2 * dt);
        self.last = (linear, angular);
        Limited { linear_mps: linear, angular_rps: angular, clamped: cv != v || cw != w }
    }

    /// Back to rest (the robot was stopped or the connection lost).
    pub fn reset(&mut self) {
        self.last = (0.0, 0.0);
    }

    /// The velocity last sent.
    pub fn last(&self) -> (f64, f64) {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limiter() -> VelocityLimiter {
        VelocityLimiter::new(LimitsConfig {
            max_linear_mps: 0.5,
            max_angular_rps: 1.0,
            max_linear_accel_mps2: 1.0,
            max_angular_accel_rps2: 2.0,
        })
    }

    #[test]
    fn accelerates_gradually_and_stops_at_once() {
        let mut l = limiter();
        let a = l.apply((0.4, 0.5), 0.1);
        assert!((a.linear_mps - 0.1).abs() < 1e-12 && (a.angular_rps - 0.2).abs() < 1e-12 && !a.clamped);
        for _ in 0..10 {
            l.apply((0.4, 0.5), 0.1);
        }
        assert_eq!(l.last(), (0.4, 0.5));
        let stop = l.apply((0.0, 0.0), 0.1);
        assert_eq!((stop.linear_mps, stop.angular_rps), (0.0, 0.0));
    }

    #[test]
    fn clamps_reverses_through_zero_and_ignores_nan() {
        let mut l = limiter();
        for _ in 0..20 {
            l.apply((2.0, -3.0), 0.1);
        }
        let a = l.apply((2.0, -3.0), 0.1);
        assert_eq!((a.linear_mps, a.angular_rps, a.clamped), (0.5, -1.0, true));
        let r = l.apply((-0.5, 1.0), 0.1);
        assert!((r.linear_mps + 0.1).abs() < 1e-12 && (r.angular_rps - 0.2).abs() < 1e-12, "{r:?}");
        let n = l.apply((f64::NAN, f64::INFINITY), 0.1);
        assert_eq!((n.linear_mps, n.angular_rps), (0.0, 0.0));
        l.reset();
        assert_eq!(l.last(), (0.0, 0.0));
    }
}
