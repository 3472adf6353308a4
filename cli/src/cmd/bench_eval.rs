//! `mmae bench eval`: the same closed-loop trials with the per-trial runner and in lockstep
//! with the batched engine, in one run, and whether they agree bit for bit.

use anyhow::{Context, Result, bail};
use mmae_engine::{Mode, Precision};
use mmae_eval::lockstep::{MAX_BATCH, run_batched};
use mmae_eval::paths::{default_weights, load_model};
use mmae_eval::progress::Progress;
use mmae_eval::{Job, Missing, Runner, TrialRecord, Unwatched, run_jobs, trial_seed};
use mmae_sim::robot::CONTROL_PERIOD_S;
use mmae_sim::{Body, World};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct BenchEvalArgs {
    /// Trials: the complex world's poses in ZCI, PGCI and SMAE, then the simple worlds' poses
    /// (short, long, curved) in SMAE, ZCI and PGCI, taken in that order.
    #[arg(long, default_value_t = 45)]
    trials: usize,
    /// Simulated seconds after which a trial stops.
    #[arg(long, default_value_t = 600.0)]
    cap: f64,
    /// The paper's complex world [default: ../shared/worlds/complex.yaml beside the checkout].
    #[arg(long)]
    complex: Option<PathBuf>,
    /// Threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Print one JSON object: {"trials", "simulated_s", "single": {"wall_s", "steps_per_s"},
    /// "batched": {"wall_s", "steps_per_s", "engine_us_per_robot_step"}, "speedup", "identical"}.
    #[arg(long)]
    json: bool,
}

/// Whether two runs' records are the same bit for bit (end, times, distances, zig-zag).
fn identical(a: &[TrialRecord], b: &[TrialRecord]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(a, b)| {
            a.end == b.end
                && a.time_s.to_bits() == b.time_s.to_bits()
                && a.distance_m.to_bits() == b.distance_m.to_bits()
                && a.turn_reversals_per_min.to_bits() == b.turn_reversals_per_min.to_bits()
        })
}

pub fn run(args: BenchEvalArgs) -> Result<()> {
    if !(args.cap.is_finite() && args.cap > 0.0) {
        bail!("--cap {}: must be a positive number of seconds", args.cap);
    }
    let complex_yaml = args.complex.clone().unwrap_or_else(|| PathBuf::from(mmae_sim::shared_worlds::COMPLEX_YAML));
    let complex = World::load(&complex_yaml)
        .with_context(|| format!("loading the complex world {} (give --complex FILE)", complex_yaml.display()))?;
    let complex_poses = if complex.start_poses.is_empty() {
        mmae_sim::poses::paper_complex_poses()
    } else {
        complex.start_poses.clone()
    };
    let simple: Vec<World> = ["short", "long", "curved"].iter().map(|n| World::builtin(n).expect("built in")).collect();
    let smae = load_model(&default_weights(Mode::Smae)?)?;
    let mmae = load_model(&default_weights(Mode::Zci)?)?;
    let mut jobs = Vec::new();
    let mut add = |world: &World, poses: &[mmae_sim::Pose], modes: [Mode; 3]| {
        for mode in modes {
            for (k, &start) in poses.iter().enumerate() {
                jobs.push((world.grid.clone(), mode, start, k));
            }
        }
    };
    add(&complex, &complex_poses, [Mode::Zci, Mode::Pgci, Mode::Smae]);
    for w in &simple {
        add(w, &w.start_poses, [Mode::Smae, Mode::Zci, Mode::Pgci]);
    }
    jobs.truncate(args.trials);
    if jobs.is_empty() {
        bail!("--trials {}: at least one trial", args.trials);
    }
    let jobs: Vec<Job<'_>> = jobs
        .iter()
        .map(|(grid, mode, start, k)| Job {
            grid,
            model: if *mode == Mode::Smae { &smae } else { &mmae },
            mode: *mode,
            precision: Precision::F32,
            confidence: None,
            missing: Missing::None,
            dropout_policy: false,
            safety: false,
            noise_sigma_m: 0.0,
            dynamics: false,
            body: Body::P3DX,
            cap_s: args.cap,
            start: *start,
            seed: trial_seed(0, *k),
            trajectory_stride: 0,
        })
        .collect();
    let total = mmae_eval::total_ticks(&jobs);
    let bar = |what: &str| {
        if args.json { indicatif::ProgressBar::hidden() } else { crate::progress::bar(0, what) }
    };
    let threads = match args.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };

    let progress = Progress::new(bar("control steps, per trial"), jobs.len(), total);
    let started = Instant::now();
    let single = run_jobs(&jobs, Runner::Single, threads, &progress, &Unwatched)?;
    let single_s = started.elapsed().as_secs_f64();
    progress.finish();

    let progress = Progress::new(bar("control steps, lockstep"), jobs.len(), total);
    let started = Instant::now();
    let (batched, stats) = run_batched(&jobs, threads, MAX_BATCH, &progress, &Unwatched)?;
    let batched_s = started.elapsed().as_secs_f64();
    progress.finish();

    let steps: u64 = single.iter().map(|t| (t.time_s / CONTROL_PERIOD_S).round() as u64).sum();
    let simulated_s = steps as f64 * CONTROL_PERIOD_S;
    let engine_us =
        if stats.batched_steps > 0 { stats.batched_engine_s * 1e6 / stats.batched_steps as f64 } else { 0.0 };
    let same = identical(&single, &batched);
    let value = serde_json::json!({
        "trials": jobs.len(),
        "simulated_s": simulated_s,
        "single": {"wall_s": single_s, "steps_per_s": steps as f64 / single_s},
        "batched": {"wall_s": batched_s, "steps_per_s": steps as f64 / batched_s, "engine_us_per_robot_step": engine_us},
        "speedup": single_s / batched_s,
        "identical": same,
        "threads": threads,
        "cap_s": args.cap,
    });
    if args.json {
        println!("{value}");
    } else {
        println!("{} trials, {:.0} simulated s ({steps} robot steps) on {threads} threads", jobs.len(), simulated_s);
        println!("per trial (f32):  {single_s:8.1} s wall, {:8.0} robot steps/s", steps as f64 / single_s);
        println!(
            "lockstep batched: {batched_s:8.1} s wall, {:8.0} robot steps/s, engine {engine_us:.0} µs per robot step",
            steps as f64 / batched_s
        );
        println!("speedup {:.2}, identical {same}", single_s / batched_s);
    }
    Ok(())
}
