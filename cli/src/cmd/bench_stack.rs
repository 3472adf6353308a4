//! `mmae bench stack`: the frame schedule and the latencies of the running stack, on the real
//! clock, against the emulator's truth.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use iceoryx2::prelude::*;
use mmae_engine::{Engine, EngineConfig, Mode};
use mmae_ipc::{Services, monotonic_now_ns, open_cmd_vel, open_scan};
use serde_json::json;

use crate::stack::{LmsBaud, LmsOutput, Programs, Stack, StackOptions};

/// Runs the emulator, laser driver, controller and motor bridge (short corridor, shipped SMAE)
/// and measures from a subscriber beside them, after a few seconds of warm-up:
///
/// - scans_per_s: scans the laser driver published per second;
/// - frames_used, frames_missing: commands the controller computed from a scan and from a
///   missing frame (no scan by the frame deadline);
/// - frame_spacing_ms: time between the stamps of the scans of consecutive commands (the
///   frames the network sees; 88-120 ms at any scan rate);
/// - scan_to_command_us: from the driver's publication of a scan to the publication of the
///   command computed from it (engine_step_us is the engine's step alone, measured here);
/// - sweep_to_command_ms: from the sweep's true measurement time (the emulator's) to that
///   command, the scan's time on the line included;
/// - stamp_error_ms: the driver's scan stamp against the sweep's true measurement time.
///
/// Medians, 99th percentiles and maxima; --json prints one object.
#[derive(Debug, clap::Args)]
pub struct BenchStackArgs {
    /// Seconds to measure (after a few seconds of warm-up).
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Weights of the controller (SMAE).
    #[arg(long, default_value = "weights/shipped/smae.mmae")]
    weights: PathBuf,
    /// The LMS200's line rate.
    #[arg(long, value_enum, default_value = "38400")]
    lms_baud: LmsBaud,
    /// When the emulated LMS200 starts a telegram.
    #[arg(long, value_enum, default_value = "next-sweep")]
    lms_output: LmsOutput,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// Median, 99th percentile and maximum of `v`.
fn summary(v: &mut [f64]) -> (f64, f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.99), v[v.len() - 1])
}

/// What the bench saw of one scan: its stamp and when it was received here.
struct SeenScan {
    stamp_ns: u64,
    received_ns: u64,
}

/// The engine's step on the same weights, in-process: median and 99th percentile, µs.
fn engine_step_us(weights: &PathBuf) -> Result<(f64, f64)> {
    let mut engine = Engine::load_path(weights, EngineConfig::new(Mode::Smae))
        .with_context(|| format!("loading {}", weights.display()))?;
    let scan = [3.0f32; mmae_ipc::LaserScan::BEAMS];
    let mut times = Vec::with_capacity(300);
    for i in 0..320 {
        let _ = engine.push_scan(&scan);
        let t = Instant::now();
        std::hint::black_box(engine.step());
        if i >= 20 {
            times.push(t.elapsed().as_secs_f64() * 1e6);
        }
    }
    let (p50, p99, _) = summary(&mut times);
    Ok((p50, p99))
}

pub fn run(args: BenchStackArgs) -> Result<()> {
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        bail!("--seconds must be positive, got {}", args.seconds);
    }
    if !args.weights.exists() {
        bail!("the weights {} do not exist (run from the repository root, or give --weights)", args.weights.display());
    }
    let engine = engine_step_us(&args.weights)?;
    let logs = std::env::temp_dir().join(format!("mmae-bench-stack-{}", std::process::id()));
    // The logs stay when the bench fails, for a look; they go when it succeeds.
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let prefix = format!("bench-stack-{}", std::process::id());
    let options = StackOptions {
        mode: "smae".into(),
        weights: args.weights.clone(),
        lms_baud: args.lms_baud.bits_per_second(),
        lms_output: args.lms_output.timing().name().into(),
        status_period_s: 1.0,
        prefix: prefix.clone(),
        logs: Some(logs.clone()),
        ..StackOptions::default()
    };
    let mut stack = Stack::launch(&Programs::this_executable()?, &options)?;
    let reports = stack.emulator.reports.take_channel();

    let services = Services::new(&prefix)?;
    let node = mmae_ipc::create_node(None)?;
    let scans = open_scan(&node, &services)?.subscriber()?;
    let commands = open_cmd_vel(&node, &services)?.subscriber()?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("creating the WaitSet: {e:?}"))?;
    let _scan_guard = waitset.attach_notification(&scans).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let _command_guard = waitset.attach_notification(&commands).map_err(|e| anyhow::anyhow!("{e:?}"))?;

    let warm_up = Duration::from_secs(6);
    let started = Instant::now();
    let total = warm_up + Duration::from_secs_f64(args.seconds);
    if !args.json {
        eprintln!(
            "measuring the stack for {:.0} s (after {} s of warm-up), LMS200 at {} baud, {}...",
            args.seconds,
            warm_up.as_secs(),
            args.lms_baud.bits_per_second(),
            args.lms_output.timing()
        );
    }
    let mut seen_scans: Vec<SeenScan> = Vec::new();
    let mut truths_ns: Vec<u64> = Vec::new();
    // (command, when received here)
    let mut seen_commands: Vec<(mmae_ipc::VelocityCommand, u64)> = Vec::new();
    let mut measuring_from_ns = None;
    while started.elapsed() < total {
        waitset
            .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, Duration::from_millis(50))
            .map_err(|e| anyhow::anyhow!("waiting: {e:?}"))?;
        let now = monotonic_now_ns();
        let _ = scans.take_events();
        let _ = commands.take_events();
        let measuring = started.elapsed() >= warm_up;
        if measuring && measuring_from_ns.is_none() {
            measuring_from_ns = Some(now);
        }
        while let Some(scan) = scans.receive()? {
            if measuring {
                seen_scans.push(SeenScan { stamp_ns: scan.stamp_ns, received_ns: now });
            }
        }
        while let Some(c) = commands.receive()? {
            if measuring {
                seen_commands.push((*c, now));
            }
        }
        while let Ok(report) = reports.try_recv() {
            if report["event"] == "scan"
                && let Some(t) = report["measured_mono_ns"].as_u64()
            {
                truths_ns.push(t);
            }
        }
        if let Some((name, status)) = stack.first_exited() {
            bail!("{name} exited ({status}) during the measurement; its log is in {}", logs.display());
        }
    }
    let span_s = measuring_from_ns.map_or(0.0, |t0| (monotonic_now_ns() - t0) as f64 / 1e9);
    if seen_commands.len() < 10 || seen_scans.len() < 10 {
        bail!(
            "only {} scans and {} commands in {span_s:.0} s; is the stack running?",
            seen_scans.len(),
            seen_commands.len()
        );
    }
    truths_ns.sort_unstable();
    // The sweep a stamp belongs to: the nearest true measurement time.
    let truth_of = |stamp: u64| -> Option<u64> {
        let i = truths_ns.partition_point(|&t| t < stamp);
        [i.checked_sub(1), Some(i)]
            .into_iter()
            .flatten()
            .filter_map(|j| truths_ns.get(j).copied())
            .min_by_key(|&t| t.abs_diff(stamp))
    };
    let scan_received = |stamp: u64| seen_scans.iter().find(|s| s.stamp_ns == stamp).map(|s| s.received_ns);

    let mut stamp_error_ms: Vec<f64> =
        seen_scans.iter().filter_map(|s| truth_of(s.stamp_ns).map(|t| t.abs_diff(s.stamp_ns) as f64 / 1e6)).collect();
    let driving: Vec<&(mmae_ipc::VelocityCommand, u64)> =
        seen_commands.iter().filter(|(c, _)| c.flags & mmae_ipc::cmd_flags::STOP == 0).collect();
    let frames_missing = driving.iter().filter(|(c, _)| c.input_stamp_ns == 0).count();
    let frames_used = driving.len() - frames_missing;
    let mut frame_spacing_ms: Vec<f64> = driving
        .windows(2)
        .filter(|w| w[0].0.input_stamp_ns != 0 && w[1].0.input_stamp_ns != 0 && w[1].0.seq == w[0].0.seq + 1)
        .map(|w| (w[1].0.input_stamp_ns as f64 - w[0].0.input_stamp_ns as f64) / 1e6)
        .collect();
    let mut scan_to_command_us = Vec::new();
    let mut sweep_to_command_ms = Vec::new();
    for (c, received) in driving.iter().filter(|(c, _)| c.input_stamp_ns != 0) {
        if let Some(scan_at) = scan_received(c.input_stamp_ns) {
            scan_to_command_us.push(received.saturating_sub(scan_at) as f64 / 1e3);
        }
        if let Some(t) = truth_of(c.input_stamp_ns) {
            sweep_to_command_ms.push(received.saturating_sub(t) as f64 / 1e6);
        }
    }
    let scans_per_s = seen_scans.len() as f64 / span_s;
    let spacing = summary(&mut frame_spacing_ms);
    let latency = summary(&mut scan_to_command_us);
    let sweep = summary(&mut sweep_to_command_ms);
    let stamp = summary(&mut stamp_error_ms);
    if args.json {
        let triple = |(p50, p99, max): (f64, f64, f64)| json!({"p50": p50, "p99": p99, "max": max});
        let pair = |(p50, p99, _): (f64, f64, f64)| json!({"p50": p50, "p99": p99});
        println!(
            "{}",
            json!({
                "lms_baud": args.lms_baud.bits_per_second(), "lms_output": args.lms_output.timing().name(),
                "seconds": span_s, "scans_per_s": scans_per_s,
                "frames_used": frames_used, "frames_missing": frames_missing,
                "frame_spacing_ms": triple(spacing),
                "scan_to_command_us": triple(latency),
                "engine_step_us": {"p50": engine.0, "p99": engine.1},
                "sweep_to_command_ms": pair(sweep),
                "stamp_error_ms": pair(stamp),
            })
        );
    } else {
        println!(
            "{:.1} s at {} baud ({}): {scans_per_s:.2} scans/s, {frames_used} frames from scans, {frames_missing} missing",
            span_s,
            args.lms_baud.bits_per_second(),
            args.lms_output.timing()
        );
        println!("| measure | p50 | p99 | max |");
        println!("|---|---:|---:|---:|");
        for (name, unit, (p50, p99, max)) in [
            ("frame spacing (scan stamps of consecutive commands)", "ms", spacing),
            ("scan published -> command published", "us", latency),
            ("sweep measured (true) -> command published", "ms", sweep),
            ("driver stamp - sweep measured (true), absolute", "ms", stamp),
        ] {
            println!("| {name} ({unit}) | {p50:.2} | {p99:.2} | {max:.2} |");
        }
        println!("engine step alone: {:.0} us (p50), {:.0} us (p99)", engine.0, engine.1);
    }
    drop(stack);
    let _ = std::fs::remove_dir_all(&logs);
    Ok(())
}
