//! The shipped SMAE drives the emulated robot through the real stack: emulator, laser driver,
//! controller and motor bridge as separate processes over iceoryx2 and the emulated serial lines.

use std::time::Duration;

use iceoryx2::prelude::*;
use mmae_ipc::{Services, open_cmd_vel};
use mmae_system_tests::{Stack, StackOptions};

#[test]
fn the_shipped_smae_drives_the_short_corridor_for_60_s_without_a_collision() {
    let stack = Stack::start("closed-loop", &StackOptions::default());
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let commands = open_cmd_vel(&node, &Services::new(&stack.prefix).unwrap()).unwrap().subscriber().unwrap();
    let moving = stack.wait_until_driving(Duration::from_secs(30));
    let t0 = moving["t_s"].as_f64().unwrap();
    let start = stack.emulator.last_status().unwrap();
    // Follow the commands while the robot drives, to check the controller's schedule.
    let mut stamps = Vec::new();
    let end = loop {
        while let Some(c) = commands.receive().unwrap() {
            stamps.push((c.seq, c.stamp_ns));
        }
        if let Some(end) = stack.emulator.wait_for(Duration::from_millis(100), |r| {
            r["type"] == "status" && r["t_s"].as_f64().unwrap_or(0.0) >= t0 + 60.0
        }) {
            break end;
        }
        assert!(stack.emulator.last_status().unwrap()["t_s"].as_f64().unwrap() < t0 + 120.0, "{}", stack.logs());
    };
    let collisions = stack.emulator.reports().iter().filter(|r| r["event"] == "collision").count();
    assert_eq!(collisions, 0, "collided:\n{}", stack.logs());
    assert_eq!(end["collisions"], 0);
    let driven = end["distance_m"].as_f64().unwrap() - start["distance_m"].as_f64().unwrap();
    // The paper's success rule as this project states it: kept moving, at least 0.1 m/s on average.
    assert!(driven >= 6.0, "drove only {driven:.1} m in 60 s\n{}", stack.logs());
    // A command for every scan: the emulated LMS200 at 38400 baud sends one every eight sweeps
    // of its 75 Hz mirror (106.7 ms), so over a minute the mean period is that to well within a
    // percent, and no step was skipped.
    let (seq0, t_first) = stamps[0];
    let (seq1, t_last) = *stamps.last().unwrap();
    let mean_ms = (t_last - t_first) as f64 / 1e6 / (seq1 - seq0) as f64;
    assert!((mean_ms - 8000.0 / 75.0).abs() < 0.5, "mean command period {mean_ms:.3} ms");
    assert!(stamps.len() as u64 >= (seq1 - seq0 + 1) * 95 / 100, "commands lost on the way: {}", stamps.len());
    assert!(stamps.windows(2).all(|w| w[1].0 > w[0].0), "sequence numbers go back");
}
