//! `mmae`: the project's command-line tool. Every job is a subcommand; the libraries do the
//! work, this binary owns the flags and turns errors into exit codes in one place.

mod cmd;
mod progress;
mod stack;
mod viz;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Multimodal deep autoencoders that drive a Pioneer P3-DX along corridors from demonstrations
/// (Sergeant et al., ACRA 2015): worlds, simulated recordings, training and evaluation.
#[derive(Debug, Parser)]
#[command(name = "mmae", version, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// List the built-in worlds, or generate random complex worlds.
    Worlds(cmd::worlds::Args),
    /// Record a data set of laser scans and demonstrator commands in a simulated world.
    Record(cmd::record::Args),
    /// Draw a world and a trajectory as a PNG.
    Render(cmd::render::Args),
    /// Print the summary of a data set or a weights file.
    Inspect(cmd::inspect::Args),
    /// Convert data sets to and from NumPy .npy arrays.
    Npy(cmd::npy::Args),
    /// Train the autoencoders: RBM pretraining, fine-tuning, export to weights files.
    Train(cmd::train::Args),
    /// Closed-loop evaluation by time to collision in simulated worlds; `mmae eval paper`
    /// reproduces the paper's tables.
    Eval(cmd::eval::Args),
    /// Command errors of trained models on held-out recorded data, with a figure.
    EvalOffline(cmd::eval_offline::Args),
    /// Benchmarks that print timings measured on this machine.
    Bench(cmd::bench::Args),
    /// The controller's confidence threshold from a model's error on held-out data.
    Calibrate(cmd::calibrate::Args),
    /// Emulate the robot's P3-DX and LMS200 on ptys and TCP, driving a simulated world.
    Emulate(cmd::emulate::Args),
    /// Run the whole stack against the emulator and show the robot drive (the main demo).
    Demo(cmd::demo::Args),
    /// Inject a long run of random faults into the emulated stack, checking each stops the
    /// motors in time and is recovered from.
    Soak(cmd::soak::Args),
    /// Run one of the stack's daemons in this process (used by `mmae demo`).
    #[command(name = "__daemon", hide = true)]
    Daemon {
        /// controller, laser-driver or motor-bridge.
        name: String,
        /// The daemon's own arguments.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<std::ffi::OsString>,
    },
    /// Drive the robot from the keyboard, publishing velocity commands as the controller does.
    Teleop(cmd::teleop::Args),
    // The summary and the long help are the doc of `cmd::view::Args`.
    View(cmd::view::Args),
    /// Convert data sets to MCAP logs for Foxglove, and MCAP recordings to data sets.
    Mcap(cmd::mcap::Args),
    /// Compact a weights file (f16 matrices where the commands agree with f32), or compare
    /// the commands of two.
    Weights(cmd::weights::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Worlds(args) => cmd::worlds::run(args),
        Command::Record(args) => cmd::record::run(args),
        Command::Render(args) => cmd::render::run(args),
        Command::Inspect(args) => cmd::inspect::run(args),
        Command::Npy(args) => cmd::npy::run(args),
        Command::Train(args) => cmd::train::run(args),
        Command::Eval(args) => cmd::eval::run(args),
        Command::EvalOffline(args) => cmd::eval_offline::run(args),
        Command::Bench(args) => cmd::bench::run(args),
        Command::Calibrate(args) => cmd::calibrate::run(args),
        Command::Emulate(args) => cmd::emulate::run(args),
        Command::Demo(args) => cmd::demo::run(args),
        Command::Soak(args) => cmd::soak::run(args),
        Command::Daemon { name, args } => return cmd::demo::run_daemon(&name, args),
        Command::Teleop(args) => cmd::teleop::run(args),
        Command::View(args) => cmd::view::run(args),
        Command::Mcap(args) => cmd::mcap::run(args),
        Command::Weights(args) => cmd::weights::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}
