//! One simulated hour of each corridor demonstrator: no collision, and commands that cover the
//! ranges of the paper's data sets (linear 0..0.45 m/s, angular -1..1 rad/s), smoothly.

use mmae_sim::World;
use mmae_sim::demonstrator::DemonstratorKind;
use mmae_sim::record::{self, RecordConfig};

fn hour(world: &str, kind: DemonstratorKind, seed: u64) -> (record::DriveSummary, f64, f64, f64) {
    let world = World::resolve(world).unwrap();
    let config = RecordConfig { duration_s: 3600.0, seed, demonstrator: Some(kind), ..Default::default() };
    let (mut last, mut max_dv, mut max_dw) = (None::<(f64, f64)>, 0.0f64, 0.0f64);
    let mut min_y_clear = f64::INFINITY;
    let summary = record::drive(&world, &config, |tick| {
        let (v, w) = (tick.command.linear_mps, tick.command.angular_rps);
        if let Some((lv, lw)) = last {
            max_dv = max_dv.max((v - lv).abs());
            max_dw = max_dw.max((w - lw).abs());
        }
        last = Some((v, w));
        min_y_clear = min_y_clear.min(1.0 - tick.pose.y.abs());
        Ok(true)
    })
    .unwrap_or_else(|e| panic!("{e}"));
    (summary, max_dv, max_dw, min_y_clear)
}

fn check_ranges(summary: &record::DriveSummary) {
    let (lo, hi) = summary.linear_range_mps;
    assert!((0.0..0.01).contains(&lo), "linear min {lo}");
    assert!(hi <= 0.45 + 1e-9 && hi > 0.4, "linear max {hi}");
    let (lo, hi) = summary.angular_range_rps;
    assert!((-1.0 - 1e-9..-0.9).contains(&lo), "angular min {lo}");
    assert!(hi <= 1.0 + 1e-9 && hi > 0.9, "angular max {hi}");
}

#[test]
fn short_corridor_hour_drives_the_length_and_turns_round_without_collision() {
    let (summary, max_dv, max_dw, clear) = hour("short", DemonstratorKind::Short, 7);
    assert_eq!(summary.ticks, 36_000);
    check_ranges(&summary);
    // Ends 2 x 4.5 m apart... the robot keeps going back and forth: well over 100 lengths.
    assert!(summary.distance_m > 1000.0, "drove {} m", summary.distance_m);
    // Smooth: at most 0.05 m/s and 0.25 rad/s change per tick.
    assert!(max_dv <= 0.05 + 1e-9 && max_dw <= 0.25 + 1e-9, "dv {max_dv} dw {max_dw}");
    assert!(clear > 0.19, "came within {clear} m of a wall with the centre");
}

#[test]
fn endless_corridor_hour_without_collision() {
    let (summary, max_dv, max_dw, _) = hour("endless", DemonstratorKind::Endless, 3);
    assert_eq!(summary.ticks, 36_000);
    check_ranges(&summary);
    assert!(summary.distance_m > 500.0, "drove {} m", summary.distance_m);
    assert!(max_dv <= 0.05 + 1e-9 && max_dw <= 0.25 + 1e-9, "dv {max_dv} dw {max_dw}");
}

#[test]
fn general_demonstrator_drives_the_ring_without_collision() {
    let world = World::resolve("curved").unwrap();
    let config = RecordConfig { duration_s: 600.0, seed: 1, ..Default::default() };
    let summary = record::drive(&world, &config, |_| Ok(true)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(summary.demonstrator, DemonstratorKind::General);
    assert!(summary.distance_m > 100.0, "drove {} m", summary.distance_m);
}

#[test]
fn same_seed_same_drive() {
    let world = World::resolve("short").unwrap();
    let config = RecordConfig { duration_s: 120.0, seed: 5, noise_sigma_m: 0.05, ..Default::default() };
    let collect = || {
        let mut out = Vec::new();
        record::drive(&world, &config, |t| {
            out.push((t.pose.x.to_bits(), t.ranges[17].to_bits(), t.command.angular_rps.to_bits()));
            Ok(true)
        })
        .unwrap();
        out
    };
    assert_eq!(collect(), collect());
}

/// The reactive demonstrator drives `world` from `start` for `duration_s`; returns the summary
/// and the largest change of the commands between ticks.
fn reactive(world: &World, start: Option<mmae_sim::Pose>, duration_s: f64) -> (record::DriveSummary, f64, f64) {
    let config = RecordConfig {
        duration_s,
        seed: 1,
        demonstrator: Some(DemonstratorKind::Reactive),
        start,
        ..Default::default()
    };
    let (mut last, mut max_dv, mut max_dw) = (None::<(f64, f64)>, 0.0f64, 0.0f64);
    let summary = record::drive(world, &config, |tick| {
        let (v, w) = (tick.command.linear_mps, tick.command.angular_rps);
        if let Some((lv, lw)) = last {
            max_dv = max_dv.max((v - lv).abs());
            max_dw = max_dw.max((w - lw).abs());
        }
        last = Some((v, w));
        Ok(true)
    })
    .unwrap_or_else(|e| panic!("{} from {start:?}: {e}", world.name));
    (summary, max_dv, max_dw)
}

#[test]
fn reactive_demonstrator_drives_the_corridors_and_turns_at_their_ends() {
    for (name, min_distance_m) in [("short", 500.0), ("long", 1000.0), ("curved", 1400.0)] {
        let world = World::resolve(name).unwrap();
        let (summary, max_dv, max_dw) = reactive(&world, None, 3600.0);
        assert_eq!(summary.ticks, 36_000);
        assert!(summary.distance_m > min_distance_m, "{name}: drove {} m", summary.distance_m);
        let (lo, hi) = summary.linear_range_mps;
        assert!(lo >= 0.0 && hi <= 0.45 + 1e-9 && hi > 0.4, "{name}: linear {lo}..{hi}");
        let (lo, hi) = summary.angular_range_rps;
        assert!(lo >= -1.0 - 1e-9 && hi <= 1.0 + 1e-9, "{name}: angular {lo}..{hi}");
        assert!(max_dv <= 0.05 + 1e-9 && max_dw <= 0.25 + 1e-9, "{name}: dv {max_dv} dw {max_dw}");
    }
    // In the short corridor it turns round at both ends: it is seen heading both ways.
    let world = World::resolve("short").unwrap();
    let config =
        RecordConfig { duration_s: 600.0, demonstrator: Some(DemonstratorKind::Reactive), ..Default::default() };
    let (mut east, mut west, mut max_x, mut min_x) = (0, 0, f64::MIN, f64::MAX);
    record::drive(&world, &config, |t| {
        if t.pose.theta.cos() > 0.9 {
            east += 1
        } else if t.pose.theta.cos() < -0.9 {
            west += 1
        }
        max_x = max_x.max(t.pose.x);
        min_x = min_x.min(t.pose.x);
        Ok(true)
    })
    .unwrap();
    assert!(east > 1000 && west > 1000, "east {east} west {west} ticks");
    assert!(max_x > 5.0 && min_x < -5.0, "reached x {min_x}..{max_x} of -6.5..6.5");
}

#[test]
fn reactive_demonstrator_gets_out_of_a_dead_end() {
    // Facing the closed end of the short corridor, 0.8 m from it: it must turn round and drive
    // away, not stall.
    let world = World::resolve("short").unwrap();
    let start = mmae_sim::Pose::new(5.7, 0.0, 0.0);
    let config = RecordConfig {
        duration_s: 30.0,
        demonstrator: Some(DemonstratorKind::Reactive),
        start: Some(start),
        ..Default::default()
    };
    let mut min_x = f64::MAX;
    record::drive(&world, &config, |t| {
        min_x = min_x.min(t.pose.x);
        Ok(true)
    })
    .unwrap();
    assert!(min_x < 0.0, "still at x >= {min_x} after 30 s");
}

#[test]
fn reactive_demonstrator_drives_a_generated_world_from_every_pose() {
    let generated = mmae_sim::generate::generate(31, &Default::default());
    let world = World {
        name: "generated-31".into(),
        kind: mmae_sim::world::WorldKind::Map,
        grid: generated.grid,
        start_poses: generated.start_poses,
        source: None,
    };
    assert!(world.start_poses.len() >= 10);
    for &start in &world.start_poses {
        let (summary, _, _) = reactive(&world, Some(start), 300.0);
        assert!(summary.distance_m > 60.0, "from {start:?}: drove {} m in 300 s", summary.distance_m);
    }
}

#[test]
fn reactive_demonstrator_drives_the_papers_complex_world_from_its_ten_poses() {
    let test = "reactive_demonstrator_drives_the_papers_complex_world_from_its_ten_poses";
    let Some(yaml) = mmae_sim::shared_worlds::complex_yaml_for_test(test) else { return };
    let world = World::load(&yaml).unwrap();
    for start in mmae_sim::poses::paper_complex_poses() {
        // No map knowledge goes into its choices, yet it drives every pose for 600 s.
        let (summary, _, _) = reactive(&world, Some(start), 600.0);
        assert!(summary.distance_m > 150.0, "from {start:?}: drove {} m in 600 s", summary.distance_m);
    }
}

#[test]
fn reactive_demonstrator_drives_the_p3dx_through_a_passage_narrower_than_its_turning_circle() {
    // Two rooms joined by a corridor 0.85 m wide: the P3-DX (0.425 m wide) fits, but turning on
    // the spot sweeps a circle 0.74 m across plus the driver's margin, more than the corridor.
    let mut canvas =
        mmae_sim::canvas::Canvas::new(glam::DVec2::new(-6.5, -2.5), glam::DVec2::new(6.5, 2.5), 0.02, true);
    canvas.rect(glam::DVec2::new(-6.0, -2.0), glam::DVec2::new(-3.0, 2.0), false);
    canvas.rect(glam::DVec2::new(-3.1, -0.425), glam::DVec2::new(3.1, 0.425), false);
    canvas.rect(glam::DVec2::new(3.0, -2.0), glam::DVec2::new(6.0, 2.0), false);
    let world = World {
        name: "passage".into(),
        kind: mmae_sim::world::WorldKind::Map,
        grid: canvas.into_grid().unwrap(),
        start_poses: vec![],
        source: None,
    };
    assert!(2.0 * (mmae_sim::Body::P3DX.turning_radius_m() + 0.1) > 0.85);
    let config = RecordConfig {
        duration_s: 60.0,
        demonstrator: Some(DemonstratorKind::Reactive),
        start: Some(mmae_sim::Pose::new(-4.5, 0.0, 0.0)),
        ..Default::default()
    };
    let mut max_x = f64::MIN;
    record::drive(&world, &config, |t| {
        max_x = max_x.max(t.pose.x);
        Ok(true)
    })
    .unwrap();
    assert!(max_x > 3.5, "got no further than x = {max_x}");
}
