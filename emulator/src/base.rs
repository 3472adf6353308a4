//! The emulated robot's body in the simulated world: where it is, how it moved, what it hit.
//!
//! Its footprint and laser mounting are those of the robot model it emulates
//! ([`body_of`]: ARIA's figures for the `p3dx` and `p3dx-sh`). It drives the velocity the
//! emulated firmware commands and never passes through a wall: a
//! step whose footprint would touch an occupied cell is not taken, the base stalls against
//! the obstacle with its bumpers pressed (as a P3-DX does), and the contact counts as one
//! collision until the base is free again. Unlike a time-to-collision trial, the emulator keeps
//! running after a collision, so a client can back away.

use mmae_driver_bridge::arcos::RobotModel;
use mmae_driver_bridge::arcos::model::ConversionFactors;
use mmae_sim::body::Body;
use mmae_sim::geometry::Pose;
use mmae_sim::grid::Grid;
use mmae_sim::robot::{VelocityCommand, integrate};

/// The body of a robot model: its footprint and where its laser sits.
pub fn body_of(model: RobotModel) -> Body {
    match model {
        RobotModel::P3dx => Body::P3DX,
        RobotModel::P3dxSh => Body::P3DX_SH,
    }
}

/// The simulated base.
#[derive(Debug, Clone)]
pub struct SimulatedBase {
    body: Body,
    pose: Pose,
    velocity: VelocityCommand,
    in_contact: bool,
    /// Number of separate contacts with obstacles so far.
    collisions: u64,
    /// Distance driven, metres.
    distance_m: f64,
    /// Emulator time of the first contact, seconds.
    first_collision_s: Option<f64>,
}

impl SimulatedBase {
    /// A base of `body` standing at `pose`.
    pub fn new(body: Body, pose: Pose) -> Self {
        Self {
            body,
            pose,
            velocity: VelocityCommand::STOP,
            in_contact: false,
            collisions: 0,
            distance_m: 0.0,
            first_collision_s: None,
        }
    }

    /// Drives `command` for `dt_s` seconds at emulator time `now_s`, in sub-steps of at most
    /// 10 ms, stopping before the footprint would touch an obstacle.
    pub fn step(&mut self, grid: &Grid, command: VelocityCommand, dt_s: f64, now_s: f64) {
        let substeps = (dt_s / 0.01).ceil().max(1.0) as usize;
        let h = dt_s / substeps as f64;
        let mut blocked = false;
        for _ in 0..substeps {
            let next = integrate(&self.pose, command, h);
            if self.body.collides(grid, &next) {
                blocked = true;
                break;
            }
            self.distance_m += (command.linear_mps * h).abs();
            self.pose = next;
        }
        if blocked {
            if !self.in_contact {
                self.collisions += 1;
                self.first_collision_s.get_or_insert(now_s);
            }
            self.in_contact = true;
            self.velocity = VelocityCommand::STOP;
        } else {
            // Free to move again once a commanded step succeeds (backing away, turning off).
            let moving = command.linear_mps != 0.0 || command.angular_rps != 0.0;
            if moving {
                self.in_contact = false;
            }
            self.velocity = command;
        }
    }

    /// Puts the base at `pose` (a simulator's SIM_SET_POSE): at rest, out of contact; the
    /// distance and collision counts stay.
    pub fn place(&mut self, pose: Pose) {
        self.pose = pose;
        self.velocity = VelocityCommand::STOP;
        self.in_contact = false;
    }

    /// The pose in the world's frame (of the point midway between the wheels).
    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// The pose of the laser in the world's frame.
    pub fn laser_pose(&self) -> Pose {
        self.body.laser_pose(&self.pose)
    }

    /// The footprint and laser mounting.
    pub fn body(&self) -> &Body {
        &self.body
    }

    /// The velocity the base has (zero while stalled against an obstacle).
    pub fn velocity(&self) -> VelocityCommand {
        self.velocity
    }

    /// Left and right wheel velocities, m/s, of the base's velocity on the track of a model
    /// (its DiffConvFactor), so the rotation the firmware computes from them is the base's.
    pub fn wheel_velocities_mps(&self, factors: &ConversionFactors) -> (f64, f64) {
        let v = self.velocity.linear_mps;
        let half = factors.wheel_difference_mps(self.velocity.angular_rps) / 2.0;
        (v - half, v + half)
    }

    /// Whether the base is pressed against an obstacle now.
    pub fn in_contact(&self) -> bool {
        self.in_contact
    }

    /// Separate contacts so far.
    pub fn collisions(&self) -> u64 {
        self.collisions
    }

    /// Emulator time of the first contact.
    pub fn first_collision_s(&self) -> Option<f64> {
        self.first_collision_s
    }

    /// Distance driven, metres.
    pub fn distance_m(&self) -> f64 {
        self.distance_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmae_sim::world::World;

    #[test]
    fn drives_and_stalls_at_a_wall_counting_one_collision() {
        let world = World::builtin("short").unwrap();
        let start = world.start_poses[0];
        let mut base = SimulatedBase::new(Body::P3DX, start);
        // Straight ahead at 0.5 m/s for a while: the corridor's end wall stops it.
        let forward = VelocityCommand::new(0.5, 0.0);
        for i in 0..100 {
            base.step(&world.grid, forward, 0.1, i as f64 * 0.1);
        }
        let p = base.pose();
        let moved = ((p.x - start.x).powi(2) + (p.y - start.y).powi(2)).sqrt();
        assert!(moved > 0.5, "it drove {moved} m");
        // Either the far wall or a side wall (if the start heading is not along the corridor).
        if base.in_contact() {
            assert_eq!(base.collisions(), 1);
            assert!(base.first_collision_s().is_some());
            assert_eq!(base.velocity(), VelocityCommand::STOP);
            assert!(!base.body().collides(&world.grid, &base.pose()));
            // Backing away frees it.
            base.step(&world.grid, VelocityCommand::new(-0.2, 0.0), 0.5, 20.0);
            assert!(!base.in_contact());
            assert_eq!(base.collisions(), 1);
        }
        assert!((base.distance_m() - moved).abs() < 0.2);
    }

    #[test]
    fn the_sip_rotation_of_a_turning_base_is_its_rotation() {
        use crate::arcos::{BaseState, P3dxEmulator};
        use mmae_driver_bridge::arcos::packet::{Packet, PacketParser};
        use mmae_driver_bridge::arcos::sip::StandardSip;
        let world = World::builtin("endless").unwrap();
        let mut base = SimulatedBase::new(Body::P3DX, world.start_poses[0]);
        base.step(&world.grid, VelocityCommand::new(0.2, 0.7), 0.1, 0.0);
        for model in RobotModel::ALL {
            let f = model.factors();
            let (left_mps, right_mps) = base.wheel_velocities_mps(&f);
            assert!((f.angular_from_wheels_rps(left_mps, right_mps) - 0.7).abs() < 1e-12);
            assert!(((left_mps + right_mps) / 2.0 - 0.2).abs() < 1e-12);
            // The SIP carries the same rotation in ROTVEL as its wheel speeds give.
            let mut emu = P3dxEmulator::new(model);
            let mut wire = Vec::new();
            emu.send_sip(&BaseState { left_mps, right_mps, ..BaseState::default() }, 0.0, &mut wire);
            let mut sip = None;
            PacketParser::new().feed(&wire, |p| {
                sip = Some(StandardSip::decode(Packet { id: p.unwrap().id, data: p.unwrap().data }).unwrap())
            });
            let sip = sip.unwrap();
            let from_wheels =
                f.angular_from_wheels_rps(f.wheel_mps(sip.left_vel.into()), f.wheel_mps(sip.right_vel.into()));
            let rot_vel = f64::from(sip.rot_vel_x10.unwrap()) / 10.0;
            assert!(
                (rot_vel - from_wheels.to_degrees()).abs() <= 0.1,
                "{model}: {rot_vel} vs {}",
                from_wheels.to_degrees()
            );
            assert!((rot_vel - 0.7f64.to_degrees()).abs() < 0.6, "{model}: {rot_vel}");
        }
    }

    #[test]
    fn the_p3dx_tail_swings_into_a_wall_behind_it_when_it_turns_on_the_spot() {
        let world = World::builtin("short").unwrap();
        // The end wall is 0.35 m behind the axle: clear of the tail (0.301 m), not of the corner
        // the tail sweeps turning on the spot (0.368 m). The paper's centred body turns freely.
        let start = Pose::new(-6.5 + 0.35, 0.0, 0.0);
        let mut base = SimulatedBase::new(body_of(RobotModel::P3dx), start);
        let mut stage = SimulatedBase::new(Body::STAGE, start);
        for i in 0..20 {
            base.step(&world.grid, VelocityCommand::new(0.0, 0.8), 0.1, i as f64 * 0.1);
            stage.step(&world.grid, VelocityCommand::new(0.0, 0.8), 0.1, i as f64 * 0.1);
        }
        assert_eq!((base.collisions(), stage.collisions()), (1, 0));
        assert!(base.pose().theta > 0.1 && base.pose().theta < 0.8, "{:?}", base.pose());
        // The laser sits 18 mm (p3dx) or 21 mm (p3dx-sh) ahead of the axle.
        let sh = SimulatedBase::new(body_of(RobotModel::P3dxSh), start);
        assert!((sh.laser_pose().x - start.x - 0.021).abs() < 1e-12);
        assert!((base.laser_pose().x - base.pose().x - 0.018 * base.pose().theta.cos()).abs() < 1e-12);
    }
}
