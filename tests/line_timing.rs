//! The running stack on the devices' own clock: the emulated LMS200 sends a telegram per sweep
//! that fits its line, each byte at the line's pace, and the laser driver stamps every scan with
//! the time its sweep was measured; the controller steps on the scans, one frame about 100 ms
//! apart, with no frame missing. At 38400 baud (9.375 scans/s) and at 500000 baud (75 scans/s).
//!
//! Stamps are checked against the emulator's truth (its `scan` reports carry each sweep's
//! measurement time on CLOCK_MONOTONIC). On a loaded machine a read can come late, so the bounds
//! are on medians, with a loose limit for every scan.

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use mmae_ipc::{LaserScan, Services, VelocityCommand, cmd_flags, open_cmd_vel, open_scan};
use mmae_system_tests::{Stack, StackOptions};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Drives the stack at `lms_baud` for `seconds` once it moves; the scans and commands seen and
/// the sweeps' true measurement times.
fn run(name: &str, lms_baud: u32, seconds: u64) -> (Vec<LaserScan>, Vec<VelocityCommand>, Vec<u64>, Stack) {
    let options = StackOptions { lms_baud, ..StackOptions::default() };
    let stack = Stack::start(name, &options);
    stack.wait_until_driving(Duration::from_secs(40));
    let services = Services::new(&stack.prefix).unwrap();
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let scans_in = open_scan(&node, &services).unwrap().subscriber().unwrap();
    let commands_in = open_cmd_vel(&node, &services).unwrap().subscriber().unwrap();
    let (mut scans, mut commands) = (Vec::new(), Vec::new());
    let until = Instant::now() + Duration::from_secs(seconds);
    while Instant::now() < until {
        while let Some(s) = scans_in.receive().unwrap() {
            scans.push(*s);
        }
        while let Some(c) = commands_in.receive().unwrap() {
            commands.push(*c);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let mut truths: Vec<u64> = stack
        .emulator
        .reports()
        .iter()
        .filter(|r| r["event"] == "scan")
        .filter_map(|r| r["measured_mono_ns"].as_u64())
        .collect();
    truths.sort_unstable();
    (scans, commands, truths, stack)
}

/// Each scan's stamp less the nearest true measurement time, ms.
fn stamp_errors_ms(scans: &[LaserScan], truths: &[u64]) -> Vec<f64> {
    scans
        .iter()
        .map(|s| {
            let nearest = truths.iter().min_by_key(|&&t| t.abs_diff(s.stamp_ns)).expect("the emulator reported sweeps");
            (s.stamp_ns as f64 - *nearest as f64) / 1e6
        })
        .collect()
}

fn check(name: &str, lms_baud: u32, scans_per_s: f64, spacing_ms: (f64, f64)) {
    let (scans, commands, truths, stack) = run(name, lms_baud, 8);
    let rate = scans.len() as f64 / 8.0;
    assert!((rate - scans_per_s).abs() < 0.1 * scans_per_s, "{lms_baud} baud: {rate} scans/s\n{}", stack.logs());
    let mut errors = stamp_errors_ms(&scans, &truths);
    let worst = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    let med = median(&mut errors);
    // A stamp one line time early (the telegram's arrival less its line time, with all its bytes
    // arriving at once) would be off by 97 ms at 38400 baud.
    assert!(med.abs() < 2.0, "{lms_baud} baud: median stamp error {med:.2} ms\n{}", stack.logs());
    assert!(worst < 25.0, "{lms_baud} baud: a stamp {worst:.1} ms off\n{}", stack.logs());

    let driving: Vec<&VelocityCommand> = commands.iter().filter(|c| c.flags & cmd_flags::STOP == 0).collect();
    let missing = driving.iter().filter(|c| c.input_stamp_ns == 0).count();
    assert!(missing * 50 <= driving.len(), "{lms_baud} baud: {missing} of {} frames missing", driving.len());
    let mut spacing: Vec<f64> = driving
        .windows(2)
        .filter(|w| w[0].input_stamp_ns != 0 && w[1].input_stamp_ns != 0)
        .map(|w| (w[1].input_stamp_ns as f64 - w[0].input_stamp_ns as f64) / 1e6)
        .collect();
    let med = median(&mut spacing);
    assert!((spacing_ms.0..=spacing_ms.1).contains(&med), "{lms_baud} baud: frames {med:.1} ms apart");
}

#[test]
fn at_38400_baud_every_scan_steps_the_network_and_stamps_are_the_sweeps() {
    // Eight sweeps a telegram: 9.375 scans/s, frames 106.7 ms apart.
    check("line-38400", 38400, 9.375, (105.0, 108.5));
}

#[test]
fn at_500000_baud_75_scans_a_second_give_frames_about_100_ms_apart() {
    // Every sweep: 75 scans/s; the seventh or eighth after the last frame steps the network.
    check("line-500k", 500_000, 75.0, (92.0, 108.0));
}
