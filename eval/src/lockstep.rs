//! Lockstep trials: the trials of a run stepped together, one control tick at a time.
//!
//! Each tick has three phases over the batch of running trials: every trial takes its scan
//! (the laser's ray casting, split over the cores), the policies answer (one policy per trial,
//! split over the cores; the phase a batched engine takes over), and every robot moves (the
//! kinematics and collision tests, split over the cores). A trial that ends leaves the batch
//! and the next waiting trial joins it, so the batch holds at most [`MAX_BATCH`] trials (each
//! with its own engine) and shrinks as the last ones finish. Every trial runs exactly the
//! operations, in the same order, that [`crate::runner::run_job`] runs for it, so the results
//! are the per-trial runner's bit for bit.

use crate::policy::{Driver, ticks_of};
use crate::progress::Progress;
use crate::runner::{Job, PROGRESS_EVERY, RunObserver, StepLog, finish_trial};
use crate::trial::TrialRecord;
use anyhow::Result;
use mmae_sim::robot::VelocityCommand;
use mmae_sim::trial::{Policy, TrialObserver, TrialRun};

/// The most trials stepped together: enough to keep every core busy, few enough that their
/// engines' weight copies stay well within memory.
pub const MAX_BATCH: usize = 64;

/// A running trial of the batch.
struct Lane<'a, 's> {
    /// The job's place in the run.
    index: usize,
    job: &'a Job<'a>,
    run: TrialRun,
    driver: Driver,
    log: Option<Box<dyn StepLog + 's>>,
    /// This tick's command.
    command: VelocityCommand,
    /// Ticks counted on the progress bar.
    reported: u64,
}

/// Runs every job in lockstep on `threads` threads; results in the order of `jobs`.
pub fn run(
    jobs: &[Job<'_>],
    threads: usize,
    progress: &Progress,
    observer: &dyn RunObserver,
) -> Result<Vec<TrialRecord>> {
    run_batched(jobs, threads, MAX_BATCH, progress, observer)
}

/// As [`run`], with at most `max_batch` trials in the batch at once.
pub fn run_batched<'a>(
    jobs: &'a [Job<'a>],
    threads: usize,
    max_batch: usize,
    progress: &Progress,
    observer: &dyn RunObserver,
) -> Result<Vec<TrialRecord>> {
    let threads = threads.max(1);
    // The longest trials join first, so that the batch does not end with one long trial alone.
    let mut waiting: Vec<usize> = (0..jobs.len()).collect();
    waiting.sort_by(|&a, &b| jobs[a].cap_s.total_cmp(&jobs[b].cap_s).then(b.cmp(&a)));
    let mut results: Vec<Option<TrialRecord>> = (0..jobs.len()).map(|_| None).collect();
    let mut batch: Vec<Lane<'a, '_>> = Vec::new();
    loop {
        while batch.len() < max_batch.max(1)
            && let Some(index) = waiting.pop()
        {
            let job = &jobs[index];
            let log = observer.trial(index, job)?;
            let run = TrialRun::new(job.grid, &job.trial_config());
            let driver = job.driver()?;
            batch.push(Lane { index, job, run, driver, log, command: VelocityCommand::STOP, reported: 0 });
        }
        // Retire the trials that ended (also those that start in a wall), keeping the order.
        let mut k = 0;
        while k < batch.len() {
            if batch[k].run.is_finished() {
                let lane = batch.remove(k);
                progress.ticks(ticks_of(lane.job.cap_s).saturating_sub(lane.reported));
                progress.trial_done();
                results[lane.index] = Some(finish_trial(lane.job, lane.run, lane.log)?);
            } else {
                k += 1;
            }
        }
        if batch.is_empty() {
            if waiting.is_empty() {
                break;
            }
            continue;
        }
        on_every_core(&mut batch, threads, |lane| lane.run.sense(lane.job.grid));
        on_every_core(&mut batch, threads, |lane| lane.command = lane.driver.act(&lane.run.observation()));
        on_every_core(&mut batch, threads, |lane| {
            let observer: &mut dyn TrialObserver = match lane.log.as_deref_mut() {
                Some(log) => log,
                None => &mut (),
            };
            lane.run.act(lane.job.grid, lane.command, observer);
        });
        let mut stepped = 0;
        for lane in &mut batch {
            if lane.run.tick().is_multiple_of(PROGRESS_EVERY) {
                lane.reported += PROGRESS_EVERY;
                stepped += PROGRESS_EVERY;
            }
        }
        progress.ticks(stepped);
    }
    Ok(results.into_iter().map(|r| r.expect("every job ran")).collect())
}

/// Applies `f` to every lane, the lanes split into one contiguous part per thread.
fn on_every_core<T: Send>(lanes: &mut [T], threads: usize, f: impl Fn(&mut T) + Sync) {
    let threads = threads.min(lanes.len());
    if threads <= 1 {
        lanes.iter_mut().for_each(f);
        return;
    }
    let part = lanes.len().div_ceil(threads);
    std::thread::scope(|s| {
        let mut parts = lanes.chunks_mut(part);
        let mine = parts.next();
        for other in parts {
            s.spawn(|| other.iter_mut().for_each(&f));
        }
        // The calling thread takes the first part instead of waiting.
        if let Some(mine) = mine {
            mine.iter_mut().for_each(&f);
        }
    });
}
