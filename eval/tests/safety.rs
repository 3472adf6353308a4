//! The safety governor in the simulator: a controller that drives flat out at a wall stops short
//! of it with the governor after it, with the P3-DX's body and its firmware's braking.

use mmae_eval::policy::Governor;
use mmae_sim::robot::{ActuatorDynamics, VelocityCommand};
use mmae_sim::trial::{Observation, TrialConfig, TrialEnd, run_trial};
use mmae_sim::{Body, Pose, World};

/// A trial of a controller that always asks for `linear` m/s straight ahead, governed or not,
/// from `start` in the short corridor (its end wall ahead).
fn straight_at(start: Pose, linear: f32, governed: bool, dynamics: bool) -> (TrialEnd, f64, u64) {
    let world = World::resolve("short").unwrap();
    let mut governor = Governor::new(&Body::P3DX);
    let mut policy = |o: &Observation<'_>| {
        let v = if governed { governor.govern(o.scan, linear, 0.0).0 } else { linear };
        VelocityCommand::new(v as f64, 0.0)
    };
    let mut config = TrialConfig::new(start);
    config.cap_s = 60.0;
    config.robot.body = Body::P3DX;
    config.robot.dynamics = dynamics.then(ActuatorDynamics::default);
    let outcome = run_trial(&world.grid, &mut policy, &config);
    (outcome.end, outcome.distance_m, governor.limited_ticks())
}

#[test]
fn a_controller_driving_at_a_wall_stops_short_of_it_only_with_the_governor() {
    for dynamics in [false, true] {
        for linear in [0.1f32, 0.3, 0.45] {
            for x in [3.0, 5.0, 6.0] {
                let start = Pose::new(x, 0.0, 0.0);
                let (end, _, _) = straight_at(start, linear, false, dynamics);
                assert_eq!(end, TrialEnd::Collision, "ungoverned from x = {x} at {linear} m/s");
                let (end, distance, limited) = straight_at(start, linear, true, dynamics);
                assert_eq!(end, TrialEnd::Cap, "governed from x = {x} at {linear} m/s, dynamics {dynamics}");
                assert!(limited > 0 && distance > 0.1, "it drove ({distance} m) and was slowed ({limited} ticks)");
            }
        }
    }
}

/// A trial of a controller that drives 0.6 m along the short corridor's right-hand wall, 0.34 m
/// from the axle (clear of the P3-DX's side and its margin), then turns left on the spot,
/// which swings its tail into the wall the laser has passed; governed or not.
fn spin_beside_the_wall(governed: bool) -> (TrialEnd, u64) {
    let world = World::resolve("short").unwrap();
    let mut governor = Governor::new(&Body::P3DX);
    let mut tick = 0;
    let mut policy = |o: &Observation<'_>| {
        let (linear, angular) = if tick < 20 { (0.3, 0.0) } else { (0.0, 1.0) };
        tick += 1;
        let (v, w) = if governed { governor.govern(o.scan, linear, angular) } else { (linear, angular) };
        VelocityCommand::new(v as f64, w as f64)
    };
    let mut config = TrialConfig::new(Pose::new(-3.0, -1.0 + 0.34, 0.0));
    config.cap_s = 20.0;
    config.robot.body = Body::P3DX;
    let outcome = run_trial(&world.grid, &mut policy, &config);
    (outcome.end, governor.limited_ticks())
}

#[test]
fn a_turn_on_the_spot_beside_a_wall_stops_before_the_tail_strikes_it_only_with_the_governor() {
    assert_eq!(spin_beside_the_wall(false).0, TrialEnd::Collision);
    let (end, limited) = spin_beside_the_wall(true);
    assert_eq!(end, TrialEnd::Cap);
    assert!(limited > 0, "the governor never limited the turn");
}
