//! `mmae eval --mcap DIR` as a process: one MCAP log per trial, read back with the `mcap` crate
//! and checked against the same run's `--json` results and `mmae mcap import`.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use foxglove::Decode;
use foxglove::messages::{FrameTransform, LaserScan, PoseInFrame, Quaternion};
use mmae_sim::dataset::Dataset;
use mmae_sim::{BEAMS, Body, Laser, LaserConfig, Pose, World};
use serde_json::Value;

fn mmae(args: &[&str], dir: &Path) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_mmae")).args(args).current_dir(dir).output().expect("mmae runs");
    assert!(out.status.success(), "mmae {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn json(args: &[&str], dir: &Path) -> Value {
    let text = mmae(args, dir);
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"))
}

/// Simulated seconds as the log's nanoseconds.
fn ns(time_s: f64) -> u64 {
    (time_s * 1e9).round() as u64
}

fn yaw(q: &Quaternion) -> f64 {
    2.0 * q.z.atan2(q.w)
}

/// What a trial's log holds.
struct TrialLog {
    /// `/cmd_vel`: log time and message.
    commands: Vec<(u64, Value)>,
    /// `/scan`: log time and message.
    scans: Vec<(u64, LaserScan)>,
    /// `/ground_truth/pose`: log time and pose.
    poses: Vec<(u64, Pose)>,
    /// `/tf` map -> base_link: log time and pose.
    base: Vec<(u64, Pose)>,
    /// `/map` messages.
    maps: usize,
    /// Metadata records by name.
    metadata: BTreeMap<String, BTreeMap<String, String>>,
}

fn read_log(path: &Path) -> TrialLog {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut log = TrialLog {
        commands: Vec::new(),
        scans: Vec::new(),
        poses: Vec::new(),
        base: Vec::new(),
        maps: 0,
        metadata: BTreeMap::new(),
    };
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let m = message.unwrap();
        let t = m.log_time;
        match m.channel.topic.as_str() {
            "/cmd_vel" => {
                assert_eq!(m.channel.schema.as_ref().unwrap().name, "mmae.VelocityCommand");
                log.commands.push((t, serde_json::from_slice(&m.data).unwrap()));
            }
            "/scan" => log.scans.push((t, LaserScan::decode(&m.data[..]).unwrap())),
            "/ground_truth/pose" => {
                let p = PoseInFrame::decode(&m.data[..]).unwrap();
                assert_eq!(p.frame_id, "map");
                let pose = p.pose.unwrap();
                let (position, orientation) = (pose.position.unwrap(), pose.orientation.unwrap());
                log.poses.push((t, Pose::new(position.x, position.y, yaw(&orientation))));
            }
            "/tf" => {
                let tf = FrameTransform::decode(&m.data[..]).unwrap();
                if tf.child_frame_id == "base_link" {
                    assert_eq!(tf.parent_frame_id, "map");
                    let p = tf.translation.unwrap();
                    log.base.push((t, Pose::new(p.x, p.y, yaw(&tf.rotation.unwrap()))));
                }
            }
            "/map" => log.maps += 1,
            _ => {}
        }
    }
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    for index in &summary.metadata_indexes {
        let record = mcap::read::metadata(&bytes, index).unwrap();
        log.metadata.insert(record.name, record.metadata);
    }
    log
}

/// The file names in `dir`, sorted.
fn files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    names
}

/// A JSON value as the metadata writes it: strings bare, everything else as JSON text.
fn text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

#[test]
fn eval_mcap_logs_every_trial_as_the_json_reports_it_and_imports_as_a_data_set() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("two.poses"), "# x,y,theta_degrees\n-5,0,0\n0,0.3,10\n").unwrap();
    let args = [
        "eval",
        "--world",
        "short",
        "--poses",
        "two.poses",
        "--mode",
        "zci",
        "--cap",
        "20",
        "--noise",
        "0.05",
        "--missing",
        "random:0.2",
        "--seed",
        "3",
        "--json",
    ];
    let plain = mmae(&args, dir.path());
    let mut with_logs = args.to_vec();
    with_logs.extend(["--mcap", "logs"]);
    let logged = mmae(&with_logs, dir.path());
    assert_eq!(logged, plain, "logging changes no result");
    let v: Value = serde_json::from_str(&logged).unwrap();
    let trials = v["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 2);

    let logs = dir.path().join("logs");
    assert_eq!(files(&logs), ["short-zci-pose1.mcap", "short-zci-pose2.mcap"], "one file per trial, no .partial");
    for (k, trial) in trials.iter().enumerate() {
        let path = logs.join(format!("short-zci-pose{}.mcap", k + 1));
        let log = read_log(&path);
        let time_s = trial["time_s"].as_f64().unwrap();
        let ticks = (time_s / 0.1).round() as usize;
        assert!(ticks > 50, "trial {k} lasted {time_s} s");

        // One command per control tick, on the trial's simulated time.
        assert_eq!(log.commands.len(), ticks, "trial {k}");
        for (i, (t, c)) in log.commands.iter().enumerate() {
            assert_eq!(*t, ns(i as f64 * 0.1), "trial {k} command {i}");
            assert_eq!(c["stamp_s"].as_f64().unwrap(), i as f64 * 0.1);
            assert!(c["linear_mps"].as_f64().unwrap().is_finite() && c["angular_rps"].as_f64().is_some());
        }
        assert!(log.commands.windows(2).all(|w| w[0].0 < w[1].0));

        // The true pose every tick and at the end: from the start pose, along the driven path.
        assert_eq!(log.poses.len(), ticks + 1);
        assert_eq!(log.base.len(), ticks + 1);
        let start = &trial["pose"];
        let p0 = log.poses[0].1;
        assert_eq!((log.poses[0].0, p0.x, p0.y), (0, start[0].as_f64().unwrap(), start[1].as_f64().unwrap()));
        assert!((p0.theta.to_degrees() - start[2].as_f64().unwrap()).abs() < 1e-9);
        assert_eq!(log.poses.last().unwrap().0, ns(time_s), "the final pose at the trial's end");
        for (i, ((t, p), (tb, b))) in log.poses.iter().zip(&log.base).enumerate() {
            assert_eq!((t, p.x, p.y), (tb, b.x, b.y), "pose {i}: /tf and /ground_truth/pose agree");
        }
        let path_m: f64 = log.poses.windows(2).map(|w| w[0].1.position().distance(w[1].1.position())).sum();
        let distance_m = trial["distance_m"].as_f64().unwrap();
        assert!(distance_m > 4.0 && (path_m - distance_m).abs() < 0.01 * distance_m, "{path_m} vs {distance_m}");

        // The scans the controller got, in the laser frame, each at its command's time; a fifth lost.
        assert!(log.scans.len() < ticks * 9 / 10 && log.scans.len() > ticks * 6 / 10, "{} of {ticks}", log.scans.len());
        for (t, scan) in &log.scans {
            assert_eq!(scan.frame_id, "laser");
            assert_eq!(scan.ranges.len(), BEAMS);
            assert!(log.commands.binary_search_by_key(t, |c| c.0).is_ok(), "a scan at {t} ns between ticks");
        }
        assert_eq!(log.maps, 1);

        // The settings and the outcome, as --json reports them.
        let settings = &log.metadata["mmae.trial"];
        for key in ["world", "mode", "weights", "seed", "noise_sigma_m", "cap_s", "missing", "robot", "precision"] {
            assert_eq!(settings[key], text(&v[key]), "mmae.trial {key}");
        }
        assert_eq!((settings["world"].as_str(), settings["mode"].as_str()), ("short", "zci"));
        assert_eq!(settings["cap_s"].parse::<f64>().unwrap(), 20.0);
        assert_eq!(settings["pose"], text(start));
        assert_eq!(settings["pose_number"], (k + 1).to_string());
        let outcome = &log.metadata["mmae.outcome"];
        for (key, value) in trial.as_object().unwrap() {
            assert_eq!(outcome[key], text(value), "mmae.outcome {key}");
        }
        assert_eq!(outcome["time_s"].parse::<f64>().unwrap().to_bits(), time_s.to_bits());
        assert_eq!(outcome["steps"], ticks.to_string());
        assert_eq!(outcome["scans"], log.scans.len().to_string());

        // The log imports as a data set with a frame per scan, each with its tick's command.
        let data = dir.path().join(format!("trial{k}.mmds"));
        mmae(&["mcap", "import", path.to_str().unwrap(), "--out", data.to_str().unwrap()], dir.path());
        let dataset = Dataset::read(&data).unwrap();
        assert_eq!(dataset.frames.len(), log.scans.len());
        for (frame, (t, scan)) in dataset.frames.iter().zip(&log.scans) {
            let ranges: Vec<f32> = scan.ranges.iter().map(|&r| r as f32).collect();
            assert_eq!(&frame.ranges_m[..], &ranges[..]);
            let command = &log.commands[log.commands.binary_search_by_key(t, |c| c.0).unwrap()].1;
            assert_eq!(frame.stamp_s, command["stamp_s"].as_f64().unwrap());
            assert_eq!(frame.linear_mps, command["linear_mps"].as_f64().unwrap() as f32);
            assert_eq!(frame.angular_rps, command["angular_rps"].as_f64().unwrap() as f32);
        }
    }
}

#[test]
fn eval_mcap_logs_the_scans_the_controller_core_got_and_a_start_in_a_wall() {
    let dir = tempfile::tempdir().unwrap();
    // A pose in the corridor and one whose footprint touches the side wall.
    std::fs::write(dir.path().join("two.poses"), "-5,0,0\n0,0.9,0\n").unwrap();
    let args = [
        "eval",
        "--world",
        "short",
        "--poses",
        "two.poses",
        "--cap",
        "6",
        "--missing",
        "newest",
        "--missing-in",
        "stream",
        "--dropout-policy",
        "on",
        "--json",
        "--mcap",
        "logs",
    ];
    let v = json(&args, dir.path());
    let logs = dir.path().join("logs");
    assert_eq!(files(&logs), ["short-smae-pose1.mcap", "short-smae-pose2.mcap"]);

    // Every fifth scan is lost on its way (ticks 4, 9, ...): the log has the other four.
    let log = read_log(&logs.join("short-smae-pose1.mcap"));
    assert_eq!(v["trials"][0]["end"], "cap");
    assert_eq!(log.commands.len(), 60);
    let scan_ticks: Vec<u64> = log.scans.iter().map(|(t, _)| (*t as f64 / 1e8).round() as u64).collect();
    assert_eq!(scan_ticks, (0..60).filter(|t| t % 5 != 4).collect::<Vec<_>>());
    // Without noise each is the simulator's scan from the laser on the logged pose.
    let world = World::resolve("short").unwrap();
    let laser = Laser::new(LaserConfig::default());
    for ((t, scan), tick) in log.scans.iter().zip(&scan_ticks) {
        let pose = log.poses[*tick as usize];
        assert_eq!(pose.0, *t);
        let mut want = [0.0f32; BEAMS];
        laser.scan(&world.grid, &Body::P3DX.laser_pose(&pose.1), &mut want);
        let off = scan.ranges.iter().zip(&want).filter(|(a, b)| (**a - f64::from(**b)).abs() > 1e-4).count();
        assert!(off <= 2, "tick {tick}: {off} beams differ");
    }
    assert_eq!(log.metadata["mmae.trial"]["missing"], "newest (stream)");
    assert_eq!(log.metadata["mmae.trial"]["dropout_policy"], "true");

    // A start in a wall: no steps, the map and the pose it stands in, and the outcome.
    let log = read_log(&logs.join("short-smae-pose2.mcap"));
    assert_eq!((log.commands.len(), log.scans.len(), log.poses.len(), log.maps), (0, 0, 1, 1));
    assert_eq!((log.poses[0].1.x, log.poses[0].1.y), (0.0, 0.9));
    let outcome = &log.metadata["mmae.outcome"];
    assert_eq!((outcome["end"].as_str(), outcome["time_s"].as_str()), ("start_in_collision", "0.0"));
    assert_eq!(v["trials"][1]["end"], "start_in_collision");
}

#[test]
fn eval_mcap_is_explained_in_the_help() {
    let dir = tempfile::tempdir().unwrap();
    let help = mmae(&["eval", "--help"], dir.path());
    let flag = &help[help.find("--mcap <DIR>").expect("the flag in --help")..];
    let flag = flag.split_whitespace().collect::<Vec<_>>().join(" ");
    for words in ["<world>-<mode>-pose<N>.mcap", "mmae.trial", "mmae.outcome", "simulated time"] {
        assert!(flag.contains(words), "{words} in {flag}");
    }
}
