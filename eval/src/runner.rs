//! The runners: every job of a run, each trial with its own seed, so the results do not depend on
//! how many threads run them, in which order, or whether they run one by one
//! ([`Runner::Single`]: each thread runs whole trials, the longest first so that the cores
//! finish together) or all together ([`Runner::Lockstep`], see [`crate::lockstep`]). A
//! [`RunObserver`] (the MCAP logs of `mmae eval --mcap`) watches each trial's steps and its
//! result without changing them.

use crate::missing::Missing;
use crate::policy::{Driver, ticks_of};
use crate::progress::Progress;
use crate::trial::TrialRecord;
use anyhow::{Result, anyhow};
use mmae_engine::{Mode, Precision};
use mmae_sim::robot::ActuatorDynamics;
use mmae_sim::trial::{Policy, TrialConfig, TrialObserver, TrialRun};
use mmae_sim::{Body, Grid, Pose};
use mmae_weights::Model;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Everything one trial needs.
#[derive(Clone)]
pub struct Job<'a> {
    /// The map.
    pub grid: &'a Grid,
    /// The trained model.
    pub model: &'a Model,
    /// How the model is run.
    pub mode: Mode,
    /// Number format of the engine's weights.
    pub precision: Precision,
    /// Confidence threshold (laser reconstruction error) below which the speed is scaled
    /// down; `None`: the confidence measure is off, as by default on the robot.
    pub confidence: Option<f32>,
    /// Frames the controller does not get.
    pub missing: Missing,
    /// Run the robot's controller core with its dropout policy (else the engine alone).
    pub dropout_policy: bool,
    /// Laser range noise, standard deviation in metres.
    pub noise_sigma_m: f64,
    /// Simulate the P3-DX's actuator dynamics (acceleration limits, one tick of latency).
    pub dynamics: bool,
    /// The robot's footprint and laser mounting.
    pub body: Body,
    /// Run the controller's safety governor (with this body's footprint) after the network.
    pub safety: bool,
    /// Simulated time after which the trial stops, in seconds.
    pub cap_s: f64,
    /// Start pose.
    pub start: Pose,
    /// Seed of the noise and random loss.
    pub seed: u64,
    /// Keep every n-th tick of the path (0: only the end).
    pub trajectory_stride: usize,
}

/// The seed of trial `index` (the pose's position in its list) under the run's `seed`, so
/// that every mode meets the same noise from the same pose.
pub fn trial_seed(seed: u64, index: usize) -> u64 {
    // splitmix64: neighbouring inputs give unrelated seeds.
    let mut z = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15).wrapping_add(index as u64).wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// How the trials of a run are stepped; both give the same results, bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Runner {
    /// Every trial of the run stepped together, one tick at a time, the laser and the
    /// robots of the batch on every core; a trial leaves the batch when it ends.
    #[default]
    Lockstep,
    /// Each thread runs whole trials one after another, the longest first.
    Single,
}

impl Runner {
    /// `lockstep` or `single`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Lockstep => "lockstep",
            Self::Single => "single",
        }
    }
}

/// Watches the trials of a run: gives each trial its own [`StepLog`], or none.
pub trait RunObserver: Sync {
    /// The log of trial `index` (its job's place in the run's list), created on a thread of the
    /// runner; `None` leaves the trial unwatched.
    fn trial<'s>(&'s self, index: usize, job: &Job<'_>) -> Result<Option<Box<dyn StepLog + 's>>>;
}

/// Watches one trial: every step (as a [`TrialObserver`]), then its end. It may move between
/// the runner's threads.
pub trait StepLog: TrialObserver + Send {
    /// The trial ended with the robot at `final_pose` and the result `record`.
    fn finish(self: Box<Self>, final_pose: &Pose, record: &TrialRecord) -> Result<()>;
}

/// No observer: the trials run unwatched.
pub struct Unwatched;

impl RunObserver for Unwatched {
    fn trial<'s>(&'s self, _index: usize, _job: &Job<'_>) -> Result<Option<Box<dyn StepLog + 's>>> {
        Ok(None)
    }
}

impl Job<'_> {
    /// The simulator's settings of this trial.
    pub fn trial_config(&self) -> TrialConfig {
        let mut trial = TrialConfig::new(self.start);
        trial.cap_s = self.cap_s;
        trial.noise_sigma_m = self.noise_sigma_m;
        trial.missing = self.missing.sim_frames();
        trial.seed = self.seed;
        trial.trajectory_stride = self.trajectory_stride;
        trial.robot.dynamics = self.dynamics.then(ActuatorDynamics::default);
        trial.robot.body = self.body;
        trial
    }

    /// The model under test as this trial's policy.
    pub fn driver(&self) -> Result<Driver> {
        let safety = self.safety.then_some(&self.body);
        Driver::new(self.model, self.mode, self.precision, self.confidence, self.missing, self.dropout_policy, safety)
            .map_err(|e| anyhow!("{} engine: {e}", self.mode.label()))
    }
}

/// Control ticks between two progress updates (a shared bar is cheap, not free).
pub(crate) const PROGRESS_EVERY: u64 = 100;

/// The record of a trial that has ended (its safety governor lowered the speed at
/// `safety_limited_ticks` ticks), after telling its log.
pub(crate) fn finish_trial(
    job: &Job<'_>,
    run: TrialRun,
    safety_limited_ticks: u64,
    log: Option<Box<dyn StepLog + '_>>,
) -> Result<TrialRecord> {
    let outcome = run.into_outcome();
    let final_pose = outcome.final_pose;
    let record = TrialRecord { safety_limited_ticks, ..TrialRecord::from_outcome(job.start, outcome) };
    if let Some(log) = log {
        log.finish(&final_pose, &record)?;
    }
    Ok(record)
}

/// Runs one trial, counting its ticks on `progress`; `log`, if any, sees its steps and its end.
pub fn run_job(job: &Job<'_>, progress: &Progress, log: Option<Box<dyn StepLog + '_>>) -> Result<TrialRecord> {
    let mut driver = job.driver()?;
    let mut run = TrialRun::new(job.grid, &job.trial_config());
    let mut log = log;
    let mut reported = 0;
    while !run.is_finished() {
        run.sense(job.grid);
        let command = driver.act(&run.observation());
        let observer: &mut dyn TrialObserver = match log.as_deref_mut() {
            Some(log) => log,
            None => &mut (),
        };
        run.act(job.grid, command, observer);
        if run.tick().is_multiple_of(PROGRESS_EVERY) {
            progress.ticks(PROGRESS_EVERY);
            reported += PROGRESS_EVERY;
        }
    }
    // A trial that ended early still counts as its whole cap on the bar.
    progress.ticks(ticks_of(job.cap_s).saturating_sub(reported));
    progress.trial_done();
    finish_trial(job, run, driver.safety_limited_ticks(), log)
}

/// Control ticks of all jobs at their caps: the length of the progress bar.
pub fn total_ticks(jobs: &[Job<'_>]) -> u64 {
    jobs.iter().map(|j| ticks_of(j.cap_s)).sum()
}

/// Runs every job with `runner` on `threads` threads (0: one per core); results in the order
/// of `jobs`, each trial watched by the log `observer` gives it. The results are the same for
/// every runner, thread count and observer.
pub fn run_jobs(
    jobs: &[Job<'_>],
    runner: Runner,
    threads: usize,
    progress: &Progress,
    observer: &dyn RunObserver,
) -> Result<Vec<TrialRecord>> {
    let threads = match threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };
    match runner {
        Runner::Single => run_single(jobs, threads, progress, observer),
        Runner::Lockstep => crate::lockstep::run(jobs, threads, progress, observer),
    }
}

/// [`Runner::Single`].
fn run_single(
    jobs: &[Job<'_>],
    threads: usize,
    progress: &Progress,
    observer: &dyn RunObserver,
) -> Result<Vec<TrialRecord>> {
    let threads = threads.min(jobs.len().max(1));
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by(|&a, &b| jobs[b].cap_s.total_cmp(&jobs[a].cap_s));
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<TrialRecord>>>> = Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&index) = order.get(k) else { break };
                    let record =
                        observer.trial(index, &jobs[index]).and_then(|log| run_job(&jobs[index], progress, log));
                    let failed = record.is_err();
                    results.lock().expect("no thread panics holding the results")[index] = Some(record);
                    if failed {
                        // Let the other threads run dry instead of starting new trials.
                        next.store(order.len(), Ordering::Relaxed);
                    }
                }
            });
        }
    });
    let results = results.into_inner().expect("no thread panicked");
    if let Some(pos) = results.iter().position(|r| matches!(r, Some(Err(_)))) {
        return Err(results.into_iter().nth(pos).flatten().expect("an error").unwrap_err());
    }
    Ok(results.into_iter().map(|r| r.expect("every job ran").expect("no job failed")).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_differ_per_pose_and_run() {
        let a: Vec<u64> = (0..10).map(|k| trial_seed(0, k)).collect();
        let mut unique = a.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), 10);
        assert_ne!(trial_seed(1, 0), trial_seed(0, 1));
        assert_eq!(trial_seed(3, 4), trial_seed(3, 4));
    }
}
