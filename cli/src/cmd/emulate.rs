//! `mmae emulate`: a simulated world in real time behind an emulated P3-DX and LMS200.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result, bail};
use mmae_driver_bridge::arcos::model::RobotModel;
use mmae_emulator::runner::{self, RunOptions};
use mmae_emulator::{Emulator, EmulatorConfig, SimLaserOptions};
use mmae_emulator::lms200::OutputTiming;
use mmae_ipc::Services;
use mmae_ipc::clock::MonotonicClock;
use mmae_sim::{Pose, World};

use super::emulate_truth::TruthPublisher;

/// Runs a simulated world in real time and exposes its robot as the real devices: an emulated
/// P3-DX (ARCOS: sync, open, config, SIPs every 100 ms, VEL/RVEL/VEL2/ENABLE/PULSE/CLOSE,
/// MOVE/HEAD/DHEAD, HOSTBAUD, the firmware watchdog that stops the motors after 2 s without a
/// packet) on a pty and on TCP, and an emulated SICK LMS200 (start-up telegrams, baud changes,
/// continuous 0xB0 scans of the simulated laser, one per sweep of its 75 Hz mirror that fits the
/// line) on a pty. Every byte on a pty takes its line time at the device's current rate, as on a
/// real serial cable. The production daemons open the ptys as serial ports:
///
///   mmae emulate --world short --lms-pty /tmp/mmae/lms --arcos-pty /tmp/mmae/p3dx &
///   mmae-laser-driver --port /tmp/mmae/lms
///   mmae-motor-bridge --port /tmp/mmae/p3dx
///
/// ARIA programs and other Pioneer clients connect to --arcos-tcp as they connect to MobileSim,
/// and it speaks MobileSim's extensions: SIM_LRF_ENABLE/SET_FOV_START/SET_FOV_END/SET_RES (and
/// SRISim's 35-38) turn on the simulated laser, sent after each SIP in laser packets (0x60, or
/// 0x61 extended), several a sweep; SIM_SET_POSE places the robot; SIM_STAT asks for SIMSTAT
/// packets (0x62) with the true pose. So the motor bridge's --sim-laser is tested here:
///
///   mmae emulate --world short --arcos-tcp 127.0.0.1:8101 &
///   mmae-motor-bridge --port 127.0.0.1:8101 --sim-laser
///
/// The true pose of the simulated robot and the world it drives in go out on iceoryx2
/// (mmae/ground_truth, 20 a second, under --service-prefix) for `mmae view` and tests.
///
/// Standard output has one JSON object a line: "ready" (the pty paths), "status" (pose,
/// velocities, collisions, distance driven), "event" (collision, commanded velocity changed,
/// connection opened or closed, and "scan" for every scan telegram: its sweep, the sweep's true
/// measurement time measured_mono_ns on CLOCK_MONOTONIC, when the telegram was on the line) and
/// "reply". Standard input takes commands, one a line:
///   fault lms|arcos drop P | corrupt P | garbage on|off | stall SECONDS | silent on|off |
///                   hangup | plug | clear
///   fault lms dazzle on|off      (every beam of the scans invalid)
///   status
///   quit
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// World: a built-in name (see `mmae worlds`), a map_server YAML file or an ARIA .map file.
    #[arg(long, default_value = "short")]
    world: String,
    /// Start pose as x,y,theta_degrees [default: the world's first starting pose].
    #[arg(long, value_parser = super::parse_pose, allow_hyphen_values = true)]
    start: Option<Pose>,
    /// Make this path a symlink to the emulated LMS200's pty.
    #[arg(long, value_name = "PATH")]
    lms_pty: Option<PathBuf>,
    /// When the LMS200 starts a scan telegram: next-sweep (at the first sweep of its 75 Hz
    /// mirror completed after the line is free: 9.375 scans/s at 38400 baud) or free-line (as
    /// soon as the line is free, with the newest sweep: 10.32 scans/s at 38400 baud). At
    /// 500000 baud both give every sweep, 75 scans/s.
    #[arg(long, default_value = "next-sweep", value_name = "TIMING", value_parser = parse_output)]
    lms_output: OutputTiming,
    /// Make this path a symlink to the emulated P3-DX's pty.
    #[arg(long, value_name = "PATH")]
    arcos_pty: Option<PathBuf>,
    /// Serve the P3-DX's ARCOS over TCP at this address (MobileSim uses 127.0.0.1:8101).
    #[arg(long, value_name = "ADDR")]
    arcos_tcp: Option<SocketAddr>,
    /// Robot model (p3dx or p3dx-sh) whose conversion factors the emulated firmware uses and
    /// whose body, as ARIA's parameter files give it, the simulated robot has: footprint 0.210 m
    /// ahead of and 0.301 m behind the axle, 0.425 m wide, the laser 18 mm (p3dx) or 21 mm
    /// (p3dx-sh) ahead of the axle.
    #[arg(long, default_value = "p3dx")]
    model: String,
    /// Laser range noise, standard deviation in metres.
    #[arg(long, default_value_t = 0.0)]
    noise: f64,
    /// Seed of the laser noise and of the random line faults.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Seconds between status lines.
    #[arg(long, default_value_t = 1.0)]
    status_period: f64,
    /// Stop after this many seconds [default: run until quit, Ctrl-C or SIGTERM].
    #[arg(long)]
    duration: Option<f64>,
    /// Stop at the first collision.
    #[arg(long)]
    stop_on_collision: bool,
    /// Prefix of the iceoryx2 service name of the ground truth (mmae/ground_truth); give the
    /// daemons' prefix [default: none, the names the daemons use by default].
    #[arg(long)]
    service_prefix: Option<String>,
    /// Do not publish the ground truth on iceoryx2.
    #[arg(long)]
    no_ground_truth: bool,
    /// Simulated laser (SIM_LRF_*, for --sim-laser clients): at most this many readings in one
    /// laser packet [default: as many as fit in one packet].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    sim_laser_packet_readings: Option<u16>,
    /// Simulated laser: leave out packet K (0-based) of every sweep, as a lossy link would.
    #[arg(long, value_name = "K")]
    sim_laser_lose_packet: Option<usize>,
    /// Simulated laser: send N readings a sweep over the field of view asked for, whatever
    /// resolution was asked (a simulator set up otherwise), for testing clients' refusal.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    sim_laser_readings: Option<u16>,
}

pub fn run(args: Args) -> Result<()> {
    if args.lms_pty.is_none() && args.arcos_pty.is_none() && args.arcos_tcp.is_none() {
        bail!("nothing to emulate: give --lms-pty PATH, --arcos-pty PATH and/or --arcos-tcp ADDR");
    }
    if !(args.noise.is_finite() && args.noise >= 0.0) {
        bail!("--noise must be a standard deviation >= 0 in metres, got {}", args.noise);
    }
    if !(args.status_period.is_finite() && args.status_period > 0.0) {
        bail!("--status-period must be a positive number of seconds, got {}", args.status_period);
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--duration must be a positive number of seconds, got {d}");
    }
    let model: RobotModel = args.model.parse().map_err(|e| anyhow::anyhow!("--model: {e}"))?;
    let world = World::resolve(&args.world).with_context(|| format!("loading the world {:?}", args.world))?;
    let start = match args.start.or_else(|| world.start_poses.first().copied()) {
        Some(pose) => pose,
        None => bail!("the world {:?} has no starting poses; give --start x,y,theta_degrees", args.world),
    };
    let config = EmulatorConfig {
        world,
        start,
        noise_sigma_m: args.noise,
        seed: args.seed,
        model,
        lms_pty: args.lms_pty,
        lms_output: args.lms_output,
        arcos_pty: args.arcos_pty,
        arcos_tcp: args.arcos_tcp,
        sim_laser: SimLaserOptions {
            packet_readings: args.sim_laser_packet_readings.map(usize::from),
            lose_packet: args.sim_laser_lose_packet,
            readings: args.sim_laser_readings.map(usize::from),
        },
    };
    // Opened before the devices, so a wrong prefix is an error before anything runs.
    let mut truth = match (args.no_ground_truth, Services::new(args.service_prefix.as_deref().unwrap_or_default())) {
        (true, _) => None,
        (false, Ok(services)) => match TruthPublisher::open(&services, &args.world) {
            Ok(publisher) => Some(publisher),
            Err(e) => {
                eprintln!("no ground truth on iceoryx2: {e:#}");
                None
            }
        },
        (false, Err(e)) => bail!("--service-prefix: {e}"),
    };
    let mut emulator = Emulator::new(config).context("starting the emulator")?;
    let ready = emulator.endpoints();
    for (key, what) in [("lms_pty", "LMS200"), ("arcos_pty", "P3-DX")] {
        if let Some(path) = ready[key]["path"].as_str() {
            eprintln!("{what} on {path} ({})", ready[key]["device"].as_str().unwrap_or("?"));
        }
    }
    if let Some(address) = ready["arcos_tcp"].as_str() {
        eprintln!("P3-DX (ARCOS over TCP) on {address}");
    }
    eprintln!(
        "world {} from ({:.2}, {:.2}, {:.1} deg); commands on stdin, reports on stdout",
        emulator.world().name,
        start.x,
        start.y,
        start.theta.to_degrees()
    );

    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(signal, Arc::clone(&stop)).context("installing the signal handler")?;
    }
    let control = runner::control_from_stdin().context("reading the control input")?;
    let options = RunOptions {
        status_period_s: args.status_period,
        duration_s: args.duration,
        stop_on_collision: args.stop_on_collision,
    };
    let mut stdout = std::io::stdout().lock();
    let mut observe = |emulator: &Emulator, now_ns: u64| {
        if let Some(truth) = truth.as_mut() {
            truth.observe(emulator, now_ns);
        }
    };
    let summary =
        runner::run_observed(&mut emulator, options, &MonotonicClock, &control, &stop, &mut stdout, &mut observe)
            .context("writing the reports")?;
    let s = &summary.status;
    eprintln!(
        "stopped ({}) after {:.1} s: {:.2} m driven, {} collision(s)",
        summary.reason,
        s["t_s"].as_f64().unwrap_or(0.0),
        s["distance_m"].as_f64().unwrap_or(0.0),
        s["collisions"]
    );
    Ok(())
}

fn parse_output(text: &str) -> Result<OutputTiming, String> {
    text.parse()
}
