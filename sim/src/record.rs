//! Recording demonstrations: a demonstrator drives the simulated robot and every control tick
//! yields the scan the robot saw and the command it was given in response.
//!
//! With a [`Learner`] a trained policy drives instead and the demonstrator only labels each
//! frame with the command it would give (DAgger): the data then holds the states the policy
//! itself reaches, mistakes included, with the demonstrator's answers to them. The demonstrator
//! takes over for a while whenever the policy's command would lead into a wall.

use crate::body::Body;
use crate::dataset::{DatasetWriteError, DatasetWriter, Frame, Header, SensorInfo};
use crate::demonstrator::{Demonstrator, DemonstratorError, DemonstratorKind};
use crate::geometry::Pose;
use crate::grid::Grid;
use crate::laser::{BEAMS, Laser, LaserConfig};
use crate::reactive::{ReactiveConfig, ReactiveDriver};
use crate::robot::{CONTROL_PERIOD_S, Robot, RobotConfig, VelocityCommand};
use crate::trial::{Observation, Policy, WINDOW};
use crate::world::World;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::io::Write;

/// Settings of a recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordConfig {
    /// Simulated duration in seconds.
    pub duration_s: f64,
    /// Seed of the demonstrator's goals and the laser noise.
    pub seed: u64,
    /// Which demonstrator drives (`None`: the one that suits the world).
    pub demonstrator: Option<DemonstratorKind>,
    /// Laser noise, standard deviation in metres.
    pub noise_sigma_m: f64,
    /// The robot (actuator dynamics off by default).
    pub robot: RobotConfig,
    /// Start pose (`None`: the world's first start pose, or its centre).
    pub start: Option<Pose>,
}

impl Default for RecordConfig {
    fn default() -> Self {
        Self {
            duration_s: 3600.0,
            seed: 0,
            demonstrator: None,
            noise_sigma_m: 0.0,
            robot: RobotConfig::default(),
            start: None,
        }
    }
}

/// One tick of a drive.
#[derive(Debug, Clone, Copy)]
pub struct Tick<'a> {
    /// Index of the tick from 0.
    pub index: u64,
    /// Simulated time at which the scan was taken, in seconds.
    pub time_s: f64,
    /// The robot's pose when the scan was taken.
    pub pose: Pose,
    /// The scan.
    pub ranges: &'a [f32; BEAMS],
    /// The demonstrator's command in response: what the robot was given, or with a learner,
    /// the label.
    pub command: VelocityCommand,
    /// The command the robot was given (the learner's, with one, outside takeovers).
    pub driven: VelocityCommand,
}

/// What a drive did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveSummary {
    /// Ticks driven.
    pub ticks: u64,
    /// Distance in metres.
    pub distance_m: f64,
    /// Smallest and largest linear command in m/s.
    pub linear_range_mps: (f64, f64),
    /// Smallest and largest angular command in rad/s.
    pub angular_range_rps: (f64, f64),
    /// The demonstrator that drove (or, with a learner, labelled).
    pub demonstrator: DemonstratorKind,
    /// Ticks the learner drove (0 without one).
    pub learner_ticks: u64,
    /// Times the demonstrator took over from the learner.
    pub takeovers: u64,
    /// With a learner: when the robot collided, which ends the drive early (a state the
    /// learner led into can be past saving).
    pub collided_s: Option<f64>,
}

/// A trained policy that drives a recording while the demonstrator labels its frames.
pub struct Learner<'a> {
    /// The policy that drives.
    pub policy: &'a mut dyn Policy,
    /// The demonstrator takes over when the policy's command, held this long, would collide.
    pub lookahead_s: f64,
    /// How long the demonstrator then drives before handing back.
    pub takeover_s: f64,
}

impl<'a> Learner<'a> {
    /// `policy` with a lookahead of 1 s and takeovers of 2 s: long enough for a P3-DX at the
    /// demonstrators' speeds to stop or turn away, short enough that the policy drives most
    /// of the time.
    pub fn new(policy: &'a mut dyn Policy) -> Self {
        Self { policy, lookahead_s: 1.0, takeover_s: 2.0 }
    }
}

/// Errors of a drive or recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The demonstrator could not start.
    #[error(transparent)]
    Demonstrator(#[from] DemonstratorError),
    /// The robot touched a wall (a demonstrator must never do that).
    #[error("the demonstrator collided at t = {time_s:.1} s at ({x:.2}, {y:.2})")]
    Collision {
        /// Time of the collision in seconds.
        time_s: f64,
        /// x in metres.
        x: f64,
        /// y in metres.
        y: f64,
    },
    /// Writing the data set failed.
    #[error(transparent)]
    Write(#[from] DatasetWriteError),
    /// The sink asked to stop.
    #[error("recording stopped by the caller after {ticks} ticks")]
    Stopped {
        /// Ticks recorded.
        ticks: u64,
    },
}

/// A demonstrator of any kind.
enum Driver {
    Planned(Box<Demonstrator>),
    Reactive(Box<ReactiveDriver>),
}

impl Driver {
    fn new(
        world: &World,
        kind: DemonstratorKind,
        body: Body,
        start: &Pose,
        seed: u64,
    ) -> Result<Self, DemonstratorError> {
        Ok(match kind {
            DemonstratorKind::Reactive => Self::Reactive(Box::new(ReactiveDriver::new(ReactiveConfig::for_body(body)))),
            _ => Self::Planned(Box::new(Demonstrator::new(world, kind, body, start, seed)?)),
        })
    }

    fn command(&mut self, ranges: &[f32; BEAMS], grid: &Grid, pose: &Pose) -> VelocityCommand {
        match self {
            Self::Planned(d) => d.command(grid, pose),
            Self::Reactive(d) => d.command(ranges, grid, pose),
        }
    }

    /// The command the robot was given instead of this driver's.
    fn executed(&mut self, command: VelocityCommand) {
        if let Self::Reactive(d) = self {
            d.executed(command);
        }
    }
}

/// The start pose a recording uses in `world` when none is given.
pub fn default_start(world: &World) -> Pose {
    world.start_poses.first().copied().unwrap_or_else(|| {
        let c = world.grid.centre();
        Pose::new(c.x, c.y, 0.0)
    })
}

/// Drives the demonstrator for the configured duration, calling `sink` for every tick. The
/// sink returns `false` to stop early.
pub fn drive(
    world: &World,
    config: &RecordConfig,
    sink: impl FnMut(&Tick<'_>) -> Result<bool, RecordError>,
) -> Result<DriveSummary, RecordError> {
    drive_with(world, config, None, sink)
}

/// As [`drive`], with `learner` (if any) driving and the demonstrator labelling: each tick's
/// [`Tick::command`] is the demonstrator's, whoever drove.
pub fn drive_with(
    world: &World,
    config: &RecordConfig,
    mut learner: Option<&mut Learner<'_>>,
    mut sink: impl FnMut(&Tick<'_>) -> Result<bool, RecordError>,
) -> Result<DriveSummary, RecordError> {
    let kind = config.demonstrator.unwrap_or_else(|| DemonstratorKind::for_world(world));
    let start = config.start.unwrap_or_else(|| default_start(world));
    let mut demonstrator = Driver::new(world, kind, config.robot.body, &start, config.seed)?;
    let laser = Laser::new(LaserConfig { noise_sigma_m: config.noise_sigma_m, ..Default::default() });
    let mut noise_rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0x006e_6f69_7365);
    let mut robot = Robot::new(config.robot, start);
    let mut ranges = [0.0f32; BEAMS];
    let ticks = (config.duration_s / CONTROL_PERIOD_S).round() as u64;
    let mut summary = DriveSummary {
        ticks: 0,
        distance_m: 0.0,
        linear_range_mps: (f64::INFINITY, f64::NEG_INFINITY),
        angular_range_rps: (f64::INFINITY, f64::NEG_INFINITY),
        demonstrator: kind,
        learner_ticks: 0,
        takeovers: 0,
        collided_s: None,
    };
    // The learner's window of scans, oldest first, and the ticks left of a takeover.
    let mut window = [[0.0f32; BEAMS]; WINDOW];
    let mut takeover_left = 0u64;
    for index in 0..ticks {
        let time_s = index as f64 * CONTROL_PERIOD_S;
        let pose = robot.pose();
        laser.scan_noisy(&world.grid, &robot.laser_pose(), &mut noise_rng, &mut ranges);
        let command = demonstrator.command(&ranges, &world.grid, &pose);
        let mut driven = command;
        if let Some(learner) = learner.as_deref_mut() {
            window.rotate_left(1);
            window[WINDOW - 1] = ranges;
            let filled = (index as usize + 1).min(WINDOW);
            let slots = std::array::from_fn(|slot| (slot >= WINDOW - filled).then_some(&window[slot]));
            let learned = learner.policy.act(&Observation { time_s, scan: Some(&ranges), window: slots });
            if takeover_left == 0 && would_collide(&robot, &world.grid, learned, learner.lookahead_s) {
                takeover_left = (learner.takeover_s / CONTROL_PERIOD_S).round().max(1.0) as u64;
                summary.takeovers += 1;
            }
            if takeover_left > 0 {
                takeover_left -= 1;
            } else {
                driven = learned;
                summary.learner_ticks += 1;
                // The next label starts from what the robot does, not from this label.
                demonstrator.executed(learned);
            }
        }
        let step = robot.step(&world.grid, driven, CONTROL_PERIOD_S);
        if step.collided {
            if learner.is_some() {
                summary.collided_s = Some(time_s);
                break;
            }
            let p = robot.pose();
            return Err(RecordError::Collision { time_s, x: p.x, y: p.y });
        }
        summary.ticks += 1;
        summary.distance_m += step.distance_m;
        let (lo, hi) = summary.linear_range_mps;
        summary.linear_range_mps = (lo.min(command.linear_mps), hi.max(command.linear_mps));
        let (lo, hi) = summary.angular_range_rps;
        summary.angular_range_rps = (lo.min(command.angular_rps), hi.max(command.angular_rps));
        if !sink(&Tick { index, time_s, pose, ranges: &ranges, command, driven })? {
            return Err(RecordError::Stopped { ticks: summary.ticks });
        }
    }
    Ok(summary)
}

/// Whether `command`, held for `horizon_s`, drives a copy of `robot` into a wall.
fn would_collide(robot: &Robot, grid: &Grid, command: VelocityCommand, horizon_s: f64) -> bool {
    let mut ahead = robot.clone();
    let steps = (horizon_s / CONTROL_PERIOD_S).round().max(1.0) as u64;
    (0..steps).any(|_| ahead.step(grid, command, CONTROL_PERIOD_S).collided)
}

/// The data set header of a simulated recording.
pub fn header(world: &World, config: &RecordConfig, kind: DemonstratorKind) -> Header {
    let source = format!(
        "sim demonstrator={} seed={} duration_s={} dynamics={} robot={}",
        kind.name(),
        config.seed,
        config.duration_s,
        if config.robot.dynamics.is_some() { "on" } else { "off" },
        config.robot.body
    );
    let mut header =
        Header::new(world.name.clone(), SensorInfo::lms200(config.noise_sigma_m as f32), source, Some(config.seed));
    header.period_s = CONTROL_PERIOD_S as f32;
    header
}

/// Records a data set into `out`; `on_tick` sees every tick after its frame is written.
/// On an error the frames recorded so far have been handed to `out`.
pub fn record<W: Write>(
    world: &World,
    config: &RecordConfig,
    learner: Option<&mut Learner<'_>>,
    out: W,
    mut on_tick: impl FnMut(&Tick<'_>),
) -> Result<(DriveSummary, W), RecordError> {
    let kind = config.demonstrator.unwrap_or_else(|| DemonstratorKind::for_world(world));
    let mut header = header(world, config, kind);
    if learner.is_some() {
        header.source.push_str(" learner=on");
    }
    let mut writer = DatasetWriter::new(out, &header)?;
    let summary = drive_with(world, config, learner, |tick| {
        writer.write_frame(&Frame {
            stamp_s: tick.time_s,
            ranges_m: *tick.ranges,
            linear_mps: tick.command.linear_mps as f32,
            angular_rps: tick.command.angular_rps as f32,
        })?;
        on_tick(tick);
        Ok(true)
    })?;
    Ok((summary, writer.finish()?))
}
