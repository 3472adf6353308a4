//! The motor bridge's `--sim-laser` against `mmae emulate --arcos-tcp`, as it runs against
//! MobileSim or AMRISim: real processes, the simulators' laser packets over TCP, the scans on
//! iceoryx2.

use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use mmae_ipc::{GroundTruth, LaserScan, Services, create_node, open_ground_truth, open_scan, scan_flags};
use mmae_sim::{BEAMS, Body, Laser, LaserConfig, Pose, World};
use serde_json::Value;

fn mmae() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mmae"));
    c.current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    c
}

/// Kills the child when dropped, so a failed assertion leaves no process behind.
struct Running(Child);

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `mmae emulate --arcos-tcp 127.0.0.1:0 EXTRA` on the short corridor; its address, start pose
/// (x, y, degrees), standard input and reports.
fn emulator(extra: &[&str]) -> (Running, String, [f64; 3], ChildStdin, mpsc::Receiver<Value>) {
    let mut child = mmae()
        .args(["emulate", "--world", "short", "--arcos-tcp", "127.0.0.1:0", "--no-ground-truth"])
        .args(extra)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdin = child.stdin.take().unwrap();
    let (tx, rx) = mpsc::channel();
    let stdout = child.stdout.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if let Ok(v) = serde_json::from_str::<Value>(&line)
                && tx.send(v).is_err()
            {
                break;
            }
        }
    });
    let ready = rx.recv_timeout(Duration::from_secs(10)).expect("the emulator's ready line");
    assert_eq!(ready["type"], "ready", "{ready}");
    let address = ready["arcos_tcp"].as_str().unwrap().to_string();
    let start = [0, 1, 2].map(|i| ready["start"][i].as_f64().unwrap());
    (Running(child), address, start, stdin, rx)
}

/// The motor bridge with `--sim-laser` on `address` under `prefix`, its log in a pipe.
fn bridge(address: &str, prefix: &str, extra: &[&str]) -> Running {
    let child = mmae()
        .args(["__daemon", "motor-bridge", "--port", address, "--sim-laser", "--service-prefix", prefix])
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    Running(child)
}

/// SIGTERM, then the process's standard error.
fn stop_and_log(mut running: Running) -> String {
    // SAFETY: a signal to our own child.
    unsafe { libc::kill(running.0.id() as i32, libc::SIGTERM) };
    let mut log = String::new();
    if let Some(mut stderr) = running.0.stderr.take() {
        let _ = std::io::Read::read_to_string(&mut stderr, &mut log);
    }
    let _ = running.0.wait();
    log
}

/// Scans received under `prefix` until `count` arrived or `timeout` passed.
fn scans(prefix: &str, count: usize, timeout: Duration) -> Vec<LaserScan> {
    let services = Services::new(prefix).unwrap();
    let node = create_node(None).unwrap();
    let subscriber = open_scan(&node, &services).unwrap().subscriber().unwrap();
    let deadline = Instant::now() + timeout;
    let mut got = Vec::new();
    while got.len() < count && Instant::now() < deadline {
        match subscriber.receive().unwrap() {
            Some(sample) => got.push(*sample),
            None => std::thread::sleep(Duration::from_millis(5)),
        }
    }
    got
}

/// The ranges the emulator's simulated laser measures from the robot's start: the world's
/// exact ranges at the P3-DX's laser mounting, in whole millimetres as the packets carry them,
/// read with the laser driver's meanings (past 8 m: no return).
fn expected_ranges(start: [f64; 3]) -> [f32; BEAMS] {
    let world = World::resolve("short").unwrap();
    let pose = Body::P3DX.laser_pose(&Pose::from_degrees(start[0], start[1], start[2]));
    let laser = Laser::new(LaserConfig::default());
    let mut exact = [0.0; BEAMS];
    laser.scan(&world.grid, &pose, &mut exact);
    let max = laser.config().range_max_m;
    exact.map(|r| {
        let mm = (f64::from(r).clamp(0.0, max) * 1e3).round() as u16;
        let m = f32::from(mm) * 1e-3;
        if m > LaserScan::LMS200_MM_MODE_RANGE_MAX_M { f32::INFINITY } else { m }
    })
}

fn assert_beams_match(scan: &LaserScan, expected: &[f32; BEAMS], lost: std::ops::Range<usize>) {
    for (i, (&got, &want)) in scan.ranges_m.iter().zip(expected).enumerate() {
        if lost.contains(&i) {
            assert!(got.is_nan(), "beam {i}: a lost packet's reading must be NaN, got {got}");
        } else {
            assert_eq!(got, want, "beam {i}");
        }
    }
    assert!(scan.validate().is_ok(), "{:?}", scan.validate());
    assert_eq!(usize::from(scan.invalid_beams), scan.ranges_m.iter().filter(|r| !scan.is_valid_range(**r)).count());
    assert_ne!(scan.flags & scan_flags::SIMULATED, 0);
}

#[test]
fn the_simulators_laser_becomes_scans_beam_by_beam_and_its_true_pose_ground_truth() {
    let prefix = format!("test-sim-laser-{}", std::process::id());
    // 20 readings a packet: every sweep comes in 10 packets.
    let (_emulator, address, start, _stdin, _reports) = emulator(&["--sim-laser-packet-readings", "20"]);
    let before = mmae_ipc::monotonic_now_ns();
    let services = Services::new(&prefix).unwrap();
    let node = create_node(None).unwrap();
    let truth = open_ground_truth(&node, &services).unwrap().subscriber().unwrap();
    let bridge = bridge(&address, &prefix, &[]);
    let got = scans(&prefix, 5, Duration::from_secs(15));
    assert!(got.len() >= 5, "{} scans", got.len());
    let expected = expected_ranges(start);
    assert!(expected.iter().any(|r| r.is_finite()) && expected.iter().any(|r| r.is_infinite()));
    for scan in &got {
        assert_beams_match(scan, &expected, 0..0);
        assert!(scan.stamp_ns > before && scan.stamp_ns <= mmae_ipc::monotonic_now_ns());
    }
    assert!(got.windows(2).all(|w| w[1].seq == w[0].seq + 1 && w[1].stamp_ns > w[0].stamp_ns));
    // SIMSTAT: the true pose, in mm and whole degrees.
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut last: Option<GroundTruth> = None;
    while last.is_none() && Instant::now() < deadline {
        last = truth.receive().unwrap().map(|s| *s);
        std::thread::sleep(Duration::from_millis(10));
    }
    let t = last.expect("a ground truth from SIMSTAT");
    assert!((t.x_m - start[0]).abs() < 2e-3 && (t.y_m - start[1]).abs() < 2e-3, "{t:?} vs {start:?}");
    assert!((t.theta_rad.to_degrees() - start[2]).abs() <= 0.5, "{t:?}");
    assert_eq!(t.collisions, 0);
    let log = stop_and_log(bridge);
    assert!(log.contains("asked the simulator for its laser"), "{log}");
}

#[test]
fn a_lost_packet_leaves_its_beams_invalid_and_garbage_between_packets_is_skipped() {
    let prefix = format!("test-sim-laser-lost-{}", std::process::id());
    let (_emulator, address, start, mut stdin, _reports) =
        emulator(&["--sim-laser-packet-readings", "40", "--sim-laser-lose-packet", "2"]);
    writeln!(stdin, "fault arcos garbage on").unwrap();
    let bridge = bridge(&address, &prefix, &[]);
    let got = scans(&prefix, 5, Duration::from_secs(20));
    assert!(got.len() >= 5, "{} scans", got.len());
    let expected = expected_ranges(start);
    // Garbage may also cost a packet now and then: every scan has the lost packet's beams NaN,
    // and the scans whose other packets all came match the world exactly.
    let whole: Vec<&LaserScan> =
        got.iter().filter(|s| s.ranges_m.iter().filter(|r| r.is_nan()).count() == 40).collect();
    assert!(!whole.is_empty(), "no scan with only the lost packet missing");
    for scan in whole {
        assert_beams_match(scan, &expected, 80..120);
    }
    for scan in &got {
        assert!(scan.ranges_m[80..120].iter().all(|r| r.is_nan()));
    }
    drop(stop_and_log(bridge));
}

#[test]
fn a_sweep_of_another_size_is_refused_with_an_error_that_says_why() {
    let prefix = format!("test-sim-laser-size-{}", std::process::id());
    let (_emulator, address, _start, _stdin, _reports) = emulator(&["--sim-laser-readings", "361"]);
    let bridge = bridge(&address, &prefix, &[]);
    let got = scans(&prefix, 1, Duration::from_secs(3));
    assert!(got.is_empty(), "a 361-reading sweep was published");
    let log = stop_and_log(bridge);
    assert!(log.contains("refusing the simulator's laser") && log.contains("361 readings"), "{log}");
    // Said once in the 3 s (at most every 5 s), not once a sweep; and not mistaken for silence.
    assert_eq!(log.matches("refusing the simulator's laser").count(), 1, "{log}");
    assert!(!log.contains("sent no laser sweep"), "{log}");
}

#[test]
fn demo_drives_a_simulators_robot_with_the_bridge_and_controller_alone() {
    let (_emulator, address, start, mut stdin, reports) = emulator(&[]);
    let dir = tempfile::tempdir().unwrap();
    // Placed half a metre ahead of where the simulator has the robot.
    let heading = start[2].to_radians();
    let placed = [start[0] + 0.5 * heading.cos(), start[1] + 0.5 * heading.sin(), start[2]];
    let out = mmae()
        .args(["demo", "--mobilesim", &address, "--duration", "6", "--json", "--start"])
        .arg(format!("{},{},{}", placed[0], placed[1], placed[2]))
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}{stderr}");
    let summary: Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(summary["source"], "mobilesim", "{summary}");
    assert_eq!(summary["collided"], false, "{summary}");
    let (duration, distance) = (summary["duration_s"].as_f64().unwrap(), summary["distance_m"].as_f64().unwrap());
    assert!(duration >= 6.0, "{summary}");
    assert!(distance > 0.5, "the robot hardly moved: {summary}");
    assert!((summary["mean_speed_mps"].as_f64().unwrap() - distance / duration).abs() < 1e-9);
    // The simulator's laser, about 10 sweeps a second, was all the controller had.
    assert!(summary["scans"].as_u64().unwrap() >= 40, "{summary}");
    assert!(summary["commands"].as_u64().unwrap() >= 40, "{summary}");
    assert!(!dir.path().join("logs/laser-driver.log").exists());
    assert!(dir.path().join("trajectory.png").exists());
    let bridge_log = std::fs::read_to_string(dir.path().join("logs/motor-bridge.log")).unwrap();
    assert!(bridge_log.contains("placing the simulated robot"), "{bridge_log}");
    // The emulator was placed where asked and drove about as far as the demo says (the demo
    // counts from the first move, the emulator from its start).
    writeln!(stdin, "status").unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let seen: Vec<Value> = reports.try_iter().collect();
    let place = seen.iter().find(|r| r["event"] == "placed").expect("a SIM_SET_POSE");
    assert!((place["pose"][0].as_f64().unwrap() - placed[0]).abs() < 2e-3, "{place}");
    // The last status is the one just asked for.
    let driven = seen.iter().rev().find(|r| r["type"] == "status").unwrap()["distance_m"].as_f64().unwrap();
    assert!(driven >= distance - 0.05 && driven < distance + 0.6, "emulator {driven} m, demo {distance} m");
}

#[test]
fn demo_counts_a_simulated_robot_pushing_against_a_wall_as_a_collision() {
    let (_emulator, address, start, _stdin, _reports) = emulator(&[]);
    // Placed 0.1 m from the wall on its left, nearer than half its width: the first move is
    // blocked, the emulated firmware reports stall and bumpers, the bridge a contact.
    let world = World::resolve("short").unwrap();
    let pose = Pose::from_degrees(start[0], start[1], start[2]);
    let left = glam::DVec2::from_angle(pose.theta + std::f64::consts::FRAC_PI_2);
    let wall = mmae_sim::laser::cast_ray(&world.grid, pose.position(), left, 10.0);
    let at = pose.position() + left * (wall - 0.1);
    let dir = tempfile::tempdir().unwrap();
    let out = mmae()
        .args(["demo", "--mobilesim", &address, "--duration", "20", "--json", "--start"])
        .arg(format!("{},{},{}", at.x, at.y, start[2]))
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    let summary: Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(summary["collided"], true, "{summary}");
    assert!(summary["duration_s"].as_f64().unwrap() < 5.0, "{summary}");
}
