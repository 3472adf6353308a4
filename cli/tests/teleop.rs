//! `mmae teleop` as a process: scripted key commands become velocity commands on iceoryx2.

use std::io::Write;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use mmae_ipc::{ControlMode, Services, cmd_flags, open_cmd_vel};

#[test]
fn scripted_teleop_publishes_commands_at_10_hz_and_stops_when_the_script_ends() {
    let prefix = format!("test-teleop-{}", std::process::id());
    let services = Services::new(&prefix).unwrap();
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let subscriber = open_cmd_vel(&node, &services).unwrap().subscriber().unwrap();

    let mut child = Command::new(env!("CARGO_BIN_EXE_mmae"))
        .args(["teleop", "--service-prefix", &prefix, "--max-linear", "0.4"])
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    writeln!(stdin, "w\nw\na\nset 0.9 0.2").unwrap();

    let mut commands = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline && commands.len() < 15 {
        while let Some(sample) = subscriber.receive().unwrap() {
            commands.push(*sample);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    drop(stdin);
    let status = child.wait().unwrap();
    while let Some(sample) = subscriber.receive().unwrap() {
        commands.push(*sample);
    }
    assert!(status.success());
    assert!(commands.len() >= 15, "{} commands", commands.len());
    assert!(commands.iter().all(|c| c.mode() == Ok(ControlMode::Teleop)));
    // `set 0.9 0.2` is clamped to the 0.4 m/s limit.
    assert!(commands.iter().any(|c| c.linear_mps == 0.4 && c.angular_rps == 0.2), "{commands:?}");
    let last = commands.last().unwrap();
    assert!(last.flags & cmd_flags::STOP != 0 && last.linear_mps == 0.0, "the last command is a stop: {last:?}");
    // Ten a second: the stamps of consecutive commands are about 100 ms apart on average.
    let span = (commands.last().unwrap().stamp_ns - commands[0].stamp_ns) as f64 / 1e9;
    let per_s = (commands.len() - 1) as f64 / span;
    assert!((5.0..20.0).contains(&per_s), "{per_s} commands/s");
}
