//! The `mmae` binary as a user runs it: each test in its own temporary folder.

use std::path::Path;
use std::process::{Command, Output};

fn mmae(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mmae")).args(args).current_dir(dir).output().expect("mmae runs")
}

fn ok(args: &[&str], dir: &Path) -> String {
    let out = mmae(args, dir);
    assert!(out.status.success(), "mmae {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn worlds_lists_the_builtin_corridors() {
    let dir = tempfile::tempdir().unwrap();
    let out = ok(&["worlds"], dir.path());
    for name in ["endless", "short", "long", "curved"] {
        assert!(out.contains(name), "{out}");
    }
}

#[test]
fn record_is_deterministic_and_prints_frames_per_second() {
    let dir = tempfile::tempdir().unwrap();
    let args = |out: &'static str| vec!["record", "--world", "short", "--duration", "60", "--seed", "7", "--out", out];
    let text = ok(&args("a.mmds"), dir.path());
    assert!(text.contains("recorded 600 frames") && text.contains("frames/s"), "{text}");
    ok(&args("b.mmds"), dir.path());
    let a = std::fs::read(dir.path().join("a.mmds")).unwrap();
    assert_eq!(a, std::fs::read(dir.path().join("b.mmds")).unwrap());
    assert!(!dir.path().join("a.mmds.partial").exists());
}

/// The shipped SMAE drives a recording while the reactive demonstrator labels it (DAgger).
#[test]
fn record_with_a_learner_says_who_drove_and_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let smae = concat!(env!("CARGO_MANIFEST_DIR"), "/../weights/shipped/smae.mmae");
    let args = |out: &'static str| {
        vec!["record", "--world", "short", "--duration", "30", "--demonstrator", "reactive", "--learner", smae]
            .into_iter()
            .chain(["--out", out])
            .collect::<Vec<_>>()
    };
    let text = ok(&args("a.mmds"), dir.path());
    assert!(text.contains("recorded 300 frames") && text.contains("learner drove"), "{text}");
    ok(&args("b.mmds"), dir.path());
    let a = std::fs::read(dir.path().join("a.mmds")).unwrap();
    assert_eq!(a, std::fs::read(dir.path().join("b.mmds")).unwrap());
    // Only the reactive demonstrator can label states it did not drive into.
    let out = mmae(&["record", "--world", "short", "--learner", smae, "--out", "c.mmds"], dir.path());
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--learner needs --demonstrator reactive"));
    // A damaged weights file is refused by name, and neither refusal leaves a file behind.
    std::fs::write(dir.path().join("junk.mmae"), b"not a model").unwrap();
    let out = mmae(
        &["record", "--world", "short", "--demonstrator", "reactive", "--learner", "junk.mmae", "--out", "d.mmds"],
        dir.path(),
    );
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("junk.mmae"), "{}", String::from_utf8_lossy(&out.stderr));
    for name in ["c.mmds", "c.mmds.partial", "d.mmds", "d.mmds.partial"] {
        assert!(!dir.path().join(name).exists(), "{name} left behind");
    }
}

#[test]
fn inspect_reports_truncation_and_keeps_the_frames_before_it() {
    let dir = tempfile::tempdir().unwrap();
    ok(&["record", "--world", "endless", "--duration", "10", "--out", "d.mmds"], dir.path());
    let path = dir.path().join("d.mmds");
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 100]).unwrap();
    let text = ok(&["inspect", "d.mmds"], dir.path());
    assert!(text.contains("frames      99 "), "{text}");
    assert!(text.contains("DAMAGED") && text.contains("frame 99"), "{text}");
}

#[test]
fn render_draws_a_recorded_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    ok(&["record", "--world", "short", "--duration", "30", "--out", "s.mmds", "--trajectory", "t.csv"], dir.path());
    let text = ok(&["render", "--world", "short", "--trajectory", "t.csv", "--out", "run.png"], dir.path());
    assert!(text.contains("300 trajectory points"), "{text}");
    let png = std::fs::read(dir.path().join("run.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn npy_round_trip_through_the_tool() {
    let dir = tempfile::tempdir().unwrap();
    ok(&["record", "--world", "short", "--duration", "5", "--out", "s.mmds"], dir.path());
    ok(&["npy", "export", "--data", "s.mmds", "--laser", "l.npy", "--commands", "c.npy"], dir.path());
    ok(
        &["npy", "import", "--laser", "l.npy", "--commands", "c.npy", "--out", "back.mmds", "--world", "short"],
        dir.path(),
    );
    let text = ok(&["inspect", "back.mmds"], dir.path());
    assert!(text.contains("frames      50 ") && text.contains("integrity   ok"), "{text}");
}

#[test]
fn generated_world_can_be_recorded_in() {
    let dir = tempfile::tempdir().unwrap();
    let text = ok(&["worlds", "generate", "--seed", "4", "--out", "w"], dir.path());
    assert!(text.contains("10 starting poses"), "{text}");
    let text = ok(&["record", "--world", "w/world.yaml", "--duration", "30", "--out", "g.mmds"], dir.path());
    assert!(text.contains("general demonstrator"), "{text}");
}

#[test]
fn bad_input_gives_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = mmae(&["record", "--world", "atlantis", "--out", "x.mmds"], dir.path());
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown world 'atlantis'"), "{err}");
    std::fs::write(dir.path().join("junk.mmds"), b"not a data set").unwrap();
    let out = mmae(&["inspect", "junk.mmds"], dir.path());
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("junk.mmds"));
}

#[test]
fn train_inspect_and_eval_offline_a_tiny_model() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    ok(&["record", "--world", "endless", "--duration", "60", "--seed", "1", "--out", "e.mmds"], p);
    ok(&["record", "--world", "short", "--duration", "60", "--seed", "2", "--out", "s.mmds"], p);
    let tiny = "[laser_rbm]\nhidden = 16\nmax_epochs = 1\n[laser_rbm.pcd]\nchains = 10\nbatch_size = 10\n\
                [command_rbm]\nhidden = 4\nmax_epochs = 1\n[command_rbm.pcd]\nchains = 10\nbatch_size = 10\n\
                [joint_rbm]\nhidden = 12\nmax_epochs = 1\n[joint_rbm.pcd]\nchains = 10\nbatch_size = 10\n\
                [finetune]\nmax_epochs = 2\nbatch_size = 10\n";
    std::fs::write(p.join("tiny.toml"), tiny).unwrap();
    let text = ok(
        &[
            "train",
            "--pretrain-data",
            "e.mmds",
            "--finetune-data",
            "s.mmds",
            "--out",
            "t",
            "--config",
            "tiny.toml",
            "--seed",
            "5",
        ],
        p,
    );
    assert!(text.contains("smae-frame-dropout") && text.contains("validation command error"), "{text}");
    for f in ["t/mmae.mmae", "t/smae.mmae", "t/smae-frame-dropout.mmae", "t/report.json", "t/loss_curves.png"] {
        assert!(p.join(f).exists(), "{f} missing");
    }
    // The summary of the model just trained: its kind, the input of the paper and the hidden
    // sizes of tiny.toml (laser 16, command 4, joint 16 + 4 -> 12), and the validation errors
    // the training recorded. (The first line names the file, so "mmae" alone proves nothing.)
    let text = ok(&["inspect", "t/mmae.mmae"], p);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[..2], ["weights file t/mmae.mmae", "MMAE model (standard)"], "{text}");
    for needle in
        ["input: 5 frames x 181 beams (905 laser values, 10 command values)", "905 -> 16", "10 -> 4", "20 -> 12"]
    {
        assert!(text.contains(needle), "{needle:?} missing from\n{text}");
    }
    assert!(text.contains("validation errors") && !text.contains("validation errors: none recorded"), "{text}");
    let text =
        ok(&["eval-offline", "--weights", "t/mmae.mmae", "--weights", "t/smae.mmae", "--data", "s.mmds", "--json"], p);
    let v: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    let modes: Vec<&str> = v["results"].as_array().unwrap().iter().map(|r| r["mode"].as_str().unwrap()).collect();
    assert_eq!(modes, ["MMAE-ZCI", "MMAE-PGCI", "SMAE"]);
    assert!(p.join("eval-offline.png").exists());
    // The default config prints and parses back.
    let config = ok(&["train", "--print-config"], p);
    assert!(config.contains("[laser_rbm.pcd]") && config.contains("hidden = 1358"), "{config}");
}

#[test]
fn calibrate_prints_a_confidence_threshold_for_the_shipped_smae() {
    let dir = tempfile::tempdir().unwrap();
    ok(&["record", "--world", "short", "--duration", "30", "--seed", "4", "--out", "s.mmds"], dir.path());
    let weights = concat!(env!("CARGO_MANIFEST_DIR"), "/../weights/shipped/smae.mmae");
    let text = ok(&["calibrate", "--weights", weights, "--data", "s.mmds", "--validation-fraction", "1"], dir.path());
    let line = text.lines().find(|l| l.starts_with("confidence_threshold = ")).expect(&text);
    let t: f32 = line["confidence_threshold = ".len()..].parse().unwrap();
    assert!(t > 0.0 && t.is_finite(), "{text}");
}

/// A 6 m x 3 m room of points 100 mm apart with a door, a RobotHome and a ForbiddenLine.
fn room_map() -> String {
    let mut points = Vec::new();
    for x in (-3000..=3000).step_by(100) {
        points.push((x, -1500));
        if !(1000..=1800).contains(&x) {
            points.push((x, 1500));
        }
    }
    for y in (-1400..=1400).step_by(100) {
        points.push((-3000, y));
    }
    let mut text =
        format!("2D-Map\nNumPoints: {}\nNumLines: 1\nResolution: 100\nLinesAreSorted: false\n", points.len());
    text += "Cairn: RobotHome -2000 -800 0 \"\" ICON \"home\"\n";
    text += "Cairn: ForbiddenLine 0 0 0 \"\" ICON \"keep out\" 0 -1500 0 1500\n";
    text += "LINES\n3000 -1500 3000 1500\nDATA\n";
    for (x, y) in points {
        text += &format!("{x} {y}\n");
    }
    text
}

#[test]
fn aria_map_worlds_are_shown_converted_and_driven_in() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    std::fs::write(p.join("room.map"), room_map()).unwrap();
    let text = ok(&["worlds", "show", "room.map"], p);
    assert!(text.contains("ARIA map    2D-Map, Resolution 100 mm"), "{text}");
    assert!(text.contains("1 forbidden") && text.contains("-2.000,-0.800,0.0"), "{text}");
    let text = ok(&["worlds", "show", "room.map", "--resolution", "0.1"], p);
    assert!(text.contains("cells at 0.1000 m"), "{text}");

    let text = ok(&["worlds", "convert", "room.map", "--out", "room.yaml"], p);
    assert!(text.contains("left out 1 ForbiddenLine"), "{text}");
    assert!(std::fs::read(p.join("room.pgm")).unwrap().starts_with(b"P5"));
    let yaml_world = ok(&["worlds", "show", "room.yaml"], p);
    assert!(yaml_world.contains("start poses 1"), "{yaml_world}");

    ok(&["worlds", "convert", "room.yaml", "--out", "back.map"], p);
    let text = ok(&["worlds", "show", "back.map"], p);
    assert!(text.contains("-2.000,-0.800,0.0"), "{text}");
    ok(&["worlds", "convert", "curved", "--out", "curved.map"], p);
    assert!(std::fs::read_to_string(p.join("curved.map")).unwrap().starts_with("2D-Map\n"));

    let text =
        ok(&["record", "--world", "room.map", "--demonstrator", "reactive", "--duration", "30", "--out", "r.mmds"], p);
    assert!(text.contains("recorded 300 frames"), "{text}");

    std::fs::write(p.join("bad.map"), "2D-Map\nDATA\n1 2\n3 four\n").unwrap();
    let out = mmae(&["worlds", "show", "bad.map"], p);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.map:4") && err.contains("DATA point"), "{err}");
    let out = mmae(&["worlds", "convert", "room.map", "--out", "room.txt"], p);
    assert!(String::from_utf8_lossy(&out.stderr).contains(".yaml (map_server) or .map (ARIA)"));
}

#[test]
fn building_world_is_generated_and_driven_in() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    let text = ok(&["worlds", "generate", "--style", "building", "--seed", "3", "--out", "b"], p);
    assert!(text.contains("building:") && text.contains("10 starting poses"), "{text}");
    assert!(p.join("b/world.png").is_file() && p.join("b/world.poses").is_file());
    let again = ok(&["worlds", "generate", "--style", "building", "--seed", "3", "--out", "c"], p);
    assert_eq!(std::fs::read(p.join("b/world.png")).unwrap(), std::fs::read(p.join("c/world.png")).unwrap());
    assert_eq!(text.replace("b/", "c/"), again);
    let text = ok(
        &["record", "--world", "b/world.yaml", "--demonstrator", "reactive", "--duration", "30", "--out", "r.mmds"],
        p,
    );
    assert!(text.contains("recorded 300 frames"), "{text}");
    let text = ok(&["worlds", "generate", "--seed", "3", "--out", "n"], p);
    assert!(text.contains("features"), "{text}");
}

/// `mmae bench train` times each PCD update and fine-tuning step, and the same updates written
/// with numpy beside them: their ratios when python3 has numpy, else a note that says why.
#[test]
fn bench_train_times_the_updates_beside_the_numpy_reference_or_says_why_not() {
    let dir = tempfile::tempdir().unwrap();
    let text = ok(&["bench", "train", "--repeats", "1", "--threads", "1", "--rounds", "3", "--json"], dir.path());
    let v: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    for rbm in ["laser", "command", "joint"] {
        assert!(v["pcd_update_ms"][rbm].as_f64().is_some_and(|ms| ms > 0.0), "{v}");
    }
    assert!(v["finetune_step_ms"]["smae"].as_f64().is_some_and(|ms| ms > 0.0), "{v}");
    assert_eq!(v["rounds"], 3);
    match v["reference"]["pcd_update_ms"]["laser"].as_f64() {
        Some(numpy) => {
            assert!(numpy > 0.0, "{v}");
            // The ratio is the median of the three rounds' ratios.
            let mut rounds: Vec<f64> =
                v["pcd_ratio_by_round"]["laser"].as_array().unwrap().iter().map(|r| r.as_f64().unwrap()).collect();
            assert_eq!(rounds.len(), 3, "{v}");
            rounds.sort_by(f64::total_cmp);
            assert_eq!(v["pcd_ratio_to_reference"]["laser"].as_f64(), Some(rounds[1]), "{v}");
        }
        None => {
            let why = v["reference"]["error"].as_str().unwrap_or_default();
            assert!(why.contains("python3") || why.contains("numpy"), "{v}");
        }
    }
    let none = ok(&["bench", "train", "--repeats", "1", "--threads", "1", "--json", "--reference", "none"], dir.path());
    let v: serde_json::Value = serde_json::from_str(none.trim()).unwrap();
    assert!(v["reference"].is_null() && v["pcd_ratio_to_reference"].as_object().is_some_and(|m| m.is_empty()), "{v}");
}
