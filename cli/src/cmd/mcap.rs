//! `mmae mcap export` and `mmae mcap import`: data sets to MCAP logs for Foxglove, and MCAP
//! recordings (from mmae or from ROS 2 / ROS 1 / Foxglove) back to data sets to train on.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use mmae_sim::World;
use mmae_sim::dataset::{DatasetReader, Header};
use mmae_sim::trajectory::{self, TrajectoryPoint};

use crate::viz::mcap_file::DATASET_METADATA;
use crate::viz::trial::SimLog;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, clap::Subcommand)]
enum Command {
    /// Write a data set as an MCAP log to open in Foxglove: every frame's scan on /scan
    /// (foxglove.LaserScan, frame laser) and its command on /cmd_vel (mmae.VelocityCommand,
    /// JSON, with the frame's exact time in stamp_s), the world's map on /map when the data set's
    /// world is a built-in or an existing map file, and the trajectory (the robot's true pose on
    /// /tf, /ground_truth/pose and /ground_truth/path) when one is given. The header goes into the
    /// metadata record mmae.dataset, so `mmae mcap import` gives the data set back bit for bit.
    Export(ExportArgs),
    /// Read an MCAP recording into a data set: one frame per message of a LaserScan topic, paired
    /// with the newest message of a velocity topic at most 0.25 s older (else the command is
    /// zero), as `mmae record --live` pairs them. Scans are resampled to the LMS200's 181 beams
    /// from -90 to +90 degrees (the nearest beam of the source; the source must cover that
    /// sweep); beams without a valid range read as the data set's maximum range, 10 m, and
    /// longer ranges are cut to it. Reads mmae's own logs and those of ROS 2 (rosbag2, CDR),
    /// ROS 1 (converted bags) and the Foxglove SDK.
    Import(ImportArgs),
}

#[derive(Debug, clap::Args)]
struct ExportArgs {
    /// The data set (.mmds).
    data: PathBuf,
    /// The MCAP file to write (through OUT.partial).
    #[arg(long)]
    out: PathBuf,
    /// The trajectory CSV of the recording (`mmae record --trajectory`), drawn as the true pose.
    #[arg(long)]
    trajectory: Option<PathBuf>,
    /// World whose map to draw: a built-in name or a map_server YAML file [default: the data
    /// set's world, if it is one].
    #[arg(long)]
    world: Option<String>,
}

#[derive(Debug, clap::Args)]
struct ImportArgs {
    /// The MCAP recording.
    mcap: PathBuf,
    /// The data set to write (.mmds, through OUT.partial).
    #[arg(long)]
    out: PathBuf,
    /// Topic of the laser scans [default: the only LaserScan topic; of several, /scan or the
    /// first].
    #[arg(long)]
    scan_topic: Option<String>,
    /// Topic of the velocity commands [default: the only velocity topic; of several, the first
    /// of /cmd_vel_executed, /cmd_vel, or else the first].
    #[arg(long)]
    velocity_topic: Option<String>,
    /// The world to name in the data set's header [default: the one an mmae export names, else
    /// "robot"].
    #[arg(long)]
    world: Option<String>,
}

pub fn run(args: Args) -> Result<()> {
    match args.command {
        Command::Export(a) => {
            let summary = export(&a.data, &a.out, a.trajectory.as_deref(), a.world.as_deref())?;
            println!(
                "exported {} frames{}{} -> {}",
                summary.frames,
                if summary.map { " with the map" } else { "" },
                match summary.poses {
                    0 => String::new(),
                    n => format!(" and {n} poses"),
                },
                a.out.display()
            );
            Ok(())
        }
        Command::Import(a) => {
            let topics = super::mcap_import::Topics { scan: a.scan_topic, velocity: a.velocity_topic };
            let summary = super::mcap_import::import(&a.mcap, &a.out, &topics, a.world.as_deref())?;
            summary.print(&a.out);
            Ok(())
        }
    }
}

/// What an export wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExportSummary {
    /// Frames (scan and command each).
    pub frames: u64,
    /// Trajectory poses.
    pub poses: usize,
    /// Whether the map is in it.
    pub map: bool,
}

/// The header as a metadata record: every field as text that parses back to the same value.
pub fn header_metadata(header: &Header, frames: u64) -> BTreeMap<String, String> {
    let s = &header.sensor;
    let mut m = BTreeMap::from([
        ("version".to_string(), header.version.to_string()),
        ("world".into(), header.world.clone()),
        ("sensor.beams".into(), s.beams.to_string()),
        ("sensor.angle_min_rad".into(), s.angle_min_rad.to_string()),
        ("sensor.angle_increment_rad".into(), s.angle_increment_rad.to_string()),
        ("sensor.range_max_m".into(), s.range_max_m.to_string()),
        ("sensor.noise_sigma_m".into(), s.noise_sigma_m.to_string()),
        ("period_s".into(), header.period_s.to_string()),
        ("source".into(), header.source.clone()),
        ("created_by".into(), header.created_by.clone()),
        ("frames".into(), frames.to_string()),
    ]);
    if let Some(seed) = header.seed {
        m.insert("seed".into(), seed.to_string());
    }
    m
}

/// The header of an mmae export's metadata record; names the key that is missing or wrong.
pub fn header_from_metadata(m: &BTreeMap<String, String>) -> Result<Header> {
    fn field<T: std::str::FromStr>(m: &BTreeMap<String, String>, key: &str) -> Result<T>
    where
        T::Err: std::fmt::Display,
    {
        let text = m.get(key).with_context(|| format!("metadata {DATASET_METADATA} has no {key}"))?;
        text.parse().map_err(|e| anyhow::anyhow!("metadata {DATASET_METADATA} {key} = {text:?}: {e}"))
    }
    let header = Header {
        version: field(m, "version")?,
        world: field(m, "world")?,
        sensor: mmae_sim::dataset::SensorInfo {
            beams: field(m, "sensor.beams")?,
            angle_min_rad: field(m, "sensor.angle_min_rad")?,
            angle_increment_rad: field(m, "sensor.angle_increment_rad")?,
            range_max_m: field(m, "sensor.range_max_m")?,
            noise_sigma_m: field(m, "sensor.noise_sigma_m")?,
        },
        period_s: field(m, "period_s")?,
        source: field(m, "source")?,
        seed: m.contains_key("seed").then(|| field(m, "seed")).transpose()?,
        created_by: field(m, "created_by")?,
    };
    header.validate().with_context(|| format!("metadata {DATASET_METADATA}"))?;
    Ok(header)
}

/// Writes the data set at `data` as an MCAP log at `out`.
pub fn export(data: &Path, out: &Path, trajectory: Option<&Path>, world: Option<&str>) -> Result<ExportSummary> {
    let mut reader = DatasetReader::open_path(data)?;
    let header = reader.header().clone();
    let poses: Vec<TrajectoryPoint> = match trajectory {
        Some(path) => trajectory::read_csv(path)?,
        None => Vec::new(),
    };
    let world = match world {
        Some(spec) => Some(World::resolve(spec).with_context(|| format!("loading the world {spec:?}"))?),
        // A live recording names no world ("robot"); a simulated one names one this build knows.
        None => World::resolve(&header.world).ok(),
    };
    if out.extension().is_none_or(|e| e != "mcap") {
        eprintln!("note: {} does not end in .mcap; Foxglove opens files by their extension", out.display());
    }
    let mut log = SimLog::create(out)?;
    let mut frames = 0;
    let mut pending = poses.iter().peekable();
    while let Some(frame) = reader.next_frame()? {
        if frames == 0
            && let Some(world) = &world
        {
            log.map(&world.grid, frame.stamp_s);
        }
        while let Some(p) = pending.next_if(|p| p.time_s <= frame.stamp_s) {
            log.pose(p.time_s, &p.pose);
        }
        log.command(frame.stamp_s, frame.linear_mps, frame.angular_rps);
        log.scan(frame.stamp_s, header.sensor.angle_min_rad, header.sensor.angle_increment_rad, &frame.ranges_m);
        frames += 1;
    }
    for p in pending {
        log.pose(p.time_s, &p.pose);
    }
    log.metadata(DATASET_METADATA, header_metadata(&header, frames))?;
    log.finish()?;
    Ok(ExportSummary { frames, poses: poses.len(), map: world.is_some() })
}
