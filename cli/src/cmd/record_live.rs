//! `mmae record --live`: the scans of the running stack, each with the command being executed.
//!
//! Every scan on mmae/scan becomes one frame of the simulator's data set format, paired with
//! the newest command the motor bridge reported executing (mmae/cmd_vel_executed) if that is
//! at most [`MAX_COMMAND_AGE_S`] older than the scan; otherwise the robot was not being driven
//! and the frame's command is zero, as the bridge's watchdog made it. Beams without a valid
//! range (no return, dazzle, device error) are stored as the data set's maximum range, the
//! value the simulator records for "nothing within range".
//!
//! Frames go to `OUT.partial` as they come, each record whole; Ctrl-C or SIGTERM ends the
//! recording after the frame in hand, flushes, syncs and renames the file to `OUT`.
//!
//! With `--mcap FILE` every service of the stack also goes into an MCAP log, as `mmae view`
//! shows it (the same subscriptions and topics), beside the data set or instead of it.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use mmae_ipc::{LaserScan, Services, VelocityCommand, open_cmd_vel_executed, open_scan};
use mmae_sim::dataset::{DatasetWriter, Frame, Header, SensorInfo};

/// A command older than this at a scan's time is no longer being executed, seconds (the motor
/// bridge's watchdog stops the robot after 250 ms).
pub const MAX_COMMAND_AGE_S: f64 = 0.25;

/// Pairs scans with the command being executed when they were taken.
#[derive(Debug, Default)]
pub struct Synchroniser {
    latest_command: Option<VelocityCommand>,
    first_scan_ns: Option<u64>,
    last_seq: Option<u64>,
    /// Beams stored as the maximum range because they had no valid reading.
    pub invalid_beams: u64,
    /// Frames whose command was too old (or missing) and recorded as zero.
    pub frames_without_command: u64,
    /// Scans lost between the ones received (gaps in the sequence numbers).
    pub scans_lost: u64,
}

impl Synchroniser {
    /// Takes note of an executed command.
    pub fn command(&mut self, command: &VelocityCommand) {
        if self.latest_command.is_none_or(|c| command.stamp_ns >= c.stamp_ns) {
            self.latest_command = Some(*command);
        }
    }

    /// The frame of `scan`: its ranges cleaned to `range_max_m`, the current command.
    pub fn frame(&mut self, scan: &LaserScan, range_max_m: f32) -> Frame {
        let first = *self.first_scan_ns.get_or_insert(scan.stamp_ns);
        if let Some(last) = self.last_seq
            && scan.seq > last + 1
        {
            self.scans_lost += scan.seq - last - 1;
        }
        self.last_seq = Some(scan.seq);
        let mut ranges_m = [range_max_m; LaserScan::BEAMS];
        for (out, &r) in ranges_m.iter_mut().zip(&scan.ranges_m) {
            if scan.is_valid_range(r) {
                *out = r.min(range_max_m);
            } else {
                self.invalid_beams += 1;
            }
        }
        let age_s = |c: &VelocityCommand| (scan.stamp_ns as f64 - c.stamp_ns as f64) * 1e-9;
        let (linear_mps, angular_rps) = match &self.latest_command {
            Some(c) if age_s(c) <= MAX_COMMAND_AGE_S && c.linear_mps.is_finite() && c.angular_rps.is_finite() => {
                (c.linear_mps, c.angular_rps)
            }
            _ => {
                self.frames_without_command += 1;
                (0.0, 0.0)
            }
        };
        Frame { stamp_s: scan.stamp_ns.saturating_sub(first) as f64 * 1e-9, ranges_m, linear_mps, angular_rps }
    }
}

pub fn run(
    out: Option<&Path>,
    mcap: Option<&Path>,
    duration_s: Option<f64>,
    service_prefix: Option<&str>,
) -> Result<()> {
    let services = match service_prefix {
        Some(prefix) => Services::new(prefix).context("the service prefix")?,
        None => Services::production(),
    };
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(signal, Arc::clone(&stop)).context("installing the signal handler")?;
    }
    let node = mmae_ipc::create_node(None)?;
    let scans = open_scan(&node, &services).context("opening mmae/scan")?.subscriber()?;
    let commands = open_cmd_vel_executed(&node, &services).context("opening mmae/cmd_vel_executed")?.subscriber()?;

    let sensor = SensorInfo::lms200(0.0);
    let range_max_m = sensor.range_max_m;
    let mut writer = match out {
        Some(out) => {
            if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            }
            let partial = out.with_extension("mmds.partial");
            let header = Header::new("robot", sensor, format!("live {}", services), None);
            Some((DatasetWriter::create(&partial, &header)?, partial, out))
        }
        None => None,
    };
    let mut log = mcap.map(|path| McapLog::open(path, &services)).transpose()?;
    let targets: Vec<String> = writer
        .iter()
        .map(|(_, _, out)| out.display().to_string())
        .chain(mcap.map(|m| m.display().to_string()))
        .collect();
    eprintln!(
        "recording {} and {} to {}; Ctrl-C stops",
        services.scan().data.as_str(),
        services.cmd_vel_executed().data.as_str(),
        targets.join(" and ")
    );

    let mut sync = Synchroniser::default();
    let mut frames = 0u64;
    let started = Instant::now();
    let mut next_report = started;
    while !stop.load(Ordering::Relaxed) && duration_s.is_none_or(|d| started.elapsed().as_secs_f64() < d) {
        // Commands first, so a scan is paired with every command sent before it arrived.
        while let Some(command) = commands.receive()? {
            sync.command(&command);
        }
        while let Some(scan) = scans.receive()? {
            let frame = sync.frame(&scan, range_max_m);
            if let Some((writer, _, _)) = writer.as_mut() {
                writer.write_frame(&frame)?;
            }
            frames += 1;
        }
        if let Some(log) = log.as_mut() {
            log.bridge.poll(&mut log.scene)?;
            log.scene.tick();
        }
        if Instant::now() >= next_report {
            next_report += Duration::from_secs(1);
            eprint!(
                "\r{} frames, {:.0} s, {} without a command, {} scans lost   ",
                frames,
                started.elapsed().as_secs_f64(),
                sync.frames_without_command,
                sync.scans_lost
            );
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    if let Some((writer, partial, out)) = writer {
        let file = writer.finish()?.into_inner().map_err(|e| e.into_error()).context("flushing the data set")?;
        file.sync_all().context("syncing the data set")?;
        std::fs::rename(&partial, out)
            .with_context(|| format!("renaming {} to {}", partial.display(), out.display()))?;
    }
    if let Some(log) = log {
        log.file.finish()?;
    }
    eprintln!();
    println!(
        "recorded {frames} frames in {:.1} s -> {} ({} without a command, {} invalid beams stored as {range_max_m} m, {} scans lost)",
        started.elapsed().as_secs_f64(),
        targets.join(" and "),
        sync.frames_without_command,
        sync.invalid_beams,
        sync.scans_lost,
    );
    Ok(())
}

/// The MCAP side of a live recording: the view's subscriptions and scene, into a file.
struct McapLog {
    bridge: super::view_bridge::Bridge,
    scene: crate::viz::live::LiveScene,
    file: crate::viz::mcap_file::McapFile,
    // The channels and the file stay connected while the context lives.
    _context: std::sync::Arc<foxglove::Context>,
}

impl McapLog {
    fn open(path: &Path, services: &Services) -> Result<Self> {
        let context = foxglove::Context::new();
        let topics = crate::viz::topics::Topics::new(&context)?;
        let file = crate::viz::mcap_file::McapFile::create(&context, path)?;
        let scene = crate::viz::live::LiveScene::new(topics, crate::viz::live::TimeBase::now(), Default::default());
        Ok(Self { bridge: super::view_bridge::Bridge::open(services)?, scene, file, _context: context })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmae_ipc::ControlMode;

    const MS: u64 = 1_000_000;

    fn scan(seq: u64, stamp_ns: u64) -> LaserScan {
        let mut s = LaserScan::new_lms200(stamp_ns, seq);
        s.ranges_m.fill(2.0);
        s.recount_invalid();
        s
    }

    #[test]
    fn scans_take_the_current_command_and_zero_once_it_is_stale() {
        let mut sync = Synchroniser::default();
        let f = sync.frame(&scan(1, 1000 * MS), 10.0);
        assert_eq!((f.linear_mps, f.angular_rps, f.stamp_s), (0.0, 0.0, 0.0));
        sync.command(&VelocityCommand::new(1050 * MS, 1, 0.3, -0.1, ControlMode::Teleop));
        let f = sync.frame(&scan(2, 1100 * MS), 10.0);
        assert_eq!((f.linear_mps, f.angular_rps), (0.3, -0.1));
        assert!((f.stamp_s - 0.1).abs() < 1e-12);
        // An older command arriving late does not replace the newer one.
        sync.command(&VelocityCommand::new(1040 * MS, 0, 0.9, 0.9, ControlMode::Teleop));
        let f = sync.frame(&scan(3, 1290 * MS), 10.0);
        assert_eq!((f.linear_mps, f.angular_rps), (0.3, -0.1));
        // 300 ms after the command: the bridge has stopped the robot.
        let f = sync.frame(&scan(5, 1350 * MS), 10.0);
        assert_eq!((f.linear_mps, f.angular_rps), (0.0, 0.0));
        assert_eq!(sync.frames_without_command, 2);
        assert_eq!(sync.scans_lost, 1);
    }

    #[test]
    fn invalid_beams_are_stored_as_the_maximum_range() {
        let mut sync = Synchroniser::default();
        let mut s = scan(1, 0);
        s.ranges_m[0] = f32::INFINITY;
        s.ranges_m[1] = f32::NAN;
        s.ranges_m[2] = -1.0;
        s.range_max_m = 80.0;
        s.ranges_m[3] = 40.0;
        s.recount_invalid();
        let f = sync.frame(&s, 10.0);
        assert_eq!(&f.ranges_m[..5], &[10.0, 10.0, 10.0, 10.0, 2.0]);
        assert_eq!(sync.invalid_beams, 3);
        assert!(f.first_invalid().is_none());
    }
}
