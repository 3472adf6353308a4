//! `mmae demo`: the whole robot stack against the emulator, in separate processes.

use std::ffi::OsString;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use mmae_ipc::{Services, VelocityCommand, cmd_flags, open_cmd_vel};
use mmae_sim::World;
use mmae_sim::render::{RenderOptions, Track, render_png};
use mmae_sim::trajectory::TrajectoryPoint;
use serde_json::Value;

use crate::stack::{LmsBaud, LmsOutput, Process, StackOptions, launch};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ModeArg {
    /// MMAE with zero command input.
    Zci,
    /// MMAE with the previously generated commands fed back.
    Pgci,
    /// Sensor-only autoencoder.
    Smae,
}

impl ModeArg {
    fn name(self) -> &'static str {
        match self {
            ModeArg::Zci => "zci",
            ModeArg::Pgci => "pgci",
            ModeArg::Smae => "smae",
        }
    }
}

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
#[derive(Debug, clap::Args)]
pub struct Args {
    /// World: a built-in name (see `mmae worlds`), a map_server YAML file or an ARIA .map file.
    #[arg(long, default_value = "short")]
    world: String,
    /// How to run the model.
    #[arg(long, value_enum, default_value = "smae")]
    mode: ModeArg,
    /// Weights file [default: the shipped weights/reactive/smae.mmae for smae,
    /// weights/reactive/mmae.mmae for zci and pgci].
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Seconds of driving (from the first command that moves the robot).
    #[arg(long, default_value_t = 60.0)]
    duration: f64,
    /// Laser range noise of the emulated LMS200, standard deviation in metres.
    #[arg(long, default_value_t = 0.0)]
    noise: f64,
    /// Start pose as x,y,theta_degrees [default: the world's first starting pose].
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
        ModeArg::Smae => "weights/reactive/smae.mmae".into(),
        ModeArg::Zci | ModeArg::Pgci => "weights/reactive/mmae.mmae".into(),
    });
    if !weights.exists() {
        bail!("the weights {} do not exist (run from the repository root, or give --weights)", weights.display());
    }
    let world = World::resolve(&args.world).with_context(|| format!("loading the world {:?}", args.world))?;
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
        world: args.world.clone(),
        start: args.start,
        noise: args.noise,
        mode: args.mode.name(),
        weights: weights.clone(),
        lms_baud: args.lms_baud,
        lms_output: args.lms_output,
        status_period_s: 0.1,
        prefix: prefix.clone(),
    };
    let mut stack = launch(&options, &logs)?;
    eprintln!(
        "demo: {} in {}, weights {}, LMS200 at {} baud ({}); processes {}, logs in {}",
        args.mode.name(),
        world.name,
        weights.display(),
        args.lms_baud.bits_per_second(),
        args.lms_output.timing(),
        stack.daemons.iter().map(|p| format!("{} (pid {})", p.name, p.child.id())).collect::<Vec<_>>().join(", "),
        logs.display()
    );

    let services = Services::new(&prefix)?;
    let node = mmae_ipc::create_node(None)?;
    let commands = open_cmd_vel(&node, &services)?.subscriber()?;

    let outcome = drive(&args, &stack.reports, &commands, &mut stack.daemons, &interrupted);
    // The controller first, then the bridge (it stops the motors), then the rest.
    stack.stop();
    viewer.stop(Duration::from_secs(5));
    let outcome = outcome?;

    let csv = args.out.join("trajectory.csv");
    mmae_sim::trajectory::write_csv(&csv, &outcome.trajectory)?;
    let png = args.out.join("trajectory.png");
    let track = Track { points: &outcome.trajectory, colour: [30, 100, 220], collided: outcome.collision_s.is_some() };
    render_png(&world.grid, &[track], &RenderOptions::default(), &png)?;
    println!();
    match outcome.collision_s {
        Some(t) => println!("collision after {t:.1} s of driving ({:.1} m)", outcome.distance_m),
        None => println!(
            "no collision in {:.1} s of driving ({:.1} m, {:.2} m/s on average)",
            outcome.driven_s,
            outcome.distance_m,
            outcome.distance_m / outcome.driven_s.max(1e-9)
        ),
    }
    if let Some(t) = outcome.collision_s {
        println!("time to collision: {t:.1} s");
    } else {
        println!("time to collision: more than {:.1} s", outcome.driven_s);
    }
    println!(
        "scans: {} ({:.2}/s); frames the network stepped with: {} from scans, {} missing",
        outcome.scans,
        outcome.scans as f64 / outcome.driven_s.max(1e-9),
        outcome.frames_used,
        outcome.frames_missing
    );
    println!("trajectory: {} ({})", png.display(), csv.display());
    if mcap.exists() {
        println!("log for Foxglove: {}", mcap.display());
    }
    if let Some(reason) = outcome.aborted {
        bail!("{reason}");
    }
    Ok(())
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

/// Follows the emulator's reports until the duration, a collision, Ctrl-C or a dead process.
fn drive(
    args: &Args,
    reports: &mpsc::Receiver<Value>,
    commands: &mmae_ipc::Subscriber<VelocityCommand>,
    stack: &mut [Process],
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
        for p in stack.iter_mut() {
            if let Ok(Some(status)) = p.child.try_wait() {
                outcome.aborted =
                    Some(format!("{} exited ({status}); see its log in {}", p.name, args.out.join("logs").display()));
            }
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
        let report = match reports.recv_timeout(Duration::from_millis(200)) {
            Ok(r) => r,
            Err(mpsc::RecvTimeoutError::Timeout) => continue,
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                outcome.aborted = Some("the emulator stopped".into());
                break;
            }
        };
        if report["event"] == "scan" {
            outcome.scans += u64::from(moving_since.is_some());
            continue;
        }
        let t = report["t_s"].as_f64().unwrap_or(0.0);
        if report["type"] == "event" && report["event"] == "commanded" && moving_since.is_none() {
            let v = report["linear_mps"].as_f64().unwrap_or(0.0);
            let w = report["angular_rps"].as_f64().unwrap_or(0.0);
            if v != 0.0 || w != 0.0 {
                moving_since = Some(t);
            }
        }
        if report["type"] == "event" && report["event"] == "collision" {
            if let Some(t0) = moving_since {
                outcome.collision_s = Some(t - t0);
                outcome.driven_s = t - t0;
            }
            outcome.distance_m = report["distance_m"].as_f64().unwrap_or(0.0) - distance_start;
            break;
        }
        if report["type"] != "status" {
            continue;
        }
        let pose = &report["pose"];
        let (x, y, deg) =
            (pose[0].as_f64().unwrap_or(0.0), pose[1].as_f64().unwrap_or(0.0), pose[2].as_f64().unwrap_or(0.0));
        let distance = report["distance_m"].as_f64().unwrap_or(0.0);
        let Some(t0) = moving_since else {
            distance_start = distance;
            continue;
        };
        let (v, w) = (report["velocity"][0].as_f64().unwrap_or(0.0), report["velocity"][1].as_f64().unwrap_or(0.0));
        trajectory.push(TrajectoryPoint {
            time_s: t - t0,
            pose: mmae_sim::Pose::from_degrees(x, y, deg),
            linear_mps: v,
            angular_rps: w,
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
