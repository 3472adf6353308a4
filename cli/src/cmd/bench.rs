//! `mmae bench`: timings measured on this machine.

use anyhow::Result;
use mmae_train::autoencoder::{Activations, Autoencoder, BackwardScratch, backward};
use mmae_train::config::TrainConfig;
use mmae_train::matrix::Mat;
use mmae_train::rbm::{PcdConfig, PcdScratch, PcdState, Rbm, Visible, pcd_update};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(Debug, clap::Subcommand)]
enum What {
    /// Time one engine step per mode (median, p99) against the time to read the same weight
    /// bytes once, the memory-bandwidth bound.
    Engine(super::bench_engine::BenchEngineArgs),
    /// Run the whole stack against the emulator and measure the controller's period jitter and
    /// its scan-to-command latency on the real clock.
    Stack(super::bench_stack::BenchStackArgs),
    /// Run the same closed-loop trials (the complex world and the simple worlds, 600 s) with the
    /// per-trial runner (f32) and in lockstep with the batched engine, and print both wall
    /// times, the speedup and whether the trials agree bit for bit.
    Eval(super::bench_eval::BenchEvalArgs),
    /// Time one PCD update of each RBM and one fine-tuning step of each autoencoder at the
    /// paper's sizes (minibatch 100), as medians over repeated runs.
    Train {
        /// Repetitions per measurement.
        #[arg(long, default_value_t = 15)]
        repeats: usize,
        /// Matrix threads (0: all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Also time the same PCD updates written with numpy (python3 with numpy, whose BLAS
        /// is OpenBLAS in the pip wheels: `pip install numpy`), in the same run and on as many
        /// threads, and give each update's time as a ratio to it. Skipped with a note when
        /// python3 or numpy is missing.
        #[arg(long, value_enum, default_value = "numpy")]
        reference: Reference,
        /// Rounds of the PCD timings: each round times the updates and then the reference,
        /// and each ratio is the median of the rounds' ratios, so that a machine whose speed
        /// drifts (a shared VM) compares the two at nearly the same moments.
        #[arg(long, default_value_t = 3)]
        rounds: usize,
    },
}

/// What `mmae bench train` compares its PCD updates with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Reference {
    /// The same update with numpy (`cli/src/cmd/bench_train_reference.py`).
    Numpy,
    /// Nothing.
    None,
}

/// The numpy reference's source, run with `python3 -c`.
const NUMPY_REFERENCE: &str = include_str!("bench_train_reference.py");

/// Runs the numpy reference for `specs` (`name:visible:hidden:batch:chains:gibbs:kind`) on
/// `threads` BLAS threads; its JSON, or why it could not run.
fn numpy_reference(specs: &[String], repeats: usize, threads: usize) -> Result<serde_json::Value, String> {
    let threads = threads.to_string();
    let out = std::process::Command::new("python3")
        .arg("-c")
        .arg(NUMPY_REFERENCE)
        .arg(repeats.to_string())
        .args(specs)
        .env("OPENBLAS_NUM_THREADS", &threads)
        .env("OMP_NUM_THREADS", &threads)
        .env("MKL_NUM_THREADS", &threads)
        .output()
        .map_err(|e| format!("cannot run python3: {e}"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().last().unwrap_or("").trim();
        return Err(format!("the numpy reference failed ({last}); `pip install numpy` provides it"));
    }
    serde_json::from_slice(&out.stdout).map_err(|e| format!("the numpy reference printed no JSON: {e}"))
}

/// One RBM's PCD update at the paper's sizes, on random data.
struct PcdBench {
    name: &'static str,
    config: PcdConfig,
    rbm: Rbm,
    state: PcdState,
    batch: Mat,
    scratch: PcdScratch,
    rng: ChaCha8Rng,
}

impl PcdBench {
    fn update(&mut self, threads: usize) {
        pcd_update(&mut self.rbm, &mut self.state, &self.config, &self.batch, &mut self.rng, &mut self.scratch, threads)
    }
}

/// The median of `values` (the upper one of an even count).
fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn median_ms(repeats: usize, mut f: impl FnMut()) -> f64 {
    f(); // warm-up: first-touch of buffers, thread pool start
    let mut t: Vec<f64> = (0..repeats.max(1))
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

pub fn run(args: Args) -> Result<()> {
    let (repeats, threads, json, reference, rounds) = match args.what {
        What::Engine(a) => return super::bench_engine::run(a),
        What::Stack(a) => return super::bench_stack::run(a),
        What::Eval(a) => return super::bench_eval::run(a),
        What::Train { repeats, threads, json, reference, rounds } => (repeats, threads, json, reference, rounds.max(1)),
    };
    let config = TrainConfig::default();
    let threads_used = if threads == 0 { faer::get_global_parallelism().degree() } else { threads };
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let stages = [
        ("laser", Visible::Gaussian, 905, &config.laser_rbm),
        ("command", Visible::Gaussian, 10, &config.command_rbm),
        ("joint", Visible::Binary, config.laser_rbm.hidden + config.command_rbm.hidden, &config.joint_rbm),
    ];
    let specs: Vec<String> = stages
        .iter()
        .map(|(name, visible, n_visible, stage)| {
            let kind = if *visible == Visible::Binary { "binary" } else { "gaussian" };
            let p = &stage.pcd;
            format!("{name}:{n_visible}:{}:{}:{}:{}:{kind}", stage.hidden, p.batch_size, p.chains, p.gibbs_steps)
        })
        .collect();
    let mut benches: Vec<PcdBench> = stages
        .into_iter()
        .map(|(name, visible, n_visible, stage)| {
            let rbm = Rbm::new(visible, n_visible, stage.hidden, &stage.pcd, &mut rng);
            let batch = Mat::from_vec(
                stage.pcd.batch_size,
                n_visible,
                (0..stage.pcd.batch_size * n_visible)
                    .map(|_| if visible == Visible::Binary { rng.random::<f32>() } else { rng.random_range(-2.0..2.0) })
                    .collect(),
            );
            let state = PcdState::new(&rbm, &stage.pcd, &batch);
            PcdBench {
                name,
                config: stage.pcd,
                rbm,
                state,
                batch,
                scratch: PcdScratch::default(),
                rng: ChaCha8Rng::seed_from_u64(2),
            }
        })
        .collect();
    // Each round: the updates here, then the reference on the same threads, so both see the
    // machine at nearly the same moment.
    let mut measured: Vec<Vec<f64>> = vec![Vec::new(); benches.len()];
    let mut references: Vec<serde_json::Value> = Vec::new();
    let mut reference_error = None;
    for _ in 0..rounds {
        for (b, times) in benches.iter_mut().zip(&mut measured) {
            times.push(median_ms(repeats, || b.update(threads)));
        }
        if reference == Reference::Numpy && reference_error.is_none() {
            match numpy_reference(&specs, repeats, threads_used) {
                Ok(r) => references.push(r),
                Err(why) => reference_error = Some(why),
            }
        }
    }
    let pcd: Vec<(&str, f64)> = benches.iter().zip(&measured).map(|(b, t)| (b.name, median(t))).collect();
    let rbms: Vec<Rbm> = benches.into_iter().map(|b| b.rbm).collect();
    let mut steps = Vec::new();
    for (name, ae) in [
        ("mmae", Autoencoder::mmae_from_rbms(&rbms[0], &rbms[1], &rbms[2])),
        ("smae", Autoencoder::smae_from_rbms(&rbms[0], &rbms[1], &rbms[2])),
    ] {
        let b = config.finetune.batch_size;
        let xl = Mat::from_vec(b, 905, (0..b * 905).map(|_| rng.random_range(-2.0..2.0)).collect());
        let xc = Mat::from_vec(b, 10, (0..b * 10).map(|_| rng.random_range(-2.0..2.0)).collect());
        let mut model = ae.clone();
        let mut grad = ae.zeros_like();
        let (mut act, mut scratch) = (Activations::default(), BackwardScratch::default());
        let ms = median_ms(repeats, || {
            model.forward(&xl, &xc, &mut act, threads);
            for p in grad.params_mut() {
                p.fill(0.0);
            }
            backward(&model, &xl, &xc, &act, &xl, &xc, 1.0, &mut grad, &mut scratch, threads);
            for (p, g) in model.params_mut().into_iter().zip(grad.params_mut()) {
                for (p, g) in p.iter_mut().zip(g.iter()) {
                    *p -= 1e-6 * g;
                }
            }
        });
        steps.push((name, ms));
    }
    // Per update: the reference's median over the rounds, and the median of the rounds' ratios.
    let reference_rounds = |k: usize, name: &str| -> Option<Vec<f64>> {
        let times: Option<Vec<f64>> = references.iter().map(|r| r["pcd_update_ms"][name].as_f64()).collect();
        times.filter(|t| !t.is_empty()).map(|t| t.iter().zip(&measured[k]).map(|(r, ms)| ms / r).collect())
    };
    let reference_ms = |name: &str| -> Option<f64> {
        let times: Option<Vec<f64>> = references.iter().map(|r| r["pcd_update_ms"][name].as_f64()).collect();
        times.filter(|t| !t.is_empty()).map(|t| median(&t))
    };
    let ratio_rounds: Vec<(String, Vec<f64>)> =
        pcd.iter().enumerate().filter_map(|(k, (n, _))| reference_rounds(k, n).map(|r| (n.to_string(), r))).collect();
    let ratios: serde_json::Map<String, serde_json::Value> =
        ratio_rounds.iter().map(|(n, r)| (n.clone(), serde_json::json!(median(r)))).collect();
    let ratio_of = |name: &str| ratios.get(name).and_then(serde_json::Value::as_f64);
    if json {
        let obj = serde_json::json!({
            "reference": match (&reference_error, references.first()) {
                (Some(why), _) => serde_json::json!({"error": why}),
                (None, Some(first)) => serde_json::json!({
                    "numpy": first["numpy"],
                    "blas": first["blas"],
                    "pcd_update_ms": pcd.iter().filter_map(|(n, _)| reference_ms(n).map(|r| (n.to_string(), serde_json::json!(r)))).collect::<serde_json::Map<_, _>>(),
                }),
                (None, None) => serde_json::Value::Null,
            },
            "pcd_ratio_to_reference": ratios,
            "pcd_ratio_by_round": ratio_rounds.iter().map(|(n, r)| (n.clone(), serde_json::json!(r))).collect::<serde_json::Map<_, _>>(),
            "rounds": rounds,
            "pcd_update_ms": pcd.iter().map(|(n, ms)| (n.to_string(), serde_json::json!(ms))).collect::<serde_json::Map<_, _>>(),
            "finetune_step_ms": steps.iter().map(|(n, ms)| (n.to_string(), serde_json::json!(ms))).collect::<serde_json::Map<_, _>>(),
            "threads": threads_used,
            "batch_size": config.finetune.batch_size,
            "repeats": repeats,
        });
        println!("{obj}");
    } else {
        println!(
            "medians of {repeats} runs on {threads_used} threads, minibatch 100 (gemm matrix products); \
             PCD updates over {rounds} rounds, ratios the median of the rounds'"
        );
        for (n, ms) in &pcd {
            match (reference_ms(n), ratio_of(n)) {
                (Some(r), Some(ratio)) => {
                    println!("PCD update, {n:<7} RBM: {ms:8.2} ms   numpy {r:8.2} ms, ratio {ratio:.2}")
                }
                _ => println!("PCD update, {n:<7} RBM: {ms:8.2} ms"),
            }
        }
        match (&reference_error, references.first()) {
            (Some(why), _) => println!("no numpy reference: {why}"),
            (None, Some(r)) => println!("numpy {} with {} on {threads_used} threads", r["numpy"], r["blas"]),
            (None, None) => {}
        }
        for (n, ms) in &steps {
            println!("fine-tuning step, {n}: {ms:8.2} ms (forward, backward, update)");
        }
    }
    Ok(())
}
