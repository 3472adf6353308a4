//! `mmae render`: a world and a trajectory as a PNG.

use anyhow::{Context, Result};
use mmae_sim::World;
use mmae_sim::render::{self, RenderOptions, Track};
use mmae_sim::trajectory;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// World: a built-in name (see `mmae worlds`), a map_server YAML file or an ARIA .map file.
    #[arg(long, default_value = "short")]
    world: String,
    /// Trajectory CSV (time_s,x_m,y_m,theta_rad,linear_mps,angular_rps), as written by
    /// `mmae record --trajectory`. May be given several times.
    #[arg(long, required = true)]
    trajectory: Vec<PathBuf>,
    /// Output PNG.
    #[arg(long, default_value = "run.png")]
    out: PathBuf,
    /// Longest side of the image in pixels.
    #[arg(long, default_value_t = 1600)]
    max_size: u32,
}

const COLOURS: [[u8; 3]; 6] =
    [[31, 119, 180], [214, 39, 40], [44, 160, 44], [148, 103, 189], [255, 127, 14], [23, 190, 207]];

pub fn run(args: Args) -> Result<()> {
    let world = World::resolve(&args.world)?;
    let tracks_points = args
        .trajectory
        .iter()
        .map(|p| trajectory::read_csv(p).map_err(anyhow::Error::from))
        .collect::<Result<Vec<_>>>()?;
    let tracks: Vec<Track<'_>> = tracks_points
        .iter()
        .enumerate()
        .map(|(k, points)| Track { points, colour: COLOURS[k % COLOURS.len()], collided: false })
        .collect();
    let options = RenderOptions { max_size_px: args.max_size, ..Default::default() };
    render::render_png(&world.grid, &tracks, &options, &args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    let n: usize = tracks_points.iter().map(Vec::len).sum();
    println!("wrote {} ({} trajectory points on {})", args.out.display(), n, world.name);
    Ok(())
}
