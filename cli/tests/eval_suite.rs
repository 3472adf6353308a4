//! `mmae eval suite` as a user runs it: generated worlds, every mode asked for, short caps.

use std::path::Path;
use std::process::{Command, Output};

fn mmae(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mmae")).args(args).current_dir(dir).output().expect("mmae runs")
}

fn json(args: &[&str], dir: &Path) -> serde_json::Value {
    let out = mmae(args, dir);
    assert!(out.status.success(), "mmae {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("not JSON ({e})"))
}

#[test]
fn a_suite_has_ten_trials_a_world_per_mode_on_evaluation_seeds_and_repeats_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let args = ["eval", "suite", "--worlds", "2", "--seed", "3", "--cap", "3", "--modes", "smae,zci", "--json"];
    let v = json(&args, dir.path());
    assert_eq!(v["style"], "building");
    assert_eq!(v["world_seeds"], serde_json::json!([1_003_000, 1_003_001]));
    assert_eq!(v["seeds_disjoint_from_training"], true);
    assert!(v["seeds_note"].as_str().unwrap().contains("below 1000000"), "{}", v["seeds_note"]);
    for mode in ["smae", "mmae-zci"] {
        let m = &v["modes"][mode];
        assert_eq!(m["trials"], 20, "{mode}: {m}");
        let worlds = m["worlds"].as_array().unwrap();
        assert_eq!(worlds.len(), 2);
        for w in worlds {
            assert_eq!(w["trials"].as_array().unwrap().len(), 10);
        }
        // 3 s is no success by the paper's rule.
        assert_eq!(m["successes"], 0);
        assert_eq!(m["safety_limited_share"], 0.0, "the governor is off by default");
    }
    assert!(v["modes"]["mmae-pgci"].is_null(), "only the modes asked for");
    assert_eq!(json(&args, dir.path()), v, "the same seed gives the same suite");

    // The tables, the JSON and a picture per world and mode.
    let out = dir.path().join("suite");
    let o = mmae(
        &["eval", "suite", "--worlds", "1", "--cap", "2", "--modes", "smae", "--safety", "on", "--out", "suite"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let readme = std::fs::read_to_string(out.join("README.md")).unwrap();
    assert!(
        readme.contains("## SMAE") && readme.contains("safety governor on") && readme.contains("1000000"),
        "{readme}"
    );
    assert!(out.join("results.json").is_file() && out.join("plots/1000000-smae.png").is_file());

    let bad = mmae(&["eval", "suite", "--worlds", "0"], dir.path());
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("--worlds 0"));
}
