//! `mmae eval paper`: the experiments of Sergeant et al. (ACRA 2015) with this project's
//! simulator, engine and shipped models, written as a report beside the paper's numbers.
//!
//! The paper's numbers beside ours are its successes of 10 in the complex world (Table 2), its
//! best result under laser noise (Table 3) and its successes of 6 missing-frame cases (Table 4);
//! the complex world and its ten poses are described in `../shared/worlds/README.md`.

mod levers;
mod report;

use crate::missing::{Missing, MissingIn};
use crate::paths::{find, load_model};
use crate::progress::Progress;
use crate::runner::{Job, Runner, Unwatched, run_jobs, total_ticks, trial_seed};
use crate::shard::{self, Shard};
use crate::suite::{self, Style, SuiteReport, SuiteWorld};
use crate::trial::{TrialRecord, trajectory_stride};
use anyhow::{Context, Result, bail};
use indicatif::ProgressBar;
use mmae_engine::{Mode, Precision};
use mmae_sim::trial::MissingFrames;
use mmae_sim::{Body, Pose, World};
use mmae_weights::Model;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Table 2: successes of 10 in the complex world, ZCI, PGCI, SMAE.
const PAPER_COMPLEX: [usize; 3] = [3, 3, 6];
/// Table 3: the best result of the noise experiment in the complex world, of 10.
const PAPER_NOISE_BEST: usize = 7;
/// Table 4: successes of the 6 missing-frame cases, ZCI, PGCI, SMAE.
const PAPER_MISSING: [usize; 3] = [1, 3, 1];
/// Table 3's noise levels, standard deviation in metres.
const NOISE_SIGMAS_M: [f64; 4] = [0.01, 0.1, 0.5, 1.0];
/// The simple worlds, built in.
const SIMPLE_WORLDS: [&str; 3] = ["short", "long", "curved"];
/// The short corridor's place in [`SIMPLE_WORLDS`]: the world of the long runs and the
/// missing-frame cases.
const SHORT: usize = 0;

/// The report's sections.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Section {
    /// Simple worlds from their start poses, and the long runs.
    Simple,
    /// The complex world from the paper's ten poses.
    Complex,
    /// Laser noise in the complex world and the short corridor.
    Noise,
    /// Missing frames in the short corridor.
    Missing,
    /// The levers beyond the paper's recipe, against it.
    Levers,
    /// The evaluation suite: generated office buildings that no model was trained on, every
    /// mode (as `mmae eval suite --style building`).
    Suite,
}

/// What `mmae eval paper` runs (its flags, as plain settings).
#[derive(Debug, Clone)]
pub struct PaperConfig {
    /// Report folder: README.md with the tables, results.json, plots/*.png.
    pub out: PathBuf,
    /// Folder holding the paper's complex world (complex.yaml, optionally complex.poses);
    /// `None`: ../shared/worlds, from here or from the workspace.
    pub worlds: Option<PathBuf>,
    /// Folder of the models under test; `None`: weights/shipped.
    pub weights_dir: Option<PathBuf>,
    /// Folder of the paper's recipe, the levers' baseline; `None`: weights/paper-recipe.
    pub baseline_dir: Option<PathBuf>,
    /// Folder of the lever models; `None`: trained/levers.
    pub levers_dir: Option<PathBuf>,
    /// Simulated seconds after which a trial stops.
    pub cap: f64,
    /// Length of the long run per mode in the short corridor, hours (0 skips it).
    pub long_run_hours: f64,
    /// Only the first N start poses of every world (0: all).
    pub max_poses: usize,
    /// Sections to run.
    pub sections: Vec<Section>,
    /// Worlds of the suite section (building style, seeded by `seed`).
    pub suite_worlds: usize,
    /// Seed of the laser noise; every trial's seed derives from it and its pose's place.
    pub seed: u64,
    /// Number format of the engine's weights.
    pub precision: Precision,
    /// The robot's body.
    pub body: Body,
    /// Threads (0: one per core).
    pub threads: usize,
    /// How the trials are stepped.
    pub runner: Runner,
    /// Run only this shard of the trials, and write only its results.json.
    pub shard: Option<Shard>,
}

/// The size of a planned run, told before it starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanSummary {
    /// Trials.
    pub trials: usize,
    /// Settings (table cells of several trials).
    pub settings: usize,
    /// Control ticks at the trials' caps.
    pub ticks: u64,
}

impl PlanSummary {
    /// Simulated hours at most.
    pub fn simulated_hours(&self) -> f64 {
        self.ticks as f64 * mmae_sim::robot::CONTROL_PERIOD_S / 3600.0
    }
}

/// What a run wrote.
#[derive(Debug, Clone)]
pub struct PaperReport {
    /// Every table, as markdown.
    pub tables: String,
    /// The report (README.md).
    pub readme: PathBuf,
    /// Every trial (results.json).
    pub json: PathBuf,
    /// Trajectory plots written.
    pub plots: usize,
    /// Wall time of the run, seconds.
    pub wall_s: f64,
}

/// A trained model and the mode it runs in: a column of the tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Controller {
    Zci,
    Pgci,
    Smae,
    /// The SMAE fine-tuned with whole frames dropped, in SMAE mode.
    SmaeFrameDropout,
}

impl Controller {
    /// The paper's three systems, in its order.
    const PAPER: [Self; 3] = [Self::Zci, Self::Pgci, Self::Smae];
    /// The three and the frame-dropout model.
    const ALL: [Self; 4] = [Self::Zci, Self::Pgci, Self::Smae, Self::SmaeFrameDropout];

    fn mode(self) -> Mode {
        match self {
            Self::Zci => Mode::Zci,
            Self::Pgci => Mode::Pgci,
            Self::Smae | Self::SmaeFrameDropout => Mode::Smae,
        }
    }

    fn weights_file(self) -> &'static str {
        match self {
            Self::Zci | Self::Pgci => "mmae.mmae",
            Self::Smae => "smae.mmae",
            Self::SmaeFrameDropout => "smae-frame-dropout.mmae",
        }
    }

    fn label(self) -> &'static str {
        match self {
            Self::SmaeFrameDropout => "SMAE frame-dropout",
            c => c.mode().label(),
        }
    }

    /// For file names and JSON.
    fn key(self) -> &'static str {
        match self {
            Self::SmaeFrameDropout => "smae-frame-dropout",
            c => c.mode().name(),
        }
    }
}

/// The loaded weights, one per file.
struct Models {
    dir: PathBuf,
    mmae: Model,
    smae: Model,
    smae_frame_dropout: Model,
}

impl Models {
    fn load(dir: &Path) -> Result<Self> {
        let load = |c: Controller| load_model(&dir.join(c.weights_file()));
        Ok(Self {
            dir: dir.to_path_buf(),
            mmae: load(Controller::Zci)?,
            smae: load(Controller::Smae)?,
            smae_frame_dropout: load(Controller::SmaeFrameDropout)?,
        })
    }

    fn of(&self, c: Controller) -> &Model {
        match c {
            Controller::Zci | Controller::Pgci => &self.mmae,
            Controller::Smae => &self.smae,
            Controller::SmaeFrameDropout => &self.smae_frame_dropout,
        }
    }
}

/// One setting: a controller in a world under one condition, from a list of poses.
#[derive(Debug, Clone)]
struct Setting {
    section: Section,
    /// Index into the loaded worlds.
    world: usize,
    controller: Controller,
    noise_sigma_m: f64,
    missing: Missing,
    dropout_policy: bool,
    cap_s: f64,
    poses: Vec<Pose>,
    /// Whether the setting gets a trajectory plot.
    plot: bool,
    /// Set for the long runs.
    long_run: bool,
    /// Set for the levers: the model, confidence and dynamics the row runs.
    lever: Option<levers::LeverRun>,
}

/// A setting's trials, in pose order (a shard's: only those it ran).
struct Group {
    setting: Setting,
    trials: Vec<TrialRecord>,
    /// Each trial's place in the run's list of trials (see [`crate::shard`]).
    places: Vec<usize>,
}

impl Group {
    fn successes(&self) -> usize {
        self.trials.iter().filter(|t| t.success).count()
    }
}

/// All results, looked up by what they are.
struct Results {
    /// The worlds' names; a setting's `world` indexes them.
    world_names: Vec<String>,
    groups: Vec<Group>,
    /// Why parts of the report are missing.
    notes: Vec<String>,
}

impl Results {
    fn find(&self, f: impl Fn(&Setting) -> bool) -> Option<&Group> {
        self.groups.iter().find(|g| f(&g.setting))
    }

    fn world_index(&self, name: &str) -> Option<usize> {
        self.world_names.iter().position(|w| w == name)
    }
}

/// Runs the sections `args` asks for and writes the report into `args.out`; `start` is told the
/// plan's size and gives the progress bar to count it on.
pub fn run(args: &PaperConfig, start: impl FnOnce(&PlanSummary) -> ProgressBar) -> Result<PaperReport> {
    let started = Instant::now();
    if !(args.cap.is_finite() && args.cap > 0.0) {
        bail!("--cap {}: must be a positive number of seconds", args.cap);
    }
    if !(args.long_run_hours.is_finite() && args.long_run_hours >= 0.0) {
        bail!("--long-run-hours {}: must be >= 0", args.long_run_hours);
    }
    let weights_dir = match &args.weights_dir {
        Some(d) => d.clone(),
        None => find(Path::new("weights/shipped"), "--weights-dir DIR")?,
    };
    let models = Models::load(&weights_dir)?;
    let wants = |s: Section| args.sections.contains(&s);
    let suite_worlds = if wants(Section::Suite) {
        if args.shard.is_some() {
            bail!(
                "--shard does not cover the suite section: leave suite out of --sections, and shard \
                 `mmae eval suite` runs by their --seed"
            );
        }
        if args.suite_worlds == 0 || args.suite_worlds > suite::MAX_WORLDS {
            bail!("--suite-worlds {}: a suite has 1 to {} worlds", args.suite_worlds, suite::MAX_WORLDS);
        }
        let mut worlds = suite::generate_worlds(Style::Building, args.suite_worlds, args.seed)?;
        for w in &mut worlds {
            w.poses = limit_poses(args, &w.poses);
        }
        worlds
    } else {
        Vec::new()
    };

    let mut worlds: Vec<World> = SIMPLE_WORLDS.iter().map(|n| World::builtin(n).expect("built-in world")).collect();
    let mut notes = Vec::new();
    let complex_poses = if wants(Section::Complex) || wants(Section::Noise) || wants(Section::Levers) {
        match complex_world(args.worlds.as_deref())? {
            Ok((world, poses)) => {
                worlds.push(world);
                Some(poses)
            }
            Err(why) => {
                eprintln!("{why}");
                notes.push(why);
                None
            }
        }
    } else {
        None
    };
    let mut settings = plan(args, &worlds, complex_poses.as_deref());
    let mut lever_models = levers::LeverModels::default();
    if wants(Section::Levers) {
        let baseline = match &args.baseline_dir {
            Some(d) => d.clone(),
            None => find(Path::new("weights/paper-recipe"), "--baseline-dir DIR")?,
        };
        let levers_dir = match &args.levers_dir {
            Some(d) => d.clone(),
            None => find(Path::new("trained/levers"), "--levers-dir DIR").unwrap_or_else(|_| "trained/levers".into()),
        };
        let dirs = levers::Dirs { baseline: &baseline, shipped: &weights_dir, levers: &levers_dir };
        let complex = complex_poses.as_ref().map(|p| (worlds.len() - 1, limit_poses(args, p)));
        let base = Setting { section: Section::Levers, ..Setting::default_for(args) };
        settings.extend(levers::plan(&base, &worlds, complex, &dirs, &mut lever_models, &mut notes)?);
    }
    let jobs: Vec<Job<'_>> = settings
        .iter()
        .flat_map(|s| {
            let stride = if s.plot { trajectory_stride(s.cap_s) } else { 0 };
            let grid = &worlds[s.world].grid;
            let model = match &s.lever {
                Some(l) => &lever_models.models[l.model].model,
                None => models.of(s.controller),
            };
            s.poses.iter().enumerate().map(move |(k, &start)| Job {
                grid,
                model,
                mode: s.controller.mode(),
                precision: args.precision,
                confidence: s.lever.as_ref().and_then(|l| l.confidence),
                missing: s.missing,
                dropout_policy: s.dropout_policy,
                noise_sigma_m: s.noise_sigma_m,
                dynamics: s.lever.as_ref().is_some_and(|l| l.dynamics),
                body: args.body,
                safety: false,
                cap_s: s.cap_s,
                start,
                seed: trial_seed(args.seed, k),
                trajectory_stride: stride,
            })
        })
        .collect();
    let places = shard::places(jobs.len(), args.shard);
    let jobs: Vec<Job<'_>> = places.iter().map(|&p| jobs[p].clone()).collect();
    let suite_settings = suite::TrialSettings {
        precision: args.precision,
        body: args.body,
        safety: false,
        cap_s: args.cap,
        trajectory_stride: trajectory_stride(args.cap),
    };
    let suite_job = |mode: Mode, grid, start, seed| {
        let model = models.of(if mode == Mode::Smae { Controller::Smae } else { Controller::Zci });
        suite_settings.job(model, mode, grid, start, seed)
    };
    let suite_modes: Vec<Mode> = Controller::PAPER.iter().map(|c| c.mode()).collect();
    let suite_trials = suite_worlds.iter().map(|w| w.poses.len()).sum::<usize>() * suite_modes.len();
    let suite_ticks = match suite_worlds.first() {
        Some(w) => total_ticks(&[suite_job(Mode::Smae, &w.grid, w.poses[0], 0)]) * suite_trials as u64,
        None => 0,
    };
    let summary = PlanSummary {
        trials: jobs.len() + suite_trials,
        settings: settings.len() + suite_worlds.len() * suite_modes.len(),
        ticks: total_ticks(&jobs) + suite_ticks,
    };
    let progress = Progress::new(start(&summary), summary.trials, summary.ticks);
    let records = run_jobs(&jobs, args.runner, args.threads, &progress, &Unwatched)?;
    let suite_report = if suite_worlds.is_empty() {
        None
    } else {
        let modes = suite::run(
            &suite_worlds,
            &suite_modes,
            suite_job,
            args.seed,
            args.runner,
            args.threads,
            &progress,
            &Unwatched,
        )?;
        Some(SuiteReport {
            style: Style::Building,
            seed: args.seed,
            world_seeds: suite_worlds.iter().map(|w| w.seed).collect(),
            safety: false,
            cap_s: args.cap,
            modes,
        })
    };
    progress.finish();
    let mut placed = places.iter().copied().zip(records).peekable();
    let mut first = 0;
    let groups: Vec<Group> = settings
        .into_iter()
        .map(|setting| {
            let end = first + setting.poses.len();
            let (mut trials, mut places) = (Vec::new(), Vec::new());
            while let Some((place, record)) = placed.next_if(|(p, _)| *p < end) {
                places.push(place);
                trials.push(record);
            }
            first = end;
            Group { setting, trials, places }
        })
        .collect();
    let world_names = worlds.iter().map(|w| w.name.clone()).collect();
    let results = Results { world_names, groups, notes };

    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let mut json = report::results_json(&results, args, &models.dir, &lever_models);
    if let Some(suite) = &suite_report {
        json["suite"] = suite.to_json();
    }
    let json_path = args.out.join("results.json");
    std::fs::write(&json_path, format!("{json:#}\n")).with_context(|| format!("writing {}", json_path.display()))?;
    let readme_path = args.out.join("README.md");
    if let Some(shard) = args.shard {
        // A shard's tables would be full of holes: its results wait for `mmae eval merge`.
        let wall_s = started.elapsed().as_secs_f64();
        let readme = report::shard_markdown(shard, places.len(), first, wall_s);
        std::fs::write(&readme_path, &readme).with_context(|| format!("writing {}", readme_path.display()))?;
        return Ok(PaperReport { tables: String::new(), readme: readme_path, json: json_path, plots: 0, wall_s });
    }
    let plots = report::write_plots(&results, &worlds, &args.out)?;
    if let Some(poses) = &complex_poses {
        let path = args.out.join("complex.poses");
        std::fs::write(&path, mmae_sim::poses::format(poses)).with_context(|| format!("writing {}", path.display()))?;
    }
    let mut tables = report::tables_markdown(&results);
    if let Some(suite) = &suite_report {
        tables += &suite_section(suite, &suite_worlds, &args.out)?;
    }
    let wall_s = started.elapsed().as_secs_f64();
    let readme = report::report_markdown(&tables, &plots, args, &models.dir, wall_s);
    std::fs::write(&readme_path, &readme).with_context(|| format!("writing {}", readme_path.display()))?;
    let suite_plots = suite_report.as_ref().map_or(0, |s| s.world_seeds.len() * s.modes.len());
    Ok(PaperReport { tables, readme: readme_path, json: json_path, plots: plots.len() + suite_plots, wall_s })
}

/// Writes the suite's own report into `out/suite` (its README.md, results.json and a
/// trajectory plot per world and mode) and gives its tables as the report's last section.
fn suite_section(suite: &SuiteReport, worlds: &[SuiteWorld], out: &Path) -> Result<String> {
    let dir = out.join("suite");
    suite.write(worlds, &dir)?;
    // The suite's headings one level down, under the section's.
    let body: String = suite
        .to_markdown()
        .lines()
        .skip_while(|l| l.starts_with("# ") || l.is_empty())
        .map(|l| if l.starts_with('#') { format!("#{l}\n") } else { format!("{l}\n") })
        .collect();
    Ok(format!(
        "## 6. Evaluation suite\n\n{} office buildings drawn as a map made from laser scans draws them \
         (`mmae worlds generate --style building`), no noise, the same trials as `mmae eval suite --style building \
         --worlds {} --seed SEED` with this report's seed, cap and robot. Plots and every trial: \
         [suite/](suite/README.md).\n\n{body}",
        suite.world_seeds.len(),
        suite.world_seeds.len(),
    ))
}

/// Writes the report of merged shards (`merged`, the whole run's results.json as
/// [`shard::merge`] gives it) into `out`: results.json and README.md with every table; the
/// trajectory plots need the trajectories, which only a run on one machine keeps.
pub fn write_merged(merged: &serde_json::Value, out: &Path) -> Result<PaperReport> {
    let results = report::results_of_json(merged)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let json_path = out.join("results.json");
    std::fs::write(&json_path, format!("{merged:#}\n")).with_context(|| format!("writing {}", json_path.display()))?;
    let tables = report::tables_markdown(&results);
    let readme = report::merged_markdown(&tables, merged);
    let readme_path = out.join("README.md");
    std::fs::write(&readme_path, &readme).with_context(|| format!("writing {}", readme_path.display()))?;
    Ok(PaperReport { tables, readme: readme_path, json: json_path, plots: 0, wall_s: 0.0 })
}

/// Every setting of the sections asked for. The complex world, when there, is the last of
/// `worlds`.
fn plan(args: &PaperConfig, worlds: &[World], complex_poses: Option<&[Pose]>) -> Vec<Setting> {
    let wants = |s: Section| args.sections.contains(&s);
    let limit = |poses: &[Pose]| limit_poses(args, poses);
    let complex = worlds.len() - 1;
    let base = Setting::default_for(args);

    let mut settings = Vec::new();
    if wants(Section::Simple) {
        for (w, world) in worlds.iter().enumerate().take(SIMPLE_WORLDS.len()) {
            for c in Controller::PAPER {
                settings.push(Setting {
                    world: w,
                    controller: c,
                    poses: limit(&world.start_poses),
                    plot: true,
                    ..base.clone()
                });
            }
        }
        if args.long_run_hours > 0.0 {
            for c in Controller::PAPER {
                settings.push(Setting {
                    controller: c,
                    cap_s: args.long_run_hours * 3600.0,
                    poses: limit(&worlds[SHORT].start_poses[..1]),
                    plot: true,
                    long_run: true,
                    ..base.clone()
                });
            }
        }
    }
    if let Some(poses) = complex_poses
        && wants(Section::Complex)
    {
        for c in Controller::PAPER {
            let s = Setting { section: Section::Complex, world: complex, controller: c, plot: true, ..base.clone() };
            settings.push(Setting { poses: limit(poses), ..s });
        }
    }
    if wants(Section::Noise) {
        for sigma in NOISE_SIGMAS_M {
            let mut places = vec![(SHORT, limit(&worlds[SHORT].start_poses), false)];
            if let Some(poses) = complex_poses {
                places.push((complex, limit(poses), true));
            }
            for (w, poses, plot) in places {
                for c in Controller::PAPER {
                    settings.push(Setting {
                        section: Section::Noise,
                        world: w,
                        controller: c,
                        noise_sigma_m: sigma,
                        poses: poses.clone(),
                        plot,
                        ..base.clone()
                    });
                }
            }
        }
    }
    if wants(Section::Missing) {
        for case in MissingFrames::PAPER_CASES {
            for (missing_in, policy) in
                [(MissingIn::Window, false), (MissingIn::Stream, false), (MissingIn::Stream, true)]
            {
                for c in Controller::ALL {
                    settings.push(Setting {
                        section: Section::Missing,
                        controller: c,
                        missing: Missing::case(case, missing_in),
                        dropout_policy: policy,
                        poses: limit(&worlds[SHORT].start_poses),
                        ..base.clone()
                    });
                }
            }
        }
    }

    settings
}

/// The first `--max-poses` of `poses` (all of them for 0).
fn limit_poses(args: &PaperConfig, poses: &[Pose]) -> Vec<Pose> {
    let n = if args.max_poses == 0 { poses.len() } else { args.max_poses.min(poses.len()) };
    poses[..n].to_vec()
}

impl Setting {
    /// The SMAE in the short corridor, nothing missing, at the run's cap, no poses yet.
    fn default_for(args: &PaperConfig) -> Self {
        Self {
            section: Section::Simple,
            world: SHORT,
            controller: Controller::Smae,
            noise_sigma_m: 0.0,
            missing: Missing::None,
            dropout_policy: false,
            cap_s: args.cap,
            poses: Vec::new(),
            plot: false,
            long_run: false,
            lever: None,
        }
    }
}

/// The complex world and its poses, or why it is not there.
fn complex_world(dir: Option<&Path>) -> Result<std::result::Result<(World, Vec<Pose>), String>> {
    let dir = match dir {
        Some(d) => d.to_path_buf(),
        None => match find(Path::new("../shared/worlds"), "--worlds DIR") {
            Ok(d) => d,
            Err(e) => return Ok(Err(format!("complex world skipped: {e}"))),
        },
    };
    let yaml = dir.join("complex.yaml");
    if !yaml.exists() {
        return Ok(Err(format!("complex world skipped: {} is absent", yaml.display())));
    }
    let world = World::load(&yaml).with_context(|| format!("loading {}", yaml.display()))?;
    let poses =
        if world.start_poses.is_empty() { mmae_sim::poses::paper_complex_poses() } else { world.start_poses.clone() };
    Ok(Ok((world, poses)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ten_poses_are_the_readmes() {
        let poses = mmae_sim::poses::PAPER_COMPLEX_POSES;
        assert_eq!(poses.len(), 10);
        assert_eq!(poses[2], (16.0, -14.8, 180.0));
        assert_eq!(PAPER_COMPLEX.iter().sum::<usize>(), 12);
    }
}
