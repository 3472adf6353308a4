//! `mmae bench engine`: the inference engine's step latency against the time it takes just to
//! read the weights that step reads.
//!
//! Per mode the step is timed hot over many iterations (a fresh scan pushed, untimed, before
//! each), and right after each step a plain streaming sum over exactly the weight bytes that
//! step reads. The modes and precisions take turns in blocks over several rounds, so noise from
//! other jobs on the machine falls on all of them alike while each block stays hot (its
//! first steps, which bring the weights back into the caches, are not counted).
//! `ratio = median / bound`: 1 would mean the step costs nothing beyond fetching its weights.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use mmae_engine::{BEAMS, Engine, EngineConfig, Mode, Precision};
use mmae_weights::{Model, ModelKind};

/// `(H1, C1, J)` of the paper, for the random stand-in models.
const PAPER_SIZES: (u32, u32, u32) = (1358, 30, 2082);
/// Largest |f16 - f32| difference of the de-normalised commands (m/s, rad/s) accepted.
const F16_TOLERANCE: f32 = 1e-3;
/// Windows compared when checking f16 against f32.
const AGREEMENT_WINDOWS: usize = 1000;

#[derive(Debug, clap::Args)]
pub struct BenchEngineArgs {
    /// Weights file; used for the modes its kind fits (default: the shipped mmae.mmae for zci
    /// and pgci and smae.mmae for smae, from weights/shipped/ here, the checkout's or
    /// /usr/local/share/mmae/weights/, if found, else random models at the paper's sizes
    /// 905 -> 1358 -> 2082).
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// Number format of the weight matrices, f32 or f16 (default: f16 if its commands agree
    /// with f32 within 1e-3 m/s and rad/s and it is faster, else f32; both are measured).
    #[arg(long, value_parser = ["f32", "f16"])]
    pub precision: Option<String>,
    /// Timed steps per mode.
    #[arg(long, default_value_t = 2000)]
    pub iterations: usize,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Where a mode's model came from.
struct Source {
    model: Model,
    label: String,
}

fn random_source(kind: ModelKind) -> Source {
    let seed = if kind == ModelKind::Mmae { 1 } else { 2 };
    Source { model: Model::random(kind, false, PAPER_SIZES, seed), label: "random".to_string() }
}

fn file_source(path: &Path) -> Result<Source> {
    let model = mmae_weights::load_path(path).with_context(|| format!("loading {}", path.display()))?;
    Ok(Source { model, label: path.display().to_string() })
}

/// The model for each kind: the given file where it fits, else the shipped file, else random.
fn sources(weights: Option<&Path>) -> Result<(Source, Source)> {
    let given = weights.map(file_source).transpose()?;
    let mut mmae = None;
    let mut smae = None;
    if let Some(s) = given {
        match s.model.kind {
            ModelKind::Mmae => mmae = Some(s),
            ModelKind::Smae => smae = Some(s),
        }
    }
    let pick = |slot: Option<Source>, kind: ModelKind| -> Result<Source> {
        match (slot, mmae_weights::shipped::path_for_kind(kind)) {
            (Some(s), _) => Ok(s),
            (None, Ok(path)) => file_source(&path),
            (None, Err(_)) => Ok(random_source(kind)),
        }
    };
    Ok((pick(mmae, ModelKind::Mmae)?, pick(smae, ModelKind::Smae)?))
}

/// A simple drive down a 2 m corridor: realistic enough inputs for timing and agreement.
fn drive(n: usize, seed: u64) -> Vec<[f32; BEAMS]> {
    let mut state = seed | 1;
    let mut unit = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    let (mut y, mut theta) = (0.0f32, 0.0f32);
    (0..n)
        .map(|_| {
            y = (y + 0.1 * (unit() - 0.5)).clamp(-0.8, 0.8);
            theta = (theta + 0.16 * (unit() - 0.5)).clamp(-0.6, 0.6);
            let mut scan = [10.0f32; BEAMS];
            for (i, r) in scan.iter_mut().enumerate() {
                let sin = (theta + (i as f32 - 90.0).to_radians()).sin();
                let d = if sin > 1e-6 {
                    (1.0 - y) / sin
                } else if sin < -1e-6 {
                    (-1.0 - y) / sin
                } else {
                    10.0
                };
                *r = (d + 0.02 * (unit() - 0.5)).clamp(0.02, 10.0);
            }
            scan
        })
        .collect()
}

/// A plain streaming sum over every weight byte one step reads.
fn read_weights(engine: &Engine) -> u64 {
    let mut acc = [0u64; 4];
    engine.for_each_step_weight(|bytes| {
        let (chunks, rest) = bytes.as_chunks::<32>();
        for c in chunks {
            for (k, a) in acc.iter_mut().enumerate() {
                let word: [u8; 8] = c[8 * k..8 * k + 8].try_into().expect("8 bytes");
                *a = a.wrapping_add(u64::from_le_bytes(word));
            }
        }
        for &b in rest {
            acc[0] = acc[0].wrapping_add(u64::from(b));
        }
    });
    acc.iter().fold(0, |s, a| s.wrapping_add(*a))
}

/// The timings of one mode at one precision.
#[derive(Debug, Clone, Copy)]
struct Timing {
    median_us: f64,
    p99_us: f64,
    bound_us: f64,
    bytes: usize,
}

impl Timing {
    fn ratio(&self) -> f64 {
        self.median_us / self.bound_us
    }

    fn json(&self, weights: &str) -> serde_json::Value {
        serde_json::json!({
            "median_us": round2(self.median_us),
            "p99_us": round2(self.p99_us),
            "bound_us": round2(self.bound_us),
            "ratio": round3(self.ratio()),
            "weight_bytes": self.bytes,
            "weights": weights,
        })
    }
}

fn round2(x: f64) -> f64 {
    (x * 100.0).round() / 100.0
}

fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let rank = ((q / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// Rounds over all engines; each round times one block of steps per engine.
const ROUNDS: usize = 10;
/// Steps at the start of each block that warm the caches and are not counted.
const WARM_UP: usize = 8;

/// Times every `(precision, mode)` engine in blocks, round after round.
fn time_all<'a>(
    runs: &[(Precision, Mode)],
    model: impl Fn(Mode) -> &'a Model,
    iterations: usize,
    scans: &[[f32; BEAMS]],
) -> Result<Vec<Timing>> {
    let mut engines = Vec::with_capacity(runs.len());
    for &(precision, mode) in runs {
        let engine = Engine::from_model(model(mode), EngineConfig::new(mode).with_precision(precision))
            .with_context(|| format!("loading the engine for {mode} in {}", precision.name()))?;
        engines.push(engine);
    }
    let block = iterations.div_ceil(ROUNDS);
    let mut steps = vec![Vec::with_capacity(block * ROUNDS); runs.len()];
    let mut bounds = vec![Vec::with_capacity(block * ROUNDS); runs.len()];
    let mut scan = scans.iter().cycle();
    let mut sink = 0u64;
    for _ in 0..ROUNDS {
        for (k, engine) in engines.iter_mut().enumerate() {
            for i in 0..WARM_UP + block {
                engine.push_scan(scan.next().expect("endless"))?;
                let t = Instant::now();
                let out = engine.step();
                let step_us = t.elapsed().as_secs_f64() * 1e6;
                std::hint::black_box(out);
                let t = Instant::now();
                sink = sink.wrapping_add(std::hint::black_box(read_weights(std::hint::black_box(engine))));
                let bound_us = t.elapsed().as_secs_f64() * 1e6;
                if i >= WARM_UP {
                    steps[k].push(step_us);
                    bounds[k].push(bound_us);
                }
            }
        }
    }
    std::hint::black_box(sink);
    Ok(engines
        .iter()
        .zip(steps.iter_mut().zip(bounds.iter_mut()))
        .map(|(engine, (steps, bounds))| {
            steps.sort_by(f64::total_cmp);
            bounds.sort_by(f64::total_cmp);
            Timing {
                median_us: percentile(steps, 50.0),
                p99_us: percentile(steps, 99.0),
                bound_us: percentile(bounds, 50.0),
                bytes: engine.step_weight_bytes(),
            }
        })
        .collect())
}

/// Largest |f16 - f32| of the de-normalised generated commands over a drive; `None` if the
/// weights do not fit in f16.
fn f16_disagreement(model: &Model, mode: Mode, scans: &[[f32; BEAMS]]) -> Result<Option<f32>> {
    let mut full = Engine::from_model(model, EngineConfig::new(mode))?;
    let mut half = match Engine::from_model(model, EngineConfig::new(mode).with_precision(Precision::F16)) {
        Ok(e) => e,
        Err(mmae_engine::EngineError::F16Overflow { .. }) => return Ok(None),
        Err(e) => return Err(e.into()),
    };
    let mut worst = 0.0f32;
    for s in scans {
        full.push_scan(s)?;
        half.push_scan(s)?;
        let (a, b) = (full.step(), half.step());
        let d = (a.generated_linear_mps - b.generated_linear_mps)
            .abs()
            .max((a.generated_angular_rps - b.generated_angular_rps).abs());
        worst = if d.is_nan() { f32::INFINITY } else { worst.max(d) };
    }
    Ok(Some(worst))
}

pub fn run(args: BenchEngineArgs) -> Result<()> {
    if args.iterations == 0 {
        bail!("--iterations must be at least 1");
    }
    let (mmae, smae) = sources(args.weights.as_deref())?;
    let source = |mode: Mode| if mode == Mode::Smae { &smae } else { &mmae };
    let scans = drive(AGREEMENT_WINDOWS.max(256), 7);
    let mut agreement = serde_json::Map::new();
    let (mut f16_agrees, mut f16_fits) = (true, true);
    for mode in Mode::ALL {
        let d = f16_disagreement(&source(mode).model, mode, &scans[..AGREEMENT_WINDOWS])?;
        f16_fits &= d.is_some();
        f16_agrees &= d.is_some_and(|d| d <= F16_TOLERANCE);
        agreement.insert(mode.name().to_string(), serde_json::json!(d));
    }
    let precisions: Vec<Precision> = match args.precision.as_deref() {
        Some("f32") => vec![Precision::F32],
        Some("f16") if !f16_fits => bail!("the weights do not fit in f16 (a magnitude beyond 65504)"),
        Some("f16") => vec![Precision::F16],
        _ if !f16_fits => vec![Precision::F32],
        _ => vec![Precision::F32, Precision::F16],
    };

    let runs: Vec<(Precision, Mode)> = precisions.iter().flat_map(|&p| Mode::ALL.map(|m| (p, m))).collect();
    let timings = time_all(&runs, |m| &source(m).model, args.iterations, &scans)?;
    let results: Vec<(Precision, Vec<(Mode, Timing)>)> = precisions
        .iter()
        .map(|&p| {
            let per_mode =
                runs.iter().zip(&timings).filter(|((q, _), _)| *q == p).map(|((_, m), t)| (*m, *t)).collect();
            (p, per_mode)
        })
        .collect();
    let total = |r: &[(Mode, Timing)]| r.iter().map(|(_, t)| t.median_us).sum::<f64>();
    let chosen = match args.precision.as_deref() {
        _ if results.len() == 1 => 0,
        Some(_) => 0,
        None => {
            let f16 = results.iter().position(|(p, _)| *p == Precision::F16).expect("measured");
            let f32 = results.iter().position(|(p, _)| *p == Precision::F32).expect("measured");
            if f16_agrees && total(&results[f16].1) < total(&results[f32].1) { f16 } else { f32 }
        }
    };
    let weights_label = if mmae.label == smae.label {
        mmae.label.clone()
    } else {
        format!("mmae: {}; smae: {}", mmae.label, smae.label)
    };

    if args.json {
        let mut out = serde_json::Map::new();
        let (precision, per_mode) = &results[chosen];
        for (mode, t) in per_mode {
            out.insert(mode.name().to_string(), t.json(&source(*mode).label));
        }
        out.insert("weights".into(), serde_json::json!(weights_label));
        out.insert("precision".into(), serde_json::json!(precision.name()));
        out.insert("kernel".into(), serde_json::json!(if mmae_engine::avx2_available() { "avx2" } else { "portable" }));
        out.insert("iterations".into(), serde_json::json!(args.iterations));
        out.insert("f16_max_abs_diff".into(), serde_json::Value::Object(agreement));
        if results.len() > 1 {
            let mut all = serde_json::Map::new();
            for (p, per_mode) in &results {
                let m: serde_json::Map<String, serde_json::Value> =
                    per_mode.iter().map(|(mode, t)| (mode.name().to_string(), t.json(&source(*mode).label))).collect();
                all.insert(p.name().to_string(), serde_json::Value::Object(m));
            }
            out.insert("all".into(), serde_json::Value::Object(all));
        }
        println!("{}", serde_json::Value::Object(out));
        return Ok(());
    }

    println!("weights: {weights_label}");
    println!(
        "kernel: {}, {} timed steps per mode; bound = streaming read of the step's weight bytes",
        if mmae_engine::avx2_available() { "avx2" } else { "portable" },
        args.iterations
    );
    for (mode, d) in &agreement {
        match d.as_f64() {
            Some(d) => println!("f16 vs f32 {mode}: max |difference| {d:.2e} (tolerance {F16_TOLERANCE:e})"),
            None => println!("f16 vs f32 {mode}: the weights do not fit in f16"),
        }
    }
    println!(
        "{:<10} {:<5} {:>10} {:>10} {:>10} {:>7} {:>9} {:>8}",
        "mode", "prec", "median_us", "p99_us", "bound_us", "ratio", "MiB", "GB/s"
    );
    for (k, (p, per_mode)) in results.iter().enumerate() {
        for (mode, t) in per_mode {
            println!(
                "{:<10} {:<5} {:>10.1} {:>10.1} {:>10.1} {:>7.3} {:>9.2} {:>8.1}{}",
                mode.label(),
                p.name(),
                t.median_us,
                t.p99_us,
                t.bound_us,
                t.ratio(),
                t.bytes as f64 / (1 << 20) as f64,
                t.bytes as f64 / t.median_us / 1e3,
                if k == chosen { "" } else { "  (not chosen)" }
            );
        }
    }
    println!("precision: {}", results[chosen].0.name());
    Ok(())
}
