//! Teach by driving: scripted teleop drives the emulated robot through the real stack, `mmae
//! record --live` records what the bridge executed, and `mmae train --init` fine-tunes the
//! shipped SMAE on it; the result loads in the engine.

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::Duration;

use mmae_engine::{Engine, EngineConfig, Mode};
use mmae_sim::dataset::Dataset;
use mmae_system_tests::{Stack, StackOptions, binary, workspace_root};

#[test]
fn teleop_record_live_then_fine_tune_the_shipped_smae() {
    let stack = Stack::start("teach", &StackOptions { controller: false, ..StackOptions::default() });
    let dir = stack.dir.path();
    let data = dir.join("robot.mmds");

    let mut recorder = Command::new(binary("mmae"))
        .args(["record", "--live", "--service-prefix", &stack.prefix, "--out"])
        .arg(&data)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = BufReader::new(recorder.stderr.take().unwrap());
    let mut line = String::new();
    while !line.starts_with("recording") {
        line.clear();
        assert!(stderr.read_line(&mut line).unwrap() > 0, "the recorder ended early");
    }
    std::thread::spawn(move || for _ in stderr.lines() {});

    let mut teleop = Command::new(binary("mmae"))
        .args(["teleop", "--service-prefix", &stack.prefix])
        .stdin(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut keys = teleop.stdin.take().unwrap();
    // Drive down the corridor, with a gentle turn each way.
    for (script, seconds) in [("set 0.3 0", 4.0), ("set 0.25 0.15", 1.5), ("set 0.25 -0.15", 1.5), ("set 0.3 0", 3.0)] {
        writeln!(keys, "{script}").unwrap();
        std::thread::sleep(Duration::from_secs_f64(seconds));
    }
    drop(keys);
    assert!(teleop.wait().unwrap().success());
    std::thread::sleep(Duration::from_millis(500));
    // SAFETY: kill sends a signal to our own child.
    unsafe { libc::kill(recorder.id() as i32, libc::SIGINT) };
    let out = recorder.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stdout));

    let status = stack.emulator.last_status().unwrap();
    assert_eq!(status["collisions"], 0, "{}", stack.logs());
    assert!(status["distance_m"].as_f64().unwrap() > 2.0, "the robot was driven: {status}");

    let set = Dataset::read(&data).unwrap();
    assert!(set.frames.len() >= 80, "{} frames", set.frames.len());
    let driving = set.frames.iter().filter(|f| (f.linear_mps - 0.3).abs() < 1e-3 && f.angular_rps == 0.0).count();
    let turning = set.frames.iter().filter(|f| f.angular_rps > 0.1).count();
    assert!(driving >= 20 && turning >= 5, "{driving} frames at 0.3 m/s, {turning} turning");

    // Fine-tune the shipped model a little on the robot's data.
    let config = dir.join("finetune.toml");
    std::fs::write(&config, "[finetune]\nmax_epochs = 1\n").unwrap();
    let shipped = workspace_root().join("weights/shipped/smae.mmae");
    let trained = dir.join("trained");
    let out = Command::new(binary("mmae"))
        .arg("train")
        .arg("--init")
        .arg(&shipped)
        .arg("--finetune-data")
        .arg(&data)
        .arg("--out")
        .arg(&trained)
        .arg("--config")
        .arg(&config)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    let model = trained.join("smae.mmae");
    let mut engine = Engine::load_path(&model, EngineConfig::new(Mode::Smae)).unwrap();
    for frame in set.frames.iter().take(5) {
        engine.push_scan(&frame.ranges_m).unwrap();
    }
    let command = engine.step();
    assert!(command.linear_mps.is_finite() && command.angular_rps.is_finite());
}
