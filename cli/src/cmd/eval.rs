//! `mmae eval`: closed-loop evaluation by time to collision, the measure of Sergeant et al.
//!
//! A trained model drives the simulated robot from each start pose of a world until it touches
//! a wall or the cap is reached, in-process and far faster than real time, on every core.
//! `mmae eval paper` runs the paper's experiments and writes the report with its tables.

mod mcap_log;
mod paper;
mod suite;

use anyhow::{Context, Result, bail};
use mmae_controller::args::{ModeArg, PrecisionArg};
use mmae_eval::paths::{default_weights, load_model};
use mmae_eval::progress::Progress;
use mmae_eval::shard::{self, Shard};
use mmae_eval::table::Table;
use mmae_eval::trial::{end_name, pose_text, trajectory_stride};
use mmae_eval::{Job, Missing, MissingIn, RunObserver, Runner, StepLog, TrialRecord, Unwatched, run_jobs, trial_seed};
use mmae_sim::World;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
#[command(after_help = "A trial is a success when the robot drives more than 60 s before its first collision \
    (the paper's rule) with a mean speed of at least 0.1 m/s, so a robot that stops itself never passes. \
    Trials stop at the cap. Every trial has a fixed seed derived from --seed and its pose's place in the \
    list, so a run gives the same results every time.")]
pub struct Args {
    #[command(subcommand)]
    paper: Option<Sub>,
    #[command(flatten)]
    single: SingleArgs,
}

#[derive(Debug, clap::Subcommand)]
enum Sub {
    /// Run the paper's experiments (simple worlds and 12-hour runs, the complex world, laser
    /// noise, missing frames) and write the tables beside the paper's numbers, trajectory plots
    /// and every result as JSON into a report folder.
    ///
    /// Sections: `simple`: the short, long and curved corridors from their five start poses in
    /// every mode, and one long run per mode in the short corridor. `complex`: the paper's
    /// complex world from its ten start poses (Table 2). `noise`: laser noise sigma 0.01, 0.1,
    /// 0.5 and 1.0 m in the complex world and the short corridor (Table 3). `missing`: the six
    /// missing-frame cases of Table 4 in the short corridor, for the three modes and the
    /// frame-dropout SMAE, three ways: the named window slots empty with the engine alone (the
    /// paper's experiment), the same number of scans lost from the stream with the engine alone,
    /// and that stream through the robot's controller core with its dropout policy. `levers`:
    /// each lever beyond the paper's recipe against it in the complex world (the demonstrators,
    /// laser noise in training, the confidence measure, actuator dynamics, and the models at
    /// sigma = 1.0 m) and the frame-dropout model on the missing-frame cases, with time to
    /// collision, speed and turn reversals.
    ///
    /// The complex world is read from `--worlds` (complex.yaml; its poses from complex.poses
    /// there, else the ten of the paper's table). The report folder gets README.md (the tables,
    /// the paper's numbers beside them), results.json (every trial), plots/*.png and
    /// complex.poses; the tables are also printed.
    Paper(paper::Args),
    /// Join the JSON of the shards of one run (`mmae eval --shard K/N --json`, or the
    /// results.json of `mmae eval paper --shard K/N`) into the JSON of the whole run, the same
    /// as one run on one machine gives. Every shard must be given once; shards of different
    /// settings are refused. For `mmae eval paper` shards, give --out DIR to write the whole
    /// report's results.json and README.md tables there.
    Merge(MergeArgs),
    /// Every mode in many generated worlds that no model was trained on (office buildings by
    /// default), ten start poses each: a table per mode (successes, mean time, collisions, mean
    /// speed, turn reversals per minute, the share of ticks the safety governor limited), and
    /// with --out the tables, every trial as JSON and the trajectories as PNG.
    Suite(suite::Args),
}

#[derive(Debug, clap::Args)]
struct MergeArgs {
    /// The shards' JSON files, in any order.
    #[arg(required = true, value_name = "JSON")]
    parts: Vec<PathBuf>,
    /// Write the merged JSON to this file (for `mmae eval --json` shards) or, for the
    /// results.json of `mmae eval paper` shards, this report folder (results.json, README.md)
    /// [default: print the JSON].
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum OnOff {
    On,
    Off,
}

#[derive(Debug, clap::Args)]
struct SingleArgs {
    /// World: a built-in name (see `mmae worlds`), a map_server YAML file or an ARIA .map file.
    #[arg(long, required = true)]
    world: Option<String>,
    /// Start poses, one `x,y,theta_degrees` a line (metres in the map's frame) [default: the
    /// world's own: a built-in world's, or `<map>.poses` beside a YAML].
    #[arg(long)]
    poses: Option<PathBuf>,
    /// How the model is run.
    #[arg(long, value_enum, default_value = "smae")]
    mode: ModeArg,
    /// Weights file [default: the shipped weights/shipped/smae.mmae for smae,
    /// weights/shipped/mmae.mmae for zci and pgci].
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Laser range noise, standard deviation in metres.
    #[arg(long, default_value_t = 0.0)]
    noise: f64,
    /// Missing frames: none, a case of the paper's Table 4 (oldest, oldest3, middle, middle3,
    /// newest, newest3) or random:P (each scan lost with probability P).
    #[arg(long, default_value = "none")]
    missing: String,
    /// Where a case's frames go missing: window (those slots of every window are empty, as in
    /// the paper) or stream (the scans of those ticks of every five are lost, so each lost frame
    /// passes through the window, as a controller sees it).
    #[arg(long, value_enum, default_value = "window")]
    missing_in: MissingIn,
    /// Run the robot's controller core with its runtime dropout policy (stops after too many
    /// missing scans, resumes after five fresh ones); off runs the engine alone, as the paper.
    #[arg(long, value_enum, default_value = "off")]
    dropout_policy: OnOff,
    /// Run the controller's safety governor after the network (with the --robot body's
    /// footprint): it lowers the speed so that the robot could stop before the nearest laser
    /// return in its path. Off, as the paper ran; the share of ticks it limited is reported.
    #[arg(long, value_enum, default_value = "off")]
    safety: OnOff,
    /// Simulate the P3-DX's actuator dynamics in the trials: the firmware's accelerations
    /// (0.3 m/s², 100 °/s²) and one tick of command latency, as on the real robot, where a
    /// controller that flips its turns zig-zags.
    #[arg(long)]
    dynamics: bool,
    /// The robot's body: its footprint about the axle and where its laser sits.
    #[arg(long, value_enum, default_value = "p3dx")]
    robot: crate::cmd::RobotArg,
    /// Simulated seconds after which a trial stops.
    #[arg(long, default_value_t = 600.0)]
    cap: f64,
    /// Seed of the laser noise and random frame loss.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number format of the engine's weights.
    #[arg(long, value_enum, default_value = "f32")]
    precision: PrecisionArg,
    /// Turn the confidence measure on with this threshold (the laser reconstruction error
    /// above which the speed is scaled down; `mmae calibrate` prints one for a model).
    #[arg(long, value_name = "THRESHOLD")]
    confidence: Option<f32>,
    /// Threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// How the trials are stepped: lockstep (all together, a tick at a time, the laser and the
    /// robots on every core) or single (each thread runs whole trials one by one); the results
    /// are the same bit for bit.
    #[arg(long, value_enum, default_value = "lockstep")]
    runner: Runner,
    /// Run only shard K of N of the trials (the poses whose place in the list is K-1 modulo N),
    /// so that a run spreads over several machines; `mmae eval merge` joins the shards' --json
    /// into the run's. The trials keep their numbers and seeds.
    #[arg(long, value_name = "K/N")]
    shard: Option<Shard>,
    /// Print one JSON object instead of the table (no progress bar).
    #[arg(long)]
    json: bool,
    /// Folder for a PNG of the trajectories (`<world>-<mode>.png`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Folder for an MCAP log of every trial, to replay and scrub in Foxglove:
    /// `DIR/<world>-<mode>-pose<N>.mcap`, N the trial's number in the table (from 1). Each holds
    /// the map (/map), every control step's true pose (/tf map->base_link, /ground_truth/pose,
    /// /ground_truth/path, and the final pose at the trial's end), the scan the controller
    /// received (/scan in frame laser; none on a step whose frame was lost) and the command it
    /// gave (/cmd_vel), as `mmae mcap export` writes a data set. Times are the trial's simulated
    /// time: nanoseconds since its start, which Foxglove shows as from the Unix epoch. The
    /// metadata record mmae.trial holds the settings (world, mode, pose, pose_number, weights,
    /// seed, trial_seed, noise_sigma_m, cap_s, ... as --json names them) and mmae.outcome the
    /// result (time_s, end, collided, success, ... as in --json's trials, with the steps and
    /// scans logged). Logging does not change any result.
    #[arg(long, value_name = "DIR")]
    mcap: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    match args.paper {
        Some(Sub::Paper(a)) => paper::run(a),
        Some(Sub::Merge(a)) => merge(a),
        Some(Sub::Suite(a)) => suite::run(a),
        None => run_single(args.single),
    }
}

/// Gives the trial at `index` of a shard's jobs the log of its place in the whole run.
struct Placed<'a> {
    observer: &'a dyn RunObserver,
    places: &'a [usize],
}

impl RunObserver for Placed<'_> {
    fn trial<'s>(&'s self, index: usize, job: &Job<'_>) -> Result<Option<Box<dyn StepLog + 's>>> {
        self.observer.trial(self.places[index], job)
    }
}

fn run_single(args: SingleArgs) -> Result<()> {
    let world_spec = args.world.as_deref().expect("clap requires --world");
    let world = World::resolve(world_spec)?;
    let poses = match &args.poses {
        Some(path) => mmae_sim::poses::read(path)?,
        None => world.start_poses.clone(),
    };
    if poses.is_empty() {
        bail!(
            "world {} has no start poses: give --poses FILE (one x,y,theta_degrees a line; `mmae eval paper` \
             writes the paper's ten for its complex world as complex.poses in its report folder)",
            world.name
        );
    }
    let mode = args.mode.mode();
    let missing = Missing::parse(&args.missing, args.missing_in).map_err(anyhow::Error::msg)?;
    let dropout_policy = args.dropout_policy == OnOff::On;
    check_missing(missing, dropout_policy)?;
    check_trial_numbers(args.noise, args.cap)?;
    if let Some(t) = args.confidence
        && !(t.is_finite() && t > 0.0)
    {
        bail!("--confidence {t}: the threshold must be a positive reconstruction error");
    }
    let weights = match &args.weights {
        Some(path) => path.clone(),
        None => default_weights(mode)?,
    };
    let model = load_model(&weights)?;
    let stride = if args.out.is_some() { trajectory_stride(args.cap) } else { 0 };
    let places = shard::places(poses.len(), args.shard);
    let jobs: Vec<Job<'_>> = places
        .iter()
        .map(|&k| (k, poses[k]))
        .map(|(k, start)| Job {
            grid: &world.grid,
            model: &model,
            mode,
            precision: args.precision.precision(),
            confidence: args.confidence,
            missing,
            dropout_policy,
            noise_sigma_m: args.noise,
            dynamics: args.dynamics,
            body: args.robot.body(),
            safety: args.safety == OnOff::On,
            cap_s: args.cap,
            start,
            seed: trial_seed(args.seed, k),
            trajectory_stride: stride,
        })
        .collect();
    let bar = if args.json { indicatif::ProgressBar::hidden() } else { crate::progress::bar(0, "control steps") };
    let progress = Progress::new(bar, jobs.len(), mmae_eval::total_ticks(&jobs));
    // The run's settings, as --json prints them and every trial's log records them.
    let settings = serde_json::json!({
        "world": world.name,
        "mode": mode.name(),
        "weights": weights.display().to_string(),
        "precision": args.precision.precision().name(),
        "confidence_threshold": args.confidence,
        "noise_sigma_m": args.noise,
        "dynamics": args.dynamics,
        "robot": args.robot.body().name,
        "missing": missing.label(),
        "dropout_policy": dropout_policy,
        "safety": args.safety == OnOff::On,
        "cap_s": args.cap,
        "seed": args.seed,
    });
    let logs = args.mcap.as_deref().map(|dir| mcap_log::McapLogs::new(dir, &world.name, mode.name(), &settings));
    let observer: &dyn RunObserver = match &logs {
        Some(logs) => logs,
        None => &Unwatched,
    };
    let placed = Placed { observer, places: &places };
    let trials = run_jobs(&jobs, args.runner, args.threads, &progress, &placed)?;
    progress.finish();
    let successes = trials.iter().filter(|t| t.success).count();
    let ticks: u64 = trials.iter().map(TrialRecord::ticks).sum();
    let limited: u64 = trials.iter().map(|t| t.safety_limited_ticks).sum();
    let limited_share = if ticks == 0 { 0.0 } else { limited as f64 / ticks as f64 };

    if let Some(dir) = &args.out {
        let png = dir.join(format!("{}-{}.png", world.name, mode.name()));
        mmae_eval::plot::trajectories_png(&world.grid, &trials, &png)?;
        if !args.json {
            println!("wrote {}", png.display());
        }
    }
    if let Some(logs) = &logs
        && !args.json
    {
        for &k in &places {
            println!("wrote {}", logs.path(k).display());
        }
    }
    if args.json {
        let mut value = settings;
        value["trials"] = match args.shard {
            Some(shard) => {
                value["shard"] = shard.to_json(poses.len());
                shard::indexed_trials(places.iter().copied().zip(trials.iter().map(TrialRecord::to_json))).into()
            }
            None => trials.iter().map(TrialRecord::to_json).collect(),
        };
        value["successes"] = successes.into();
        value["poses"] = trials.len().into();
        value["collisions"] = trials.iter().filter(|t| t.collided()).count().into();
        value["safety_limited_share"] = limited_share.into();
        println!("{value}");
        return Ok(());
    }
    println!(
        "{} in {}, robot {}, {} ({}), noise {} m, missing {}, {}{}{}, cap {} s",
        mode.label(),
        world.name,
        args.robot.body(),
        weights.display(),
        args.precision.precision().name(),
        args.noise,
        missing.label(),
        if dropout_policy { "controller core with the dropout policy" } else { "engine alone" },
        if args.dynamics { ", actuator dynamics" } else { "" },
        if args.safety == OnOff::On { ", safety governor" } else { "" },
        args.cap
    );
    let mut table =
        Table::new(["#", "pose", "time s", "end", "distance m", "mean speed m/s", "turn reversals/min", "success"])
            .left_aligned(2);
    for (&k, t) in places.iter().zip(&trials) {
        table.row([
            (k + 1).to_string(),
            pose_text(&t.pose),
            format!("{:.1}", t.time_s),
            end_name(t.end).to_string(),
            format!("{:.1}", t.distance_m),
            format!("{:.3}", t.mean_speed_mps),
            format!("{:.1}", t.turn_reversals_per_min),
            if t.success { "yes" } else { "no" }.to_string(),
        ]);
    }
    print!("{}", table.to_markdown());
    match args.shard {
        Some(shard) => println!("successes: {successes} of {} (shard {shard} of {} trials)", trials.len(), poses.len()),
        None => println!("successes: {successes} of {}", trials.len()),
    }
    if args.safety == OnOff::On {
        println!("the safety governor lowered the speed at {:.1} % of the control ticks", 100.0 * limited_share);
    }
    Ok(())
}

fn merge(args: MergeArgs) -> Result<()> {
    let parts: Vec<(String, serde_json::Value)> = args
        .parts
        .iter()
        .map(|path| {
            let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
            let value = serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
            Ok((path.display().to_string(), value))
        })
        .collect::<Result<_>>()?;
    let merged = shard::merge(&parts)?;
    let Some(out) = &args.out else {
        println!("{merged}");
        return Ok(());
    };
    if merged.get("groups").is_some() {
        let written = mmae_eval::paper::write_merged(&merged, out)?;
        print!("{}", written.tables);
        println!("\nwrote {} and {}", written.readme.display(), written.json.display());
    } else {
        std::fs::write(out, format!("{merged}\n")).with_context(|| format!("writing {}", out.display()))?;
        println!("wrote {}", out.display());
    }
    Ok(())
}

/// The runtime dropout policy judges a stream of scans, which cannot miss one slot of every
/// window (see [`missing`]).
fn check_missing(missing: Missing, dropout_policy: bool) -> Result<()> {
    if dropout_policy && matches!(missing, Missing::Window { .. }) {
        bail!(
            "the runtime dropout policy sees a stream of scans, in which a frame cannot be missing from \
             one window slot only: use --missing-in stream with --dropout-policy on"
        );
    }
    Ok(())
}

fn check_trial_numbers(noise: f64, cap: f64) -> Result<()> {
    if !(noise.is_finite() && noise >= 0.0) {
        bail!("--noise {noise}: must be a standard deviation >= 0 in metres");
    }
    if !(cap.is_finite() && cap > 0.0) {
        bail!("--cap {cap}: must be a positive number of seconds");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_policy_cannot_see_window_slots() {
        let window = Missing::case("oldest", MissingIn::Window);
        assert!(check_missing(window, true).is_err());
        assert!(check_missing(window, false).is_ok());
        assert!(check_missing(Missing::case("oldest", MissingIn::Stream), true).is_ok());
    }
}
