//! `mmae demo`: the whole robot stack against the emulator, in separate processes.

use std::ffi::OsString;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use mmae_controller::args::ModeArg;
use mmae_ipc::{Services, VelocityCommand, cmd_flags, open_cmd_vel};
use mmae_sim::render::{RenderOptions, Track, render_png};
use mmae_sim::trajectory::TrajectoryPoint;
use mmae_sim::{Grid, World};

use super::demo_watch::{Seen, TopicWatch, Watch};
use crate::stack::{LmsBaud, LmsOutput, Programs, SimulatorStack, Stack, StackOptions};

/// Runs the whole stack against the emulator: `mmae emulate` (the world, an emulated P3-DX and
/// LMS200 on ptys), the laser driver, the controller and the motor bridge, each a process of
/// its own talking over iceoryx2 and the emulated serial lines, as on the robot. Shows the
/// time, pose, command and its flags while the robot drives; after the duration or at a
/// collision it stops everything, prints the time to collision and writes the trajectory on
/// the map as a PNG, with each process's log and the whole run as an MCAP log for Foxglove
/// (run.mcap, recorded by `mmae view`, which --view also serves live), into the output folder.
///
/// The daemons run the same code as the installed mmae-laser-driver, mmae-controller and
/// mmae-motor-bridge binaries (started from this executable, so `cargo run --bin mmae` is
/// all that needs building), under a service prefix of their own, so a demo never talks to a
/// robot's services.
///
/// With --mobilesim HOST:PORT it drives a robot of a running MobileSim or AMRISim instead: the
/// motor bridge (with --sim-laser: the simulator's laser as the scans, its SIMSTAT as the true
/// pose) and the controller, no emulator and no laser driver. The robot is placed at --start
/// with SIM_SET_POSE if given; the pose shown is the simulator's true pose while it answers
/// SIM_STAT, else odometry; a pressed bumper or a stalled wheel counts as a collision.
///
/// --json ends the run with one JSON object on standard output (the rest goes to standard
/// error): source, duration_s, distance_m, mean_speed_mps, collided, scans, commands.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// World: a built-in name (see `mmae worlds`), a map_server YAML file or an ARIA .map file
    /// [default: short; with --mobilesim none, the simulator has its own map: give the same
    /// map to draw the trajectory on it].
    #[arg(long)]
    world: Option<String>,
    /// Drive a robot of a running MobileSim or AMRISim at this address (MobileSim listens on
    /// 127.0.0.1:8101) instead of the emulator.
    #[arg(long, value_name = "HOST:PORT", conflicts_with_all = ["noise", "lms_baud", "lms_output"])]
    mobilesim: Option<String>,
    /// End with one JSON object on standard output: source, duration_s, distance_m,
    /// mean_speed_mps, collided, scans, commands.
    #[arg(long)]
    json: bool,
    /// How to run the model.
    #[arg(long, value_enum, default_value = "smae")]
    mode: ModeArg,
    /// Weights file [default: the shipped weights/shipped/smae.mmae for smae,
    /// weights/shipped/mmae.mmae for zci and pgci].
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Seconds of driving (from the first command that moves the robot).
    #[arg(long, default_value_t = 60.0)]
    duration: f64,
    /// Laser range noise of the emulated LMS200, standard deviation in metres.
    #[arg(long, default_value_t = 0.0)]
    noise: f64,
    /// Start pose as x,y,theta_degrees [default: the world's first starting pose; with
    /// --mobilesim: where the simulator has the robot].
    #[arg(long, value_parser = super::parse_pose, allow_hyphen_values = true)]
    start: Option<mmae_sim::Pose>,
    /// Output folder for the trajectory PNG, its CSV, the processes' logs and run.mcap (the
    /// whole run as an MCAP log for Foxglove).
    #[arg(long, default_value = "demo-out")]
    out: PathBuf,
    /// The LMS200's line rate: 38400 (RS-232, 9.4-10.3 scans/s) or 500000 (RS-422, 75 scans/s).
    #[arg(long, value_enum, default_value = "38400")]
    lms_baud: LmsBaud,
    /// When the emulated LMS200 starts a telegram: on the next sweep after the line is free, or
    /// as soon as it is free.
    #[arg(long, value_enum, default_value = "next-sweep")]
    lms_output: LmsOutput,
    /// Also show the run live in Foxglove: `mmae view` serves it on --listen.
    #[arg(long)]
    view: bool,
    /// With --view: the address `mmae view` listens on.
    #[arg(long, default_value = "127.0.0.1:8765", requires = "view")]
    listen: std::net::SocketAddr,
}

pub fn run(args: Args) -> Result<()> {
    if !(args.duration.is_finite() && args.duration > 0.0) {
        bail!("--duration must be a positive number of seconds, got {}", args.duration);
    }
    let weights = args.weights.clone().unwrap_or_else(|| match args.mode {
        ModeArg::Smae => "weights/shipped/smae.mmae".into(),
        ModeArg::Zci | ModeArg::Pgci => "weights/shipped/mmae.mmae".into(),
    });
    if !weights.exists() {
        bail!("the weights {} do not exist (run from the repository root, or give --weights)", weights.display());
    }
    let world_spec = match (&args.world, &args.mobilesim) {
        (Some(world), _) => Some(world.clone()),
        (None, None) => Some("short".to_string()),
        (None, Some(_)) => None,
    };
    let world = match &world_spec {
        Some(spec) => Some(World::resolve(spec).with_context(|| format!("loading the world {spec:?}"))?),
        None => None,
    };
    let logs = args.out.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let prefix = format!("demo-{}", std::process::id());

    let interrupted = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(signal, Arc::clone(&interrupted)).context("installing the signal handler")?;
    }

    // The viewer records run.mcap (and serves the run with --view) from before the stack starts.
    let mcap = args.out.join("run.mcap");
    let mut viewer = super::view::start_for_demo(&prefix, &mcap, args.view.then_some(args.listen), &logs)?;
    if args.view {
        eprintln!("demo: Foxglove: Open connection, Foxglove WebSocket, ws://{}", args.listen);
    }
    let options = StackOptions {
        world: world_spec.clone().unwrap_or_default(),
        start: args.start.map(|p| [p.x, p.y, p.theta.to_degrees()]),
        noise: args.noise,
        mode: args.mode.name().into(),
        weights: weights.clone(),
        lms_baud: args.lms_baud.bits_per_second(),
        lms_output: args.lms_output.timing().name().into(),
        status_period_s: 0.1,
        prefix: prefix.clone(),
        logs: Some(logs.clone()),
        ..StackOptions::default()
    };
    let services = Services::new(&prefix)?;
    let programs = Programs::this_executable()?;
    let (mut stack, mut watch) = match &args.mobilesim {
        None => {
            let stack = Stack::launch(&programs, &options)?;
            eprintln!(
                "demo: {} in {}, weights {}, LMS200 at {} baud ({}); processes {}, logs in {}",
                args.mode.name(),
                world.as_ref().map_or("?", |w| w.name.as_str()),
                weights.display(),
                args.lms_baud.bits_per_second(),
                args.lms_output.timing(),
                stack.describe(),
                logs.display()
            );
            let reports = stack.emulator.reports.take_channel();
            (Launched::Emulated(Box::new(stack)), Watch::Emulator(reports))
        }
        Some(address) => {
            // Subscribed before the bridge starts, so the first scans and poses are seen.
            let watch = Watch::Simulator(Box::new(TopicWatch::open(&services)?));
            let stack = SimulatorStack::launch(&programs, address, &options)?;
            eprintln!(
                "demo: {} on the simulator at {address}, weights {}; processes {}, logs in {}",
                args.mode.name(),
                weights.display(),
                stack.describe(),
                logs.display()
            );
            (Launched::Simulator(stack), watch)
        }
    };

    let node = mmae_ipc::create_node(None)?;
    let commands = open_cmd_vel(&node, &services)?.subscriber()?;

    let outcome = drive(&args, &mut watch, &commands, &mut stack, &interrupted);
    // The controller first, then the bridge (it stops the motors), then the rest.
    stack.stop();
    viewer.terminate(Duration::from_secs(5));
    let outcome = outcome?;

    let csv = args.out.join("trajectory.csv");
    mmae_sim::trajectory::write_csv(&csv, &outcome.trajectory)?;
    let png = args.out.join("trajectory.png");
    let track = Track { points: &outcome.trajectory, colour: [30, 100, 220], collided: outcome.collision_s.is_some() };
    let blank;
    let grid = match &world {
        Some(world) => &world.grid,
        None => {
            blank = blank_grid_around(&outcome.trajectory)?;
            &blank
        }
    };
    render_png(grid, &[track], &RenderOptions::default(), &png)?;
    let mean_speed = outcome.distance_m / outcome.driven_s.max(1e-9);
    // With --json the words go to standard error and standard output has only the object.
    let say = |line: String| if args.json { eprintln!("{line}") } else { println!("{line}") };
    say(String::new());
    match outcome.collision_s {
        Some(t) => say(format!("collision after {t:.1} s of driving ({:.1} m)", outcome.distance_m)),
        None => say(format!(
            "no collision in {:.1} s of driving ({:.1} m, {mean_speed:.2} m/s on average)",
            outcome.driven_s, outcome.distance_m,
        )),
    }
    if let Some(t) = outcome.collision_s {
        say(format!("time to collision: {t:.1} s"));
    } else {
        say(format!("time to collision: more than {:.1} s", outcome.driven_s));
    }
    say(format!(
        "scans: {} ({:.2}/s); frames the network stepped with: {} from scans, {} missing",
        outcome.scans,
        outcome.scans as f64 / outcome.driven_s.max(1e-9),
        outcome.frames_used,
        outcome.frames_missing
    ));
    say(format!("trajectory: {} ({})", png.display(), csv.display()));
    if mcap.exists() {
        say(format!("log for Foxglove: {}", mcap.display()));
    }
    if args.json {
        let summary = serde_json::json!({
            "source": watch.source(),
            "duration_s": outcome.driven_s,
            "distance_m": outcome.distance_m,
            "mean_speed_mps": mean_speed,
            "collided": outcome.collision_s.is_some(),
            "scans": outcome.scans,
            "commands": outcome.frames_used + outcome.frames_missing,
        });
        println!("{summary}");
    }
    if let Some(reason) = outcome.aborted {
        bail!("{reason}");
    }
    Ok(())
}

/// An empty map around a trajectory (a simulator's own map is not known here), 2 m of margin.
fn blank_grid_around(trajectory: &[TrajectoryPoint]) -> Result<Grid> {
    const RESOLUTION_M: f64 = 0.05;
    const MARGIN_M: f64 = 2.0;
    let (xs, ys) = (trajectory.iter().map(|p| p.pose.x), trajectory.iter().map(|p| p.pose.y));
    let bounds = |v: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)));
        if lo.is_finite() { (lo - MARGIN_M, hi + MARGIN_M) } else { (-MARGIN_M, MARGIN_M) }
    };
    let ((x0, x1), (y0, y1)) = (bounds(&mut { xs }), bounds(&mut { ys }));
    let (width, height) = (((x1 - x0) / RESOLUTION_M).ceil() as usize, ((y1 - y0) / RESOLUTION_M).ceil() as usize);
    let origin = mmae_sim::Pose::new(x0, y0, 0.0).position();
    Ok(Grid::new(width, height, RESOLUTION_M, origin, vec![false; width * height])?)
}

struct Outcome {
    trajectory: Vec<TrajectoryPoint>,
    collision_s: Option<f64>,
    driven_s: f64,
    distance_m: f64,
    aborted: Option<String>,
    /// Scan telegrams the emulated LMS200 sent while the robot drove.
    scans: u64,
    /// Commands computed from a scan, and from a missing frame, while the robot drove.
    frames_used: u64,
    frames_missing: u64,
}

/// The processes the demo started: the whole emulated stack, or the bridge and controller on a
/// simulator.
enum Launched {
    Emulated(Box<Stack>),
    Simulator(SimulatorStack),
}

impl Launched {
    fn first_exited(&mut self) -> Option<(String, std::process::ExitStatus)> {
        match self {
            Launched::Emulated(stack) => stack.first_exited(),
            Launched::Simulator(stack) => stack.first_exited(),
        }
    }

    /// The controller first, then the bridge (it stops the motors), then the rest.
    fn stop(&mut self) {
        match self {
            Launched::Emulated(stack) => stack.stop(),
            Launched::Simulator(stack) => stack.stop(),
        }
    }
}

/// Follows the robot until the duration, a collision, Ctrl-C or a dead process.
fn drive(
    args: &Args,
    watch: &mut Watch,
    commands: &mmae_ipc::Subscriber<VelocityCommand>,
    stack: &mut Launched,
    interrupted: &AtomicBool,
) -> Result<Outcome> {
    let terminal = std::io::stderr().is_terminal();
    let mut trajectory = Vec::new();
    let mut moving_since: Option<f64> = None;
    let mut last_command: Option<VelocityCommand> = None;
    let mut last_print = Instant::now();
    let mut distance_start = 0.0;
    let mut outcome = Outcome {
        trajectory: Vec::new(),
        collision_s: None,
        driven_s: 0.0,
        distance_m: 0.0,
        aborted: None,
        scans: 0,
        frames_used: 0,
        frames_missing: 0,
    };
    let started = Instant::now();
    loop {
        if interrupted.load(Ordering::Relaxed) {
            outcome.aborted = Some("interrupted".into());
            break;
        }
        if let Some((name, status)) = stack.first_exited() {
            outcome.aborted =
                Some(format!("{name} exited ({status}); see its log in {}", args.out.join("logs").display()));
        }
        if outcome.aborted.is_some() {
            break;
        }
        if moving_since.is_none() && started.elapsed() > Duration::from_secs(30) {
            outcome.aborted = Some("the robot did not start moving within 30 s; see the logs".into());
            break;
        }
        while let Ok(Some(sample)) = commands.receive() {
            if moving_since.is_some() && sample.flags & cmd_flags::STOP == 0 {
                if sample.input_stamp_ns == 0 {
                    outcome.frames_missing += 1;
                } else {
                    outcome.frames_used += 1;
                }
            }
            last_command = Some(*sample);
        }
        let (t, (x, y, deg), velocity, distance) = match watch.next(Duration::from_millis(200)) {
            Seen::Nothing => continue,
            Seen::Ended(why) => {
                outcome.aborted = Some(why);
                break;
            }
            Seen::Scan => {
                outcome.scans += u64::from(moving_since.is_some());
                continue;
            }
            Seen::Moving { t_s } => {
                moving_since.get_or_insert(t_s);
                continue;
            }
            Seen::Collision { t_s, distance_m } => {
                // A robot already touching something when its first command moves it collides
                // at once.
                let t0 = moving_since.unwrap_or(t_s);
                outcome.collision_s = Some(t_s - t0);
                outcome.driven_s = t_s - t0;
                outcome.distance_m = distance_m - distance_start;
                break;
            }
            Seen::State { t_s, pose, velocity, distance_m } => (t_s, pose, velocity, distance_m),
        };
        let Some(t0) = moving_since else {
            distance_start = distance;
            continue;
        };
        trajectory.push(TrajectoryPoint {
            time_s: t - t0,
            pose: mmae_sim::Pose::from_degrees(x, y, deg),
            linear_mps: velocity.0,
            angular_rps: velocity.1,
        });
        outcome.driven_s = t - t0;
        outcome.distance_m = distance - distance_start;
        if last_print.elapsed() >= Duration::from_millis(if terminal { 200 } else { 1000 }) {
            last_print = Instant::now();
            let (cmd, flags) = match &last_command {
                Some(c) => (
                    format!("{:+.2} m/s {:+.2} rad/s", c.linear_mps, c.angular_rps),
                    cmd_flags::display(c.flags).to_string(),
                ),
                None => ("-".into(), "-".into()),
            };
            let line = format!(
                "t {:5.1} s  pose ({:6.2}, {:6.2}, {:6.1} deg)  command {cmd}  flags {flags}  {:.1} m",
                t - t0,
                x,
                y,
                deg,
                outcome.distance_m
            );
            if terminal {
                eprint!("\r\x1b[2K{line}");
            } else {
                eprintln!("{line}");
            }
        }
        if t - t0 >= args.duration {
            break;
        }
    }
    outcome.trajectory = trajectory;
    Ok(outcome)
}

/// `mmae __daemon NAME ARGS`: runs one of the stack's daemons in this process, as the demo
/// starts them (hidden from the help; the installed binaries are the public way).
pub fn run_daemon(name: &str, args: Vec<OsString>) -> std::process::ExitCode {
    let argv = |program: &str| std::iter::once(OsString::from(program)).chain(args.clone());
    match name {
        "controller" => mmae_controller::cli::main_from(argv("mmae-controller")),
        "laser-driver" => mmae_driver_bridge::laser_driver::cli::main_from(argv("mmae-laser-driver")),
        "motor-bridge" => mmae_driver_bridge::motor_bridge::cli::main_from(argv("mmae-motor-bridge")),
        other => {
            eprintln!("error: unknown daemon {other:?}: controller, laser-driver or motor-bridge");
            std::process::ExitCode::FAILURE
        }
    }
}
