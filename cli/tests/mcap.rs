//! `mmae mcap export`, `mmae mcap import` and `mmae record --live --mcap` as processes, their
//! MCAP files read with the `mcap` crate.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use foxglove::Decode;
use mmae_ipc::{
    ControlMode, GroundTruth, LaserScan, NodeStatus, Odometry, Services, VelocityCommand, monotonic_now_ns,
    open_cmd_vel_executed, open_ground_truth, open_odom, open_scan, open_status,
};
use mmae_sim::dataset::Dataset;
use serde_json::Value;

fn mmae() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mmae"));
    c.current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    c
}

fn run(args: &[&str]) -> String {
    let out = mmae().args(args).output().unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "mmae {args:?} failed:\n{text}");
    text
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every message of `topic`: (log time, payload).
fn messages(bytes: &[u8], topic: &str) -> Vec<(u64, Vec<u8>)> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .map(|m| (m.log_time, m.data.into_owned()))
        .collect()
}

#[test]
fn an_exported_data_set_holds_every_frame_and_imports_back_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("short.mmds");
    let trajectory = dir.path().join("short.csv");
    let out = dir.path().join("short.mcap");
    run(&["record", "--world", "short", "--duration", "40", "--seed", "5", "--noise", "0.02"]
        .into_iter()
        .chain(["--out", s(&data), "--trajectory", s(&trajectory)])
        .collect::<Vec<_>>());
    let text = run(&["mcap", "export", s(&data), "--out", s(&out), "--trajectory", s(&trajectory)]);
    assert!(text.contains("exported 400 frames with the map and 400 poses"), "{text}");

    let dataset = Dataset::read(&data).unwrap();
    let bytes = std::fs::read(&out).unwrap();
    let scans = messages(&bytes, "/scan");
    let commands = messages(&bytes, "/cmd_vel");
    assert_eq!((scans.len(), commands.len()), (dataset.frames.len(), dataset.frames.len()));
    for (i, (frame, ((scan_t, scan), (command_t, command)))) in
        dataset.frames.iter().zip(scans.iter().zip(&commands)).enumerate()
    {
        let scan = foxglove::messages::LaserScan::decode(&scan[..]).unwrap();
        assert_eq!(scan.frame_id, "laser");
        let ranges: Vec<u32> = scan.ranges.iter().map(|&r| (r as f32).to_bits()).collect();
        let want: Vec<u32> = frame.ranges_m.iter().map(|r| r.to_bits()).collect();
        assert_eq!(ranges, want, "frame {i}: ranges");
        let command: Value = serde_json::from_slice(command).unwrap();
        assert_eq!((command["linear_mps"].as_f64().unwrap() as f32).to_bits(), frame.linear_mps.to_bits(), "frame {i}");
        assert_eq!(
            (command["angular_rps"].as_f64().unwrap() as f32).to_bits(),
            frame.angular_rps.to_bits(),
            "frame {i}"
        );
        assert_eq!(command["stamp_s"].as_f64().unwrap().to_bits(), frame.stamp_s.to_bits(), "frame {i}");
        assert_eq!(scan_t, command_t);
        assert!((*scan_t as f64 * 1e-9 - frame.stamp_s).abs() < 1e-6, "frame {i}: logged at its time");
    }
    assert_eq!(messages(&bytes, "/map").len(), 1);
    assert_eq!(messages(&bytes, "/ground_truth/pose").len(), 400);

    let back = dir.path().join("back.mmds");
    let text = run(&["mcap", "import", s(&out), "--out", s(&back)]);
    assert!(text.contains("imported 400 frames") && text.contains("from the mmae export"), "{text}");
    assert_eq!(Dataset::read(&back).unwrap().header, dataset.header);
    assert!(std::fs::read(&back).unwrap() == std::fs::read(&data).unwrap(), "the data set came back byte for byte");
}

#[test]
fn a_live_mcap_recording_imports_to_the_frames_record_live_writes() {
    let prefix = format!("test-record-mcap-{}", std::process::id());
    let services = Services::new(&prefix).unwrap();
    let node = mmae_ipc::create_node(None).unwrap();
    let scans = open_scan(&node, &services).unwrap().publisher().unwrap();
    let commands = open_cmd_vel_executed(&node, &services).unwrap().publisher().unwrap();
    let odom = open_odom(&node, &services).unwrap().publisher().unwrap();
    let status = open_status(&node, &services).unwrap().publisher().unwrap();
    let truth = open_ground_truth(&node, &services).unwrap().publisher().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (data, log) = (dir.path().join("live.mmds"), dir.path().join("live.mcap"));

    let mut child = mmae()
        .args(["record", "--live", "--service-prefix", &prefix, "--out", s(&data), "--mcap", s(&log)])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    while !line.starts_with("recording") {
        line.clear();
        assert!(stderr.read_line(&mut line).unwrap() > 0, "the recorder ended before it started recording");
    }
    assert!(line.contains("live.mmds and") && line.contains("live.mcap"), "{line}");

    let sent = 40;
    for seq in 1..=sent {
        let now = monotonic_now_ns();
        // Every fifth scan goes without a fresh command: the bridge had stopped.
        if seq % 5 != 0 {
            let c = VelocityCommand::new(now, seq, 0.01 * seq as f32, -0.2 + 0.001 * seq as f32, ControlMode::Teleop);
            commands.send(&c).unwrap();
        }
        let mut scan = LaserScan::new_lms200(now + 1_000_000, seq);
        for (i, r) in scan.ranges_m.iter_mut().enumerate() {
            *r = 0.5 + 0.01 * i as f32 + 0.001 * seq as f32;
        }
        scan.ranges_m[45] = f32::INFINITY;
        scan.ranges_m[46] = f32::NAN;
        scan.recount_invalid();
        scans.send(&scan).unwrap();
        let mut o = Odometry::new(now, seq);
        o.x_m = 0.02 * seq as f64;
        odom.send(&o).unwrap();
        let mut t = GroundTruth::new(now, seq, "short");
        t.x_m = 1.0 + 0.02 * seq as f64;
        truth.send(&t).unwrap();
        if seq % 10 == 0 {
            status.send(&NodeStatus::new("controller", 7, 1)).unwrap();
        }
        // 300 ms before scans 5, 15, 25 and 35, which have no command of their own: theirs is stale.
        std::thread::sleep(Duration::from_millis(if seq % 10 == 4 { 300 } else { 30 }));
    }
    std::thread::sleep(Duration::from_millis(300));
    // SAFETY: kill sends a signal to our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let output = child.wait_with_output().unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stdout));

    let recorded = Dataset::read(&data).unwrap();
    assert_eq!(recorded.frames.len(), sent as usize);
    let bytes = std::fs::read(&log).unwrap();
    for (topic, n) in [("/scan", 40), ("/cmd_vel_executed", 32), ("/odom", 40), ("/ground_truth", 40), ("/status", 4)] {
        assert_eq!(messages(&bytes, topic).len(), n, "{topic}");
    }
    assert_eq!(messages(&bytes, "/map").len(), 1, "the ground truth's world is drawn");

    let back = dir.path().join("back.mmds");
    let text = run(&["mcap", "import", s(&log), "--out", s(&back)]);
    assert!(text.contains("scans on /scan [foxglove.LaserScan]"), "{text}");
    assert!(text.contains("commands on /cmd_vel_executed [mmae.VelocityCommand]"), "{text}");
    let imported = Dataset::read(&back).unwrap();
    assert_eq!(imported.frames.len(), recorded.frames.len());
    for (i, (a, b)) in imported.frames.iter().zip(&recorded.frames).enumerate() {
        assert_eq!(a.stamp_s.to_bits(), b.stamp_s.to_bits(), "frame {i}: time");
        assert_eq!((a.linear_mps, a.angular_rps), (b.linear_mps, b.angular_rps), "frame {i}: command");
        assert_eq!(a.ranges_m.map(f32::to_bits), b.ranges_m.map(f32::to_bits), "frame {i}: ranges");
    }
    assert_eq!(recorded.frames[4].ranges_m[45], 10.0, "no return is stored as the maximum range");
    assert_eq!(recorded.frames.iter().filter(|f| f.linear_mps == 0.0).count(), 4, "scans 300 ms after a command");
}

/// CDR (little-endian) of a `sensor_msgs/msg/LaserScan` with an empty frame id.
fn ros2_scan(sec: i32, angle_min: f32, increment: f32, ranges: &[f32]) -> Vec<u8> {
    let mut b = vec![0x00, 0x01, 0x00, 0x00];
    b.extend(sec.to_le_bytes());
    b.extend(0u32.to_le_bytes());
    b.extend(1u32.to_le_bytes()); // frame_id: the NUL alone
    b.extend([0, 0, 0, 0]); // NUL and padding to 16
    let end = angle_min + increment * (ranges.len() - 1) as f32;
    for v in [angle_min, end, increment, 0.0, 0.1, 0.02, 25.0] {
        b.extend(v.to_le_bytes());
    }
    b.extend((ranges.len() as u32).to_le_bytes());
    for r in ranges {
        b.extend(r.to_le_bytes());
    }
    b.extend(0u32.to_le_bytes());
    b
}

fn ros2_twist(linear: f64, angular: f64) -> Vec<u8> {
    let mut b = vec![0x00, 0x01, 0x00, 0x00];
    for v in [linear, 0.0, 0.0, 0.0, 0.0, angular] {
        b.extend(v.to_le_bytes());
    }
    b
}

#[test]
fn a_ros2_bag_is_imported_with_its_topics_found_by_schema() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("corridor_0.mcap");
    let mut writer = mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(&bag).unwrap())).unwrap();
    let scan_schema = writer.add_schema("sensor_msgs/msg/LaserScan", "ros2msg", b"# (definition)").unwrap();
    let twist_schema = writer.add_schema("geometry_msgs/msg/Twist", "ros2msg", b"# (definition)").unwrap();
    let odom_schema = writer.add_schema("nav_msgs/msg/Odometry", "ros2msg", b"# (definition)").unwrap();
    let scan = writer.add_channel(scan_schema, "/base_scan", "cdr", &BTreeMap::new()).unwrap();
    let twist = writer.add_channel(twist_schema, "/cmd_vel", "cdr", &BTreeMap::new()).unwrap();
    let odom = writer.add_channel(odom_schema, "/odom", "cdr", &BTreeMap::new()).unwrap();
    let ms = 1_000_000u64;
    let t0 = 1_700_000_000_000 * ms;
    // A 360-degree scanner at 1 degree from -180: data set beam i is source beam 90 + i.
    let ranges: Vec<f32> = (0..360).map(|j| if j == 100 { f32::NAN } else { 0.01 * j as f32 }).collect();
    let write = |writer: &mut mcap::Writer<_>, channel, time, sequence, data: &[u8]| {
        let header = mcap::records::MessageHeader { channel_id: channel, sequence, log_time: time, publish_time: time };
        writer.write_to_known_channel(&header, data).unwrap();
    };
    for k in 0..20u32 {
        let t = t0 + u64::from(k) * 100 * ms;
        write(&mut writer, odom, t, k, &[0, 1, 0, 0]);
        if k < 15 {
            write(&mut writer, twist, t - 20 * ms, k, &ros2_twist(0.05 * f64::from(k), 0.1));
        }
        write(&mut writer, scan, t, k, &ros2_scan(k as i32, -std::f32::consts::PI, 1f32.to_radians(), &ranges));
    }
    writer.finish().unwrap();
    drop(writer);

    let out = dir.path().join("bag.mmds");
    let text = run(&["mcap", "import", s(&bag), "--out", s(&out)]);
    assert!(text.contains("scans on /base_scan [sensor_msgs/msg/LaserScan]"), "{text}");
    assert!(text.contains("commands on /cmd_vel [geometry_msgs/msg/Twist]"), "{text}");
    assert!(text.contains("3 frames without a command"), "{text}");
    let data = Dataset::read(&out).unwrap();
    assert_eq!(data.frames.len(), 20);
    assert_eq!(data.header.world, "robot");
    assert!((data.header.period_s - 0.1).abs() < 1e-6);
    let f = &data.frames[3];
    assert!((f.stamp_s - 0.3).abs() < 1e-9);
    assert_eq!((f.linear_mps, f.angular_rps), ((0.05f64 * 3.0) as f32, 0.1));
    assert_eq!(f.ranges_m[0], 0.01 * 90.0, "beam -90 degrees");
    assert_eq!(f.ranges_m[10], 10.0, "the NaN beam is the maximum range");
    assert_eq!(f.ranges_m[180], 0.01 * 270.0, "beam +90 degrees");
    assert_eq!(data.frames[16].linear_mps, (0.05f64 * 14.0) as f32, "the last command, 220 ms old");
    assert_eq!(data.frames[17].linear_mps, 0.0, "no command for 320 ms");

    let err = mmae().args(["mcap", "import", s(&bag), "--out", s(&out), "--scan-topic", "/odom"]).output().unwrap();
    assert!(!err.status.success());
    let msg = String::from_utf8_lossy(&err.stderr);
    assert!(msg.contains("/odom [nav_msgs/msg/Odometry cdr] is not a LaserScan topic"), "{msg}");
    let err = mmae().args(["mcap", "import", s(&bag), "--out", s(&out), "--velocity-topic", "/nope"]).output().unwrap();
    assert!(String::from_utf8_lossy(&err.stderr).contains("there is no topic /nope; the topics are: /base_scan"));
}
