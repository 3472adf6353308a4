//! `mmae mcap import`: an MCAP recording's scans and velocity commands as a data set.
//!
//! The messages of the chosen scan and velocity topics are put in log-time order (file order
//! among equal times) and paired by [`Synchroniser`], the rule of `mmae record --live`: a scan
//! takes the newest command no more than [`MAX_COMMAND_AGE_S`] older, else zero. A log written
//! by `mmae mcap export` carries the data set's header (metadata `mmae.dataset`) and each frame's
//! exact time (`stamp_s` in its command), so importing it gives the data set back bit for bit.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};
use mmae_ipc::{ControlMode, LaserScan, VelocityCommand};
use mmae_sim::dataset::{DEFAULT_PERIOD_S, DatasetWriter, Header, SensorInfo};

use super::mcap_decode::{self, ForeignScan, ForeignTwist};
use super::record_live::{MAX_COMMAND_AGE_S, Synchroniser};
use crate::viz::mcap_file::DATASET_METADATA;

/// The 8 bytes an MCAP file starts (and ends) with.
const MCAP_MAGIC: [u8; 8] = *b"\x89MCAP0\r\n";

/// The topics to read; `None`: guess by schema.
#[derive(Debug, Clone, Default)]
pub struct Topics {
    /// The LaserScan topic.
    pub scan: Option<String>,
    /// The velocity topic.
    pub velocity: Option<String>,
}

/// What an import read and wrote.
#[derive(Debug, Clone)]
pub struct ImportSummary {
    /// Frames written.
    pub frames: u64,
    /// The scan topic and its schema.
    pub scan_topic: (String, String),
    /// The velocity topic and its schema.
    pub velocity_topic: (String, String),
    /// Frames whose command was too old or missing (recorded as zero).
    pub frames_without_command: u64,
    /// Beams stored as the maximum range because they had no valid reading.
    pub invalid_beams: u64,
    /// Messages of the two topics that could not be decoded, and the first reason.
    pub undecodable: (u64, Option<String>),
    /// Whether the header and frame times came from an mmae export.
    pub exported: bool,
    /// The data set's frame period, seconds.
    pub period_s: f32,
}

impl ImportSummary {
    /// Prints what happened.
    pub fn print(&self, out: &Path) {
        println!(
            "imported {} frames (scans on {} [{}], commands on {} [{}]) -> {}",
            self.frames,
            self.scan_topic.0,
            self.scan_topic.1,
            self.velocity_topic.0,
            self.velocity_topic.1,
            out.display()
        );
        if self.exported {
            println!("header and frame times from the mmae export (metadata {DATASET_METADATA})");
        } else {
            println!("frame period {:.3} s (the median time between scans)", self.period_s);
        }
        println!(
            "{} frames without a command within {MAX_COMMAND_AGE_S} s (zero), {} invalid beams stored as the maximum range",
            self.frames_without_command, self.invalid_beams
        );
        if let (n @ 1.., Some(first)) = &self.undecodable {
            println!("{n} messages could not be read and were skipped; the first: {first}");
        }
    }
}

/// A channel of the file.
#[derive(Debug, Clone)]
struct ChannelInfo {
    id: u16,
    topic: String,
    schema: String,
    encoding: String,
}

impl ChannelInfo {
    fn describe(&self) -> String {
        format!(
            "{} [{} {}]",
            self.topic,
            if self.schema.is_empty() { "no schema" } else { &self.schema },
            self.encoding
        )
    }
}

/// Reads the MCAP file at `path` into a data set at `out`.
pub fn import(path: &Path, out: &Path, topics: &Topics, world: Option<&str>) -> Result<ImportSummary> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let what = || format!("{}", path.display());
    if !bytes.starts_with(&MCAP_MAGIC) {
        let start = &bytes[..bytes.len().min(8)];
        let hint = if start.starts_with(&mmae_sim::dataset::MAGIC[..6]) {
            " (it is an mmae data set; `mmae mcap export` writes one as MCAP)"
        } else {
            ""
        };
        bail!("{} is not an MCAP file: it starts with \"{}\"{hint}", path.display(), start.escape_ascii());
    }
    let channels = channels(&bytes).with_context(what)?;
    let (scan, scan_format) = choose(&channels, topics.scan.as_deref(), "LaserScan", &["/scan"], |c| {
        mcap_decode::scan_format(&c.schema, &c.encoding)
    })
    .with_context(what)?;
    let (velocity, velocity_format) =
        choose(&channels, topics.velocity.as_deref(), "velocity", &["/cmd_vel_executed", "/cmd_vel"], |c| {
            mcap_decode::twist_format(&c.schema, &c.encoding)
        })
        .with_context(what)?;
    let exported = dataset_header(&bytes).with_context(what)?;

    let mut events = Vec::new();
    let mut undecodable = (0u64, None);
    for message in mcap::MessageStream::new(&bytes).with_context(what)? {
        let message = message.with_context(what)?;
        let id = message.channel.id;
        let event = if id == scan.id {
            decode(&message, |d| mcap_decode::decode_scan(scan_format, d).map(Event::Scan))
        } else if id == velocity.id {
            decode(&message, |d| mcap_decode::decode_twist(velocity_format, d).map(Event::Command))
        } else {
            continue;
        };
        match event {
            Ok(event) => events.push((message.log_time, event)),
            Err(e) => {
                undecodable.0 += 1;
                undecodable.1.get_or_insert(e);
            }
        }
    }
    // Stable: messages logged at the same time keep their order in the file.
    events.sort_by_key(|(t, _)| *t);

    let scan_times: Vec<u64> = events.iter().filter_map(|(t, e)| matches!(e, Event::Scan(_)).then_some(*t)).collect();
    if scan_times.is_empty() {
        bail!("{}: the topic {} holds no readable scans", path.display(), scan.topic);
    }
    let period_s = median_period_s(&scan_times);
    let header = match &exported {
        Some(header) => header.clone(),
        None => {
            let mut h = Header::new(
                world.unwrap_or("robot"),
                SensorInfo::lms200(0.0),
                format!("mcap {} scan {} velocity {}", file_name(path), scan.topic, velocity.topic),
                None,
            );
            h.period_s = period_s;
            h
        }
    };
    if exported.is_none() && !(0.05..=0.2).contains(&period_s) {
        eprintln!(
            "note: the scans are {period_s:.3} s apart; the network is trained on frames about {DEFAULT_PERIOD_S} s apart"
        );
    }

    let (mut writer, partial) = create(out, &header)?;
    let mut sync = Synchroniser::default();
    // The newest command's log time and its data set time, if an export gave one.
    let mut newest: Option<(u64, Option<f64>)> = None;
    for (seq, (t, event)) in events.iter().enumerate() {
        match event {
            Event::Command(twist) => {
                let mut c = VelocityCommand::new(
                    *t,
                    seq as u64,
                    twist.linear_mps as f32,
                    twist.angular_rps as f32,
                    ControlMode::External,
                );
                c.input_stamp_ns = *t;
                sync.command(&c);
                newest = Some((*t, twist.stamp_s));
            }
            Event::Scan(foreign) => {
                let ipc = resample(foreign, &header.sensor, *t, seq as u64)
                    .with_context(|| format!("{}: topic {}", path.display(), scan.topic))?;
                let mut frame = sync.frame(&ipc, header.sensor.range_max_m);
                if let Some((command_t, Some(stamp_s))) = newest
                    && command_t == *t
                {
                    frame.stamp_s = stamp_s;
                }
                writer.write_frame(&frame).with_context(|| format!("writing {}", partial.display()))?;
            }
        }
    }
    let frames = writer.frames_written();
    let file = writer.finish()?.into_inner().map_err(|e| e.into_error()).context("flushing the data set")?;
    file.sync_all().context("syncing the data set")?;
    std::fs::rename(&partial, out).with_context(|| format!("renaming {} to {}", partial.display(), out.display()))?;
    Ok(ImportSummary {
        frames,
        scan_topic: (scan.topic.clone(), scan.schema.clone()),
        velocity_topic: (velocity.topic.clone(), velocity.schema.clone()),
        frames_without_command: sync.frames_without_command,
        invalid_beams: sync.invalid_beams,
        undecodable,
        exported: exported.is_some(),
        period_s: header.period_s,
    })
}

enum Event {
    Scan(ForeignScan),
    Command(ForeignTwist),
}

fn decode(message: &mcap::Message, f: impl FnOnce(&[u8]) -> Result<Event, String>) -> Result<Event, String> {
    f(&message.data).map_err(|e| {
        format!("{} message {} (log time {} ns): {e}", message.channel.topic, message.sequence, message.log_time)
    })
}

fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned())
}

fn create(
    out: &Path,
    header: &Header,
) -> Result<(DatasetWriter<std::io::BufWriter<std::fs::File>>, std::path::PathBuf)> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let partial = out.with_extension("mmds.partial");
    Ok((DatasetWriter::create(&partial, header)?, partial))
}

/// Every channel, from the summary, or from the messages when the file has none (a recording
/// cut short).
fn channels(bytes: &[u8]) -> Result<Vec<ChannelInfo>> {
    let info = |c: &mcap::Channel| ChannelInfo {
        id: c.id,
        topic: c.topic.clone(),
        schema: c.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
        encoding: c.message_encoding.clone(),
    };
    let mut found: Vec<ChannelInfo> = match mcap::Summary::read(bytes).context("reading the summary")? {
        Some(summary) => summary.channels.values().map(|c| info(c)).collect(),
        None => {
            let mut seen = BTreeMap::new();
            for message in mcap::MessageStream::new(bytes)? {
                let message = message?;
                seen.entry(message.channel.id).or_insert_with(|| info(&message.channel));
            }
            seen.into_values().collect()
        }
    };
    found.sort_by_key(|c| c.id);
    Ok(found)
}

/// The channel of `wanted`, or the one guessed among those `format` reads.
fn choose<F: Copy>(
    channels: &[ChannelInfo],
    wanted: Option<&str>,
    kind: &str,
    preferred: &[&str],
    format: impl Fn(&ChannelInfo) -> Option<F>,
) -> Result<(ChannelInfo, F)> {
    let all = || channels.iter().map(ChannelInfo::describe).collect::<Vec<_>>().join(", ");
    if let Some(topic) = wanted {
        let Some(c) = channels.iter().find(|c| c.topic == topic) else {
            bail!("there is no topic {topic}; the topics are: {}", all());
        };
        let Some(f) = format(c) else {
            bail!("the topic {} is not a {kind} topic this reads ({})", c.describe(), mcap_decode::SUPPORTED);
        };
        return Ok((c.clone(), f));
    }
    let candidates: Vec<(&ChannelInfo, F)> = channels.iter().filter_map(|c| format(c).map(|f| (c, f))).collect();
    let chosen =
        preferred.iter().find_map(|p| candidates.iter().find(|(c, _)| c.topic == *p)).or(candidates.first()).copied();
    match chosen {
        Some((c, f)) => {
            if candidates.len() > 1 {
                let others: Vec<&str> =
                    candidates.iter().filter(|(o, _)| o.id != c.id).map(|(o, _)| o.topic.as_str()).collect();
                eprintln!(
                    "{kind} topic {} chosen of several (also {}); name another with its flag",
                    c.topic,
                    others.join(", ")
                );
            }
            Ok((c.clone(), f))
        }
        None => bail!("no {kind} topic of a schema this reads ({}); the topics are: {}", mcap_decode::SUPPORTED, all()),
    }
}

/// The header an mmae export stored, if the file is one.
fn dataset_header(bytes: &[u8]) -> Result<Option<Header>> {
    for record in mcap::read::LinearReader::new(bytes).context("reading the records")? {
        if let mcap::records::Record::Metadata(m) = record.context("reading the records")?
            && m.name == DATASET_METADATA
        {
            return super::mcap::header_from_metadata(&m.metadata).map(Some);
        }
    }
    Ok(None)
}

/// The median time between consecutive scans, seconds.
fn median_period_s(times_ns: &[u64]) -> f32 {
    let mut gaps: Vec<u64> = times_ns.windows(2).map(|w| w[1] - w[0]).filter(|&g| g > 0).collect();
    if gaps.is_empty() {
        return DEFAULT_PERIOD_S;
    }
    gaps.sort_unstable();
    (gaps[gaps.len() / 2] as f64 * 1e-9) as f32
}

/// A foreign scan as an LMS200 scan with the data set's beams: for each beam the nearest beam
/// of the source; a range outside the source's valid interval becomes NaN (invalid).
fn resample(scan: &ForeignScan, sensor: &SensorInfo, stamp_ns: u64, seq: u64) -> Result<LaserScan> {
    let n = scan.ranges_m.len();
    if n == 0 || !(scan.angle_increment_rad.is_finite() && scan.angle_increment_rad != 0.0 || n == 1) {
        bail!("a scan with {n} beams {} rad apart cannot be read", scan.angle_increment_rad);
    }
    let mut out = LaserScan::new_lms200(stamp_ns, seq);
    out.angle_min_rad = sensor.angle_min_rad;
    out.angle_increment_rad = sensor.angle_increment_rad;
    out.range_max_m = if scan.range_max_m.is_finite() { scan.range_max_m as f32 } else { f32::MAX };
    for (i, range) in out.ranges_m.iter_mut().enumerate() {
        let angle = f64::from(sensor.angle_min_rad) + i as f64 * f64::from(sensor.angle_increment_rad);
        let index = if n == 1 { 0.0 } else { (angle - scan.angle_min_rad) / scan.angle_increment_rad };
        let j = index.round();
        if !(0.0..n as f64).contains(&j) {
            let end = scan.angle_min_rad + (n - 1) as f64 * scan.angle_increment_rad;
            bail!(
                "the scans sweep {:.1} to {:.1} degrees, but the data set needs {:.1} to {:.1}",
                scan.angle_min_rad.to_degrees(),
                end.to_degrees(),
                f64::from(sensor.angle_min_rad).to_degrees(),
                (f64::from(sensor.angle_min_rad)
                    + (mmae_sim::laser::BEAMS - 1) as f64 * f64::from(sensor.angle_increment_rad))
                .to_degrees()
            );
        }
        let r = scan.ranges_m[j as usize];
        let valid = r.is_finite() && f64::from(r) >= scan.range_min_m && f64::from(r) <= scan.range_max_m;
        *range = if valid { r } else { f32::NAN };
    }
    out.recount_invalid();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn foreign(angle_min: f64, increment: f64, n: usize) -> ForeignScan {
        ForeignScan {
            angle_min_rad: angle_min,
            angle_increment_rad: increment,
            range_min_m: 0.1,
            range_max_m: 2000.0,
            ranges_m: (0..n).map(|i| 1.0 + i as f32).collect(),
        }
    }

    #[test]
    fn a_wider_finer_scan_is_resampled_to_the_nearest_beams() {
        // 270 degrees at 0.25 degrees, as a Hokuyo UTM-30LX: beam 0 of the data set (-90) is
        // source beam 180 (-135 + 180 * 0.25).
        let sensor = SensorInfo::lms200(0.0);
        let s = foreign((-135.0f64).to_radians(), 0.25f64.to_radians(), 1081);
        let out = resample(&s, &sensor, 5, 1).unwrap();
        assert_eq!(out.ranges_m[0], 181.0);
        assert_eq!(out.ranges_m[90], 1.0 + 540.0);
        assert_eq!(out.ranges_m[180], 1.0 + 900.0);
        assert_eq!(out.invalid_beams, 0);
    }

    #[test]
    fn a_clockwise_scan_reads_from_the_other_end_and_bad_ranges_are_invalid() {
        let sensor = SensorInfo::lms200(0.0);
        let mut s = foreign(std::f64::consts::FRAC_PI_2, -std::f64::consts::PI / 180.0, 181);
        s.ranges_m[180] = 0.05; // under range_min
        s.ranges_m[0] = f32::INFINITY;
        let out = resample(&s, &sensor, 5, 1).unwrap();
        assert!(out.ranges_m[0].is_nan(), "data set beam 0 (right) is the source's last beam, under range_min");
        assert!(out.ranges_m[180].is_nan());
        assert_eq!(out.ranges_m[1], 180.0);
        assert_eq!(out.invalid_beams, 2);
        out.validate().unwrap();
    }

    #[test]
    fn a_scan_that_does_not_cover_the_sweep_is_refused_with_its_angles() {
        let sensor = SensorInfo::lms200(0.0);
        let err = resample(&foreign((-60.0f64).to_radians(), 1.0f64.to_radians(), 121), &sensor, 0, 0).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("-60.0 to 60.0") && msg.contains("-90.0 to 90.0"), "{msg}");
    }

    #[test]
    fn the_period_is_the_median_gap() {
        let ms = 1_000_000;
        assert_eq!(median_period_s(&[0, 100 * ms, 200 * ms, 900 * ms, 1000 * ms]), 0.1);
        assert_eq!(median_period_s(&[5]), DEFAULT_PERIOD_S);
    }
}
