//! `mmae eval --mcap DIR`: an MCAP log of every trial, to replay and scrub in Foxglove.
//!
//! Each trial's log is written as it runs, by an observer of the runner's steps, on the topics
//! of an exported data set (`crate::viz::trial`): the map, every step's true pose, the scan the
//! controller received and the command it gave, with the trial's settings and its result as
//! metadata. The log only reads what the trial does, so the results are the same without it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Result;
use mmae_sim::Pose;
use mmae_sim::trial::{TrialObserver, TrialStep};
use serde_json::Value;

use crate::viz::trial::{TrialFrame, TrialLog};
use mmae_eval::trial::pose_json;
use mmae_eval::{Job, Missing, RunObserver, StepLog, TrialRecord};

/// How the logs' times read, for the metadata record `mmae.trial`.
pub const TIME_BASE: &str = "log time = simulated time since the trial's start in nanoseconds (from the Unix epoch)";

/// The MCAP logs of one `mmae eval` run: `DIR/<world>-<mode>-pose<N>.mcap`, N the trial's
/// number in the table (from 1).
pub struct McapLogs {
    dir: PathBuf,
    stem: String,
    settings: BTreeMap<String, String>,
}

impl McapLogs {
    /// Logs into `dir` for trials of `mode` in `world`; `settings` (a JSON object, the run's
    /// settings as `--json` prints them) go into every log's `mmae.trial` record.
    pub fn new(dir: &Path, world: &str, mode: &str, settings: &Value) -> Self {
        let mut settings = metadata_of(settings);
        settings.insert("time".into(), TIME_BASE.into());
        Self { dir: dir.to_path_buf(), stem: format!("{world}-{mode}"), settings }
    }

    /// The log of trial `index` (its place in the run, from 0).
    pub fn path(&self, index: usize) -> PathBuf {
        self.dir.join(format!("{}-pose{}.mcap", self.stem, index + 1))
    }
}

impl RunObserver for McapLogs {
    fn trial<'s>(&'s self, index: usize, job: &Job<'_>) -> Result<Option<Box<dyn StepLog + 's>>> {
        let mut settings = self.settings.clone();
        settings.insert("pose".into(), pose_json(&job.start).to_string());
        settings.insert("pose_number".into(), (index + 1).to_string());
        settings.insert("trial_seed".into(), job.seed.to_string());
        let log = TrialLog::create(&self.path(index), job.grid, settings)?;
        Ok(Some(Box::new(McapTrial { log, missing: job.missing })))
    }
}

/// One trial's log.
struct McapTrial {
    log: TrialLog,
    /// What the driver drops on the way, so the log holds the scans the controller got.
    missing: Missing,
}

impl TrialObserver for McapTrial {
    fn step(&mut self, step: &TrialStep<'_>) {
        self.log.step(&TrialFrame {
            time_s: step.time_s,
            pose: step.pose,
            scan: self.missing.received(step.tick, step.observation.scan),
            linear_mps: step.command.linear_mps,
            angular_rps: step.command.angular_rps,
        });
    }
}

impl StepLog for McapTrial {
    fn finish(self: Box<Self>, final_pose: &Pose, record: &TrialRecord) -> Result<()> {
        let (steps, scans) = self.log.counts();
        let mut outcome = metadata_of(&record.to_json());
        outcome.insert("steps".into(), steps.to_string());
        outcome.insert("scans".into(), scans.to_string());
        self.log.finish(record.time_s, final_pose, outcome)?;
        Ok(())
    }
}

/// A JSON object as an MCAP metadata record: each value as its JSON text (strings bare), so
/// numbers read back bit for bit.
pub fn metadata_of(value: &Value) -> BTreeMap<String, String> {
    let Some(object) = value.as_object() else { return BTreeMap::new() };
    object
        .iter()
        .map(|(key, v)| {
            let text = match v {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            (key.clone(), text)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metadata_keeps_numbers_exact_and_strings_bare() {
        let m = metadata_of(&serde_json::json!({"world": "short", "time_s": 0.1 + 0.2, "pose": [1.0, -2.5, 90.0],
            "confidence_threshold": null, "success": false}));
        assert_eq!(m["world"], "short");
        assert_eq!(m["time_s"].parse::<f64>().unwrap(), 0.1 + 0.2);
        assert_eq!(m["pose"], "[1.0,-2.5,90.0]");
        assert_eq!((m["confidence_threshold"].as_str(), m["success"].as_str()), ("null", "false"));
        let logs = McapLogs::new(Path::new("logs"), "short", "smae", &serde_json::json!({}));
        assert_eq!(logs.path(0), Path::new("logs/short-smae-pose1.mcap"));
    }
}
