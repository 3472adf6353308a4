//! `mmae eval suite`: every mode in many generated worlds that no model was trained on.

use super::{ModeArg, OnOff, PrecisionArg};
use anyhow::{Result, bail};
use mmae_engine::Mode;
use mmae_eval::paths::{default_weights, load_model};
use mmae_eval::progress::Progress;
use mmae_eval::suite::{self, MAX_WORLDS, Style, SuiteReport};
use mmae_eval::{Runner, Unwatched, total_ticks};
use std::path::PathBuf;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum StyleArg {
    /// Office buildings as a map made from laser scans draws them: walls of points with gaps,
    /// furniture, open and closed doors, alcoves, pillars (`mmae worlds generate --style building`).
    Building,
    /// Clean corridors, junctions and rooms (`mmae worlds generate`).
    Corridors,
}

#[derive(Debug, clap::Args)]
#[command(after_help = "World k of the suite (from 0) is generated from seed 1000000 + 1000 * SEED + k; the \
    project's training worlds come from seeds below 1000000, so no world of a suite was trained on, and the \
    output says so. Each world is driven from its ten start poses (in corridors, 0.7-1.5 m from the nearest \
    wall, at least 5 m free ahead) in every mode; a trial is a success by the paper's rule (more than 60 s \
    before its first collision, mean speed at least 0.1 m/s). The same seed gives the same worlds and tables.")]
pub struct Args {
    /// How the worlds are drawn.
    #[arg(long, value_enum, default_value = "building")]
    style: StyleArg,
    /// How many worlds (at most 1000).
    #[arg(long, default_value_t = 20)]
    worlds: usize,
    /// The suite's seed: which worlds, and the seeds of their trials.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The modes to run, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_values = ["zci", "pgci", "smae"])]
    modes: Vec<ModeArg>,
    /// The MMAE for zci and pgci [default: the shipped weights/shipped/mmae.mmae].
    #[arg(long)]
    mmae_weights: Option<PathBuf>,
    /// The SMAE [default: the shipped weights/shipped/smae.mmae].
    #[arg(long)]
    smae_weights: Option<PathBuf>,
    /// Simulated seconds after which a trial stops.
    #[arg(long, default_value_t = 600.0)]
    cap: f64,
    /// The robot's body: its footprint about the axle and where its laser sits.
    #[arg(long, value_enum, default_value = "p3dx")]
    robot: crate::cmd::RobotArg,
    /// Run the controller's safety governor after the network; the share of ticks it limited is
    /// reported.
    #[arg(long, value_enum, default_value = "off")]
    safety: OnOff,
    /// Number format of the engine's weights.
    #[arg(long, value_enum, default_value = "f32")]
    precision: PrecisionArg,
    /// Threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// How the trials are stepped (the results are the same bit for bit).
    #[arg(long, value_enum, default_value = "lockstep")]
    runner: Runner,
    /// Folder for README.md (the tables), results.json (every trial) and plots/<seed>-<mode>.png.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print one JSON object instead of the tables (no progress bar).
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> Result<()> {
    if args.worlds == 0 || args.worlds > MAX_WORLDS {
        bail!("--worlds {}: a suite has 1 to {MAX_WORLDS} worlds", args.worlds);
    }
    if !(args.cap.is_finite() && args.cap > 0.0) {
        bail!("--cap {}: must be a positive number of seconds", args.cap);
    }
    let mut modes: Vec<Mode> = Vec::new();
    for m in args.modes.iter().map(|m| m.mode()) {
        if !modes.contains(&m) {
            modes.push(m);
        }
    }
    let style = match args.style {
        StyleArg::Building => Style::Building,
        StyleArg::Corridors => Style::Corridors,
    };
    let weights = |given: &Option<PathBuf>, mode| match given {
        Some(p) => Ok(p.clone()),
        None => default_weights(mode),
    };
    let needs_mmae = modes.iter().any(|m| *m != Mode::Smae);
    let mmae = if needs_mmae { Some(load_model(&weights(&args.mmae_weights, Mode::Zci)?)?) } else { None };
    let smae =
        if modes.contains(&Mode::Smae) { Some(load_model(&weights(&args.smae_weights, Mode::Smae)?)?) } else { None };

    if !args.json {
        eprintln!("generating {} {} worlds ...", args.worlds, style.name());
    }
    let worlds = suite::generate_worlds(style, args.worlds, args.seed)?;
    let world_seeds: Vec<u64> = worlds.iter().map(|w| w.seed).collect();
    if !args.json {
        println!("{}", suite::seeds_note(style, &world_seeds));
    }
    let settings = suite::TrialSettings {
        precision: args.precision.precision(),
        body: args.robot.body(),
        safety: args.safety == OnOff::On,
        cap_s: args.cap,
        trajectory_stride: if args.out.is_some() { mmae_eval::trial::trajectory_stride(args.cap) } else { 0 },
    };
    let job = |mode: Mode, grid, start, seed| {
        let model = match mode {
            Mode::Smae => smae.as_ref().expect("loaded for smae"),
            _ => mmae.as_ref().expect("loaded for zci and pgci"),
        };
        settings.job(model, mode, grid, start, seed)
    };
    let trials: usize = worlds.iter().map(|w| w.poses.len()).sum::<usize>() * modes.len();
    let bar = if args.json { indicatif::ProgressBar::hidden() } else { crate::progress::bar(0, "control steps") };
    // The bar's length: every trial at its cap.
    let ticks = total_ticks(&[job(modes[0], &worlds[0].grid, worlds[0].poses[0], 0)]) * trials as u64;
    let progress = Progress::new(bar, trials, ticks);
    let results = suite::run(&worlds, &modes, job, args.seed, args.runner, args.threads, &progress, &Unwatched)?;
    progress.finish();
    let report =
        SuiteReport { style, seed: args.seed, world_seeds, safety: settings.safety, cap_s: args.cap, modes: results };
    if let Some(out) = &args.out {
        report.write(&worlds, out)?;
    }
    if args.json {
        println!("{}", report.to_json());
    } else {
        print!("{}", report.to_markdown());
        if let Some(out) = &args.out {
            println!(
                "wrote {}, {} and {}",
                out.join("README.md").display(),
                out.join("results.json").display(),
                out.join("plots").display()
            );
        }
    }
    Ok(())
}
