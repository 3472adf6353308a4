//! `mmae record`: a simulated demonstration recorded as a data set, or (`--live`) the scans and
//! executed commands of a running robot stack.

use anyhow::{Context, Result, bail};
use mmae_controller::args::ModeArg;
use mmae_eval::missing::Missing;
use mmae_eval::paths::load_model;
use mmae_eval::policy::Driver;
use mmae_sim::demonstrator::DemonstratorKind;
use mmae_sim::record::{self, Learner, RecordConfig};
use mmae_sim::robot::{ActuatorDynamics, RobotConfig};
use mmae_sim::trajectory::{self, TrajectoryPoint};
use mmae_sim::{Pose, World};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum Demonstrator {
    /// Random goals near the centre of a straight corridor.
    Endless,
    /// Goals alternating between the two ends of a straight corridor.
    Short,
    /// Random reachable goals in any map, planned with clearance.
    General,
    /// No goals and no map: every command follows from the scan (the most open direction
    /// ahead, the middle of the open sector, speed by the room ahead), so a network that sees
    /// only scans can learn it. Works in any map.
    Reactive,
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// World: a built-in name (see `mmae worlds`), a map_server YAML file or an ARIA .map file.
    #[arg(long, required_unless_present = "live")]
    world: Option<String>,
    /// Duration in seconds [default: 3600 simulated; with --live, until Ctrl-C or SIGTERM].
    #[arg(long)]
    duration: Option<f64>,
    /// Record the running robot (or emulator) instead of a simulation: every scan on mmae/scan
    /// with the command the motor bridge was executing at that time (mmae/cmd_vel_executed).
    #[arg(long, conflicts_with_all = ["world", "demonstrator", "dynamics", "start", "trajectory", "noise", "robot"])]
    live: bool,
    /// With --live: prefix of the iceoryx2 service names.
    #[arg(long, requires = "live")]
    service_prefix: Option<String>,
    /// Seed of the demonstrator and the laser noise; the same seed gives the same bytes.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output data set (.mmds); written to OUT.partial and renamed when complete.
    #[arg(long, required_unless_present = "mcap")]
    out: Option<PathBuf>,
    /// With --live: also (or, without --out, only) write an MCAP log of everything the stack
    /// publishes, as `mmae view` shows it, to open in Foxglove or read back with `mmae mcap
    /// import`.
    #[arg(long, requires = "live", value_name = "FILE")]
    mcap: Option<PathBuf>,
    /// Demonstrator [default: endless for corridors of 50 m or more, short for shorter
    /// corridors, general otherwise].
    #[arg(long, value_enum)]
    demonstrator: Option<Demonstrator>,
    /// Laser range noise, standard deviation in metres.
    #[arg(long, default_value_t = 0.0)]
    noise: f64,
    /// Simulate actuator dynamics (P3-DX accelerations, one tick of latency) as on a real robot.
    #[arg(long)]
    dynamics: bool,
    /// The robot's body: its footprint about the axle and where its laser sits.
    #[arg(long, value_enum, default_value = "p3dx")]
    robot: super::RobotArg,
    /// Start pose as x,y,theta_degrees [default: the world's first starting pose].
    #[arg(long, value_parser = super::parse_pose, allow_hyphen_values = true)]
    start: Option<Pose>,
    /// Also write the driven trajectory as CSV (for `mmae render`).
    #[arg(long)]
    trajectory: Option<PathBuf>,
    /// A trained model (weights file) that drives while the demonstrator only labels every
    /// frame with the command it would give (DAgger): the data then holds the states the model
    /// itself gets into, with the demonstrator's answers. Whenever the model's command, held
    /// for 1 s, would collide, the demonstrator drives for 2 s. A collision ends the recording
    /// early, keeping its frames. Needs a demonstrator that answers any state: reactive.
    #[arg(long, value_name = "WEIGHTS")]
    learner: Option<PathBuf>,
    /// How the --learner model is run.
    #[arg(long, value_enum, default_value = "smae", requires = "learner")]
    learner_mode: ModeArg,
}

pub fn run(args: Args) -> Result<()> {
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--duration must be a positive number of seconds, got {d}");
    }
    if args.mcap.is_some() && !args.live {
        bail!("--mcap records a running stack and goes with --live; `mmae mcap export` writes a data set as MCAP");
    }
    if args.live {
        return super::record_live::run(
            args.out.as_deref(),
            args.mcap.as_deref(),
            args.duration,
            args.service_prefix.as_deref(),
        );
    }
    let Some(out_path) = args.out.clone() else { bail!("--out is required") };
    let duration = args.duration.unwrap_or(3600.0);
    let world_name = args.world.as_deref().unwrap_or_default();
    if !(args.noise.is_finite() && args.noise >= 0.0) {
        bail!("--noise must be a standard deviation >= 0 in metres, got {}", args.noise);
    }
    let world = World::resolve(world_name)?;
    let config = RecordConfig {
        duration_s: duration,
        seed: args.seed,
        demonstrator: args.demonstrator.map(|d| match d {
            Demonstrator::Endless => DemonstratorKind::Endless,
            Demonstrator::Short => DemonstratorKind::Short,
            Demonstrator::General => DemonstratorKind::General,
            Demonstrator::Reactive => DemonstratorKind::Reactive,
        }),
        noise_sigma_m: args.noise,
        robot: RobotConfig {
            body: args.robot.body(),
            dynamics: args.dynamics.then(ActuatorDynamics::default),
            ..Default::default()
        },
        start: args.start,
    };
    // Before the output file exists, so that a bad --learner leaves nothing behind.
    let mut learner_policy = match &args.learner {
        Some(path) => {
            if config.demonstrator != Some(DemonstratorKind::Reactive) {
                bail!(
                    "--learner needs --demonstrator reactive: the planned demonstrators follow a path \
                     and cannot label the states a learner drives into"
                );
            }
            let model = load_model(path)?;
            let mode = args.learner_mode.mode();
            Some(
                Driver::new(&model, mode, mmae_engine::Precision::F32, None, Missing::None, false, None)
                    .with_context(|| format!("running {} in mode {}", path.display(), mode.name()))?,
            )
        }
        None => None,
    };
    if let Some(dir) = out_path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let partial = out_path.with_extension("mmds.partial");
    let file = std::fs::File::create(&partial).with_context(|| format!("creating {}", partial.display()))?;
    let ticks = (duration / mmae_sim::robot::CONTROL_PERIOD_S).round() as u64;
    let bar = crate::progress::bar(ticks, "frames");
    let started = Instant::now();
    let mut poses: Vec<TrajectoryPoint> = Vec::new();
    let keep_trajectory = args.trajectory.is_some();
    let mut learner = learner_policy.as_mut().map(|p| Learner::new(p));
    let result = record::record(&world, &config, learner.as_mut(), std::io::BufWriter::new(file), |tick| {
        if keep_trajectory {
            poses.push(TrajectoryPoint {
                time_s: tick.time_s,
                pose: tick.pose,
                linear_mps: tick.driven.linear_mps,
                angular_rps: tick.driven.angular_rps,
            });
        }
        if tick.index % 256 == 0 {
            bar.set_position(tick.index);
        }
    });
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let (summary, mut out) = result.map_err(|e| {
        anyhow::Error::from(e).context(format!("recording stopped; the frames so far are in {}", partial.display()))
    })?;
    std::io::Write::flush(&mut out)?;
    out.into_inner().map_err(|e| e.into_error())?.sync_all()?;
    std::fs::rename(&partial, &out_path)
        .with_context(|| format!("renaming {} to {}", partial.display(), out_path.display()))?;
    if let Some(path) = &args.trajectory {
        trajectory::write_csv(path, &poses)?;
    }
    println!(
        "recorded {} frames ({:.0} s simulated, {:.0} m driven) in {} with the {} demonstrator -> {}",
        summary.ticks,
        summary.ticks as f64 * mmae_sim::robot::CONTROL_PERIOD_S,
        summary.distance_m,
        world.name,
        summary.demonstrator.name(),
        out_path.display()
    );
    println!(
        "commands: linear {:.2}..{:.2} m/s, angular {:.2}..{:.2} rad/s",
        summary.linear_range_mps.0,
        summary.linear_range_mps.1,
        summary.angular_range_rps.0,
        summary.angular_range_rps.1
    );
    if args.learner.is_some() {
        println!(
            "learner drove {} of {} ticks ({:.0} %), the demonstrator took over {} times{}",
            summary.learner_ticks,
            summary.ticks,
            100.0 * summary.learner_ticks as f64 / summary.ticks.max(1) as f64,
            summary.takeovers,
            match summary.collided_s {
                Some(t) => format!("; collided at t = {t:.1} s, which ended the recording"),
                None => String::new(),
            }
        );
    }
    println!("speed: {:.0} frames/s ({:.2} s wall time)", summary.ticks as f64 / wall.max(1e-9), wall);
    Ok(())
}
