//! `mmae npy`: data sets to and from NumPy arrays (N x 181 ranges, N x 2 commands).

use anyhow::{Context, Result};
use mmae_sim::dataset::{Dataset, Header, SensorInfo};
use mmae_sim::npy;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    action: Action,
}

#[derive(Debug, clap::Subcommand)]
enum Action {
    /// Write a data set as two float32 arrays: ranges N x 181 (metres, beam 0 at -90 degrees)
    /// and commands N x 2 (linear m/s, angular rad/s).
    Export {
        /// The data set (.mmds).
        #[arg(long)]
        data: PathBuf,
        /// Output .npy of the ranges.
        #[arg(long)]
        laser: PathBuf,
        /// Output .npy of the commands.
        #[arg(long)]
        commands: PathBuf,
    },
    /// Make a data set from two arrays (float32 or float64): ranges N x 181 and commands N x 2,
    /// one row per 100 ms frame.
    Import {
        /// Input .npy of the ranges.
        #[arg(long)]
        laser: PathBuf,
        /// Input .npy of the commands.
        #[arg(long)]
        commands: PathBuf,
        /// Output data set (.mmds).
        #[arg(long)]
        out: PathBuf,
        /// World name to put in the header.
        #[arg(long, default_value = "unknown")]
        world: String,
        /// Laser noise sigma in metres to put in the header.
        #[arg(long, default_value_t = 0.0)]
        noise: f32,
    },
}

pub fn run(args: Args) -> Result<()> {
    match args.action {
        Action::Export { data, laser, commands } => {
            let dataset = Dataset::read(&data)?;
            npy::export(&dataset, &laser, &commands)?;
            println!("wrote {} frames to {} and {}", dataset.frames.len(), laser.display(), commands.display());
        }
        Action::Import { laser, commands, out, world, noise } => {
            let source = format!("npy import of {} and {}", laser.display(), commands.display());
            let header = Header::new(world, SensorInfo::lms200(noise), source, None);
            let dataset = npy::import(&laser, &commands, header)?;
            dataset.write(&out).with_context(|| format!("writing {}", out.display()))?;
            println!("wrote {} frames to {}", dataset.frames.len(), out.display());
        }
    }
    Ok(())
}
