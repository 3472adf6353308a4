//! Real processes over real shared memory: this test publishes recorded scans at 10 Hz, a
//! separate `mmae-controller` process runs the shipped SMAE, and this test receives its
//! commands. Then the scans stop (the controller must stop the robot), and SIGTERM makes it
//! publish a deliberate stop and exit 0.

use iceoryx2::prelude::*;
use mmae_ipc::{Services, cmd_flags, open_cmd_vel, open_scan, publish_scan};
use mmae_sim::World;
use mmae_sim::record::{self, RecordConfig};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The shipped SMAE.
const WEIGHTS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../weights/shipped/smae.mmae");

#[test]
fn controller_process_drives_on_recorded_scans_and_stops_when_they_end() {
    // Scans recorded in the simulator's short corridor.
    let world = World::resolve("short").unwrap();
    let mut ranges = Vec::new();
    record::drive(&world, &RecordConfig { duration_s: 4.0, seed: 3, ..Default::default() }, |t| {
        ranges.push(*t.ranges);
        Ok(true)
    })
    .unwrap();

    let prefix = format!("proc-controller-{}", std::process::id());
    let services = Services::new(&prefix).unwrap();
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let scans = open_scan(&node, &services).unwrap().publisher().unwrap();
    let commands = open_cmd_vel(&node, &services).unwrap().subscriber().unwrap();

    let mut child = Command::new(env!("CARGO_BIN_EXE_mmae-controller"))
        .args(["--weights", WEIGHTS, "--mode", "smae", "--service-prefix", &prefix])
        .stderr(Stdio::piped())
        .spawn()
        .expect("mmae-controller starts");

    let mut received = Vec::new();
    let start = Instant::now();
    let mut next = start;
    let mut seq = 0u64;
    for r in &ranges {
        let mut scan = mmae_ipc::LaserScan::new_lms200(mmae_ipc::monotonic_now_ns(), seq);
        seq += 1;
        scan.range_max_m = 10.0;
        scan.ranges_m = *r;
        scan.recount_invalid();
        publish_scan(&scans, &scan).unwrap();
        next += Duration::from_millis(100);
        while Instant::now() < next {
            while let Some(c) = commands.receive().unwrap() {
                received.push((Instant::now(), *c));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    let scans_ended = Instant::now();
    // No more scans for a second.
    while scans_ended.elapsed() < Duration::from_secs(1) {
        while let Some(c) = commands.receive().unwrap() {
            received.push((Instant::now(), *c));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let status = child.wait().unwrap();
    let mut stderr = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    while let Some(c) = commands.receive().unwrap() {
        received.push((Instant::now(), *c));
    }
    assert!(status.success(), "controller exit {status:?}\n{stderr}");

    let driving: Vec<_> =
        received.iter().filter(|(_, c)| c.flags & (cmd_flags::STOPPED_NO_DATA | cmd_flags::STOP) == 0).collect();
    assert!(received.len() >= 40, "{} commands\n{stderr}", received.len());
    assert!(driving.len() >= 25, "{} driving commands\n{stderr}", driving.len());
    assert!(driving.iter().all(|(_, c)| c.linear_mps >= 0.0 && c.linear_mps <= 0.45 && c.angular_rps.abs() <= 1.0));
    assert!(driving.iter().any(|(_, c)| c.linear_mps > 0.1), "the SMAE drives forward in a corridor");
    // After the scans ended, a stop within 250 ms, and only stops from then on.
    let first_stop = received
        .iter()
        .find(|(t, c)| *t > scans_ended && c.flags & cmd_flags::STOPPED_NO_DATA != 0)
        .expect("a stop for missing data");
    assert!(first_stop.0 - scans_ended <= Duration::from_millis(250), "stopped after {:?}", first_stop.0 - scans_ended);
    assert!(
        received.iter().filter(|(t, _)| *t > first_stop.0).all(|(_, c)| c.linear_mps == 0.0 && c.angular_rps == 0.0)
    );
    // The last command is the deliberate stop of the shutdown.
    assert!(received.last().unwrap().1.flags & cmd_flags::STOP != 0, "{stderr}");
    assert!(stderr.contains("weights loaded") && stderr.contains("published a stop"), "{stderr}");
}
