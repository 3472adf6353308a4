//! The controller under test, as a simulator [`Policy`]: the inference engine alone (the
//! paper's setting, every command goes to the motors), or the robot's own controller core with
//! its runtime dropout policy (stale and missing scans, stop and resume).

use super::missing::Missing;
use indicatif::ProgressBar;
use mmae_controller::config::ControllerConfig;
use mmae_controller::core::ControllerCore;
use mmae_engine::{Confidence, Engine, EngineConfig, Limits, Mode, Precision};
use mmae_ipc::LaserScan;
use mmae_sim::laser::RANGE_MAX_M;
use mmae_sim::robot::{CONTROL_PERIOD_S, VelocityCommand};
use mmae_sim::trial::{Observation, Policy};
use mmae_weights::Model;

/// Control ticks between two progress updates (a shared bar is cheap, not free).
const PROGRESS_EVERY: u64 = 100;

/// The engine configuration the controller daemon builds from its default configuration, with
/// the confidence measure at `confidence` (its threshold) if given.
pub fn engine_config(mode: Mode, precision: Precision, confidence: Option<f32>) -> EngineConfig {
    let c = ControllerConfig::default();
    let config = EngineConfig::new(mode).with_precision(precision).with_limits(Limits {
        linear_min_mps: c.min_linear_mps,
        linear_max_mps: c.max_linear_mps,
        angular_max_rps: c.max_angular_rps,
        ..Limits::default()
    });
    match confidence {
        Some(threshold) => {
            config.with_confidence(Confidence { threshold, min_linear_scale: c.confidence_min_linear_scale })
        }
        None => config,
    }
}

// One per trial and never moved while it runs, so the size of the variants does not matter.
#[allow(clippy::large_enum_variant)]
enum Brain {
    Engine(Engine),
    Core(ControllerCore),
}

/// Drives the simulated robot with a trained model; counts its ticks on a progress bar.
pub struct Driver<'a> {
    brain: Brain,
    missing: Missing,
    tick: u64,
    reported: u64,
    progress: &'a ProgressBar,
    /// The scan handed to the controller core, reused every tick.
    scan: LaserScan,
}

impl<'a> Driver<'a> {
    /// A driver running `model` in `mode`; with `dropout_policy` the ticks go through the
    /// controller core the robot runs.
    pub fn new(
        model: &Model,
        config: EngineConfig,
        missing: Missing,
        dropout_policy: bool,
        progress: &'a ProgressBar,
    ) -> Result<Self, mmae_engine::EngineError> {
        let engine = Engine::from_model(model, config)?;
        let brain = if dropout_policy {
            Brain::Core(ControllerCore::new(engine, ControllerConfig::default()))
        } else {
            Brain::Engine(engine)
        };
        let mut scan = LaserScan::new_lms200(0, 0);
        // The simulated laser reaches 10 m; anything it reports is a valid range.
        scan.range_max_m = RANGE_MAX_M as f32;
        Ok(Self { brain, missing, tick: 0, reported: 0, progress, scan })
    }

    /// Ticks already counted on the progress bar.
    pub fn reported(&self) -> u64 {
        self.reported
    }
}

impl Policy for Driver<'_> {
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
                (out.linear_mps, out.angular_rps)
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
        if self.tick.is_multiple_of(PROGRESS_EVERY) {
            self.progress.inc(PROGRESS_EVERY);
            self.reported += PROGRESS_EVERY;
        }
        VelocityCommand::new(linear as f64, angular as f64)
    }
}

/// Control ticks of a trial capped at `cap_s`.
pub fn ticks_of(cap_s: f64) -> u64 {
    (cap_s / CONTROL_PERIOD_S).round() as u64
}
