//! `mmae bench`: timings measured on this machine.

use anyhow::Result;
use mmae_train::autoencoder::{Activations, Autoencoder, BackwardScratch, backward};
use mmae_train::config::TrainConfig;
use mmae_train::matrix::Mat;
use mmae_train::rbm::{PcdScratch, PcdState, Rbm, Visible, pcd_update};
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
    },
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
    let (repeats, threads, json) = match args.what {
        What::Engine(a) => return super::bench_engine::run(a),
        What::Stack(a) => return super::bench_stack::run(a),
        What::Eval(a) => return super::bench_eval::run(a),
        What::Train { repeats, threads, json } => (repeats, threads, json),
    };
    let config = TrainConfig::default();
    let threads_used = if threads == 0 { faer::get_global_parallelism().degree() } else { threads };
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut pcd = Vec::new();
    let stages = [
        ("laser", Visible::Gaussian, 905, &config.laser_rbm),
        ("command", Visible::Gaussian, 10, &config.command_rbm),
        ("joint", Visible::Binary, config.laser_rbm.hidden + config.command_rbm.hidden, &config.joint_rbm),
    ];
    let mut rbms = Vec::new();
    for (name, visible, n_visible, stage) in stages {
        let mut rbm = Rbm::new(visible, n_visible, stage.hidden, &stage.pcd, &mut rng);
        let batch = Mat::from_vec(
            stage.pcd.batch_size,
            n_visible,
            (0..stage.pcd.batch_size * n_visible)
                .map(|_| if visible == Visible::Binary { rng.random::<f32>() } else { rng.random_range(-2.0..2.0) })
                .collect(),
        );
        let mut state = PcdState::new(&rbm, &stage.pcd, &batch);
        let mut scratch = PcdScratch::default();
        let mut step_rng = ChaCha8Rng::seed_from_u64(2);
        let ms = median_ms(repeats, || {
            pcd_update(&mut rbm, &mut state, &stage.pcd, &batch, &mut step_rng, &mut scratch, threads)
        });
        pcd.push((name, ms));
        rbms.push(rbm);
    }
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
    if json {
        let obj = serde_json::json!({
            "pcd_update_ms": pcd.iter().map(|(n, ms)| (n.to_string(), serde_json::json!(ms))).collect::<serde_json::Map<_, _>>(),
            "finetune_step_ms": steps.iter().map(|(n, ms)| (n.to_string(), serde_json::json!(ms))).collect::<serde_json::Map<_, _>>(),
            "threads": threads_used,
            "batch_size": config.finetune.batch_size,
            "repeats": repeats,
        });
        println!("{obj}");
    } else {
        println!("medians of {repeats} runs on {threads_used} threads, minibatch 100 (faer matrix products)");
        for (n, ms) in &pcd {
            println!("PCD update, {n:<7} RBM: {ms:8.2} ms");
        }
        for (n, ms) in &steps {
            println!("fine-tuning step, {n}: {ms:8.2} ms (forward, backward, update)");
        }
    }
    Ok(())
}
