//! `mmae-laser-driver`: publishes the scans of a SICK LMS200 (or of a recorded data set) on
//! `mmae/scan`, with a status report on `mmae/status` once a second.

use std::path::PathBuf;
use std::time::Duration;

use crate::laser_driver::{IpcOutputs, LaserDriver, LaserDriverConfig, LinkConnector, Replay};
use crate::link::Endpoint;
use crate::lms200::Units;
use anyhow::{Context, Result};
use clap::Parser;
use mmae_daemon as daemon;
use mmae_daemon::Notifier;
use mmae_ipc::MonotonicClock;

/// Drives a SICK LMS200 laser scanner over its serial line and publishes every scan (181 ranges
/// over 180 degrees, in metres) on iceoryx2, stamped with CLOCK_MONOTONIC.
///
/// At start it opens the line at 9600 baud, switches the scanner to the configured rate
/// (probing 19200, 38400 and 500000 baud when it does not answer, as when it was left streaming),
/// reads its status and type, selects 180 degrees at 1 degree and the units, and starts
/// continuous output. A lost scanner (unplugged, silent, garbled) is reopened with backoff; the
/// status report says `degraded` meanwhile and counts reconnects, dropped bytes and bad CRCs.
///
/// With --replay it publishes a recorded data set (.mmds) at real time instead.
///
/// Under systemd (Type=notify) it reports READY=1 once iceoryx2 is up, WATCHDOG=1 at most every
/// 250 ms while it runs and STATUS= once a second; SIGTERM stops continuous output and exits 0.
#[derive(Debug, Parser)]
#[command(name = "mmae-laser-driver", version)]
struct Args {
    /// Serial device of the scanner (overrides the config file).
    #[arg(long, value_name = "PATH", conflicts_with = "replay")]
    port: Option<String>,
    /// Replay this recorded data set at real time instead of reading a scanner.
    #[arg(long, value_name = "FILE.mmds")]
    replay: Option<PathBuf>,
    /// With --replay: start over at the end of the file, until stopped.
    #[arg(long = "loop", requires = "replay")]
    looping: bool,
    /// Line rate: 38400 (181 values at about 10 Hz), 500000 (RS-422), 19200 or 9600 [default: 38400].
    #[arg(long, value_name = "BAUD")]
    baud: Option<u32>,
    /// Units of the scanner's values: mm (to 8.18 m) or cm (to 81.8 m) [default: mm].
    #[arg(long)]
    units: Option<Units>,
    /// TOML configuration [default: /etc/mmae/laser-driver.toml if it exists].
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Prefix of the iceoryx2 service names (overrides the config file).
    #[arg(long, value_name = "PREFIX")]
    service_prefix: Option<String>,
    /// Print the default configuration with the meaning of every key, and exit.
    #[arg(long)]
    print_config: bool,
}

const DEFAULT_CONFIG: &str = "/etc/mmae/laser-driver.toml";

fn load_config(args: &Args) -> Result<LaserDriverConfig> {
    let mut config = daemon::load_config(args.config.as_deref(), DEFAULT_CONFIG, |text| {
        LaserDriverConfig::from_toml(text).map_err(anyhow::Error::from)
    })?;
    if let Some(port) = &args.port {
        config.port = port.clone();
    }
    if let Some(baud) = args.baud {
        config.baud = baud;
    }
    if let Some(units) = args.units {
        config.units = units;
    }
    if let Some(prefix) = &args.service_prefix {
        config.service_prefix = prefix.clone();
    }
    config.validate()?;
    Ok(config)
}

/// Runs the laser driver with the process's command line; the exit code to return.
pub fn main() -> std::process::ExitCode {
    main_from(std::env::args_os())
}

/// Runs the laser driver with the command line `args` (the first is the program name); `mmae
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
        print!("{}", LaserDriverConfig::documented_defaults());
        return Ok(());
    }
    let config = load_config(&args)?;
    // SIGTERM and SIGINT only raise a flag; the loop stops the scanner and exits.
    let stop = daemon::stop_on_signals()?;

    let services = daemon::services(&config.service_prefix).context("the service prefix")?;
    // NOTIFY_SOCKET is read once, here; the outputs ping through the socket this opens.
    let mut outputs = IpcOutputs::open(&services, Notifier::from_env())
        .map_err(anyhow::Error::msg)
        .context("opening the iceoryx2 services")?;
    outputs.notifier_mut().ready("running, looking for the scanner");

    if let Some(path) = &args.replay {
        let status_period = Duration::from_secs_f64(config.status_period_s);
        let mut replay =
            Replay::new(path, args.looping, outputs, MonotonicClock, Box::new(std::thread::sleep), stop, status_period);
        let counters = replay.run().with_context(|| format!("replaying {}", path.display()))?;
        tracing::info!("replay finished: {} scans published", counters.scans);
    } else {
        let endpoint: Endpoint = config.port.parse().map_err(anyhow::Error::msg).context("the port")?;
        tracing::info!(port = %endpoint, baud = config.baud, units = %config.units, prefix = services.prefix(), "laser driver starting");
        let connector = LinkConnector { endpoint, read_timeout: Duration::from_secs_f64(config.read_timeout_s) };
        let mut driver = LaserDriver::new(config, connector, outputs, MonotonicClock, stop)?;
        driver.run();
    }
    // The outputs went with the driver; a last message on a socket of its own.
    Notifier::from_env().stopping("stopped");
    Ok(())
}
