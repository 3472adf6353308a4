//! `mmae calibrate`: the confidence threshold of a model, from the distribution of its laser
//! reconstruction error on held-out recorded data.

use anyhow::{Context, Result, anyhow};
use mmae_engine::calibrate::{confidence_distribution, percentile};
use mmae_engine::{Confidence, Engine, EngineConfig, Mode};
use mmae_sim::dataset::Dataset;
use mmae_train::data::split_frames;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Weights file (.mmae) [default: the shipped smae.mmae, from weights/shipped/ here, the
    /// checkout's or /usr/local/share/mmae/weights/].
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Mode the controller will run the model in [default: smae for an SMAE, zci for an MMAE].
    #[arg(long, value_parser = ["zci", "pgci", "smae"])]
    mode: Option<String>,
    /// Recorded data set (.mmds); its held-out block is used.
    #[arg(long)]
    data: PathBuf,
    /// Fraction of the data set at its end to use (as in training); 1 uses all of it.
    #[arg(long, default_value_t = 0.17)]
    validation_fraction: f64,
    /// Percentile of the error distribution that becomes the threshold.
    #[arg(long, default_value_t = 99.0)]
    percentile: f32,
}

pub fn run(args: Args) -> Result<()> {
    let weights = match args.weights {
        Some(p) => p,
        None => mmae_weights::shipped::path(mmae_weights::shipped::Shipped::Smae)?,
    };
    let model = mmae_weights::load_path(&weights).with_context(|| format!("loading {}", weights.display()))?;
    let mode = match (args.mode.as_deref(), model.kind) {
        (Some("zci"), _) => Mode::Zci,
        (Some("pgci"), _) => Mode::Pgci,
        (Some(_), _) | (None, mmae_weights::ModelKind::Smae) => Mode::Smae,
        (None, mmae_weights::ModelKind::Mmae) => Mode::Zci,
    };
    let mut engine = Engine::from_model(&model, EngineConfig::new(mode).with_confidence(Confidence::measure_only()))?;
    let data = Dataset::read(&args.data).with_context(|| format!("reading {}", args.data.display()))?;
    let (_, held_out) = split_frames(&data.frames, args.validation_fraction.clamp(0.0, 1.0));
    let errors = confidence_distribution(&mut engine, held_out.iter().map(|f| Some(&f.ranges_m)))?;
    let threshold = percentile(&errors, args.percentile).ok_or_else(|| anyhow!("no full window in the data"))?;
    println!("{} windows of {} in {} mode", errors.len(), args.data.display(), mode.label());
    for q in [50.0, 90.0, 99.0, 99.9] {
        if let Some(v) = percentile(&errors, q) {
            println!("p{q:<5} laser reconstruction error {v:.5}");
        }
    }
    println!("\n# for /etc/mmae/controller.toml (p{} of the held-out data):", args.percentile);
    println!("confidence_threshold = {threshold:.6}");
    Ok(())
}
