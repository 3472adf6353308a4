//! `mmae-motor-bridge`: drives a Pioneer P3-DX over ARCOS with the velocity commands of
//! `mmae/cmd_vel`, and publishes its odometry on `mmae/odom`.

use std::path::PathBuf;

use crate::arcos::ModelSetting;
use crate::motor_bridge::{Bridge, BridgeConfig, Ports};
use anyhow::{Context, Result};
use clap::Parser;
use mmae_daemon as daemon;
use mmae_ipc::clock::MonotonicClock;

/// Connects to a Pioneer P3-DX (ARCOS firmware) on a serial port, or to MobileSim/AMRISim or
/// the mmae emulator over TCP, and drives it with the velocity commands published on
/// `mmae/cmd_vel`; publishes odometry on `mmae/odom` and its health on `mmae/status`.
///
/// Safe by default: a command older than 250 ms (by its stamp or its arrival), a dead
/// controller node or a stop command make it send zero velocity until fresh commands arrive;
/// velocities and accelerations are limited (see --print-config). A lost serial port or TCP
/// connection is reopened with backoff; a robot left open by an earlier session is closed and
/// synchronised again. On a serial line it switches to 38400 baud with HOSTBAUD when the robot
/// offers it, as ARIA does.
///
/// With --sim-laser (MobileSim, AMRISim, or `mmae emulate --arcos-tcp`) it also asks the
/// simulator for its laser and true pose when the connection opens, and publishes each sweep
/// on `mmae/scan` as the laser driver publishes an LMS200's (181 beams from -90 to +90
/// degrees, flagged SIMULATED, stamped at reception; a sweep of another size is refused) and
/// the true pose on `mmae/ground_truth`, so `mmae-controller` drives the simulated robot with
/// no laser driver:
///
///   mmae-motor-bridge --port 127.0.0.1:8101 --sim-laser --sim-start 0,0,0
///   mmae-controller
///
/// Under systemd (Type=notify) it reports READY=1 once iceoryx2 is up, WATCHDOG=1 at most every
/// 250 ms and STATUS= once a second, from fixed buffers on a socket opened once. SIGTERM or SIGINT send VEL 0, RVEL 0, ENABLE 0 and CLOSE to the
/// robot and exit 0.
#[derive(Debug, Parser)]
#[command(name = "mmae-motor-bridge", version)]
struct Args {
    /// Serial device of the robot (/dev/ttyS0), or host:port of MobileSim/AMRISim
    /// (127.0.0.1:8101) or the emulator [default: from the config, /dev/ttyS0].
    #[arg(long, value_name = "PATH|HOST:PORT")]
    port: Option<String>,
    /// Robot model, which sets the conversion factors: auto takes the subclass the robot
    /// reports; with p3dx or p3dx-sh a robot that reports another is refused [default: from
    /// the config, auto].
    #[arg(long, value_name = "auto|p3dx|p3dx-sh")]
    model: Option<ModelSetting>,
    /// Serial line rate to connect at (ignored on TCP); the bridge then switches to 38400 with
    /// HOSTBAUD when the robot offers it (connection.switch_to_baud) [default: from the config,
    /// 9600].
    #[arg(long)]
    baud: Option<u32>,
    /// TOML configuration [default: /etc/mmae/motor-bridge.toml if it exists].
    #[arg(long)]
    config: Option<PathBuf>,
    /// Prefix of the iceoryx2 service names (overrides the config file).
    #[arg(long)]
    service_prefix: Option<String>,
    /// The robot is a simulator's: publish its laser on mmae/scan and its true pose on
    /// mmae/ground_truth (the config key sim_laser).
    #[arg(long)]
    sim_laser: bool,
    /// With --sim-laser: place the simulated robot at x,y (metres) and theta (degrees) with
    /// SIM_SET_POSE when the first connection opens.
    #[arg(long, value_name = "X,Y,DEG", requires = "sim_laser", allow_hyphen_values = true, value_parser = parse_pose)]
    sim_start: Option<(f64, f64, f64)>,
    /// Print the default configuration with the meaning of every key, and exit.
    #[arg(long)]
    print_config: bool,
    /// Lock all memory (mlockall) at start, so the bridge's loop never waits for a page fault;
    /// needs a memory-lock limit that allows it (LimitMEMLOCK=infinity).
    #[arg(long)]
    lock_memory: bool,
}

const DEFAULT_CONFIG: &str = "/etc/mmae/motor-bridge.toml";

/// `x,y,theta_degrees` to metres and radians.
fn parse_pose(s: &str) -> Result<(f64, f64, f64), String> {
    let v: Vec<f64> =
        s.split(',').map(|p| p.trim().parse::<f64>().map_err(|e| format!("{p:?}: {e}"))).collect::<Result<_, _>>()?;
    match v[..] {
        [x, y, deg] if v.iter().all(|x| x.is_finite()) => Ok((x, y, deg.to_radians())),
        _ => Err(format!("expected x,y,theta_degrees, got {s:?}")),
    }
}

fn load_config(args: &Args) -> Result<BridgeConfig> {
    let mut config = daemon::load_config(args.config.as_deref(), DEFAULT_CONFIG, |text| {
        BridgeConfig::from_toml(text).map_err(anyhow::Error::from)
    })?;
    if let Some(port) = &args.port {
        config.port = port.clone();
    }
    if let Some(model) = args.model {
        config.model = model;
    }
    if let Some(baud) = args.baud {
        config.baud = baud;
    }
    if let Some(prefix) = &args.service_prefix {
        config.service_prefix = prefix.clone();
    }
    config.sim_laser |= args.sim_laser;
    config.validate().context("the configuration with the command-line options")?;
    Ok(config)
}

/// Runs the motor bridge with the process's command line; the exit code to return.
pub fn main() -> std::process::ExitCode {
    main_from(std::env::args_os())
}

/// Runs the motor bridge with the command line `args` (the first is the program name); `mmae
/// demo` starts it this way in a process of its own.
pub fn main_from<I, T>(args: I) -> std::process::ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let args = Args::parse_from(args);
    daemon::init_logging();
    daemon::exit_code(run(args))
}

fn run(args: Args) -> Result<()> {
    if args.print_config {
        print!("{}", BridgeConfig::documented_defaults());
        return Ok(());
    }
    let config = load_config(&args)?;
    if args.lock_memory {
        mmae_daemon::realtime::lock_memory().context("--lock-memory")?;
        tracing::info!("memory locked");
    }
    // SIGTERM and SIGINT only raise a flag; the loop stops and closes the robot, then exits.
    let terminate = daemon::stop_on_signals()?;
    let services = daemon::services(&config.service_prefix).context("the service prefix")?;
    let ports = Ports::open(&services, config.sim_laser).context("opening the iceoryx2 services")?;
    let mut bridge = Bridge::new(config.clone(), &ports, MonotonicClock)?;
    if let Some((x, y, theta)) = args.sim_start {
        bridge.place_simulated_robot(x, y, theta);
    }
    tracing::info!(
        port = %config.port,
        model = %config.model,
        baud = config.baud,
        sim_laser = config.sim_laser,
        prefix = services.prefix(),
        "motor bridge running"
    );
    bridge.notify_ready("running, connecting to the robot");
    let closed = bridge.run(&terminate);
    if let Some(why) = bridge.refusal() {
        anyhow::bail!("refused the robot on {}: {why}", config.port);
    }
    if closed {
        tracing::info!("terminated: sent VEL 0, RVEL 0, ENABLE 0, CLOSE; {}", bridge.summary());
    } else {
        tracing::info!("terminated with no robot connection open; {}", bridge.summary());
    }
    Ok(())
}
