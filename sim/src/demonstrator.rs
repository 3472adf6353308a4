//! Demonstrators: stand-ins for the teleoperator and the navigation stack that drove the robot
//! when the paper's data sets were recorded.
//!
//! A demonstrator picks goals by a [`GoalPolicy`], plans a path to each with the [`Planner`]
//! (clear of walls, along the middle of corridors), and follows it like a local planner: a
//! look-ahead point, a heading controller, slowing down towards the goal, turning on the spot
//! when the path lies behind, and acceleration limits that keep the commands smooth. Before a
//! command goes out it is checked against a short forward simulation of the footprint, so a
//! demonstrator never collides.

use crate::body::Body;
use crate::geometry::{Pose, wrap_angle};
use crate::grid::Grid;
use crate::planner::{Planner, PlannerConfig};
use crate::robot::{CONTROL_PERIOD_S, VelocityCommand, command_is_safe};
use crate::world::{World, WorldKind};
use glam::DVec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Which demonstrator drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DemonstratorKind {
    /// Random goals in a small area around the centre of a straight corridor (the paper's
    /// `endless` corridor data).
    Endless,
    /// Goals alternating between the two ends of a straight corridor: drive the length, slow
    /// down, turn round, drive back (the paper's `short` corridor data).
    Short,
    /// Random reachable goals anywhere in any map.
    General,
    /// No goals: every command follows from the scan alone (see [`crate::reactive`]).
    Reactive,
}

impl DemonstratorKind {
    /// The demonstrator that suits a world: `endless` for corridors of 50 m or more, `short`
    /// for shorter corridors, `general` otherwise.
    pub fn for_world(world: &World) -> Self {
        match world.kind {
            WorldKind::Corridor { length_m } if length_m >= 50.0 => Self::Endless,
            WorldKind::Corridor { .. } => Self::Short,
            _ => Self::General,
        }
    }

    /// The name used on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Endless => "endless",
            Self::Short => "short",
            Self::General => "general",
            Self::Reactive => "reactive",
        }
    }
}

/// Errors setting up a demonstrator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DemonstratorError {
    /// `endless` and `short` need a straight corridor world.
    #[error("the '{kind}' demonstrator needs a straight corridor world; '{world}' is not one (use 'general')")]
    NotACorridor {
        /// The demonstrator asked for.
        kind: &'static str,
        /// The world's name.
        world: String,
    },
    /// The reactive demonstrator drives by the scan and plans nothing.
    #[error("the 'reactive' demonstrator plans no paths: it is driven by its scans (mmae_sim::record::drive)")]
    NotPlanned,
    /// The start pose has no room to plan from.
    #[error("no free space to drive from the start pose ({x:.2}, {y:.2})")]
    NoRoom {
        /// Start x in metres.
        x: f64,
        /// Start y in metres.
        y: f64,
    },
}

/// How goals are chosen.
#[derive(Debug, Clone, PartialEq)]
pub enum GoalPolicy {
    /// Alternate between two points, each jittered sideways by up to `lateral_jitter_m`.
    AlternateEnds {
        /// The two ends.
        ends: [DVec2; 2],
        /// Random sideways offset of each goal, in metres.
        lateral_jitter_m: f64,
    },
    /// Uniform random goals in a box.
    RandomInBox {
        /// Lower-left corner.
        min: DVec2,
        /// Upper-right corner.
        max: DVec2,
        /// Smallest distance from the robot to a new goal, in metres.
        min_distance_m: f64,
    },
    /// Uniform random goals among the reachable places of the map.
    RandomReachable {
        /// Smallest distance from the robot to a new goal, in metres.
        min_distance_m: f64,
    },
}

/// Tuning of the path follower, like a local planner's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemonstratorConfig {
    /// The body whose footprint the safety check and the planner keep off the walls.
    pub body: Body,
    /// Top linear speed in m/s.
    pub max_linear_mps: f64,
    /// Top angular speed in rad/s.
    pub max_angular_rps: f64,
    /// Largest change of the linear command per second, in m/s².
    pub linear_accel_mps2: f64,
    /// Largest change of the angular command per second, in rad/s².
    pub angular_accel_rps2: f64,
    /// Distance to the look-ahead point on the path, in metres.
    pub lookahead_m: f64,
    /// Gain of the heading controller, rad/s per rad of heading error.
    pub heading_gain: f64,
    /// A goal closer than this is reached, in metres.
    pub goal_tolerance_m: f64,
    /// Distance before the goal over which the robot slows down, in metres.
    pub slow_down_m: f64,
    /// Heading error above which the robot turns on the spot, in radians.
    pub turn_in_place_rad: f64,
    /// How far ahead commands are checked for collision, in seconds.
    pub safety_horizon_s: f64,
    /// Extra margin around the footprint in that check, in metres.
    pub safety_margin_m: f64,
    /// Planner settings.
    pub planner: PlannerConfig,
}

impl DemonstratorConfig {
    /// Its rate limits and safety check.
    pub fn shaping(&self) -> CommandShaping {
        CommandShaping {
            body: self.body,
            linear_accel_mps2: self.linear_accel_mps2,
            angular_accel_rps2: self.angular_accel_rps2,
            safety_horizon_s: self.safety_horizon_s,
            safety_margin_m: self.safety_margin_m,
        }
    }
}

impl Default for DemonstratorConfig {
    fn default() -> Self {
        Self {
            body: Body::default(),
            max_linear_mps: 0.45,
            max_angular_rps: 1.0,
            linear_accel_mps2: 0.5,
            angular_accel_rps2: 2.5,
            lookahead_m: 0.7,
            heading_gain: 1.8,
            goal_tolerance_m: 0.25,
            slow_down_m: 1.5,
            turn_in_place_rad: 1.0,
            safety_horizon_s: 0.8,
            safety_margin_m: 0.03,
            planner: PlannerConfig::default(),
        }
    }
}

/// A demonstrator driving one robot in one world.
#[derive(Debug, Clone)]
pub struct Demonstrator {
    config: DemonstratorConfig,
    policy: GoalPolicy,
    planner: Planner,
    rng: ChaCha8Rng,
    /// Places goals may be drawn from (for [`GoalPolicy::RandomReachable`]).
    reachable: Vec<DVec2>,
    path: Vec<DVec2>,
    /// Index of the path point nearest the robot.
    progress: usize,
    next_end: usize,
    last: VelocityCommand,
}

impl Demonstrator {
    /// The demonstrator of `kind` for a robot of `body` in `world`, starting from `start`, seeded.
    pub fn new(
        world: &World,
        kind: DemonstratorKind,
        body: Body,
        start: &Pose,
        seed: u64,
    ) -> Result<Self, DemonstratorError> {
        let policy = match (kind, world.kind) {
            (DemonstratorKind::Endless, WorldKind::Corridor { .. }) => {
                GoalPolicy::RandomInBox { min: DVec2::new(-8.0, -0.4), max: DVec2::new(8.0, 0.4), min_distance_m: 2.0 }
            }
            (DemonstratorKind::Short, WorldKind::Corridor { length_m }) => {
                let end = length_m / 2.0 - 1.0;
                GoalPolicy::AlternateEnds {
                    ends: [DVec2::new(end, 0.0), DVec2::new(-end, 0.0)],
                    lateral_jitter_m: 0.25,
                }
            }
            (DemonstratorKind::General, _) => GoalPolicy::RandomReachable { min_distance_m: 3.0 },
            (DemonstratorKind::Reactive, _) => return Err(DemonstratorError::NotPlanned),
            (k, _) => return Err(DemonstratorError::NotACorridor { kind: k.name(), world: world.name.clone() }),
        };
        Self::with_policy(&world.grid, policy, DemonstratorConfig { body, ..Default::default() }, start, seed)
    }

    /// A demonstrator with an explicit goal policy and tuning.
    pub fn with_policy(
        grid: &Grid,
        policy: GoalPolicy,
        config: DemonstratorConfig,
        start: &Pose,
        seed: u64,
    ) -> Result<Self, DemonstratorError> {
        // The path keeps the robot where it can still turn on the spot.
        let min_clearance_m = config.planner.min_clearance_m.max(config.body.turning_radius_m() + 0.02);
        let planner = Planner::new(grid, PlannerConfig { min_clearance_m, ..config.planner });
        let reachable = match policy {
            GoalPolicy::RandomReachable { .. } => {
                let r = planner.reachable_from(start.position());
                if r.is_empty() {
                    return Err(DemonstratorError::NoRoom { x: start.x, y: start.y });
                }
                r
            }
            _ => Vec::new(),
        };
        // Head first for the end the robot faces.
        let next_end = match &policy {
            GoalPolicy::AlternateEnds { ends, .. } => {
                let facing = DVec2::from_angle(start.theta);
                usize::from((ends[1] - start.position()).dot(facing) > (ends[0] - start.position()).dot(facing))
            }
            _ => 0,
        };
        Ok(Self {
            config,
            policy,
            planner,
            rng: ChaCha8Rng::seed_from_u64(seed),
            reachable,
            path: Vec::new(),
            progress: 0,
            next_end,
            last: VelocityCommand::STOP,
        })
    }

    /// The goal being driven to, if any.
    pub fn goal(&self) -> Option<DVec2> {
        self.path.last().copied()
    }

    /// The command for the robot at `pose`, one control tick long.
    pub fn command(&mut self, grid: &Grid, pose: &Pose) -> VelocityCommand {
        let here = pose.position();
        if self.goal().is_none_or(|g| g.distance(here) < self.config.goal_tolerance_m) && !self.new_goal(here) {
            return self.smooth_and_check(grid, pose, VelocityCommand::STOP);
        }
        self.advance_progress(here);
        let target = self.lookahead_point(here);
        let to_target = target - here;
        let alpha = wrap_angle(to_target.y.atan2(to_target.x) - pose.theta);
        let c = &self.config;
        let desired = if alpha.abs() > c.turn_in_place_rad {
            VelocityCommand::new(0.0, alpha.signum() * c.max_angular_rps)
        } else {
            let remaining = self.remaining_length(here);
            let slow = (remaining / c.slow_down_m).clamp(0.15, 1.0);
            let aligned = 1.0 - alpha.abs() / c.turn_in_place_rad;
            let v = c.max_linear_mps * slow * aligned;
            let w = (c.heading_gain * alpha).clamp(-c.max_angular_rps, c.max_angular_rps);
            VelocityCommand::new(v, w)
        };
        self.smooth_and_check(grid, pose, desired)
    }

    /// Picks and plans a new goal; false if none could be found.
    fn new_goal(&mut self, here: DVec2) -> bool {
        for _ in 0..50 {
            let goal = match &self.policy {
                GoalPolicy::AlternateEnds { ends, lateral_jitter_m } => {
                    let g = ends[self.next_end];
                    self.next_end = 1 - self.next_end;
                    let j = *lateral_jitter_m;
                    g + DVec2::new(0.0, if j > 0.0 { self.rng.random_range(-j..=j) } else { 0.0 })
                }
                GoalPolicy::RandomInBox { min, max, min_distance_m } => {
                    let g = DVec2::new(self.rng.random_range(min.x..=max.x), self.rng.random_range(min.y..=max.y));
                    if g.distance(here) < *min_distance_m {
                        continue;
                    }
                    g
                }
                GoalPolicy::RandomReachable { min_distance_m } => {
                    let g = self.reachable[self.rng.random_range(0..self.reachable.len())];
                    if g.distance(here) < *min_distance_m {
                        continue;
                    }
                    g
                }
            };
            if let Some(path) = self.planner.plan(here, goal) {
                self.path = path;
                self.progress = 0;
                return true;
            }
        }
        self.path.clear();
        false
    }

    fn advance_progress(&mut self, here: DVec2) {
        let end = (self.progress + 40).min(self.path.len());
        let mut best = (f64::INFINITY, self.progress);
        for k in self.progress..end {
            let d = self.path[k].distance_squared(here);
            if d < best.0 {
                best = (d, k);
            }
        }
        self.progress = best.1;
    }

    fn lookahead_point(&self, here: DVec2) -> DVec2 {
        self.path[self.progress..]
            .iter()
            .copied()
            .find(|p| p.distance(here) >= self.config.lookahead_m)
            .unwrap_or(*self.path.last().expect("a planned path"))
    }

    fn remaining_length(&self, here: DVec2) -> f64 {
        let rest = &self.path[self.progress..];
        let along: f64 = rest.windows(2).map(|w| w[0].distance(w[1])).sum();
        here.distance(rest[0]) + along
    }

    /// Limits the change from the last command, then makes sure the command is safe.
    fn smooth_and_check(&mut self, grid: &Grid, pose: &Pose, desired: VelocityCommand) -> VelocityCommand {
        self.last = self.config.shaping().apply(grid, pose, self.last, desired);
        self.last
    }
}

/// What every demonstrator does to a command before it goes out: limit its change from the last
/// one, then fall back to slower or turning-only commands until one is safe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandShaping {
    /// The body the safety check keeps off the walls.
    pub body: Body,
    /// Largest change of the linear command per second, in m/s².
    pub linear_accel_mps2: f64,
    /// Largest change of the angular command per second, in rad/s².
    pub angular_accel_rps2: f64,
    /// How far ahead commands are checked for collision, in seconds.
    pub safety_horizon_s: f64,
    /// Extra margin around the footprint in that check, in metres.
    pub safety_margin_m: f64,
}

impl CommandShaping {
    /// The command to give after `last` when `desired` is wanted (a stop when nothing is safe).
    pub fn apply(&self, grid: &Grid, pose: &Pose, last: VelocityCommand, desired: VelocityCommand) -> VelocityCommand {
        let dv = self.linear_accel_mps2 * CONTROL_PERIOD_S;
        let dw = self.angular_accel_rps2 * CONTROL_PERIOD_S;
        let smooth = VelocityCommand::new(
            last.linear_mps + (desired.linear_mps - last.linear_mps).clamp(-dv, dv),
            last.angular_rps + (desired.angular_rps - last.angular_rps).clamp(-dw, dw),
        );
        let candidates = [
            smooth,
            VelocityCommand::new(smooth.linear_mps * 0.5, smooth.angular_rps),
            VelocityCommand::new(0.0, smooth.angular_rps),
            VelocityCommand::new(0.0, -smooth.angular_rps),
        ];
        candidates
            .into_iter()
            .find(|cmd| command_is_safe(grid, &self.body, pose, *cmd, self.safety_horizon_s, self.safety_margin_m))
            .unwrap_or(VelocityCommand::STOP)
    }
}
