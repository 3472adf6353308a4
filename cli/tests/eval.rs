//! `mmae eval` as a user runs it: closed-loop trials with the shipped weights, short caps.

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

fn json(args: &[&str], dir: &Path) -> serde_json::Value {
    let text = ok(args, dir);
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"))
}

#[test]
fn eval_json_has_a_trial_per_pose_and_a_short_cap_never_succeeds() {
    let dir = tempfile::tempdir().unwrap();
    let v = json(&["eval", "--world", "short", "--mode", "zci", "--cap", "20", "--json"], dir.path());
    let trials = v["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 5, "the short corridor's five start poses");
    for t in trials {
        assert_eq!(t["pose"].as_array().unwrap().len(), 3);
        for key in ["time_s", "distance_m", "mean_speed_mps"] {
            assert!(t[key].as_f64().is_some(), "{key} in {t}");
        }
        // The shipped MMAE drives the short corridor without touching a wall.
        assert_eq!(t["collided"], false, "{t}");
        assert_eq!(t["time_s"], 20.0);
        assert!(t["mean_speed_mps"].as_f64().unwrap() > 0.1, "{t}");
        assert_eq!(t["success"], false, "20 s is not more than 60 s: {t}");
    }
    assert_eq!(v["successes"], 0);
    assert_eq!(trials[0]["pose"], serde_json::json!([-5.0, 0.0, 0.0]));
}

#[test]
fn eval_is_deterministic_under_noise_and_random_loss() {
    let dir = tempfile::tempdir().unwrap();
    let args = ["eval", "--world", "curved", "--cap", "15", "--noise", "0.3", "--missing", "random:0.2", "--json"];
    let a = ok(&args, dir.path());
    assert_eq!(a, ok(&args, dir.path()));
    // One thread gives the same as two.
    let mut one = args.to_vec();
    one.extend(["--threads", "1"]);
    assert_eq!(a, ok(&one, dir.path()));
}

#[test]
fn eval_of_a_robot_the_dropout_policy_holds_stopped_is_no_success() {
    // Three of every five scans lost: the window is never acceptable (more than two missing), so
    // the policy never lets the robot start, and it stands for the whole trial.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("one.poses"), "# x,y,theta_degrees\n-5,0,0\n").unwrap();
    let args = [
        "eval",
        "--world",
        "short",
        "--poses",
        "one.poses",
        "--cap",
        "70",
        "--missing",
        "newest3",
        "--missing-in",
        "stream",
        "--dropout-policy",
        "on",
        "--json",
    ];
    let v = json(&args, dir.path());
    let t = &v["trials"][0];
    assert_eq!(v["trials"].as_array().unwrap().len(), 1);
    assert_eq!((t["time_s"].as_f64(), t["collided"].as_bool()), (Some(70.0), Some(false)), "{t}");
    assert_eq!(t["mean_speed_mps"], 0.0);
    assert_eq!(t["success"], false);
    // The same losses without the policy: the engine drives on.
    let without = json(&args[..args.len() - 3].iter().chain(&["--json"]).copied().collect::<Vec<_>>(), dir.path());
    assert!(without["trials"][0]["distance_m"].as_f64().unwrap() > 1.0, "{without}");
}

#[test]
fn eval_window_cases_are_for_the_engine_alone_and_bad_input_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let out = mmae(&["eval", "--world", "short", "--missing", "oldest", "--dropout-policy", "on"], dir.path());
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--missing-in stream"));
    let out = mmae(&["eval", "--world", "short", "--missing", "sideways"], dir.path());
    assert!(String::from_utf8_lossy(&out.stderr).contains("middle3"));
    let out = mmae(&["eval", "--world", "short", "--weights", "nothing.mmae"], dir.path());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nothing.mmae"));
    std::fs::write(dir.path().join("bad.poses"), "1,2\n").unwrap();
    let out = mmae(&["eval", "--world", "short", "--poses", "bad.poses"], dir.path());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.poses:1"));
    let out = mmae(&["eval", "paper", "--sections", "simple,suite", "--shard", "1/2"], dir.path());
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--shard does not cover the suite section"));
    let out = mmae(&["eval", "paper", "--sections", "suite", "--suite-worlds", "0"], dir.path());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--suite-worlds 0"));
}

#[test]
fn eval_prints_a_table_and_draws_the_trajectories() {
    let dir = tempfile::tempdir().unwrap();
    let text = ok(&["eval", "--world", "long", "--cap", "5", "--out", "plots"], dir.path());
    assert!(text.contains("| pose") && text.contains("successes: 0 of 5"), "{text}");
    let png = std::fs::read(dir.path().join("plots/long-smae.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn eval_paper_writes_the_report_with_tables_plots_and_json() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("no-worlds")).unwrap();
    let args = [
        "eval",
        "paper",
        "--out",
        "rep",
        "--worlds",
        "no-worlds",
        "--cap",
        "3",
        "--long-run-hours",
        "0.002",
        "--max-poses",
        "1",
        "--sections",
        "simple,complex,noise,missing,levers,suite",
        "--suite-worlds",
        "2",
    ];
    let text = ok(&args, dir.path());
    let readme = std::fs::read_to_string(dir.path().join("rep/README.md")).unwrap();
    for heading in [
        "## 1. Simple worlds",
        "### Long runs",
        "## 3. Laser noise",
        "## 4. Missing frames",
        "## 6. Evaluation suite",
        "targets",
    ] {
        assert!(readme.contains(heading), "{heading} missing from\n{readme}");
        assert!(text.contains(heading), "{heading} not printed");
    }
    assert!(readme.contains("complex world skipped"), "{readme}");
    assert!(readme.contains("(paper 3)"), "Table 4's PGCI number beside ours");
    assert!(dir.path().join("rep/plots/short-smae.png").exists());
    assert!(dir.path().join("rep/plots/long-run-pgci.png").exists());
    let results = std::fs::read_to_string(dir.path().join("rep/results.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&results).unwrap();
    let groups = v["groups"].as_array().unwrap();
    // Simple 3 worlds x 3 modes + 3 long runs + noise 4 x 3 in the short corridor + missing
    // 6 cases x 3 ways x 4 models + the levers' frame-dropout rows, 6 cases x 4 models (their
    // complex-world rows need the complex world).
    assert_eq!(groups.len(), 9 + 3 + 12 + 72 + 24);
    assert!(readme.contains("## 5. Levers"), "{readme}");
    assert!(groups.iter().all(|g| g["trials"].as_array().unwrap().len() == 1));
    assert!(groups.iter().all(|g| g["successes"] == 0), "a 3 s cap passes nothing");
    // The suite section: two building worlds from evaluation seeds, one pose each, every mode,
    // with its own report beside.
    let suite = &v["suite"];
    assert_eq!(suite["world_seeds"], serde_json::json!([1_000_000, 1_000_001]), "{suite}");
    assert_eq!(suite["seeds_disjoint_from_training"], true);
    for mode in ["mmae-zci", "mmae-pgci", "smae"] {
        assert_eq!(suite["modes"][mode]["worlds"].as_array().map(Vec::len), Some(2), "{mode}");
    }
    assert!(readme.contains("### SMAE") && readme.contains("suite/README.md"), "{readme}");
    assert!(dir.path().join("rep/suite/plots/1000001-mmae-pgci.png").exists());
    // The same results again.
    ok(&args, dir.path());
    assert_eq!(results, std::fs::read_to_string(dir.path().join("rep/results.json")).unwrap());
}

#[test]
fn eval_paper_runs_the_complex_world_from_the_ten_poses() {
    let Some(yaml) =
        mmae_sim::shared_worlds::complex_yaml_for_test("eval_paper_runs_the_complex_world_from_the_ten_poses")
    else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let worlds = yaml.parent().unwrap().to_str().unwrap().to_string();
    let text = ok(&["eval", "paper", "--sections", "complex", "--worlds", &worlds, "--cap", "2"], dir.path());
    assert!(text.contains("Table 2") && text.contains("(paper 6)"), "{text}");
    let poses = std::fs::read_to_string(dir.path().join("report/complex.poses")).unwrap();
    assert_eq!(poses.lines().filter(|l| !l.starts_with('#')).count(), 10);
    // The written poses drive a single evaluation of the same map.
    let v = json(
        &["eval", "--world", yaml.to_str().unwrap(), "--poses", "report/complex.poses", "--cap", "2", "--json"],
        dir.path(),
    );
    assert_eq!(v["trials"].as_array().unwrap().len(), 10);
    assert_eq!(v["trials"][2]["pose"], serde_json::json!([16.0, -14.8, 180.0]));
}

#[test]
fn eval_with_the_confidence_measure_runs_it_and_refuses_a_bad_threshold() {
    let dir = tempfile::tempdir().unwrap();
    let v = json(
        &["eval", "--world", "short", "--mode", "smae", "--cap", "10", "--confidence", "0.0925", "--json"],
        dir.path(),
    );
    assert_eq!(v["confidence_threshold"].as_f64().map(|t| (t * 1e4).round()), Some(925.0), "{v}");
    assert_eq!(v["trials"].as_array().unwrap().len(), 5);
    let out = mmae(&["eval", "--world", "short", "--confidence", "0", "--cap", "1"], dir.path());
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--confidence 0"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn eval_paper_levers_compare_each_lever_with_the_papers_recipe() {
    let Some(yaml) =
        mmae_sim::shared_worlds::complex_yaml_for_test("eval_paper_levers_compare_each_lever_with_the_papers_recipe")
    else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let worlds = yaml.parent().unwrap().to_str().unwrap().to_string();
    // One lever model present (any SMAE serves), the other absent.
    std::fs::create_dir(dir.path().join("levers")).unwrap();
    let paper_smae = Path::new(env!("CARGO_MANIFEST_DIR")).join("../weights/paper-recipe/smae.mmae");
    std::fs::copy(&paper_smae, dir.path().join("levers/smae-general.mmae")).unwrap();
    let args = [
        "eval",
        "paper",
        "--sections",
        "levers",
        "--worlds",
        &worlds,
        "--levers-dir",
        "levers",
        "--cap",
        "3",
        "--max-poses",
        "2",
    ];
    let text = ok(&args, dir.path());
    assert!(text.contains("## 5. Levers"), "{text}");
    for row in [
        "paper's recipe",
        "the general demonstrator in generated worlds",
        "the reactive demonstrator in generated worlds",
        "laser noise up to 1.2 m on 30 % of the training windows (shipped)",
        "laser noise sigma = 1.0 m in the trials, paper's recipe",
        "laser noise sigma = 1.0 m in the trials, shipped",
        "confidence measure (threshold 0.",
        "actuator dynamics in the trials, shipped",
        "frame-dropout model: the paper's missing-frame cases, shipped",
    ] {
        assert!(text.contains(row), "no row '{row}' in\n{text}");
    }
    let readme = std::fs::read_to_string(dir.path().join("report/README.md")).unwrap();
    for absent in ["smae-dynamics.mmae is absent", "smae-reactive.mmae is absent"] {
        assert!(readme.contains(absent), "the skipped lever is named: {readme}");
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report/results.json")).unwrap()).unwrap();
    let levers: Vec<&serde_json::Value> =
        v["groups"].as_array().unwrap().iter().filter(|g| g["section"] == "levers").collect();
    // Complex world: paper 3 + general 1 + reactive MMAE 2 (its SMAE absent) + shipped 1 +
    // confidence 2 + dynamics 2 + sigma 1.0 m 3 (paper) + 1 (shipped) = 15; missing frames: 6
    // cases x 4 models.
    assert_eq!(levers.len(), 15 + 24);
    assert_eq!(levers.iter().filter(|g| g["noise_sigma_m"] == 1.0).count(), 4);
    let confident: Vec<f64> = levers.iter().filter_map(|g| g["confidence_threshold"].as_f64()).collect();
    assert_eq!(confident.len(), 2);
    assert!(confident.iter().all(|t| *t > 0.0 && *t < 1.0), "{confident:?}");
    assert_eq!(levers.iter().filter(|g| g["dynamics"] == true).count(), 2);
    assert!(levers.iter().all(|g| g["trials"][0]["turn_reversals_per_min"].as_f64().is_some()));
}
