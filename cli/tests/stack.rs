//! `mmae emulate` and `mmae demo` as processes.

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};

fn mmae() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mmae"));
    c.current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    c
}

#[test]
fn emulate_reports_its_endpoints_answers_control_lines_and_refuses_nonsense() {
    let out = mmae().args(["emulate", "--world", "short"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nothing to emulate"));

    let mut child = mmae()
        .args(["emulate", "--arcos-tcp", "127.0.0.1:0", "--status-period", "0.2", "--duration", "3"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    writeln!(stdin, "fault lms drop 0.1\nfault arcos melt\nfault arcos garbage on\nstatus\nquit").unwrap();
    let lines: Vec<serde_json::Value> = BufReader::new(child.stdout.take().unwrap())
        .lines()
        .map(|l| serde_json::from_str(&l.unwrap()).unwrap())
        .collect();
    assert!(child.wait().unwrap().success());
    assert_eq!(lines[0]["type"], "ready");
    assert!(lines[0]["arcos_tcp"].as_str().unwrap().starts_with("127.0.0.1:"));
    let replies: Vec<&serde_json::Value> = lines.iter().filter(|l| l["type"] == "reply").collect();
    assert_eq!(replies[0]["ok"], false);
    assert!(replies[0]["error"].as_str().unwrap().contains("no LMS200"), "{}", replies[0]);
    assert!(replies[1]["error"].as_str().unwrap().contains("unknown fault"), "{}", replies[1]);
    assert_eq!(replies[2]["ok"], true);
    assert_eq!(lines.last().unwrap()["reason"], "quit");
    assert!(lines.iter().any(|l| l["type"] == "status" && l["arcos"]["faults"] == true));
}

#[test]
fn demo_drives_the_stack_and_writes_the_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    let out = mmae().args(["demo", "--duration", "5", "--out"]).arg(dir.path()).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("time to collision: more than"), "{stdout}");
    for f in
        ["trajectory.png", "trajectory.csv", "logs/controller.log", "logs/laser-driver.log", "logs/motor-bridge.log"]
    {
        assert!(dir.path().join(f).exists(), "{f} missing");
    }
    let csv = std::fs::read_to_string(dir.path().join("trajectory.csv")).unwrap();
    assert!(csv.lines().count() > 30, "{csv}");
}
