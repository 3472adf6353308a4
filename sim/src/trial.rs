//! Time-to-collision trials, the paper's measure of a controller.
//!
//! A trial puts the robot at a start pose, gives a [`Policy`] the latest laser scans every
//! control tick (with optional noise and missing frames), applies its command, and runs until
//! the footprint touches a wall or the time cap is reached. It is deterministic for a seed.

use crate::geometry::Pose;
use crate::grid::Grid;
use crate::laser::{BEAMS, Laser, LaserConfig};
use crate::robot::{CONTROL_PERIOD_S, Robot, RobotConfig, VelocityCommand};
use crate::trajectory::TrajectoryPoint;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Frames in the input window of the paper's networks.
pub const WINDOW: usize = 5;

/// What a policy sees at one control tick.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// Simulated time in seconds.
    pub time_s: f64,
    /// This tick's scan, or `None` if it went missing.
    pub scan: Option<&'a [f32; BEAMS]>,
    /// The last [`WINDOW`] scans, oldest first; `None` for a missing frame (and, at the start,
    /// for ticks before the first).
    pub window: [Option<&'a [f32; BEAMS]>; WINDOW],
}

/// Anything that maps the latest scans to a velocity command.
pub trait Policy {
    /// The command for this tick.
    fn act(&mut self, observation: &Observation<'_>) -> VelocityCommand;
}

impl<F: FnMut(&Observation<'_>) -> VelocityCommand> Policy for F {
    fn act(&mut self, observation: &Observation<'_>) -> VelocityCommand {
        self(observation)
    }
}

/// One control step of a trial as it happened, for an observer (a log) and never for control.
#[derive(Debug, Clone, Copy)]
pub struct TrialStep<'a> {
    /// The tick, from 0.
    pub tick: u64,
    /// Simulated time in seconds from the trial's start.
    pub time_s: f64,
    /// The robot's true pose when the scan was taken and the command given.
    pub pose: Pose,
    /// What the policy was given.
    pub observation: &'a Observation<'a>,
    /// The command applied to the robot (a non-finite one replaced by a stop).
    pub command: VelocityCommand,
}

/// Watches a trial's steps; it sees, and cannot change, what the policy and the robot do.
pub trait TrialObserver {
    /// Called once per control tick, after the policy has answered and before the robot moves.
    fn step(&mut self, _step: &TrialStep<'_>) {}
}

/// No observer.
impl TrialObserver for () {}

/// Which frames go missing.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum MissingFrames {
    /// Every frame arrives.
    #[default]
    None,
    /// These window slots (oldest first) are always missing, as in the paper's Table 4.
    Slots([bool; WINDOW]),
    /// Each tick's scan is lost with this probability, independently (seeded).
    Random {
        /// Probability of losing a scan, 0..1.
        probability: f64,
    },
}

impl MissingFrames {
    /// The paper's missing-frame cases by name: `oldest`, `oldest3`, `middle`, `middle3`,
    /// `newest`, `newest3` (and `none`).
    pub fn paper_case(name: &str) -> Option<Self> {
        let slots = match name {
            "none" => return Some(Self::None),
            "oldest" => [true, false, false, false, false],
            "oldest3" => [true, true, true, false, false],
            "middle" => [false, false, true, false, false],
            "middle3" => [false, true, true, true, false],
            "newest" => [false, false, false, false, true],
            "newest3" => [false, false, true, true, true],
            _ => return None,
        };
        Some(Self::Slots(slots))
    }

    /// Names accepted by [`MissingFrames::paper_case`].
    pub const PAPER_CASES: [&'static str; 6] = ["oldest", "oldest3", "middle", "middle3", "newest", "newest3"];
}

/// Settings of one trial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialConfig {
    /// Where the robot starts.
    pub start: Pose,
    /// Laser range noise, standard deviation in metres.
    pub noise_sigma_m: f64,
    /// Which frames go missing.
    pub missing: MissingFrames,
    /// Simulated time after which the trial stops, in seconds (the paper: 600 s).
    pub cap_s: f64,
    /// Seed of the noise and of random frame loss.
    pub seed: u64,
    /// The robot's settings (actuator dynamics off by default).
    pub robot: RobotConfig,
    /// Keep every n-th tick of the trajectory (0 keeps none; the last pose is always kept).
    pub trajectory_stride: usize,
}

impl TrialConfig {
    /// A trial from `start` with the paper's 600 s cap, no noise, no missing frames.
    pub fn new(start: Pose) -> Self {
        Self {
            start,
            noise_sigma_m: 0.0,
            missing: MissingFrames::None,
            cap_s: 600.0,
            seed: 0,
            robot: RobotConfig::default(),
            trajectory_stride: 1,
        }
    }
}

/// Why a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrialEnd {
    /// The footprint touched a wall.
    Collision,
    /// The time cap was reached without a collision.
    Cap,
    /// The start pose already touches a wall.
    StartInCollision,
}

/// What a trial found.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialOutcome {
    /// Time to collision, or the cap, in seconds.
    pub time_s: f64,
    /// Why it ended.
    pub end: TrialEnd,
    /// Distance driven in metres.
    pub distance_m: f64,
    /// Where the robot ended.
    pub final_pose: Pose,
    /// The trajectory, one point per `trajectory_stride` ticks.
    pub trajectory: Vec<TrajectoryPoint>,
    /// How often the commanded turn changed direction (see [`TurnReversals`]).
    pub turn_reversals: u64,
}

impl TrialOutcome {
    /// Whether it ended in a collision.
    pub fn collided(&self) -> bool {
        self.end != TrialEnd::Cap
    }

    /// Mean speed over the trial in m/s.
    pub fn mean_speed_mps(&self) -> f64 {
        if self.time_s > 0.0 { self.distance_m / self.time_s } else { 0.0 }
    }

    /// Turn reversals per minute of the trial: how much the controller zig-zags.
    pub fn turn_reversals_per_min(&self) -> f64 {
        if self.time_s > 0.0 { self.turn_reversals as f64 * 60.0 / self.time_s } else { 0.0 }
    }
}

/// Counts zig-zag: how often the commanded turn changes from left to right or back. Turns
/// slower than [`TurnReversals::DEADBAND_RPS`] count as straight, so noise around zero is no
/// reversal; a reversal is a turn beyond the band one way after the last one beyond it the
/// other way. A real P3-DX, whose motors lag the commands, zig-zags when they flip often.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TurnReversals {
    last_side: i8,
    count: u64,
}

impl TurnReversals {
    /// Angular speeds within this band are straight driving, in rad/s.
    pub const DEADBAND_RPS: f64 = 0.1;

    /// Takes the next commanded angular velocity.
    pub fn observe(&mut self, angular_rps: f64) {
        let side = if angular_rps > Self::DEADBAND_RPS {
            1
        } else if angular_rps < -Self::DEADBAND_RPS {
            -1
        } else {
            return;
        };
        if self.last_side == -side {
            self.count += 1;
        }
        self.last_side = side;
    }

    /// Reversals so far.
    pub fn count(&self) -> u64 {
        self.count
    }
}

/// Runs one trial of `policy` in `grid`.
pub fn run_trial(grid: &Grid, policy: &mut dyn Policy, config: &TrialConfig) -> TrialOutcome {
    run_trial_observed(grid, policy, config, &mut ())
}

/// Runs one trial as [`run_trial`], telling `observer` every step; the outcome is the same.
pub fn run_trial_observed(
    grid: &Grid,
    policy: &mut dyn Policy,
    config: &TrialConfig,
    observer: &mut dyn TrialObserver,
) -> TrialOutcome {
    let mut run = TrialRun::new(grid, config);
    while !run.is_finished() {
        run.sense(grid);
        let cmd = policy.act(&run.observation());
        run.act(grid, cmd, observer);
    }
    run.into_outcome()
}

/// One trial stepped tick by tick, so that a runner can step many together: each tick is
/// [`TrialRun::sense`] (the laser scan), then [`TrialRun::observation`] for the policy, then
/// [`TrialRun::act`] with its command (the robot moves). Stepped to its end it gives exactly
/// what [`run_trial_observed`] gives, which is this loop.
#[derive(Debug, Clone)]
pub struct TrialRun {
    config: TrialConfig,
    laser: Laser,
    robot: Robot,
    noise_rng: ChaCha8Rng,
    loss_rng: ChaCha8Rng,
    trajectory: Vec<TrajectoryPoint>,
    reversals: TurnReversals,
    /// Ring of the last WINDOW scans; `present[k]` says whether slot k arrived.
    scans: [[f32; BEAMS]; WINDOW],
    present: [bool; WINDOW],
    newest: usize,
    /// Ticks of the cap.
    ticks: u64,
    /// The tick being stepped (sensed, not yet acted on) or next to be.
    tick: u64,
    /// Whether this tick's scan has been taken.
    sensed: bool,
    distance: f64,
    outcome: Option<TrialOutcome>,
}

impl TrialRun {
    /// A trial at its start; one whose start pose touches a wall has already ended.
    pub fn new(grid: &Grid, config: &TrialConfig) -> Self {
        let mut run = Self {
            config: *config,
            laser: Laser::new(LaserConfig { noise_sigma_m: config.noise_sigma_m, ..Default::default() }),
            robot: Robot::new(config.robot, config.start),
            noise_rng: ChaCha8Rng::seed_from_u64(config.seed),
            // A separate stream, so that losing frames does not change the noise of the others.
            loss_rng: ChaCha8Rng::seed_from_u64(config.seed ^ 0x6d69_7373_696e_6721),
            trajectory: Vec::new(),
            reversals: TurnReversals::default(),
            scans: [[0.0f32; BEAMS]; WINDOW],
            present: [false; WINDOW],
            newest: WINDOW - 1,
            ticks: (config.cap_s / CONTROL_PERIOD_S).round() as u64,
            tick: 0,
            sensed: false,
            distance: 0.0,
            outcome: None,
        };
        if run.robot.in_collision(grid) {
            run.finish(TrialEnd::StartInCollision, 0.0);
        } else if run.ticks == 0 {
            run.finish(TrialEnd::Cap, 0.0);
        }
        run
    }

    /// The trial's settings.
    pub fn config(&self) -> &TrialConfig {
        &self.config
    }

    /// The next tick to step, from 0 (after the end: the ticks stepped).
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Whether the trial has ended.
    pub fn is_finished(&self) -> bool {
        self.outcome.is_some()
    }

    /// Takes this tick's scan (and decides whether it is lost). Panics after the end.
    pub fn sense(&mut self, grid: &Grid) {
        assert!(!self.is_finished(), "a finished trial takes no scans");
        if self.sensed {
            return;
        }
        self.newest = (self.newest + 1) % WINDOW;
        self.laser.scan_noisy(grid, &self.robot.laser_pose(), &mut self.noise_rng, &mut self.scans[self.newest]);
        self.present[self.newest] = match self.config.missing {
            MissingFrames::Random { probability } => !self.loss_rng.random_bool(probability.clamp(0.0, 1.0)),
            _ => true,
        };
        self.sensed = true;
    }

    /// What the policy sees at this tick; [`TrialRun::sense`] first.
    pub fn observation(&self) -> Observation<'_> {
        debug_assert!(self.sensed, "sense before observing");
        let tick = self.tick;
        let mut window: [Option<&[f32; BEAMS]>; WINDOW] = std::array::from_fn(|slot| {
            // Slot 0 is the oldest: WINDOW - 1 ticks before the newest.
            let age = WINDOW - 1 - slot;
            let idx = (self.newest + WINDOW - age) % WINDOW;
            (self.present[idx] && (tick as usize) >= age).then_some(&self.scans[idx])
        });
        if let MissingFrames::Slots(missing) = self.config.missing {
            for (slot, m) in window.iter_mut().zip(missing) {
                if m {
                    *slot = None;
                }
            }
        }
        Observation { time_s: self.time_s(), scan: window[WINDOW - 1], window }
    }

    /// Simulated time of this tick, seconds.
    fn time_s(&self) -> f64 {
        self.tick as f64 * CONTROL_PERIOD_S
    }

    /// Applies the policy's command for this tick (a non-finite one is a stop), tells
    /// `observer`, moves the robot and ends the trial at a collision or the cap. Returns whether
    /// the trial has ended.
    pub fn act(&mut self, grid: &Grid, command: VelocityCommand, observer: &mut dyn TrialObserver) -> bool {
        assert!(self.sensed && !self.is_finished(), "act once per sensed tick of a running trial");
        let cmd = if command.linear_mps.is_finite() && command.angular_rps.is_finite() {
            command
        } else {
            VelocityCommand::STOP
        };
        self.reversals.observe(cmd.angular_rps);
        let (tick, time_s, pose) = (self.tick, self.time_s(), self.robot.pose());
        observer.step(&TrialStep { tick, time_s, pose, observation: &self.observation(), command: cmd });
        let step = self.robot.step(grid, cmd, CONTROL_PERIOD_S);
        self.distance += step.distance_m;
        if self.config.trajectory_stride > 0 && tick % self.config.trajectory_stride as u64 == 0 {
            self.trajectory.push(TrajectoryPoint {
                time_s,
                pose,
                linear_mps: cmd.linear_mps,
                angular_rps: cmd.angular_rps,
            });
        }
        self.sensed = false;
        self.tick += 1;
        if step.collided {
            self.finish(TrialEnd::Collision, time_s + CONTROL_PERIOD_S);
        } else if self.tick >= self.ticks {
            self.finish(TrialEnd::Cap, self.ticks as f64 * CONTROL_PERIOD_S);
        }
        self.is_finished()
    }

    fn finish(&mut self, end: TrialEnd, time_s: f64) {
        let final_pose = self.robot.pose();
        let mut trajectory = std::mem::take(&mut self.trajectory);
        if trajectory.last().is_none_or(|p| p.time_s < time_s) {
            trajectory.push(TrajectoryPoint { time_s, pose: final_pose, ..Default::default() });
        }
        self.outcome = Some(TrialOutcome {
            time_s,
            end,
            distance_m: self.distance,
            final_pose,
            trajectory,
            turn_reversals: self.reversals.count(),
        });
    }

    /// The outcome, once the trial has ended.
    pub fn outcome(&self) -> Option<&TrialOutcome> {
        self.outcome.as_ref()
    }

    /// The outcome of the ended trial. Panics while it runs.
    pub fn into_outcome(self) -> TrialOutcome {
        self.outcome.expect("the trial has ended")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Body, World};

    #[test]
    fn straight_into_the_end_wall_collides_at_the_predicted_time() {
        let world = World::builtin("short").unwrap();
        // From x = 0 facing +x at 0.4 m/s; the P3-DX's front, 0.210 m ahead of its axle, reaches
        // the wall at 6.5 m after (6.5 - 0.210) / 0.4 = 15.725 s, so the collision shows in the
        // tick ending at 15.8 s. The paper's centred Stage body reaches it after
        // (6.5 - 0.2275) / 0.4 = 15.68 s, in the tick ending at 15.7 s.
        for (body, front, end_s) in [(Body::P3DX, 0.210, 15.8), (Body::STAGE, 0.2275, 15.7)] {
            let mut policy = |_: &Observation<'_>| VelocityCommand::new(0.4, 0.0);
            let mut config = TrialConfig::new(Pose::new(0.0, 0.0, 0.0));
            config.robot.body = body;
            let out = run_trial(&world.grid, &mut policy, &config);
            assert_eq!(out.end, TrialEnd::Collision);
            assert!((out.time_s - end_s).abs() < 1e-9, "{body}: {}", out.time_s);
            assert!((out.distance_m - (6.5 - front)).abs() < 0.05, "{body}: {}", out.distance_m);
        }
    }

    #[test]
    fn standing_still_reaches_the_cap_and_windows_fill_oldest_first() {
        let world = World::builtin("short").unwrap();
        let mut seen = Vec::new();
        let mut policy = |o: &Observation<'_>| {
            seen.push(o.window.map(|s| s.is_some()));
            VelocityCommand::STOP
        };
        let mut config = TrialConfig::new(Pose::new(0.0, 0.0, 0.0));
        config.cap_s = 1.0;
        let out = run_trial(&world.grid, &mut policy, &config);
        assert_eq!(out.end, TrialEnd::Cap);
        assert_eq!(out.time_s, 1.0);
        assert_eq!(seen.len(), 10);
        assert_eq!(seen[0], [false, false, false, false, true]);
        assert_eq!(seen[2], [false, false, true, true, true]);
        assert_eq!(seen[9], [true; 5]);
        assert_eq!(out.mean_speed_mps(), 0.0);
    }

    #[test]
    fn missing_slots_and_random_loss_are_deterministic() {
        let world = World::builtin("short").unwrap();
        let run = |missing| {
            let mut seen = Vec::new();
            let mut policy = |o: &Observation<'_>| {
                seen.push((o.scan.is_some(), o.window.map(|s| s.is_some())));
                VelocityCommand::new(0.1, 0.0)
            };
            let mut config = TrialConfig::new(Pose::new(0.0, 0.0, 0.0));
            config.cap_s = 5.0;
            config.missing = missing;
            config.seed = 9;
            run_trial(&world.grid, &mut policy, &config);
            seen
        };
        let newest3 = run(MissingFrames::paper_case("newest3").unwrap());
        assert!(newest3[10..].iter().all(|(scan, w)| !scan && *w == [true, true, false, false, false]));
        let random = run(MissingFrames::Random { probability: 0.3 });
        assert_eq!(random, run(MissingFrames::Random { probability: 0.3 }));
        let lost = random.iter().filter(|(scan, _)| !scan).count();
        assert!((5..=28).contains(&lost), "{lost} of 50 lost");
        // A lost frame stays lost as it moves through the window.
        for k in 1..random.len() {
            if !random[k - 1].0 {
                assert!(!random[k].1[3]);
            }
        }
    }

    #[test]
    fn turn_reversals_count_flips_beyond_the_band() {
        let mut r = TurnReversals::default();
        // Noise around zero, then left, straight, right (1), right, left (2), straight, left.
        for w in [0.05, -0.08, 0.5, 0.0, -0.3, -0.2, 0.2, 0.0, 0.4] {
            r.observe(w);
        }
        assert_eq!(r.count(), 2);

        // A controller that flips its turn every tick for 6 s: 59 reversals, 590 a minute.
        let world = World::builtin("short").unwrap();
        let mut tick = 0;
        let mut policy = |_: &Observation<'_>| {
            tick += 1;
            VelocityCommand::new(0.0, if tick % 2 == 0 { 0.5 } else { -0.5 })
        };
        let mut config = TrialConfig::new(Pose::new(0.0, 0.0, 0.0));
        config.cap_s = 6.0;
        let out = run_trial(&world.grid, &mut policy, &config);
        assert_eq!(out.turn_reversals, 59);
        assert!((out.turn_reversals_per_min() - 590.0).abs() < 1e-9);
    }

    #[test]
    fn an_observer_sees_every_step_and_changes_nothing() {
        struct Steps(Vec<(u64, f64, Pose, bool, VelocityCommand)>);
        impl TrialObserver for Steps {
            fn step(&mut self, s: &TrialStep<'_>) {
                self.0.push((s.tick, s.time_s, s.pose, s.observation.scan.is_some(), s.command));
            }
        }
        let world = World::builtin("curved").unwrap();
        let policy = || {
            let mut tick = 0;
            move |o: &Observation<'_>| {
                tick += 1;
                // Steers by the scan, so the noise and the losses matter; NaN now and then.
                let left = o.scan.map_or(0.0, |s| s[150] - s[30]) as f64;
                if tick % 17 == 0 { VelocityCommand::new(f64::NAN, 0.0) } else { VelocityCommand::new(0.3, 0.3 * left) }
            }
        };
        let mut config = TrialConfig::new(world.start_poses[0]);
        config.cap_s = 8.0;
        config.noise_sigma_m = 0.1;
        config.missing = MissingFrames::Random { probability: 0.2 };
        config.seed = 4;
        let plain = run_trial(&world.grid, &mut policy(), &config);
        let mut steps = Steps(Vec::new());
        let observed = run_trial_observed(&world.grid, &mut policy(), &config, &mut steps);
        assert_eq!(observed, plain);
        // The trajectory holds every tick's pose and then the final one.
        assert_eq!(steps.0.len(), plain.trajectory.len() - 1);
        for (k, (step, point)) in steps.0.iter().zip(&plain.trajectory).enumerate() {
            assert_eq!(step.0, k as u64);
            assert_eq!((step.1, step.2), (point.time_s, point.pose), "tick {k}");
            assert_eq!((step.4.linear_mps, step.4.angular_rps), (point.linear_mps, point.angular_rps), "tick {k}");
        }
        assert!(steps.0.iter().any(|s| !s.3) && steps.0.iter().any(|s| s.3), "some scans lost, some not");
        assert!(steps.0.iter().all(|s| s.4.linear_mps.is_finite()), "the command as applied");
    }

    #[test]
    fn start_in_a_wall_is_reported() {
        let world = World::builtin("short").unwrap();
        let mut policy = |_: &Observation<'_>| VelocityCommand::STOP;
        let out = run_trial(&world.grid, &mut policy, &TrialConfig::new(Pose::new(0.0, 0.9, 0.0)));
        assert_eq!(out.end, TrialEnd::StartInCollision);
        assert!(out.collided());
    }
}
