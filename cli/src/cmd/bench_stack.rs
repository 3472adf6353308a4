//! `mmae bench stack`: the controller's timing in the running stack, on the real clock.

use std::collections::HashMap;
use std::ffi::OsString;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use mmae_ipc::{Services, monotonic_now_ns, open_cmd_vel, open_scan};

use crate::stack::{RemoveDir, start_daemon, start_emulator};

/// Runs the emulator, laser driver, controller and motor bridge (short corridor, shipped SMAE)
/// and measures from a subscriber beside them: how far each command's time stamp is from the
/// controller's 100 ms schedule (period jitter), and how long after a scan arrived the command
/// computed from it came out. Medians, 99th percentiles and maxima, in microseconds.
#[derive(Debug, clap::Args)]
pub struct BenchStackArgs {
    /// Seconds to measure (after a few seconds of warm-up).
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    /// Weights of the controller (SMAE).
    #[arg(long, default_value = "weights/reactive/smae.mmae")]
    weights: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// Median, 99th percentile and maximum of `v`, in the units of `v`.
fn summary(v: &mut [f64]) -> (f64, f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.99), v[v.len() - 1])
}

pub fn run(args: BenchStackArgs) -> Result<()> {
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        bail!("--seconds must be positive, got {}", args.seconds);
    }
    if !args.weights.exists() {
        bail!("the weights {} do not exist (run from the repository root, or give --weights)", args.weights.display());
    }
    let dir = std::env::temp_dir().join(format!("mmae-bench-stack-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let _remove = RemoveDir(dir.clone());
    let (lms, p3dx) = (dir.join("lms200"), dir.join("p3dx"));
    let prefix = format!("bench-stack-{}", std::process::id());
    let emulate: Vec<OsString> = vec![
        "--world".into(),
        "short".into(),
        "--lms-pty".into(),
        lms.clone().into(),
        "--arcos-pty".into(),
        p3dx.clone().into(),
    ];
    let (_emulator, _stdin, _reports) = start_emulator(&emulate, &dir)?;
    let with_prefix = |mut v: Vec<OsString>| {
        v.extend(["--service-prefix".into(), prefix.clone().into()]);
        v
    };
    let _bridge = start_daemon("motor-bridge", &with_prefix(vec!["--port".into(), p3dx.into()]), &dir)?;
    let _driver = start_daemon("laser-driver", &with_prefix(vec!["--port".into(), lms.into()]), &dir)?;
    let _controller = start_daemon(
        "controller",
        &with_prefix(vec!["--weights".into(), args.weights.clone().into(), "--mode".into(), "smae".into()]),
        &dir,
    )?;

    let services = Services::new(&prefix)?;
    let node = mmae_ipc::create_node(None)?;
    let scans = open_scan(&node, &services)?.subscriber()?;
    let commands = open_cmd_vel(&node, &services)?.subscriber()?;

    let warm_up = Duration::from_secs(4);
    let started = Instant::now();
    let total = warm_up + Duration::from_secs_f64(args.seconds);
    let mut arrivals: HashMap<u64, u64> = HashMap::new();
    let mut ticks: Vec<(u64, u64)> = Vec::new(); // (seq, stamp)
    let mut latency_arrival_us = Vec::new();
    let mut latency_measured_us = Vec::new();
    let mut delivery_us = Vec::new();
    if !args.json {
        eprintln!("measuring the stack for {:.0} s (after {} s of warm-up)...", args.seconds, warm_up.as_secs());
    }
    while started.elapsed() < total {
        while let Some(scan) = scans.receive()? {
            arrivals.insert(scan.stamp_ns, monotonic_now_ns());
        }
        while let Some(c) = commands.receive()? {
            let received = monotonic_now_ns();
            if started.elapsed() < warm_up {
                continue;
            }
            ticks.push((c.seq, c.stamp_ns));
            delivery_us.push(received.saturating_sub(c.stamp_ns) as f64 / 1e3);
            if let Some(&arrived) = arrivals.get(&c.input_stamp_ns) {
                latency_arrival_us.push(c.stamp_ns.saturating_sub(arrived) as f64 / 1e3);
                latency_measured_us.push(c.stamp_ns.saturating_sub(c.input_stamp_ns) as f64 / 1e3);
            }
        }
        std::thread::sleep(Duration::from_micros(500));
    }
    if ticks.len() < 10 {
        bail!("only {} commands in {:.0} s; see the logs in {}", ticks.len(), args.seconds, dir.display());
    }
    // The controller ticks on an absolute schedule: tick k is due at start + k * 100 ms.
    let period_ns = 100_000_000f64;
    let (seq0, t0) = ticks[0];
    let mut jitter_us: Vec<f64> =
        ticks.iter().map(|&(seq, t)| ((t as f64 - t0 as f64) - (seq - seq0) as f64 * period_ns).abs() / 1e3).collect();
    let span_s = (ticks.last().unwrap().1 - t0) as f64 / 1e9;
    let mean_period_ms = span_s * 1e3 / (ticks.last().unwrap().0 - seq0) as f64;
    let missed = (ticks.last().unwrap().0 - seq0 + 1) as usize - ticks.len();
    let jitter = summary(&mut jitter_us);
    let from_arrival = summary(&mut latency_arrival_us);
    let from_measurement = summary(&mut latency_measured_us);
    let delivery = summary(&mut delivery_us);
    if args.json {
        let triple =
            |(p50, p99, max): (f64, f64, f64)| serde_json::json!({"p50_us": p50, "p99_us": p99, "max_us": max});
        println!(
            "{}",
            serde_json::json!({
                "commands": ticks.len(), "commands_not_received": missed, "mean_period_ms": mean_period_ms,
                "period_jitter": triple(jitter),
                "scan_arrival_to_command": triple(from_arrival),
                "scan_measured_to_command": triple(from_measurement),
                "command_delivery": triple(delivery),
            })
        );
    } else {
        println!(
            "{} commands over {span_s:.1} s, mean period {mean_period_ms:.3} ms, {missed} not received",
            ticks.len()
        );
        println!("| measure | p50 (us) | p99 (us) | max (us) |");
        println!("|---|---:|---:|---:|");
        for (name, (p50, p99, max)) in [
            ("command time stamp - schedule (period jitter)", jitter),
            ("scan arrival -> command (includes the wait for the next tick)", from_arrival),
            ("scan measured (stamp) -> command", from_measurement),
            ("command published -> received (iceoryx2)", delivery),
        ] {
            println!("| {name} | {p50:.0} | {p99:.0} | {max:.0} |");
        }
    }
    Ok(())
}
