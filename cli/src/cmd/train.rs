//! `mmae train`: the training pipeline.

use anyhow::{Context, Result, bail};
use indicatif::ProgressBar;
use mmae_sim::dataset::Dataset;
use mmae_train::config::TrainConfig;
use mmae_train::pipeline::{Observer, Pipeline, Stage, Target};
use std::path::PathBuf;

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum StageArg {
    /// The three RBMs (laser, command, joint).
    Pretrain,
    /// The autoencoders, from pretrained RBMs in --out or from --init.
    Finetune,
    /// Both.
    All,
}

#[derive(Debug, Clone, Copy, PartialEq, clap::ValueEnum)]
enum ModelArg {
    Mmae,
    Smae,
    SmaeFrameDropout,
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Data sets for pretraining the RBMs (the paper: the endless corridor). May be repeated.
    #[arg(long)]
    pretrain_data: Vec<PathBuf>,
    /// Data sets for fine-tuning (the paper: the short corridor). May be repeated.
    #[arg(long)]
    finetune_data: Vec<PathBuf>,
    /// Output folder: pretrained.rbms, mmae.mmae, smae.mmae, smae-frame-dropout.mmae,
    /// checkpoints/, report.json, loss_curves.png.
    #[arg(long, default_value = "trained")]
    out: PathBuf,
    /// Which part to run.
    #[arg(long, value_enum, default_value = "all")]
    stage: StageArg,
    /// Models to fine-tune (comma-separated).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "mmae,smae,smae-frame-dropout")]
    models: Vec<ModelArg>,
    /// Continue fine-tuning this weights file on --finetune-data (for example data recorded on
    /// your own robot); keeps its normalisation. Implies --stage finetune.
    #[arg(long)]
    init: Option<PathBuf>,
    /// Seed of every random choice (overrides the config file).
    #[arg(long)]
    seed: Option<u64>,
    /// TOML config file with any hyperparameters to change (see --print-config).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Print the default config (every hyperparameter) and exit.
    #[arg(long)]
    print_config: bool,
}

fn read_sets(paths: &[PathBuf]) -> Result<Vec<Dataset>> {
    paths.iter().map(|p| Dataset::read(p).with_context(|| format!("reading {}", p.display()))).collect()
}

/// Progress bar per stage, and one log line per epoch.
struct Progress {
    bar: ProgressBar,
}

impl Observer for Progress {
    fn stage(&mut self, name: &str, max_epochs: usize) {
        self.bar.finish_and_clear();
        self.bar = crate::progress::bar(0, "batches");
        self.bar.set_message(format!("{name} (at most {max_epochs} epochs)"));
    }
    fn batch(&mut self, done: usize, total: usize) {
        if self.bar.length() != Some(total as u64) {
            self.bar.set_length(total as u64);
        }
        self.bar.set_position(done as u64);
    }
    fn epoch(&mut self, _: &str, line: &str) {
        self.bar.println(line);
        eprintln!("{line}");
    }
    fn info(&mut self, line: &str) {
        self.bar.println(line);
        eprintln!("{line}");
    }
}

pub fn run(args: Args) -> Result<()> {
    let mut config = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
            TrainConfig::from_toml(&text).with_context(|| format!("in {}", path.display()))?
        }
        None => TrainConfig::default(),
    };
    if let Some(seed) = args.seed {
        config.seed = seed;
    }
    if args.print_config {
        print!("{}", config.to_toml());
        return Ok(());
    }
    let init = match &args.init {
        Some(p) => Some(mmae_weights::load_path(p).with_context(|| format!("loading {}", p.display()))?),
        None => None,
    };
    let stage = match (args.stage, &init) {
        (_, Some(_)) => Stage::Finetune,
        (StageArg::Pretrain, None) => Stage::Pretrain,
        (StageArg::Finetune, None) => Stage::Finetune,
        (StageArg::All, None) => Stage::All,
    };
    if matches!(stage, Stage::Pretrain | Stage::All) && args.pretrain_data.is_empty() {
        bail!("pretraining needs --pretrain-data");
    }
    if matches!(stage, Stage::Finetune | Stage::All) && args.finetune_data.is_empty() {
        bail!("fine-tuning needs --finetune-data");
    }
    let pretrain_data = read_sets(&args.pretrain_data)?;
    let finetune_data = read_sets(&args.finetune_data)?;
    let targets = args
        .models
        .iter()
        .map(|m| match m {
            ModelArg::Mmae => Target::Mmae,
            ModelArg::Smae => Target::Smae,
            ModelArg::SmaeFrameDropout => Target::SmaeFrameDropout,
        })
        .collect();
    let pipeline = Pipeline {
        config,
        out: args.out.clone(),
        pretrain_data: &pretrain_data,
        finetune_data: &finetune_data,
        init,
        targets,
    };
    let mut progress = Progress { bar: ProgressBar::hidden() };
    let report = pipeline.run(stage, &mut progress)?;
    progress.bar.finish_and_clear();
    let curves = args.out.join("loss_curves.png");
    crate::cmd::report::loss_curves(&report, &curves)?;
    println!(
        "training done in {:.0} s on {} threads; report in {}",
        report.seconds,
        report.threads,
        args.out.join("report.json").display()
    );
    println!("loss curves in {}", curves.display());
    for f in &report.finetune {
        println!(
            "{:<20} best epoch {:>3}: validation command error {:.4} (newest), {:.4} (all), laser {:.4}",
            f.model, f.best_epoch, f.validation.command_newest, f.validation.command_all, f.validation.laser
        );
    }
    Ok(())
}
