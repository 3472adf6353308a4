//! The `mmae-controller` command line: runs a trained autoencoder at 10 Hz on the scans of
//! `mmae/scan` and publishes velocity commands on `mmae/cmd_vel`, stopping the robot when scans
//! go missing. The binary `mmae-controller` is [`main`]; `mmae demo` runs the same code in a
//! process of its own through [`main_from`].

use crate::args::{ModeArg, PrecisionArg};
use crate::clock::MonotonicClock;
use crate::config::ControllerConfig;
use crate::core::ControllerCore;
use crate::daemon::{Daemon, Ports};
use anyhow::{Context, Result};
use clap::Parser;
use iceoryx2::prelude::*;
use mmae_daemon::Notifier;
use mmae_engine::{Engine, Mode};
use mmae_weights::shipped::Shipped;
use std::path::PathBuf;

/// Runs a trained multimodal deep autoencoder on the laser scans and publishes velocity
/// commands, a step per frame about 100 ms apart: a fresh scan steps the network as soon as it
/// arrives once min_frame_spacing_s (0.09 s) has passed since the scan of the previous step,
/// whatever the scanner's rate; with no scan within frame_deadline_s (0.15 s) the frame is
/// missing. Missing or stale scans degrade the command and, when too many are missing, stop the
/// robot until a full window of fresh scans has arrived.
///
/// Scans that fail validation, whose beams are not the model's (181 from -90 degrees, 1 degree
/// apart) or that are stamped more than max_future_stamp_s (0.05 s) ahead are refused and
/// counted in the status.
///
/// Under systemd (Type=notify) it reports READY=1 once the weights and iceoryx2 are up,
/// WATCHDOG=1 at most every 250 ms while the loop runs and STATUS= once a second; SIGTERM, or
/// an error in the loop, publishes a stop before it exits.
#[derive(Debug, Parser)]
#[command(name = "mmae-controller", version)]
struct Args {
    /// Weights file (.mmae) to run [default: the shipped model of the mode, mmae.mmae for zci
    /// and pgci, smae.mmae for smae, from ./weights/shipped/, this checkout's weights/shipped/
    /// or the installed /usr/local/share/mmae/weights/, the first that has it].
    #[arg(long)]
    weights: Option<PathBuf>,
    /// How to run the model: an MMAE runs as zci or pgci, an SMAE as smae.
    #[arg(long, value_enum, default_value = "smae")]
    mode: ModeArg,
    /// TOML configuration [default: /etc/mmae/controller.toml if it exists].
    #[arg(long)]
    config: Option<PathBuf>,
    /// Prefix of the iceoryx2 service names (overrides the config file).
    #[arg(long)]
    service_prefix: Option<String>,
    /// Weight precision.
    #[arg(long, value_enum, default_value = "f32")]
    precision: PrecisionArg,
    /// Print the default configuration with the meaning of every key, and exit.
    #[arg(long)]
    print_config: bool,
    /// Lock all memory (mlockall) after loading the weights, so the realtime cycle never waits
    /// for a page fault; needs a memory-lock limit that allows it (LimitMEMLOCK=infinity).
    #[arg(long)]
    lock_memory: bool,
}

const DEFAULT_CONFIG: &str = "/etc/mmae/controller.toml";

fn load_config(args: &Args) -> Result<ControllerConfig> {
    let mut config = mmae_daemon::load_config(args.config.as_deref(), DEFAULT_CONFIG, |text| {
        ControllerConfig::from_toml(text).map_err(anyhow::Error::from)
    })?;
    if let Some(prefix) = &args.service_prefix {
        config.service_prefix = prefix.clone();
    }
    Ok(config)
}

/// Runs the controller with the process's command line; the exit code to return.
pub fn main() -> std::process::ExitCode {
    main_from(std::env::args_os())
}

/// Runs the controller with the command line `args` (the first is the program name).
pub fn main_from<I, T>(args: I) -> std::process::ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let args = Args::parse_from(args);
    mmae_daemon::init_logging();
    mmae_daemon::exit_code(run(args))
}

fn run(args: Args) -> Result<()> {
    if args.print_config {
        print!("{}", ControllerConfig::documented_defaults());
        return Ok(());
    }
    // NOTIFY_SOCKET is read once, here; the loop pings through the socket this opens.
    let notifier = Notifier::from_env();
    let config = load_config(&args)?;
    // SIGTERM and SIGINT only raise a flag; the loop publishes a stop and exits.
    let terminate = mmae_daemon::stop_on_signals()?;

    let mode = args.mode.mode();
    let precision = args.precision.precision();
    let engine_config = config.engine_config(mode, precision);
    let weights = match &args.weights {
        Some(path) => path.clone(),
        None => {
            let shipped = if mode == Mode::Smae { Shipped::Smae } else { Shipped::Mmae };
            mmae_weights::shipped::path(shipped)?
        }
    };
    let engine = Engine::load_path(&weights, engine_config)
        .with_context(|| format!("loading the weights {}", weights.display()))?;
    tracing::info!(
        weights = %weights.display(),
        mode = mode.label(),
        kernel = engine.kernel().name(),
        precision = precision.name(),
        "weights loaded"
    );

    if args.lock_memory {
        mmae_daemon::realtime::lock_memory().context("--lock-memory")?;
        tracing::info!("memory locked");
    }

    let services = mmae_daemon::services(&config.service_prefix).context("the service prefix")?;
    let ports = Ports::open(&services).context("opening the iceoryx2 services")?;
    let core = ControllerCore::new(engine, config.clone());
    // From here on every way out publishes a stop (the daemon does it when dropped).
    let mut daemon = Daemon::new(&ports, core, MonotonicClock, notifier);
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("creating the WaitSet: {e:?}"))?;
    let _guard = waitset
        .attach_notification(&ports.scans)
        .map_err(|e| anyhow::anyhow!("attaching the scan subscriber: {e:?}"))?;
    tracing::info!(
        prefix = services.prefix(),
        min_frame_spacing_s = config.min_frame_spacing_s,
        frame_deadline_s = config.frame_deadline_s,
        "controller running: a step per fresh scan, frames at least min_frame_spacing_s apart"
    );
    daemon.notifier_mut().ready("running, waiting for scans");

    match daemon.run(&waitset, &terminate) {
        Ok(()) => {
            tracing::info!("terminated: published a stop; {}", daemon.summary());
            Ok(())
        }
        Err(e) => {
            tracing::error!("published a stop; {}", daemon.summary());
            Err(e).context("the control loop")
        }
    }
}
