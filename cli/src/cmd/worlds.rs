//! `mmae worlds`: the built-in worlds, the generator of random worlds, and map files described
//! and converted between the map_server and ARIA formats.

use anyhow::{Context, Result, bail};
use mmae_sim::World;
use mmae_sim::ariamap::{self, AriaMap, ObjectRole, RasterOptions};
use mmae_sim::building::{self, BuildingConfig};
use mmae_sim::generate::{self, GeneratorConfig};
use mmae_sim::mapserver::{self, ImageFormat};
use mmae_sim::world::{BUILTIN_WORLDS, is_aria_map};
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    action: Option<Action>,
}

#[derive(Debug, clap::Subcommand)]
enum Action {
    /// List the built-in worlds (the default).
    List,
    /// Write a random world as a map_server map (world.yaml, world.png) with its starting poses
    /// (world.poses, one `x,y,theta_degrees` a line).
    ///
    /// Styles: `corridors` (the default): a network of corridors of varying width carved out of
    /// solid rock, with corners, T- and Y-junctions, S-bends, open areas with pillars, obstacles
    /// and doorways, clean walls; start poses on corridor centre lines. `building`: an office
    /// building as a map made from laser scans shows it: corridors and rooms, walls as jagged
    /// runs of points of varying thickness with holes and gaps (narrower than any robot, so it
    /// cannot leave the building through them), doors open and closed, alcoves, pillars, desks
    /// and cabinets as boxes against walls and mid-room, tables and chairs as clusters of leg
    /// points; start poses in corridors, 0.7-1.5 m from the nearest wall, at least 5 m free
    /// ahead.
    Generate {
        /// Seed of the generator; the same seed gives the same world.
        #[arg(long)]
        seed: u64,
        /// Folder to write the map into (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// What the world looks like.
        #[arg(long, value_enum, default_value = "corridors")]
        style: Style,
    },
    /// Describe one world: a built-in name, a map_server YAML file or an ARIA .map file (for
    /// which also its header, data and objects).
    Show {
        /// Built-in name, YAML path or .map path.
        world: String,
        /// Cell size an ARIA map is rasterised at, metres.
        #[arg(long, default_value_t = ariamap::DEFAULT_RESOLUTION_M)]
        resolution: f64,
    },
    /// Convert a world between formats, by the extension of --out: `.yaml` writes a map_server
    /// map (YAML + PGM, and the start poses as `<stem>.poses`), `.map` an ARIA map that
    /// MobileSim/AMRISim and Mapper3 load (the surface of the walls as points and straight
    /// lines at the grid's resolution, the start poses as RobotHome objects).
    ///
    /// An ARIA map's ForbiddenLines and ForbiddenAreas are rules for planners, not walls; a
    /// map_server map has no place for them, so they are left out (the count is printed).
    #[command(verbatim_doc_comment)]
    Convert {
        /// The world: a built-in name, a map_server YAML file or an ARIA .map file.
        input: String,
        /// The file to write: FILE.yaml or FILE.map.
        #[arg(long)]
        out: PathBuf,
        /// Cell size an ARIA map is rasterised at, metres.
        #[arg(long, default_value_t = ariamap::DEFAULT_RESOLUTION_M)]
        resolution: f64,
    },
}

/// The generator's styles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Style {
    /// A network of clean corridors carved out of rock.
    Corridors,
    /// An office building drawn the way a scanned map draws it.
    Building,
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
            println!(
                "\nAny command that takes --world also takes the path of a ROS map_server YAML file or of an \
                 ARIA .map file."
            );
            Ok(())
        }
        Action::Generate { seed, out, style: Style::Building } => {
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let b = building::generate(seed, &BuildingConfig::default());
            let yaml = generate::write_map(&b.grid, &b.start_poses, &out)
                .with_context(|| format!("writing the world into {}", out.display()))?;
            let (size, c) = (b.outline.size(), &b.contents);
            println!(
                "wrote {} (a {:.0} m x {:.0} m building: {} corridors, {} rooms, {} doors open and {} closed, {} \
                 alcoves, {} pillars, {} desks and cabinets, {} tables and chairs, {} gaps in the walls; {} starting \
                 poses)",
                yaml.display(),
                size.x,
                size.y,
                c.corridors.len(),
                c.rooms.len(),
                c.open_doors,
                c.closed_doors,
                c.alcoves,
                c.pillars,
                c.boxes,
                c.leg_clusters,
                c.gaps.len(),
                b.start_poses.len()
            );
            Ok(())
        }
        Action::Generate { seed, out, style: Style::Corridors } => {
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
        Action::Show { world, resolution } => show(&world, resolution),
        Action::Convert { input, out, resolution } => convert(&input, &out, resolution),
    }
}

fn raster(resolution: f64) -> Result<RasterOptions> {
    if !(resolution.is_finite() && resolution > 0.0) {
        bail!("--resolution {resolution}: must be a positive number of metres");
    }
    Ok(RasterOptions { resolution_m: resolution, ..RasterOptions::default() })
}

/// The world named by `spec`, an ARIA map rasterised at `resolution`.
fn resolve(spec: &str, resolution: f64) -> Result<World> {
    let path = Path::new(spec);
    if World::builtin(spec).is_none() && is_aria_map(path) && path.exists() {
        return Ok(World::load_with(path, &raster(resolution)?)?);
    }
    Ok(World::resolve(spec)?)
}

fn show(spec: &str, resolution: f64) -> Result<()> {
    let w = resolve(spec, resolution)?;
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
    if let Some(path) = w.source.as_deref().filter(|p| is_aria_map(p)) {
        print_aria(&ariamap::read(path)?);
        if path.with_extension("poses").exists() {
            println!(
                "            (start poses from {}, not the map's objects)",
                path.with_extension("poses").display()
            );
        }
    }
    println!("start poses {}", w.start_poses.len());
    for p in &w.start_poses {
        println!("  {:.3},{:.3},{:.1}", p.x, p.y, p.theta.to_degrees());
    }
    Ok(())
}

/// The ARIA-specific part of `mmae worlds show`.
fn print_aria(map: &AriaMap) {
    let resolution = map.resolution_m.map_or("none".to_string(), |r| format!("{:.0} mm", r * 1e3));
    println!("ARIA map    {}, Resolution {resolution}", map.intro);
    println!("data        {} points, {} lines", map.points.len(), map.lines.len());
    let count = |role: fn(&ObjectRole) -> bool| map.objects.iter().filter(|o| role(&o.role)).count();
    println!(
        "objects     {} start, {} obstacle boxes, {} wall lines, {} forbidden (no walls), {} other",
        count(|r| matches!(r, ObjectRole::Start { .. })),
        count(|r| *r == ObjectRole::Obstacle),
        count(|r| *r == ObjectRole::Wall),
        count(|r| *r == ObjectRole::Forbidden),
        count(|r| *r == ObjectRole::Other),
    );
    if map.other_sensor_data > 0 || map.skipped_lines > 0 {
        println!(
            "skipped     {} lines of other sensors' data, {} metadata lines not used here",
            map.other_sensor_data, map.skipped_lines
        );
    }
}

fn convert(input: &str, out: &Path, resolution: f64) -> Result<()> {
    let world = resolve(input, resolution)?;
    let extension = out.extension().map(|e| e.to_string_lossy().to_ascii_lowercase());
    match extension.as_deref() {
        Some("yaml" | "yml") => {
            let dir = out.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
            let stem = out.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            let yaml = mapserver::save_as(&world.grid, dir, &stem, ImageFormat::Pgm)?;
            if yaml != out {
                std::fs::rename(&yaml, out)
                    .with_context(|| format!("renaming {} to {}", yaml.display(), out.display()))?;
            }
            let poses = out.with_extension("poses");
            std::fs::write(&poses, mmae_sim::poses::format(&world.start_poses))
                .with_context(|| format!("writing {}", poses.display()))?;
            println!(
                "wrote {} with {}.pgm and {} ({} start poses)",
                out.display(),
                stem,
                poses.display(),
                world.start_poses.len()
            );
        }
        Some("map") => {
            ariamap::save(&world.grid, &world.start_poses, out)?;
            println!(
                "wrote {} ({} x {} cells at {} mm, {} start poses as RobotHome)",
                out.display(),
                world.grid.width(),
                world.grid.height(),
                (world.grid.resolution() * 1e3).round(),
                world.start_poses.len()
            );
        }
        _ => bail!("--out {}: give a file ending in .yaml (map_server) or .map (ARIA)", out.display()),
    }
    if let Some(path) = world.source.as_deref().filter(|p| is_aria_map(p)) {
        let map = ariamap::read(path)?;
        let forbidden = map.objects.iter().filter(|o| o.role == ObjectRole::Forbidden).count();
        if forbidden > 0 {
            println!("left out {forbidden} ForbiddenLine/ForbiddenArea objects (rules for planners, not walls)");
        }
    }
    Ok(())
}
