//! `mmae eval paper`: the flags of the paper's experiments (run by [`mmae_eval::paper`]) and
//! the printing of their tables.

use super::PrecisionArg;
use anyhow::Result;
use mmae_eval::Runner;
use mmae_eval::paper::{PaperConfig, Section};
use mmae_eval::shard::Shard;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Report folder: README.md with the tables, results.json, plots/*.png.
    #[arg(long, default_value = "report")]
    out: PathBuf,
    /// Folder holding the paper's complex world (complex.yaml, optionally complex.poses)
    /// [default: ../shared/worlds, from here or from the workspace]. Without it the
    /// complex-world experiments are skipped.
    #[arg(long)]
    worlds: Option<PathBuf>,
    /// Folder of the models under test: mmae.mmae, smae.mmae and smae-frame-dropout.mmae
    /// [default: weights/shipped, the shipped models, from here or from the workspace].
    #[arg(long)]
    weights_dir: Option<PathBuf>,
    /// Folder of the paper's recipe, the levers' baseline: mmae.mmae, smae.mmae and
    /// smae-frame-dropout.mmae [default: weights/paper-recipe].
    #[arg(long)]
    baseline_dir: Option<PathBuf>,
    /// Folder of the lever models smae-general.mmae, smae-reactive.mmae and smae-dynamics.mmae,
    /// as weights/train-levers.sh writes them [default: trained/levers]; rows whose file is absent
    /// are skipped with a note.
    #[arg(long)]
    levers_dir: Option<PathBuf>,
    /// Simulated seconds after which a trial stops (the paper: 600).
    #[arg(long, default_value_t = 600.0)]
    cap: f64,
    /// Length of the long run per mode in the short corridor, hours of simulated time (0 skips it).
    #[arg(long, default_value_t = 12.0)]
    long_run_hours: f64,
    /// Use only the first N start poses of every world (0: all), for a quick look.
    #[arg(long, default_value_t = 0)]
    max_poses: usize,
    /// Sections to run (add suite for the evaluation suite in generated buildings).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "simple,complex,noise,missing,levers")]
    sections: Vec<Section>,
    /// Worlds of the suite section: generated office buildings, seeded by --seed as
    /// `mmae eval suite --style building --seed SEED` seeds them (none was trained on).
    #[arg(long, default_value_t = 20)]
    suite_worlds: usize,
    /// Seed of the laser noise; every trial's seed derives from it and its pose's place.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number format of the engine's weights.
    #[arg(long, value_enum, default_value = "f32")]
    precision: PrecisionArg,
    /// The robot's body: its footprint about the axle and where its laser sits (the paper's
    /// Stage robot by default, so that the tables compare with the paper's).
    #[arg(long, value_enum, default_value = "stage")]
    robot: crate::cmd::RobotArg,
    /// Threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// How the trials are stepped: lockstep (all together, a tick at a time, on every core) or
    /// single (each thread runs whole trials one by one); the results are the same bit for bit.
    #[arg(long, value_enum, default_value = "lockstep")]
    runner: Runner,
    /// Run only shard K of N of the run's trials (every N-th of the list of all settings' trials,
    /// from the K-th) and write only their results.json into --out; `mmae eval merge
    /// DIR1/results.json DIR2/results.json ... --out DIR` joins the shards into the whole report.
    #[arg(long, value_name = "K/N")]
    shard: Option<Shard>,
}

pub fn run(args: Args) -> Result<()> {
    let config = PaperConfig {
        out: args.out,
        worlds: args.worlds,
        weights_dir: args.weights_dir,
        baseline_dir: args.baseline_dir,
        levers_dir: args.levers_dir,
        cap: args.cap,
        long_run_hours: args.long_run_hours,
        max_poses: args.max_poses,
        sections: args.sections,
        suite_worlds: args.suite_worlds,
        seed: args.seed,
        precision: args.precision.precision(),
        body: args.robot.body(),
        threads: args.threads,
        runner: args.runner,
        shard: args.shard,
    };
    let report = mmae_eval::paper::run(&config, |plan| {
        let shard = config.shard.map(|s| format!(" (shard {s})")).unwrap_or_default();
        eprintln!(
            "{} trials in {} settings{shard}, {:.1} simulated hours at most",
            plan.trials,
            plan.settings,
            plan.simulated_hours()
        );
        crate::progress::bar(plan.ticks, "control steps")
    })?;
    print!("{}", report.tables);
    println!(
        "\nwall time {:.0} s; wrote {}, {} and {} plots",
        report.wall_s,
        report.readme.display(),
        report.json.display(),
        report.plots
    );
    Ok(())
}
