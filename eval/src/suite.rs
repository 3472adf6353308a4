//! The evaluation suite (`mmae eval suite`): generated worlds that no model was trained on, ten
//! start poses each, every mode, and a table per mode.
//!
//! The worlds come from evaluation seeds, kept apart from every seed the project trains on:
//! world `k` of a suite with seed `S` is generated from `EVALUATION_SEED_BASE + S * 1000 + k`,
//! and the training scripts (`weights/record-demonstrations.sh`) generate their worlds from
//! seeds below [`EVALUATION_SEED_BASE`]. The same seed gives the same worlds and, trials being
//! deterministic, the same tables.

use crate::missing::Missing;
use crate::plot::trajectories_png;
use crate::progress::Progress;
use crate::runner::{Job, RunObserver, Runner, run_jobs, trial_seed};
use crate::table::Table;
use crate::trial::{TrialRecord, pose_json};
use anyhow::{Context, Result, bail};
use mmae_engine::{Mode, Precision};
use mmae_sim::building::{self, BuildingConfig};
use mmae_sim::generate::{self, GeneratorConfig};
use mmae_sim::{Body, Grid, Pose};
use mmae_weights::Model;
use serde_json::{Value, json};
use std::path::Path;

/// The least seed of an evaluation world; training worlds are generated from seeds below it.
pub const EVALUATION_SEED_BASE: u64 = 1_000_000;
/// Worlds a suite can hold: the seeds of two suites never overlap.
pub const MAX_WORLDS: usize = 1000;
/// Start poses driven in each world.
pub const POSES_PER_WORLD: usize = 10;

/// How the suite's worlds are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// Office buildings as a map made from laser scans shows them (`mmae worlds generate
    /// --style building`).
    Building,
    /// Clean corridors, junctions and rooms (`mmae worlds generate`, the default style).
    Corridors,
}

impl Style {
    /// The name the command line uses.
    pub fn name(self) -> &'static str {
        match self {
            Style::Building => "building",
            Style::Corridors => "corridors",
        }
    }
}

/// The seed of world `index` of the suite seeded `seed`.
pub fn world_seed(seed: u64, index: usize) -> Result<u64> {
    if index >= MAX_WORLDS {
        bail!("a suite holds at most {MAX_WORLDS} worlds");
    }
    seed.checked_mul(MAX_WORLDS as u64)
        .and_then(|s| s.checked_add(EVALUATION_SEED_BASE + index as u64))
        .with_context(|| format!("--seed {seed} is too large: the world seeds would overflow"))
}

/// What the output says of the seeds.
pub fn seeds_note(style: Style, seeds: &[u64]) -> String {
    let range = match (seeds.first(), seeds.last()) {
        (Some(a), Some(b)) => format!("{a}..={b}"),
        _ => "none".into(),
    };
    format!(
        "evaluation worlds: {} style, seeds {range}; training worlds are generated from seeds below {} \
         (weights/record-demonstrations.sh), so no world here was trained on",
        style.name(),
        EVALUATION_SEED_BASE
    )
}

/// One world of the suite.
pub struct SuiteWorld {
    /// Its generator seed.
    pub seed: u64,
    /// The map.
    pub grid: Grid,
    /// The start poses driven (at most [`POSES_PER_WORLD`]).
    pub poses: Vec<Pose>,
}

/// Generates the `count` worlds of the suite seeded `seed`.
pub fn generate_worlds(style: Style, count: usize, seed: u64) -> Result<Vec<SuiteWorld>> {
    (0..count)
        .map(|k| {
            let seed = world_seed(seed, k)?;
            let (grid, mut poses) = match style {
                Style::Building => {
                    let b = building::generate(seed, &BuildingConfig::default());
                    (b.grid, b.start_poses)
                }
                Style::Corridors => {
                    let w = generate::generate(seed, &GeneratorConfig::default());
                    (w.grid, w.start_poses)
                }
            };
            poses.truncate(POSES_PER_WORLD);
            if poses.is_empty() {
                bail!("world seed {seed} has no start pose");
            }
            Ok(SuiteWorld { seed, grid, poses })
        })
        .collect()
}

/// The trials of one mode: per world, per pose.
pub struct ModeResults {
    /// The mode.
    pub mode: Mode,
    /// `trials[w][p]`: world `w`, pose `p`.
    pub trials: Vec<Vec<TrialRecord>>,
}

/// Figures over a set of trials.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Trials.
    pub trials: usize,
    /// Successes by the paper's rule.
    pub successes: usize,
    /// Mean time to collision (or the cap), seconds.
    pub mean_time_s: f64,
    /// Trials that ended in a collision.
    pub collisions: usize,
    /// Mean of the trials' mean speeds, m/s.
    pub mean_speed_mps: f64,
    /// Mean turn reversals per minute.
    pub turn_reversals_per_min: f64,
    /// Share of control ticks the safety governor limited (0 when it was off).
    pub safety_limited_share: f64,
}

impl Summary {
    /// The figures of `trials`.
    pub fn of<'a>(trials: impl IntoIterator<Item = &'a TrialRecord>) -> Self {
        let trials: Vec<&TrialRecord> = trials.into_iter().collect();
        let n = trials.len().max(1) as f64;
        let mean = |f: &dyn Fn(&TrialRecord) -> f64| trials.iter().map(|t| f(t)).sum::<f64>() / n;
        let ticks: u64 = trials.iter().map(|t| t.ticks()).sum();
        let limited: u64 = trials.iter().map(|t| t.safety_limited_ticks).sum();
        Summary {
            trials: trials.len(),
            successes: trials.iter().filter(|t| t.success).count(),
            mean_time_s: mean(&|t| t.time_s),
            collisions: trials.iter().filter(|t| t.collided()).count(),
            mean_speed_mps: mean(&|t| t.mean_speed_mps),
            turn_reversals_per_min: mean(&|t| t.turn_reversals_per_min),
            safety_limited_share: if ticks == 0 { 0.0 } else { limited as f64 / ticks as f64 },
        }
    }

    /// Successes per world of ten poses.
    pub fn successes_per_ten(&self) -> f64 {
        if self.trials == 0 { 0.0 } else { 10.0 * self.successes as f64 / self.trials as f64 }
    }

    fn to_json(self) -> Value {
        json!({
            "trials": self.trials,
            "successes": self.successes,
            "successes_per_10": self.successes_per_ten(),
            "mean_time_s": self.mean_time_s,
            "collisions": self.collisions,
            "mean_speed_mps": self.mean_speed_mps,
            "turn_reversals_per_min": self.turn_reversals_per_min,
            "safety_limited_share": self.safety_limited_share,
        })
    }
}

/// A whole suite's results.
pub struct SuiteReport {
    /// How the worlds were drawn.
    pub style: Style,
    /// The suite's seed.
    pub seed: u64,
    /// Each world's generator seed.
    pub world_seeds: Vec<u64>,
    /// Whether the safety governor ran.
    pub safety: bool,
    /// The trials' cap, seconds.
    pub cap_s: f64,
    /// Per mode.
    pub modes: Vec<ModeResults>,
}

/// How a suite's trials run: the engine alone (no dropout policy, no confidence measure) on a
/// clean laser that gives every frame, with these settings.
#[derive(Debug, Clone, Copy)]
pub struct TrialSettings {
    pub precision: Precision,
    pub body: Body,
    /// The safety governor after the network.
    pub safety: bool,
    pub cap_s: f64,
    /// Every n-th tick of the path kept (0: only the end).
    pub trajectory_stride: usize,
}

impl TrialSettings {
    /// The trial of `mode`, with `model`, from `start` in `grid`.
    pub fn job<'a>(&self, model: &'a Model, mode: Mode, grid: &'a Grid, start: Pose, seed: u64) -> Job<'a> {
        Job {
            grid,
            model,
            mode,
            precision: self.precision,
            confidence: None,
            missing: Missing::None,
            dropout_policy: false,
            noise_sigma_m: 0.0,
            dynamics: false,
            body: self.body,
            safety: self.safety,
            cap_s: self.cap_s,
            start,
            seed,
            trajectory_stride: self.trajectory_stride,
        }
    }
}

/// Runs every mode's trials in every world: `job(mode, world, pose, seed)` makes each trial's
/// job (the caller knows the models and settings).
#[allow(clippy::too_many_arguments)]
pub fn run<'a>(
    worlds: &'a [SuiteWorld],
    modes: &[Mode],
    job: impl Fn(Mode, &'a Grid, Pose, u64) -> Job<'a>,
    seed: u64,
    runner: Runner,
    threads: usize,
    progress: &Progress,
    observer: &dyn RunObserver,
) -> Result<Vec<ModeResults>> {
    let mut jobs = Vec::new();
    for &mode in modes {
        for world in worlds {
            for (p, &pose) in world.poses.iter().enumerate() {
                jobs.push(job(mode, &world.grid, pose, trial_seed(seed ^ world.seed, p)));
            }
        }
    }
    // All modes in one run, so the lockstep batch is as large as it can be.
    let mut records = run_jobs(&jobs, runner, threads, progress, observer)?.into_iter();
    Ok(modes
        .iter()
        .map(|&mode| ModeResults {
            mode,
            trials: worlds.iter().map(|w| records.by_ref().take(w.poses.len()).collect()).collect(),
        })
        .collect())
}

impl SuiteReport {
    /// Start poses driven in each world: [`POSES_PER_WORLD`], or fewer where a world has fewer
    /// or a run limited them.
    pub fn poses_per_world(&self) -> usize {
        self.modes.iter().flat_map(|m| m.trials.iter().map(Vec::len)).max().unwrap_or(0)
    }

    /// The figures of one mode over the whole suite.
    pub fn summary(results: &ModeResults) -> Summary {
        Summary::of(results.trials.iter().flatten())
    }

    /// The tables, as Markdown: one per mode (a row per world and the whole suite).
    pub fn to_markdown(&self) -> String {
        let mut out = format!(
            "# Evaluation suite: {} worlds, {} style, seed {}\n\n{}.\n\nUp to {} start poses a world, {} s cap, safety \
             governor {}.\n\n",
            self.world_seeds.len(),
            self.style.name(),
            self.seed,
            seeds_note(self.style, &self.world_seeds),
            self.poses_per_world(),
            self.cap_s,
            if self.safety { "on" } else { "off" }
        );
        let header = [
            "world seed",
            "successes",
            "mean time s",
            "collisions",
            "mean speed m/s",
            "turn reversals/min",
            "safety-limited ticks",
        ];
        let row = |table: &mut Table, name: String, s: Summary| {
            table.row([
                name,
                format!("{}/{}", s.successes, s.trials),
                format!("{:.0}", s.mean_time_s),
                s.collisions.to_string(),
                format!("{:.2}", s.mean_speed_mps),
                format!("{:.1}", s.turn_reversals_per_min),
                format!("{:.1} %", 100.0 * s.safety_limited_share),
            ])
        };
        for results in &self.modes {
            let mut table = Table::new(header).left_aligned(1);
            for (seed, trials) in self.world_seeds.iter().zip(&results.trials) {
                row(&mut table, seed.to_string(), Summary::of(trials));
            }
            let all = Self::summary(results);
            row(&mut table, format!("all ({:.1}/10 a world)", all.successes_per_ten()), all);
            out += &format!("## {}\n\n{}\n", results.mode.label(), table.to_markdown());
        }
        out
    }

    /// Everything as one JSON object.
    pub fn to_json(&self) -> Value {
        let modes: serde_json::Map<String, Value> = self
            .modes
            .iter()
            .map(|r| {
                let worlds: Vec<Value> = self
                    .world_seeds
                    .iter()
                    .zip(&r.trials)
                    .map(|(seed, trials)| {
                        let mut w = Summary::of(trials).to_json();
                        w["seed"] = json!(seed);
                        w["trials"] = json!(trials.iter().map(TrialRecord::to_json).collect::<Vec<_>>());
                        w
                    })
                    .collect();
                let mut m = Self::summary(r).to_json();
                m["worlds"] = json!(worlds);
                (r.mode.label().to_lowercase(), m)
            })
            .collect();
        json!({
            "style": self.style.name(),
            "seed": self.seed,
            "world_seeds": self.world_seeds,
            "evaluation_seed_base": EVALUATION_SEED_BASE,
            "seeds_disjoint_from_training": true,
            "seeds_note": seeds_note(self.style, &self.world_seeds),
            "poses_per_world": self.poses_per_world(),
            "cap_s": self.cap_s,
            "safety": self.safety,
            "modes": modes,
        })
    }

    /// Writes `README.md` (the tables), `results.json` and `plots/<seed>-<mode>.png` into `out`.
    pub fn write(&self, worlds: &[SuiteWorld], out: &Path) -> Result<()> {
        let plots = out.join("plots");
        std::fs::create_dir_all(&plots).with_context(|| format!("creating {}", plots.display()))?;
        std::fs::write(out.join("README.md"), self.to_markdown())
            .with_context(|| format!("writing {}", out.join("README.md").display()))?;
        let json = serde_json::to_string_pretty(&self.to_json())?;
        std::fs::write(out.join("results.json"), json)
            .with_context(|| format!("writing {}", out.join("results.json").display()))?;
        for results in &self.modes {
            for (world, trials) in worlds.iter().zip(&results.trials) {
                let name = format!("{}-{}.png", world.seed, results.mode.label().to_lowercase());
                trajectories_png(&world.grid, trials, &plots.join(name))?;
            }
        }
        Ok(())
    }
}

/// The start poses of a world as JSON (for `--list`-style output and tests).
pub fn poses_json(world: &SuiteWorld) -> Value {
    json!(world.poses.iter().map(pose_json).collect::<Vec<_>>())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn world_seeds_stay_apart_from_training_and_from_other_suites() {
        assert_eq!(world_seed(0, 0).unwrap(), EVALUATION_SEED_BASE);
        assert_eq!(world_seed(3, 19).unwrap(), EVALUATION_SEED_BASE + 3019);
        // Suite 0's last world is below suite 1's first.
        assert!(world_seed(0, MAX_WORLDS - 1).unwrap() < world_seed(1, 0).unwrap());
        assert!(world_seed(0, MAX_WORLDS).is_err());
        assert!(world_seed(u64::MAX / 2, 0).is_err());
        let note = seeds_note(Style::Building, &[1_000_000, 1_000_019]);
        assert!(note.contains("1000000..=1000019") && note.contains("below 1000000"), "{note}");
    }

    #[test]
    fn the_same_seed_gives_the_same_worlds_with_ten_poses_each() {
        let a = generate_worlds(Style::Building, 2, 7).unwrap();
        let b = generate_worlds(Style::Building, 2, 7).unwrap();
        for (a, b) in a.iter().zip(&b) {
            assert_eq!(a.seed, b.seed);
            assert_eq!(poses_json(a), poses_json(b));
            assert_eq!(a.poses.len(), POSES_PER_WORLD);
        }
        assert_ne!(poses_json(&a[0]), poses_json(&a[1]));
    }
}
