//! Section 5 of `mmae eval paper`: the levers beyond the paper's recipe, each measured in the
//! complex world from the paper's ten poses against the paper's recipe (or, for the frame-dropout
//! model, on the paper's missing-frame cases), with time to collision and zig-zag.
//!
//! The models compared: the paper's recipe (`--baseline-dir`), the shipped models
//! (`--weights-dir`), and the lever models that `weights/train-levers.sh` trains
//! (`--levers-dir`: the general demonstrator's SMAE, the reactive demonstrator's SMAE without
//! noise in training, and the SMAE trained with actuator dynamics); a row whose weights file is
//! absent is skipped with a note.

use super::{Controller, Group, Results, SHORT, Section, Setting};
use crate::missing::{Missing, MissingIn};
use crate::paths::load_model;
use crate::table::Table;
use anyhow::{Result, anyhow};
use mmae_engine::calibrate::{confidence_distribution, percentile};
use mmae_engine::{Confidence, Engine, EngineConfig};
use mmae_sim::demonstrator::DemonstratorKind;
use mmae_sim::record::{self, RecordConfig};
use mmae_sim::trial::MissingFrames;
use mmae_sim::{BEAMS, Pose, World};
use mmae_weights::Model;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What a lever row runs beyond its model and mode.
#[derive(Debug, Clone, PartialEq)]
pub struct LeverRun {
    /// The row's title in the levers table.
    pub row: String,
    /// Index into [`LeverModels`].
    pub model: usize,
    /// Confidence threshold, when the confidence measure is on.
    pub confidence: Option<f32>,
    /// Actuator dynamics in the trials.
    pub dynamics: bool,
}

/// A weights file a lever row runs.
pub struct LeverModel {
    /// Where it came from.
    pub path: PathBuf,
    /// The weights.
    pub model: Model,
}

/// The weights the levers section runs, loaded once.
#[derive(Default)]
pub struct LeverModels {
    /// In the order they were loaded.
    pub models: Vec<LeverModel>,
}

impl LeverModels {
    /// Loads `path` (once) and returns its index; `None` when the file is absent.
    fn load(&mut self, path: &Path) -> Result<Option<usize>> {
        if let Some(k) = self.models.iter().position(|m| m.path == path) {
            return Ok(Some(k));
        }
        if !path.exists() {
            return Ok(None);
        }
        self.models.push(LeverModel { path: path.to_path_buf(), model: load_model(path)? });
        Ok(Some(self.models.len() - 1))
    }
}

/// Where the three sets of models live.
pub struct Dirs<'a> {
    /// The paper's recipe.
    pub baseline: &'a Path,
    /// The shipped models.
    pub shipped: &'a Path,
    /// The lever models of `weights/train-levers.sh`.
    pub levers: &'a Path,
}

/// The confidence threshold of `model`: the 99th percentile of its laser reconstruction error
/// over 600 s of the reactive demonstrator in the short corridor (`mmae calibrate` on such a
/// recording gives the same number).
pub fn calibrated_threshold(model: &Model) -> Result<f32> {
    let world = World::builtin("short").expect("built-in world");
    let config = RecordConfig {
        duration_s: 600.0,
        seed: 1,
        demonstrator: Some(DemonstratorKind::Reactive),
        ..Default::default()
    };
    let mut scans: Vec<[f32; BEAMS]> = Vec::new();
    record::drive(&world, &config, |tick| {
        scans.push(*tick.ranges);
        Ok(true)
    })?;
    let mode = match model.kind {
        mmae_weights::ModelKind::Smae => mmae_engine::Mode::Smae,
        mmae_weights::ModelKind::Mmae => mmae_engine::Mode::Zci,
    };
    let mut engine = Engine::from_model(model, EngineConfig::new(mode).with_confidence(Confidence::measure_only()))?;
    let errors = confidence_distribution(&mut engine, scans.iter().map(Some))?;
    percentile(&errors, 99.0).ok_or_else(|| anyhow!("no full window to calibrate the confidence measure on"))
}

/// One complex-world row of the levers table: its weights and what its trials add.
struct Row {
    title: String,
    /// Weights files and the modes each runs in.
    runs: Vec<(PathBuf, Vec<Controller>)>,
    confidence: bool,
    dynamics: bool,
    noise_sigma_m: f64,
}

impl Row {
    fn new(title: &str, runs: Vec<(PathBuf, Vec<Controller>)>) -> Self {
        Self { title: title.to_string(), runs, confidence: false, dynamics: false, noise_sigma_m: 0.0 }
    }

    /// With the confidence measure at the model's calibrated threshold.
    fn with_confidence(self) -> Self {
        Self { confidence: true, ..self }
    }

    /// With actuator dynamics in the trials.
    fn with_dynamics(self) -> Self {
        Self { dynamics: true, ..self }
    }

    /// With laser noise of this standard deviation in the trials.
    fn with_noise(self, sigma_m: f64) -> Self {
        Self { noise_sigma_m: sigma_m, ..self }
    }
}

/// The levers' settings; `notes` gets a line for every row skipped.
pub fn plan(
    base: &Setting,
    worlds: &[World],
    complex: Option<(usize, Vec<Pose>)>,
    dirs: &Dirs<'_>,
    models: &mut LeverModels,
    notes: &mut Vec<String>,
) -> Result<Vec<Setting>> {
    let mut settings = Vec::new();
    let missing_file = |path: &Path, row: &str, notes: &mut Vec<String>| {
        notes.push(format!("levers: '{row}' skipped, {} is absent (weights/train-levers.sh trains it)", path.display()))
    };
    if let Some((world, poses)) = complex {
        let baseline_smae = dirs.baseline.join("smae.mmae");
        let shipped_smae = dirs.shipped.join("smae.mmae");
        let mut thresholds = Vec::new();
        for path in [&baseline_smae, &shipped_smae] {
            if let Some(k) = models.load(path)? {
                thresholds.push((path.clone(), calibrated_threshold(&models.models[k].model)?));
            }
        }
        let threshold_of = |p: &Path| thresholds.iter().find(|(q, _)| q == p).map(|&(_, t)| t);
        let mmae = |dir: &Path| dir.join("mmae.mmae");
        let confidence = |p: &Path| threshold_of(p).map(|t| format!("{t:.3}")).unwrap_or_default();
        let reactive_smae = dirs.levers.join("smae-reactive.mmae");
        let mmae_and_smae = |dir: &Path, smae: &Path| {
            vec![(mmae(dir), vec![Controller::Zci, Controller::Pgci]), (smae.to_path_buf(), vec![Controller::Smae])]
        };
        let smae_only = |path: &Path| vec![(path.to_path_buf(), vec![Controller::Smae])];
        let rows = [
            Row::new(ROW_PAPER, mmae_and_smae(dirs.baseline, &baseline_smae)),
            Row::new(ROW_GENERAL, smae_only(&dirs.levers.join("smae-general.mmae"))),
            Row::new(ROW_REACTIVE, mmae_and_smae(dirs.shipped, &reactive_smae)),
            Row::new(ROW_NOISE_TRAINING, smae_only(&shipped_smae)),
            Row::new(
                &format!("confidence measure (threshold {}), paper's recipe", confidence(&baseline_smae)),
                smae_only(&baseline_smae),
            )
            .with_confidence(),
            Row::new(
                &format!("confidence measure (threshold {}), shipped", confidence(&shipped_smae)),
                smae_only(&shipped_smae),
            )
            .with_confidence(),
            Row::new(ROW_DYNAMICS_PAPER, smae_only(&baseline_smae)).with_dynamics(),
            Row::new(ROW_DYNAMICS_SHIPPED, smae_only(&shipped_smae)).with_dynamics(),
            Row::new(ROW_DYNAMICS_TRAINED, smae_only(&dirs.levers.join("smae-dynamics.mmae"))).with_dynamics(),
            Row::new(ROW_SIGMA_PAPER, mmae_and_smae(dirs.baseline, &baseline_smae)).with_noise(1.0),
            Row::new(ROW_SIGMA_REACTIVE, smae_only(&reactive_smae)).with_noise(1.0),
            Row::new(ROW_SIGMA_SHIPPED, smae_only(&shipped_smae)).with_noise(1.0),
        ];
        for row in rows {
            for (path, controllers) in row.runs {
                let Some(model) = models.load(&path)? else {
                    missing_file(&path, &row.title, notes);
                    continue;
                };
                let confidence = if row.confidence { threshold_of(&path) } else { None };
                for controller in controllers {
                    settings.push(Setting {
                        section: Section::Levers,
                        world,
                        controller,
                        noise_sigma_m: row.noise_sigma_m,
                        poses: poses.clone(),
                        lever: Some(LeverRun { row: row.title.clone(), model, confidence, dynamics: row.dynamics }),
                        ..base.clone()
                    });
                }
            }
        }
    } else {
        notes.push("levers: the complex-world rows need the complex world".into());
    }
    // The frame-dropout model against its SMAE on the paper's missing-frame cases: the first
    // start pose of the short corridor, as the paper ran them.
    for (dir, recipe) in [(dirs.baseline, "paper's recipe"), (dirs.shipped, "shipped")] {
        for (file, controller) in
            [("smae.mmae", Controller::Smae), ("smae-frame-dropout.mmae", Controller::SmaeFrameDropout)]
        {
            let row = format!("{ROW_FRAME_DROPOUT}, {recipe}");
            let path = dir.join(file);
            let Some(model) = models.load(&path)? else {
                missing_file(&path, &row, notes);
                continue;
            };
            for case in MissingFrames::PAPER_CASES {
                settings.push(Setting {
                    section: Section::Levers,
                    world: SHORT,
                    controller,
                    missing: Missing::case(case, MissingIn::Window),
                    poses: worlds[SHORT].start_poses[..1].to_vec(),
                    lever: Some(LeverRun { row: row.clone(), model, confidence: None, dynamics: false }),
                    ..base.clone()
                });
            }
        }
    }
    Ok(settings)
}

const ROW_PAPER: &str = "paper's recipe: goal-driven demonstrators in the endless and short corridors";
const ROW_GENERAL: &str = "richer demonstrations, goal-driven: the general demonstrator in generated worlds";
const ROW_REACTIVE: &str = "richer demonstrations, reactive: the reactive demonstrator in generated worlds";
const ROW_NOISE_TRAINING: &str =
    "reactive demonstrations and laser noise up to 1.2 m on 30 % of the training windows (shipped)";
const ROW_DYNAMICS_PAPER: &str = "actuator dynamics in the trials, paper's recipe";
const ROW_DYNAMICS_SHIPPED: &str = "actuator dynamics in the trials, shipped";
const ROW_DYNAMICS_TRAINED: &str = "actuator dynamics in training and in the trials";
const ROW_SIGMA_PAPER: &str = "laser noise sigma = 1.0 m in the trials, paper's recipe";
const ROW_SIGMA_REACTIVE: &str =
    "laser noise sigma = 1.0 m in the trials, reactive demonstrations without noise in training";
const ROW_SIGMA_SHIPPED: &str = "laser noise sigma = 1.0 m in the trials, shipped";
const ROW_FRAME_DROPOUT: &str = "frame-dropout model: the paper's missing-frame cases";

/// The levers table.
pub fn table(r: &Results, md: &mut String) {
    let groups: Vec<&Group> = r.groups.iter().filter(|g| g.setting.section == Section::Levers).collect();
    if groups.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "## 5. Levers beyond the paper's recipe\n\n\
         Each lever against the paper's recipe, in the complex world from the paper's ten poses (the \
         frame-dropout rows: the six missing-frame cases of section 4 from the first pose of the short corridor). \
         Mean time is the mean time to collision or to the cap; turn reversals per minute count how often the \
         commanded turn flips from left to right or back (beyond 0.1 rad/s), the zig-zag a real P3-DX shows when \
         its motors lag the commands. The laser-noise rows add Gaussian noise of sigma = 1.0 m to every \
         range in the trials, the strongest of Table 3. Confidence thresholds are the 99th percentile of \
         each model's laser reconstruction error over 600 s of the reactive demonstrator in the short \
         corridor.\n"
    );
    let mut t = Table::new(["lever", "mode", "successes", "mean time s", "mean speed m/s", "turn reversals/min"])
        .left_aligned(2);
    let mut seen: Vec<(&str, Controller)> = Vec::new();
    for g in &groups {
        let lever = g.setting.lever.as_ref().expect("lever settings carry their lever");
        let key = (lever.row.as_str(), g.setting.controller);
        if seen.contains(&key) {
            continue;
        }
        seen.push(key);
        let same: Vec<&&Group> = groups
            .iter()
            .filter(|h| {
                h.setting.controller == key.1 && h.setting.lever.as_ref().is_some_and(|l| l.row.as_str() == key.0)
            })
            .collect();
        let trials: Vec<_> = same.iter().flat_map(|h| &h.trials).collect();
        let n = trials.len() as f64;
        let successes = trials.iter().filter(|t| t.success).count();
        let of = if same.len() > 1 {
            format!("{successes}/{} cases", same.len())
        } else {
            format!("{successes}/{}", trials.len())
        };
        t.row([
            lever.row.clone(),
            g.setting.controller.label().to_string(),
            of,
            format!("{:.0}", trials.iter().map(|t| t.time_s).sum::<f64>() / n),
            format!("{:.3}", trials.iter().map(|t| t.mean_speed_mps).sum::<f64>() / n),
            format!("{:.1}", trials.iter().map(|t| t.turn_reversals_per_min).sum::<f64>() / n),
        ]);
    }
    md.push_str(&t.to_markdown());
    md.push('\n');
}
