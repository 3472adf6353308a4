//! Faults of the running stack: whatever fails, the emulated motors are commanded to zero in
//! time, and the stack drives again once the fault clears.
//!
//! Stop times are measured on CLOCK_MONOTONIC from the moment the test injects the fault to
//! the moment the emulated P3-DX receives the zero command (the emulator's `commanded` event).
//! The budget is 250 ms (the motor bridge's command watchdog, or two controller ticks without
//! a scan) plus [`MARGIN_MS`] for the loops and the scheduler of a shared test machine.

use std::time::Duration;

use iceoryx2::prelude::*;
use mmae_ipc::{Services, node_names, open_status};
use mmae_system_tests::{Stack, StackOptions, binary, now_ns, workspace_root};
use serde_json::Value;

/// Allowance above the 250 ms budget for a bridge loop pass (10 ms), the emulator's loop (1 ms)
/// and scheduling delays of a loaded machine.
const MARGIN_MS: f64 = 60.0;
const BUDGET_MS: f64 = 250.0 + MARGIN_MS;
/// The latest a dazzled scanner can be stopped for, after the fault: the telegram on the line
/// when it came still carries a clean sweep, and each later one starts a telegram interval
/// (106.7 ms at 38400 baud) after the one before and arrives a line time (96.9 ms) after it
/// starts; the second dazzled scan in a row stops the robot.
const DAZZLE_STOP_MS: f64 = 2.0 * 106.7 + 96.9 + MARGIN_MS;

fn commanded(r: &Value) -> bool {
    r["type"] == "event" && r["event"] == "commanded"
}

fn is_stop(r: &Value) -> bool {
    commanded(r) && r["stop"] == true
}

fn is_drive(r: &Value) -> bool {
    commanded(r) && r["linear_mps"].as_f64().unwrap_or(0.0) > 0.0
}

/// Waits until the newest command the motors got moves the robot forward.
fn wait_driving(stack: &Stack, what: &str) {
    let mark = stack.emulator.mark();
    let deadline = std::time::Instant::now() + Duration::from_secs(30);
    loop {
        let reports = stack.emulator.reports();
        let last = reports.iter().rev().find(|r| commanded(r));
        if last.is_some_and(is_drive) && reports.len() > mark {
            return;
        }
        assert!(std::time::Instant::now() < deadline, "{what}: the robot is not driving\n{}", stack.logs());
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Injects a fault with `inject`, returns the milliseconds until the motors got a zero command.
fn stop_latency_ms(stack: &mut Stack, what: &str, inject: impl FnOnce(&mut Stack)) -> f64 {
    wait_driving(stack, what);
    let mark = stack.emulator.mark();
    let t0 = now_ns();
    inject(stack);
    let stop = stack
        .emulator
        .wait_for_after(mark, Duration::from_secs(5), is_stop)
        .unwrap_or_else(|| panic!("{what}: the motors were not stopped\n{}", stack.logs()));
    let ms = (stop["mono_ns"].as_u64().unwrap() as f64 - t0 as f64) / 1e6;
    eprintln!("{what}: motors commanded to zero {ms:.0} ms after the fault");
    ms
}

/// Waits for the robot to be driven again after the fault cleared.
fn recovers(stack: &Stack, what: &str) {
    let mark = stack.emulator.mark();
    stack
        .emulator
        .wait_for_after(mark, Duration::from_secs(30), is_drive)
        .unwrap_or_else(|| panic!("{what}: the stack did not drive again\n{}", stack.logs()));
    let collisions = stack.emulator.reports().iter().filter(|r| r["event"] == "collision").count();
    assert_eq!(collisions, 0, "{what}: the robot collided\n{}", stack.logs());
}

#[test]
fn a_killed_or_hung_controller_stops_the_motors_and_a_restarted_one_drives_again() {
    let mut stack = Stack::start("controller-faults", &StackOptions::default());
    stack.wait_until_driving(Duration::from_secs(30));

    let ms = stop_latency_ms(&mut stack, "kill -9 controller", |s| s.controller.as_mut().unwrap().kill());
    assert!(ms <= BUDGET_MS, "kill -9 controller: {ms:.0} ms");
    stack.controller.as_mut().unwrap().restart().expect("restarting the daemon");
    recovers(&stack, "controller restarted");

    let ms =
        stop_latency_ms(&mut stack, "SIGSTOP controller", |s| s.controller.as_ref().unwrap().signal(libc::SIGSTOP));
    assert!(ms <= BUDGET_MS, "SIGSTOP controller: {ms:.0} ms");
    std::thread::sleep(Duration::from_millis(500));
    stack.controller.as_ref().unwrap().signal(libc::SIGCONT);
    recovers(&stack, "controller continued");
}

#[test]
fn laser_faults_stop_the_motors_and_the_stack_recovers() {
    let mut stack = Stack::start("laser-faults", &StackOptions::default());
    stack.wait_until_driving(Duration::from_secs(30));

    let ms = stop_latency_ms(&mut stack, "kill -9 laser driver", |s| s.laser_driver.kill());
    assert!(ms <= BUDGET_MS, "kill -9 laser driver: {ms:.0} ms\n{}", stack.logs());
    stack.laser_driver.restart().expect("restarting the daemon");
    recovers(&stack, "laser driver restarted");

    let ms = stop_latency_ms(&mut stack, "laser stops answering", |s| s.emulator.command("fault lms silent on"));
    assert!(ms <= BUDGET_MS, "laser silent: {ms:.0} ms");
    stack.emulator.command("fault lms silent off");
    recovers(&stack, "laser answers again");

    // A dazzled sweep is seen when its telegram is in: up to a telegram interval and a line time
    // after the fault; from then on the budget holds.
    let ms = stop_latency_ms(&mut stack, "NaN scans (dazzled laser)", |s| s.emulator.command("fault lms dazzle on"));
    assert!(ms <= DAZZLE_STOP_MS, "NaN scans: {ms:.0} ms");
    stack.emulator.command("fault lms dazzle off");
    recovers(&stack, "laser no longer dazzled");

    let ms = stop_latency_ms(&mut stack, "laser unplugged", |s| s.emulator.command("fault lms hangup"));
    assert!(ms <= BUDGET_MS, "laser unplugged: {ms:.0} ms");
    stack.emulator.command("fault lms plug");
    recovers(&stack, "laser plugged back in");
}

#[test]
fn a_killed_motor_bridge_leaves_the_robot_to_its_firmware_watchdog_and_a_new_one_takes_over() {
    let mut stack = Stack::start("bridge-faults", &StackOptions::default());
    stack.wait_until_driving(Duration::from_secs(30));
    wait_driving(&stack, "before killing the bridge");
    let mark = stack.emulator.mark();
    let t0 = now_ns();
    stack.motor_bridge.kill();
    // Nothing commands zero now: the firmware's own watchdog stops the motors 2 s after the
    // last packet, and the wheels then brake at the firmware's deceleration.
    let engaged = stack
        .emulator
        .wait_for_after(mark, Duration::from_secs(5), |r| r["event"] == "firmware_watchdog")
        .unwrap_or_else(|| panic!("the firmware watchdog did not stop the robot\n{}", stack.logs()));
    let s = (engaged["mono_ns"].as_u64().unwrap() as f64 - t0 as f64) / 1e9;
    eprintln!("kill -9 motor bridge: the firmware watchdog stopped the motors {s:.2} s after the kill");
    assert!(s <= 2.0 + MARGIN_MS / 1e3, "{s:.2} s");
    stack
        .emulator
        .wait_for_after(mark, Duration::from_secs(5), |r| {
            r["type"] == "status" && r["velocity"][0].as_f64() == Some(0.0) && r["velocity"][1].as_f64() == Some(0.0)
        })
        .unwrap_or_else(|| panic!("the wheels did not come to rest\n{}", stack.logs()));
    // The robot is still open from the dead bridge's session; the new one closes and resyncs.
    stack.motor_bridge.restart().expect("restarting the daemon");
    recovers(&stack, "bridge restarted");
}

#[test]
fn serial_garbage_on_both_lines_is_counted_and_skipped() {
    let mut stack = Stack::start("garbage", &StackOptions::default());
    stack.wait_until_driving(Duration::from_secs(30));
    wait_driving(&stack, "before the garbage");
    stack.emulator.command("fault lms garbage on");
    stack.emulator.command("fault arcos garbage on");
    std::thread::sleep(Duration::from_secs(3));
    stack.emulator.command("status");
    let status = stack
        .emulator
        .wait_for_after(stack.emulator.mark().saturating_sub(1), Duration::from_secs(2), |r| {
            r["type"] == "status" && r["lms"]["injected"].as_u64().unwrap_or(0) > 0
        })
        .expect("a status with the injected bytes");
    assert!(status["arcos"]["injected"].as_u64().unwrap() > 0);
    stack.emulator.command("fault lms clear");
    stack.emulator.command("fault arcos clear");
    recovers(&stack, "garbage stopped");
    // Garbage between telegrams costs no scans: the robot kept driving the whole time.
    let driven = stack.emulator.last_status().unwrap()["distance_m"].as_f64().unwrap();
    assert!(driven > 1.0, "{driven} m\n{}", stack.logs());
    // Both drivers counted what they skipped.
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let statuses = open_status(&node, &Services::new(&stack.prefix).unwrap()).unwrap().subscriber().unwrap();
    let mut dropped = std::collections::HashMap::new();
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    while dropped.len() < 2 && std::time::Instant::now() < deadline {
        while let Some(s) = statuses.receive().unwrap() {
            if s.dropped_bytes > 0 {
                dropped.insert(s.node_name().to_owned(), s.dropped_bytes);
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    eprintln!("bytes skipped by the drivers: {dropped:?}");
    for node in [node_names::LASER_DRIVER, node_names::MOTOR_BRIDGE] {
        assert!(dropped.contains_key(node), "{node} reported no dropped bytes: {dropped:?}");
    }
}

/// `mmae soak --faults 20 --seed 1 --json`: twenty faults drawn from the whole set (kills and
/// SIGSTOPs of each daemon, laser stall, dazzle, NaN and future-stamped scans, garbage,
/// hang-ups, TCP drop, cable pull), each stopped within its budget and recovered from; the
/// object has the documented fields and adds up.
#[test]
fn soak_of_twenty_faults_has_no_miss_and_recovers_from_each() {
    let out = tempfile::tempdir().unwrap();
    let run = std::process::Command::new(binary("mmae"))
        .args(["soak", "--faults", "20", "--seed", "1", "--json", "--out"])
        .arg(out.path())
        .current_dir(workspace_root())
        .output()
        .expect("running mmae soak");
    let stderr = String::from_utf8_lossy(&run.stderr);
    let stdout = String::from_utf8_lossy(&run.stdout);
    let records = std::fs::read_to_string(out.path().join("faults.jsonl")).unwrap_or_default();
    assert!(run.status.success(), "mmae soak failed: {}\n{stdout}\n{stderr}\nrecords:\n{records}", run.status);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 1, "one object on standard output: {stdout}");
    let summary: Value = serde_json::from_str(lines[0]).expect("a JSON object");
    let mut keys: Vec<&str> = summary.as_object().unwrap().keys().map(String::as_str).collect();
    keys.sort_unstable();
    assert_eq!(keys, ["by_kind", "faults", "misses", "recoveries", "stop_latency_ms"]);
    assert_eq!(summary["faults"], 20);
    assert_eq!(summary["misses"], 0, "{summary}\n{records}");
    assert_eq!(summary["recoveries"], 20, "{summary}\n{records}");
    let latency = &summary["stop_latency_ms"];
    let (p50, p99, max) =
        (latency["p50"].as_f64().unwrap(), latency["p99"].as_f64().unwrap(), latency["max"].as_f64().unwrap());
    assert!(0.0 < p50 && p50 <= p99 && p99 <= max, "{latency}");
    // Every kind is listed; the kinds drawn add up to the whole.
    let by_kind = summary["by_kind"].as_object().unwrap();
    assert_eq!(by_kind.len(), 14, "{summary}");
    let total: u64 = by_kind.values().map(|k| k["faults"].as_u64().unwrap()).sum();
    assert_eq!(total, 20);
    assert!(by_kind.values().filter(|k| k["faults"].as_u64().unwrap() > 0).count() >= 6, "{summary}");
    for (name, k) in by_kind {
        assert_eq!(k["misses"], 0, "{name}");
        assert_eq!(k["recoveries"], k["faults"], "{name}");
        if k["faults"].as_u64().unwrap() > 0 && name != "serial-garbage" {
            assert!(k["stop_latency_ms"]["p50"].as_f64().unwrap() <= k["stop_latency_ms"]["max"].as_f64().unwrap());
        }
    }
    // One record per fault, each with its stop and recovery.
    let records: Vec<Value> = records.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(records.len(), 20);
    assert!(records.iter().all(|r| r["miss"] == false && r["recovered"] == true), "{records:?}");
}
