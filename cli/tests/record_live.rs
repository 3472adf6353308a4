//! `mmae record --live` as a process: scans and executed commands over iceoryx2 become a data set,
//! and Ctrl-C ends it cleanly with every frame whole.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

use iceoryx2::prelude::*;
use mmae_ipc::{ControlMode, LaserScan, Services, VelocityCommand, monotonic_now_ns, open_cmd_vel_executed, open_scan};
use mmae_sim::dataset::Dataset;

#[test]
fn live_recording_pairs_each_scan_with_the_executed_command_and_stops_cleanly_on_sigint() {
    let prefix = format!("test-record-live-{}", std::process::id());
    let services = Services::new(&prefix).unwrap();
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let scans = open_scan(&node, &services).unwrap().publisher().unwrap();
    let commands = open_cmd_vel_executed(&node, &services).unwrap().publisher().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("robot.mmds");

    let mut child = Command::new(env!("CARGO_BIN_EXE_mmae"))
        .args(["record", "--live", "--service-prefix", &prefix, "--out", out.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until it has subscribed: it says so before its first poll.
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    while !line.starts_with("recording") {
        line.clear();
        assert!(stderr.read_line(&mut line).unwrap() > 0, "the recorder ended before it started recording");
    }

    let sent = 30;
    for seq in 1..=sent {
        let now = monotonic_now_ns();
        let linear = 0.01 * seq as f32;
        commands.send(&VelocityCommand::new(now, seq, linear, -0.2, ControlMode::Teleop)).unwrap();
        let mut scan = LaserScan::new_lms200(now + 1_000_000, seq);
        scan.ranges_m.fill(1.5);
        scan.ranges_m[90] = f32::INFINITY;
        scan.recount_invalid();
        scans.send(&scan).unwrap();
        std::thread::sleep(Duration::from_millis(30));
    }
    std::thread::sleep(Duration::from_millis(200));
    // SAFETY: kill sends a signal to our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let output = child.wait_with_output().unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stdout));
    assert!(!dir.path().join("robot.mmds.partial").exists());

    let data = Dataset::read(&out).unwrap();
    assert_eq!(data.frames.len(), sent as usize, "one frame per scan, none lost or half-written");
    for (i, frame) in data.frames.iter().enumerate() {
        assert_eq!(frame.linear_mps, 0.01 * (i + 1) as f32, "frame {i} has the command sent just before its scan");
        assert_eq!(frame.angular_rps, -0.2);
        assert_eq!(frame.ranges_m[0], 1.5);
        assert_eq!(frame.ranges_m[90], data.header.sensor.range_max_m, "no return stored as the maximum range");
    }
    assert!(String::from_utf8_lossy(&output.stdout).contains(&format!("recorded {sent} frames")));
}
