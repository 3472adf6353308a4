//! The controller under test, as a simulator [`Policy`]: the inference engine alone (the
//! paper's setting, every command goes to the motors), or the robot's own controller core with
//! its runtime dropout policy (stale and missing scans, stop and resume).

use crate::missing::Missing;
use mmae_controller::config::ControllerConfig;
use mmae_controller::core::ControllerCore;
use mmae_controller::safety::{SafetyConfig, SafetyGovernor};
use mmae_engine::{Engine, EngineConfig, Mode, Precision};
use mmae_ipc::LaserScan;
use mmae_sim::laser::RANGE_MAX_M;
use mmae_sim::robot::{CONTROL_PERIOD_S, VelocityCommand};
use mmae_sim::trial::{Observation, Policy};
use mmae_sim::{BEAMS, Body};
use mmae_weights::Model;

/// The controller configuration a trial runs: the daemon's defaults, with the confidence
/// measure at `confidence` (its threshold) if given, and the safety governor off, as the
/// paper's experiments ran.
pub fn controller_config(confidence: Option<f32>) -> ControllerConfig {
    ControllerConfig {
        confidence_threshold: confidence.unwrap_or(0.0),
        safety: mmae_controller::safety::SafetyConfig::off(),
        ..ControllerConfig::default()
    }
}

/// The engine configuration the controller daemon builds for `mode` and `precision` from its
/// default configuration with `confidence` (see [`controller_config`]).
pub fn engine_config(mode: Mode, precision: Precision, confidence: Option<f32>) -> EngineConfig {
    controller_config(confidence).engine_config(mode, precision)
}

/// The safety governor for a simulated robot of `body`: the controller's defaults, the body's
/// footprint and laser mounting.
pub fn safety_config(body: &Body) -> SafetyConfig {
    SafetyConfig {
        length_front_m: body.length_front_m as f32,
        length_rear_m: body.length_rear_m as f32,
        width_m: body.width_m as f32,
        laser_ahead_m: body.laser_ahead_m as f32,
        ..SafetyConfig::default()
    }
}

/// The safety governor after an engine that runs without the controller core, with the ticks
/// it limited.
pub struct Governor {
    governor: SafetyGovernor,
    /// The command it let through last tick, which the robot drove for a control period.
    sent: (f32, f32),
    limited_ticks: u64,
}

impl Governor {
    /// A governor for a robot of `body`.
    pub fn new(body: &Body) -> Self {
        Self { governor: SafetyGovernor::new(safety_config(body)), sent: (0.0, 0.0), limited_ticks: 0 }
    }

    /// The command (linear, angular) to send for the network's, seeing this tick's scan
    /// (`None`: missing, the returns it holds stand, moved by the last command).
    pub fn govern(&mut self, scan: Option<&[f32; BEAMS]>, linear_mps: f32, angular_rps: f32) -> (f32, f32) {
        self.governor.moved(self.sent.0, self.sent.1, CONTROL_PERIOD_S as f32);
        if let Some(ranges) = scan {
            // The simulated laser reports no return as its maximum range.
            self.governor.observe_ranges(ranges, RANGE_MAX_M as f32);
        }
        let limited = self.governor.limit(linear_mps, angular_rps);
        self.limited_ticks += u64::from(limited.limited);
        self.sent = (limited.linear_mps, limited.angular_rps);
        self.sent
    }

    /// Ticks whose command it lowered.
    pub fn limited_ticks(&self) -> u64 {
        self.limited_ticks
    }
}

// One per trial and never moved while it runs, so the size of the variants does not matter.
#[allow(clippy::large_enum_variant)]
enum Brain {
    Engine(Engine),
    Core(ControllerCore),
}

/// Drives the simulated robot with a trained model.
pub struct Driver {
    brain: Brain,
    missing: Missing,
    tick: u64,
    /// The scan handed to the controller core, reused every tick.
    scan: LaserScan,
    /// The safety governor after the engine alone (the core has its own).
    governor: Option<Governor>,
}

impl Driver {
    /// A driver running `model` in `mode` at `precision`, with the confidence measure at
    /// `confidence` if given; with `dropout_policy` the ticks go through the controller core
    /// the robot runs; with `safety` the safety governor runs for a robot of that body.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        model: &Model,
        mode: Mode,
        precision: Precision,
        confidence: Option<f32>,
        missing: Missing,
        dropout_policy: bool,
        safety: Option<&Body>,
    ) -> Result<Self, mmae_engine::EngineError> {
        let mut controller = controller_config(confidence);
        if let Some(body) = safety {
            controller.safety = safety_config(body);
        }
        let engine = Engine::from_model(model, controller.engine_config(mode, precision))?;
        let brain =
            if dropout_policy { Brain::Core(ControllerCore::new(engine, controller)) } else { Brain::Engine(engine) };
        let mut scan = LaserScan::new_lms200(0, 0);
        // The simulated laser reaches 10 m; anything it reports is a valid range.
        scan.range_max_m = RANGE_MAX_M as f32;
        let governor = match (&brain, safety) {
            (Brain::Engine(_), Some(body)) => Some(Governor::new(body)),
            _ => None,
        };
        Ok(Self { brain, missing, tick: 0, scan, governor })
    }

    /// Ticks whose linear velocity the safety governor lowered.
    pub fn safety_limited_ticks(&self) -> u64 {
        match &self.brain {
            Brain::Engine(_) => self.governor.as_ref().map_or(0, Governor::limited_ticks),
            Brain::Core(core) => core.stats().safety_limited,
        }
    }
}

impl Policy for Driver {
    fn act(&mut self, observation: &Observation<'_>) -> VelocityCommand {
        let scan = self.missing.received(self.tick, observation.scan);
        let (linear, angular) = match &mut self.brain {
            Brain::Engine(engine) => {
                match scan {
                    // A rejected scan enters as missing inside the engine; the simulator
                    // never produces one.
                    Some(ranges) => {
                        let _ = engine.push_scan(ranges);
                    }
                    None => engine.push_missing(),
                }
                let out = match self.missing.window_mask() {
                    Some(mask) => engine.step_masked(mask),
                    None => engine.step(),
                };
                match &mut self.governor {
                    Some(g) => g.govern(scan, out.linear_mps, out.angular_rps),
                    None => (out.linear_mps, out.angular_rps),
                }
            }
            Brain::Core(core) => {
                let now_ns = (observation.time_s * 1e9).round() as u64;
                let arrived = scan.map(|ranges| {
                    // Measured this tick, so never stale.
                    self.scan.stamp_ns = now_ns;
                    self.scan.seq = self.tick + 1;
                    self.scan.ranges_m = *ranges;
                    self.scan.recount_invalid();
                    &self.scan
                });
                let result = core.tick(now_ns, arrived);
                (result.command.linear_mps, result.command.angular_rps)
            }
        };
        self.tick += 1;
        VelocityCommand::new(linear as f64, angular as f64)
    }
}

/// Control ticks of a trial capped at `cap_s`.
pub fn ticks_of(cap_s: f64) -> u64 {
    (cap_s / CONTROL_PERIOD_S).round() as u64
}
