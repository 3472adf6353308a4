//! The whole training pipeline: data, pretraining of the three RBMs, fine-tuning of the
//! MMAE, the SMAE and the frame-dropout SMAE, export to weights files, and a report.
//!
//! Everything lands in one output folder:
//!
//! | file | what |
//! |---|---|
//! | `pretrained.rbms` | the three pretrained RBMs and the normalisation (input of fine-tuning) |
//! | `mmae.mmae`, `smae.mmae`, `smae-frame-dropout.mmae` | the fine-tuned models |
//! | `checkpoints/*.ckpt` | the state of every stage after its last epoch; an interrupted run resumes from them |
//! | `report.json` | config, data, every epoch of every stage, final validation errors, timings |
//!
//! A stage whose checkpoint was written with the same config and data resumes where it
//! stopped (or is skipped if it had finished); otherwise it starts afresh.

use crate::autoencoder::{Autoencoder, Kind};
use crate::config::{RbmStage, TrainConfig};
use crate::data::{self, Normalisation, Windows};
use crate::export;
use crate::finetune::{EpochRecord, FinetuneState, ValidationErrors};
use crate::matrix::Mat;
use crate::pretrain::{RbmEpoch, RbmTraining};
use crate::rbm::{Rbm, Visible, posteriors};
use mmae_sim::dataset::Dataset;
use mmae_weights::{Model, TrainingMetadata};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Which part of the pipeline to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// The three RBMs only.
    Pretrain,
    /// Fine-tuning only (needs `pretrained.rbms` in the output folder, or an initial model).
    Finetune,
    /// Both.
    All,
}

/// A model the pipeline can fine-tune.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Target {
    /// The MMAE.
    Mmae,
    /// The SMAE.
    Smae,
    /// The SMAE fine-tuned with whole laser frames dropped.
    SmaeFrameDropout,
}

impl Target {
    /// All three, in training order.
    pub const ALL: [Target; 3] = [Target::Mmae, Target::Smae, Target::SmaeFrameDropout];

    /// File stem of the model (and its checkpoint).
    pub fn stem(&self) -> &'static str {
        match self {
            Target::Mmae => "mmae",
            Target::Smae => "smae",
            Target::SmaeFrameDropout => "smae-frame-dropout",
        }
    }

    fn kind(&self) -> Kind {
        if *self == Target::Mmae { Kind::Mmae } else { Kind::Smae }
    }

    fn frame_dropout(&self) -> bool {
        *self == Target::SmaeFrameDropout
    }

    /// The target a weights-file model belongs to.
    pub fn of_model(model: &Model) -> Self {
        match (model.kind, model.frame_dropout) {
            (mmae_weights::ModelKind::Mmae, _) => Target::Mmae,
            (mmae_weights::ModelKind::Smae, false) => Target::Smae,
            (mmae_weights::ModelKind::Smae, true) => Target::SmaeFrameDropout,
        }
    }
}

/// Errors of the pipeline.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file of the pipeline's own is damaged.
    #[error("{path}: {reason}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Not enough data for a stage.
    #[error("{stage}: {reason}")]
    Data {
        /// The stage.
        stage: &'static str,
        /// What is missing.
        reason: String,
    },
    /// Fine-tuning needs pretrained RBMs or an initial model.
    #[error("fine-tuning needs {0} (run the pretrain stage first, or give --init)")]
    NoPretrained(PathBuf),
    /// The initial model cannot be trained further.
    #[error(transparent)]
    Import(#[from] export::ImportError),
    /// Writing a weights file failed.
    #[error("{path}: {source}")]
    Save {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: mmae_weights::SaveError,
    },
}

/// What the pipeline tells its caller as it goes.
pub trait Observer {
    /// A stage begins, with at most `max_epochs` epochs.
    fn stage(&mut self, name: &str, max_epochs: usize);
    /// A minibatch is done.
    fn batch(&mut self, done: usize, total: usize);
    /// An epoch is done; `line` summarises it.
    fn epoch(&mut self, name: &str, line: &str);
    /// Anything else worth a log line.
    fn info(&mut self, line: &str);
}

/// An observer that ignores everything.
pub struct Silent;

impl Observer for Silent {
    fn stage(&mut self, _: &str, _: usize) {}
    fn batch(&mut self, _: usize, _: usize) {}
    fn epoch(&mut self, _: &str, _: &str) {}
    fn info(&mut self, _: &str) {}
}

/// The pretrained RBMs with the statistics they were trained under.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pretrained {
    /// Normalisation of inputs and outputs.
    pub normalisation: Normalisation,
    /// Laser RBM (905 Gaussian visible).
    pub laser: Rbm,
    /// Command RBM (10 Gaussian visible).
    pub command: Rbm,
    /// Joint RBM (binary, on the concatenated posteriors).
    pub joint: Rbm,
    /// Digests of the pretraining data sets.
    pub data_digests: Vec<String>,
}

/// The history of one RBM stage in the report.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RbmReport {
    /// Stage name.
    pub name: String,
    /// Best epoch.
    pub best_epoch: usize,
    /// Its validation reconstruction error.
    pub best_validation_error: f32,
    /// Every epoch.
    pub epochs: Vec<RbmEpoch>,
}

/// The history of one fine-tuning run in the report.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FinetuneReport {
    /// Model file stem.
    pub model: String,
    /// Best epoch (0: the initial model).
    pub best_epoch: usize,
    /// Validation errors of the best model.
    pub validation: ValidationErrors,
    /// Every epoch.
    pub epochs: Vec<EpochRecord>,
}

/// The report of a run.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Report {
    /// The config, as TOML.
    pub config_toml: String,
    /// Digests of the pretraining data sets.
    pub pretrain_data: Vec<String>,
    /// Digests of the fine-tuning data sets.
    pub finetune_data: Vec<String>,
    /// Training and validation windows of the pretraining data.
    pub pretrain_windows: (usize, usize),
    /// Training and validation windows of the fine-tuning data.
    pub finetune_windows: (usize, usize),
    /// The normalisation used.
    pub normalisation: Option<Normalisation>,
    /// The RBM stages run.
    pub rbms: Vec<RbmReport>,
    /// The fine-tuning runs.
    pub finetune: Vec<FinetuneReport>,
    /// Wall time in seconds.
    pub seconds: f64,
    /// Matrix threads used.
    pub threads: usize,
}

/// What to run.
pub struct Pipeline<'a> {
    /// Hyperparameters.
    pub config: TrainConfig,
    /// Output folder.
    pub out: PathBuf,
    /// Data sets for the RBMs.
    pub pretrain_data: &'a [Dataset],
    /// Data sets for fine-tuning.
    pub finetune_data: &'a [Dataset],
    /// A model to continue fine-tuning from (then only its target is fine-tuned).
    pub init: Option<Model>,
    /// Which models to fine-tune (ignored with `init`).
    pub targets: Vec<Target>,
}

#[derive(Serialize, Deserialize)]
struct Checkpoint<T> {
    key: String,
    state: T,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> PipelineError + '_ {
    move |source| PipelineError::Io { path: path.to_path_buf(), source }
}

/// Writes `bytes` to `path` through a temporary file, so that a crash leaves the old file.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), PipelineError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

fn save_postcard<T: Serialize>(path: &Path, value: &T) -> Result<(), PipelineError> {
    let bytes = postcard::to_stdvec(value)
        .map_err(|e| PipelineError::Corrupt { path: path.to_path_buf(), reason: e.to_string() })?;
    write_atomic(path, &bytes)
}

fn load_postcard<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, PipelineError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    postcard::from_bytes(&bytes).map_err(|e| PipelineError::Corrupt { path: path.to_path_buf(), reason: e.to_string() })
}

/// A checkpoint's state if it was written under `key`.
fn resume<T: for<'de> Deserialize<'de>>(path: &Path, key: &str, obs: &mut dyn Observer) -> Option<T> {
    if !path.exists() {
        return None;
    }
    match load_postcard::<Checkpoint<T>>(path) {
        Ok(c) if c.key == key => Some(c.state),
        Ok(_) => {
            obs.info(&format!("{} was written with another config or data; starting afresh", path.display()));
            None
        }
        Err(e) => {
            obs.info(&format!("ignoring unreadable checkpoint: {e}"));
            None
        }
    }
}

/// Training and validation windows of data sets, each split on its own.
fn split_windows(sets: &[Dataset], fraction: f64, norm: &Normalisation) -> (Windows, Windows) {
    let (mut train, mut val) = (Windows::empty(), Windows::empty());
    for set in sets {
        let (t, v) = data::split_frames(&set.frames, fraction);
        let period = set.header.period_s as f64;
        train.extend(&data::windows(t, period, norm));
        val.extend(&data::windows(v, period, norm));
    }
    (train, val)
}

fn digests(sets: &[Dataset]) -> Vec<String> {
    sets.iter().map(|d| d.digest()).collect()
}

fn created_unix_s() -> u64 {
    // SOURCE_DATE_EPOCH makes repeated runs byte-identical.
    std::env::var("SOURCE_DATE_EPOCH").ok().and_then(|s| s.parse().ok()).unwrap_or_else(|| {
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0)
    })
}

impl Pipeline<'_> {
    /// The `pretrained.rbms` path.
    pub fn pretrained_path(&self) -> PathBuf {
        self.out.join("pretrained.rbms")
    }

    /// Runs `stage` and writes the report.
    pub fn run(&self, stage: Stage, obs: &mut dyn Observer) -> Result<Report, PipelineError> {
        let started = std::time::Instant::now();
        let checkpoints = self.out.join("checkpoints");
        std::fs::create_dir_all(&checkpoints).map_err(io(&checkpoints))?;
        let threads =
            if self.config.threads == 0 { faer::get_global_parallelism().degree() } else { self.config.threads };
        let mut report = Report {
            config_toml: self.config.to_toml(),
            pretrain_data: digests(self.pretrain_data),
            finetune_data: digests(self.finetune_data),
            threads,
            ..Default::default()
        };
        let config_key = format!("{}|{:?}|{:?}", report.config_toml, report.pretrain_data, report.finetune_data);

        let mut pretrained = None;
        if matches!(stage, Stage::Pretrain | Stage::All) {
            pretrained = Some(self.pretrain(&checkpoints, &config_key, &mut report, obs)?);
        }
        if matches!(stage, Stage::Finetune | Stage::All) {
            self.finetune(pretrained, &checkpoints, &config_key, &mut report, obs)?;
        }
        report.seconds = started.elapsed().as_secs_f64();
        let path = self.out.join("report.json");
        let json = serde_json::to_string_pretty(&report).expect("the report serialises");
        write_atomic(&path, json.as_bytes())?;
        Ok(report)
    }

    fn normalisation(&self) -> Normalisation {
        let fraction = self.config.validation_fraction;
        let parts: Vec<&[mmae_sim::dataset::Frame]> = self
            .pretrain_data
            .iter()
            .chain(self.finetune_data)
            .map(|d| data::split_frames(&d.frames, fraction).0)
            .collect();
        data::fit_normalisation(parts)
    }

    fn pretrain(
        &self,
        checkpoints: &Path,
        key: &str,
        report: &mut Report,
        obs: &mut dyn Observer,
    ) -> Result<Pretrained, PipelineError> {
        let c = &self.config;
        let norm = self.normalisation();
        report.normalisation = Some(norm);
        let (train, val) = split_windows(self.pretrain_data, c.validation_fraction, &norm);
        report.pretrain_windows = (train.len(), val.len());
        if train.len() < c.laser_rbm.pcd.batch_size {
            return Err(PipelineError::Data {
                stage: "pretrain",
                reason: format!("{} training windows, fewer than one minibatch", train.len()),
            });
        }
        obs.info(&format!("pretraining on {} windows, validating on {}", train.len(), val.len()));
        let t = c.threads;
        let laser = self.rbm_stage(
            "laser_rbm",
            Visible::Gaussian,
            &train.laser,
            &val.laser,
            &c.laser_rbm,
            1,
            checkpoints,
            key,
            report,
            obs,
        )?;
        let command = self.rbm_stage(
            "command_rbm",
            Visible::Gaussian,
            &train.command,
            &val.command,
            &c.command_rbm,
            2,
            checkpoints,
            key,
            report,
            obs,
        )?;
        let joint_data = |w: &Windows| {
            let (pl, pc) = (posteriors(&laser, &w.laser, t), posteriors(&command, &w.command, t));
            let mut z = Mat::default();
            crate::autoencoder::hconcat(&pl, &pc, &mut z);
            z
        };
        let (jt, jv) = (joint_data(&train), joint_data(&val));
        let joint =
            self.rbm_stage("joint_rbm", Visible::Binary, &jt, &jv, &c.joint_rbm, 3, checkpoints, key, report, obs)?;
        let pretrained =
            Pretrained { normalisation: norm, laser, command, joint, data_digests: report.pretrain_data.clone() };
        save_postcard(&self.pretrained_path(), &pretrained)?;
        obs.info(&format!("wrote {}", self.pretrained_path().display()));
        Ok(pretrained)
    }

    #[allow(clippy::too_many_arguments)]
    fn rbm_stage(
        &self,
        name: &'static str,
        visible: Visible,
        train: &Mat,
        val: &Mat,
        stage: &RbmStage,
        salt: u64,
        checkpoints: &Path,
        key: &str,
        report: &mut Report,
        obs: &mut dyn Observer,
    ) -> Result<Rbm, PipelineError> {
        let path = checkpoints.join(format!("{name}.ckpt"));
        let seed = self.config.seed.wrapping_mul(1000).wrapping_add(salt);
        let mut training = match resume::<RbmTraining>(&path, key, obs) {
            Some(t) => {
                obs.info(&format!("{name}: resuming after epoch {}", t.epoch));
                t
            }
            None => RbmTraining::new(visible, train, stage, seed),
        };
        obs.stage(name, stage.max_epochs);
        while !training.finished(stage) {
            let e = training.train_epoch(train, val, stage, seed, self.config.threads, |d, n| obs.batch(d, n));
            obs.epoch(
                name,
                &format!(
                    "{name} epoch {:>3}: lr {:.2e}  train {:.4}  validation {:.4}{}  ({:.1} s)",
                    e.epoch,
                    e.learning_rate,
                    e.train_error,
                    e.validation_error,
                    if training.best_epoch == e.epoch { " *" } else { "" },
                    e.seconds
                ),
            );
            save_postcard(&path, &Checkpoint { key: key.to_string(), state: &training })?;
        }
        report.rbms.push(RbmReport {
            name: name.to_string(),
            best_epoch: training.best_epoch,
            best_validation_error: training.best_error,
            epochs: training.history.clone(),
        });
        Ok(training.best)
    }

    fn finetune(
        &self,
        pretrained: Option<Pretrained>,
        checkpoints: &Path,
        key: &str,
        report: &mut Report,
        obs: &mut dyn Observer,
    ) -> Result<(), PipelineError> {
        let c = &self.config;
        // Where the models start, and under which statistics.
        // The data the starting point was trained on counts as this model's data too.
        let mut earlier_data: Vec<String> = Vec::new();
        let (norm, starts): (Normalisation, Vec<(Target, Autoencoder)>) = match (&self.init, pretrained) {
            (Some(model), _) => {
                earlier_data.clone_from(&model.metadata.dataset_digests);
                (model.normalisation, vec![(Target::of_model(model), export::from_model(model)?)])
            }
            (None, pretrained) => {
                let p = match pretrained {
                    Some(p) => p,
                    None if self.pretrained_path().exists() => load_postcard(&self.pretrained_path())?,
                    None => return Err(PipelineError::NoPretrained(self.pretrained_path())),
                };
                earlier_data.clone_from(&p.data_digests);
                let starts = self
                    .targets
                    .iter()
                    .map(|&t| {
                        let ae = match t.kind() {
                            Kind::Mmae => Autoencoder::mmae_from_rbms(&p.laser, &p.command, &p.joint),
                            Kind::Smae => Autoencoder::smae_from_rbms(&p.laser, &p.command, &p.joint),
                        };
                        (t, ae)
                    })
                    .collect();
                (p.normalisation, starts)
            }
        };
        report.normalisation = Some(norm);
        let (train, val) = split_windows(self.finetune_data, c.validation_fraction, &norm);
        report.finetune_windows = (train.len(), val.len());
        if train.is_empty() {
            return Err(PipelineError::Data { stage: "finetune", reason: "no training windows".into() });
        }
        obs.info(&format!("fine-tuning on {} windows, validating on {}", train.len(), val.len()));
        for (target, start) in starts {
            let name = target.stem();
            let path = checkpoints.join(format!("{name}.ckpt"));
            let init_key = self.init.as_ref().map(|m| format!("{:?}", m.metadata)).unwrap_or_default();
            let key = format!("{key}|{name}|{init_key}");
            let mut state = match resume::<FinetuneState>(&path, &key, obs) {
                Some(s) => {
                    obs.info(&format!("{name}: resuming after epoch {}", s.epoch));
                    s
                }
                None => FinetuneState::new(start, target.frame_dropout(), &val, c.threads),
            };
            let seed = c.seed.wrapping_mul(1000).wrapping_add(10 + target as u64);
            obs.stage(name, c.finetune.max_epochs);
            while !state.finished(&c.finetune) {
                let e = crate::finetune::train_epoch(
                    &mut state,
                    &train,
                    &val,
                    &c.finetune,
                    &norm,
                    seed,
                    c.threads,
                    |d, n, _| obs.batch(d, n),
                );
                obs.epoch(
                    name,
                    &format!(
                        "{name} epoch {:>3}: lr {:.2e}  loss {:.4}  validation command {:.4} (newest) {:.4} (all)  laser {:.4}{}  ({:.1} s)",
                        e.epoch,
                        e.learning_rate,
                        e.train_loss,
                        e.validation.command_newest,
                        e.validation.command_all,
                        e.validation.laser,
                        if state.best_epoch == e.epoch { " *" } else { "" },
                        e.seconds
                    ),
                );
                save_postcard(&path, &Checkpoint { key: key.clone(), state: &state })?;
            }
            let best_val = crate::finetune::validate(&state.best, &val, c.threads);
            let metadata = TrainingMetadata {
                dataset_digests: earlier_data.iter().chain(&report.finetune_data).cloned().collect(),
                seed: c.seed,
                hyperparameters: c.as_pairs(),
                epochs: state.epoch as u32,
                validation_errors: vec![
                    ("command_newest".into(), best_val.command_newest),
                    ("command_all".into(), best_val.command_all),
                    ("laser".into(), best_val.laser),
                    ("best_epoch".into(), state.best_epoch as f32),
                ],
                tool_version: concat!("mmae-train ", env!("CARGO_PKG_VERSION")).to_string(),
                created_unix_s: created_unix_s(),
            };
            let model = export::to_model(&state.best, target.frame_dropout(), norm, metadata);
            let out = self.out.join(format!("{name}.mmae"));
            mmae_weights::save_path(&out, &model)
                .map_err(|source| PipelineError::Save { path: out.clone(), source })?;
            obs.info(&format!(
                "wrote {} (best epoch {}, validation newest-command error {:.4})",
                out.display(),
                state.best_epoch,
                best_val.command_newest
            ));
            report.finetune.push(FinetuneReport {
                model: name.to_string(),
                best_epoch: state.best_epoch,
                validation: best_val,
                epochs: state.history.clone(),
            });
        }
        Ok(())
    }
}
