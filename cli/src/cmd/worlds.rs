//! `mmae worlds`: the built-in worlds, and the generator of random complex worlds.

use anyhow::{Context, Result};
use mmae_sim::World;
use mmae_sim::generate::{self, GeneratorConfig};
use mmae_sim::world::BUILTIN_WORLDS;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    action: Option<Action>,
}

#[derive(Debug, clap::Subcommand)]
enum Action {
    /// List the built-in worlds (the default).
    List,
    /// Write a random complex world as a map_server map (world.yaml, world.png) with its
    /// starting poses (world.poses, one `x,y,theta_degrees` a line).
    Generate {
        /// Seed of the generator; the same seed gives the same world.
        #[arg(long)]
        seed: u64,
        /// Folder to write the map into (created if missing).
        #[arg(long)]
        out: PathBuf,
    },
    /// Describe one world: a built-in name or a map_server YAML file.
    Show {
        /// Built-in name or YAML path.
        world: String,
    },
}

pub fn run(args: Args) -> Result<()> {
    match args.action.unwrap_or(Action::List) {
        Action::List => {
            println!("{:<10} {:>12}  description", "name", "size (m)");
            for (name, description) in BUILTIN_WORLDS {
                let world = World::builtin(name).expect("listed built-in world");
                let size = world.grid.size_m();
                println!("{name:<10} {:>12}  {description}", format!("{:.1} x {:.1}", size.x, size.y));
            }
            println!("\nAny command that takes --world also takes the path of a ROS map_server YAML file.");
            Ok(())
        }
        Action::Generate { seed, out } => {
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let world = generate::generate(seed, &GeneratorConfig::default());
            let yaml =
                generate::write(&world, &out).with_context(|| format!("writing the world into {}", out.display()))?;
            let size = world.grid.size_m();
            println!(
                "wrote {} ({:.0} m x {:.0} m, {} features, {} starting poses)",
                yaml.display(),
                size.x,
                size.y,
                world.features.len(),
                world.start_poses.len()
            );
            Ok(())
        }
        Action::Show { world } => {
            let w = World::resolve(&world)?;
            let size = w.grid.size_m();
            let o = w.grid.origin();
            println!("world       {}", w.name);
            println!(
                "size        {:.2} m x {:.2} m ({} x {} cells at {:.4} m)",
                size.x,
                size.y,
                w.grid.width(),
                w.grid.height(),
                w.grid.resolution()
            );
            println!("origin      ({:.3}, {:.3}) m (lower-left corner)", o.x, o.y);
            let occupied = w.grid.occupancy().iter().filter(|&&c| c).count();
            println!("occupied    {:.1} %", 100.0 * occupied as f64 / w.grid.occupancy().len() as f64);
            println!("start poses {}", w.start_poses.len());
            for p in &w.start_poses {
                println!("  {:.3},{:.3},{:.1}", p.x, p.y, p.theta.to_degrees());
            }
            Ok(())
        }
    }
}
