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
    assert!(lo >= 0.0 && lo < 0.01, "linear min {lo}");
    assert!(hi <= 0.45 + 1e-9 && hi > 0.4, "linear max {hi}");
    let (lo, hi) = summary.angular_range_rps;
    assert!(lo >= -1.0 - 1e-9 && lo < -0.9, "angular min {lo}");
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
