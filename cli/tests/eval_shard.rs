//! `mmae eval --shard K/N` and `mmae eval merge`: the shards of a run, merged, are the run; the
//! lockstep and per-trial runners give the same JSON.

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

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"))
}

#[test]
fn merged_shards_of_eval_are_the_whole_run() {
    let dir = tempfile::tempdir().unwrap();
    let run =
        ["eval", "--world", "curved", "--mode", "pgci", "--cap", "25", "--noise", "0.1", "--missing", "random:0.2"];
    let whole = ok(&[&run[..], &["--json"]].concat(), dir.path());
    let single = ok(&[&run[..], &["--json", "--runner", "single"]].concat(), dir.path());
    assert_eq!(json(&whole), json(&single), "lockstep and per-trial runs agree");
    let mut files = Vec::new();
    for k in ["3/3", "1/3", "2/3"] {
        let text = ok(&[&run[..], &["--json", "--shard", k]].concat(), dir.path());
        let v = json(&text);
        assert_eq!(v["shard"]["count"], 3);
        assert!(v["trials"].as_array().unwrap().iter().all(|t| t["index"].is_u64()), "{v}");
        let file = dir.path().join(format!("shard{}.json", &k[..1]));
        std::fs::write(&file, text).unwrap();
        files.push(file.display().to_string());
    }
    let merged = ok(&["eval", "merge", &files[0], &files[1], &files[2]], dir.path());
    assert_eq!(json(&merged), json(&whole));
    ok(&["eval", "merge", &files[1], &files[2], &files[0], "--out", "merged.json"], dir.path());
    assert_eq!(json(&std::fs::read_to_string(dir.path().join("merged.json")).unwrap()), json(&whole));

    // A shard missing or given twice is named.
    let out = mmae(&["eval", "merge", &files[0], &files[1]], dir.path());
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("is missing"), "{}", String::from_utf8_lossy(&out.stderr));
    let out = mmae(&["eval", "merge", &files[0], &files[0], &files[1]], dir.path());
    assert!(String::from_utf8_lossy(&out.stderr).contains("given twice"));
    assert!(!mmae(&["eval", "--world", "short", "--shard", "4/3"], dir.path()).status.success());
}

#[test]
fn merged_shards_of_eval_paper_are_the_whole_report() {
    let dir = tempfile::tempdir().unwrap();
    let run =
        ["eval", "paper", "--sections", "simple,missing", "--cap", "3", "--long-run-hours", "0", "--max-poses", "2"];
    ok(&[&run[..], &["--out", "whole"]].concat(), dir.path());
    for k in 1..=2 {
        let out = format!("part{k}");
        ok(&[&run[..], &["--out", &out, "--shard", &format!("{k}/2")]].concat(), dir.path());
    }
    let tables = ok(&["eval", "merge", "part2/results.json", "part1/results.json", "--out", "merged"], dir.path());
    let read = |p: &str| std::fs::read_to_string(dir.path().join(p)).unwrap();
    assert_eq!(json(&read("merged/results.json")), json(&read("whole/results.json")));
    // The same tables as the run on one machine.
    let whole = read("whole/README.md");
    let start = whole.find("Cells give").expect("the legend");
    let end = whole.find("## Trajectories").unwrap_or(whole.len());
    assert!(read("merged/README.md").contains(&whole[start..end]), "{}", read("merged/README.md"));
    assert!(tables.contains("## 1. Simple worlds"));
}
