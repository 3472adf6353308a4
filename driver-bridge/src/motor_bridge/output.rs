//! What goes to the robot each cycle: VEL and RVEL, or a PULSE, or nothing.
//!
//! While the robot is to move, VEL and RVEL go out every cycle. A stop is sent at once and then
//! repeated every cycle for a hold time and for as long as the SIPs show the wheels turning, so
//! one lost or corrupted packet cannot leave the robot running. After that, at rest with nothing
//! to say, a PULSE goes out once per pulse period to keep the firmware watchdog (2 s) quiet
//! (ARIA's state reflector does the same).

/// One cycle's output, in ARCOS units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Output {
    /// Send VEL (mm/s) and RVEL (deg/s).
    Velocity {
        /// Translational velocity, mm/s.
        vel_mmps: i16,
        /// Rotational velocity, deg/s.
        rvel_dps: i16,
    },
    /// Send PULSE.
    Pulse,
    /// Send nothing.
    Nothing,
}

/// SI velocity to the ARCOS integers VEL takes (mm/s) and RVEL takes (deg/s), rounded and
/// saturated.
pub fn to_arcos_units(linear_mps: f64, angular_rps: f64) -> (i16, i16) {
    let sat = |x: f64| if x.is_finite() { x.round().clamp(-32767.0, 32767.0) as i16 } else { 0 };
    (sat(linear_mps * 1e3), sat(angular_rps.to_degrees()))
}

/// Decides each cycle's [`Output`].
#[derive(Debug, Clone)]
pub struct OutputPolicy {
    pulse_period_ns: u64,
    hold_zero_ns: u64,
    last_sent_ns: Option<u64>,
    last_velocity: Option<(i16, i16)>,
    last_nonzero_ns: u64,
}

impl OutputPolicy {
    /// A policy that PULSEs every `pulse_period_ns` at rest, after repeating a stop for
    /// `hold_zero_ns`.
    pub fn new(pulse_period_ns: u64, hold_zero_ns: u64) -> Self {
        Self { pulse_period_ns, hold_zero_ns, last_sent_ns: None, last_velocity: None, last_nonzero_ns: 0 }
    }

    /// Forgets what was sent (a new connection).
    pub fn reset(&mut self) {
        self.last_sent_ns = None;
        self.last_velocity = None;
        self.last_nonzero_ns = 0;
    }

    /// The output for velocity `(vel_mmps, rvel_dps)` at `now_ns`; `robot_moving` is what the
    /// last SIP says. Call once per cycle, and whenever the velocity must go out at once.
    pub fn next(&mut self, vel_mmps: i16, rvel_dps: i16, robot_moving: bool, now_ns: u64) -> Output {
        let zero = vel_mmps == 0 && rvel_dps == 0;
        if !zero {
            self.last_nonzero_ns = now_ns;
        }
        let holding = now_ns.saturating_sub(self.last_nonzero_ns) < self.hold_zero_ns;
        let output = if !zero || self.last_velocity != Some((0, 0)) || robot_moving || holding {
            self.last_velocity = Some((vel_mmps, rvel_dps));
            Output::Velocity { vel_mmps, rvel_dps }
        } else if self.last_sent_ns.is_none_or(|t| now_ns.saturating_sub(t) >= self.pulse_period_ns) {
            Output::Pulse
        } else {
            Output::Nothing
        };
        if output != Output::Nothing {
            self.last_sent_ns = Some(now_ns);
        }
        output
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn drives_every_cycle_holds_the_stop_then_pulses() {
        let mut p = OutputPolicy::new(1000 * MS, 1000 * MS);
        assert_eq!(p.next(300, 5, false, 0), Output::Velocity { vel_mmps: 300, rvel_dps: 5 });
        assert_eq!(p.next(300, 5, true, 100 * MS), Output::Velocity { vel_mmps: 300, rvel_dps: 5 });
        // The stop goes out at once and is repeated for the hold time.
        let mut t = 200 * MS;
        while t < 1100 * MS {
            assert_eq!(p.next(0, 0, false, t), Output::Velocity { vel_mmps: 0, rvel_dps: 0 }, "at {t}");
            t += 100 * MS;
        }
        // And while the wheels still turn.
        assert_eq!(p.next(0, 0, true, t), Output::Velocity { vel_mmps: 0, rvel_dps: 0 });
        t += 100 * MS;
        assert_eq!(p.next(0, 0, false, t), Output::Nothing);
        t += 900 * MS;
        assert_eq!(p.next(0, 0, false, t), Output::Pulse);
        t += 100 * MS;
        assert_eq!(p.next(0, 0, false, t), Output::Nothing);
    }

    #[test]
    fn a_fresh_start_at_rest_says_stop_first() {
        let mut p = OutputPolicy::new(1000 * MS, 0);
        assert_eq!(p.next(0, 0, false, 5_000 * MS), Output::Velocity { vel_mmps: 0, rvel_dps: 0 });
        assert_eq!(p.next(0, 0, false, 5_100 * MS), Output::Nothing);
        p.reset();
        assert_eq!(p.next(0, 0, false, 5_200 * MS), Output::Velocity { vel_mmps: 0, rvel_dps: 0 });
        assert_eq!(to_arcos_units(0.3004, -0.5), (300, -29));
        assert_eq!(to_arcos_units(f64::NAN, 1e9), (0, 32767));
    }
}
