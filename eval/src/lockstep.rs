//! Lockstep trials: the trials of a run stepped together, one control tick at a time.
//!
//! Each tick has three phases over the batch of running trials: every trial takes its scan
//! (the laser's ray casting, split over the cores), the policies answer, and every robot moves
//! (the kinematics and collision tests, split over the cores). Trials of the engine alone that
//! share a model, precision and confidence threshold share a [`BatchEngine`] (ZCI and PGCI
//! trials of one MMAE share one, since the two modes share its weights), whose products are
//! split over the cores by their outputs: each tick, each core reads its share of the
//! weights once for all of the engine's robots, and each robot gets the command its own
//! engine would give, bit for bit. A trial through the controller core (the dropout
//! policy) keeps its own core and engine. A trial that ends
//! leaves the batch and the next waiting trial joins it, so the batch holds at most
//! [`MAX_BATCH`] trials and shrinks as the last ones finish. Every trial runs exactly the operations, in the same order, that
//! [`crate::runner::run_job`] runs for it, so the results are the per-trial runner's bit for
//! bit.

use crate::missing::Missing;
use crate::policy::{Driver, Governor, engine_config, ticks_of};
use crate::progress::Progress;
use crate::runner::{Job, PROGRESS_EVERY, RunObserver, StepLog, finish_trial};
use crate::trial::TrialRecord;
use anyhow::{Result, anyhow};
use mmae_engine::{BEAMS, BatchEngine, FRAMES, Mode, Output, Parallel, Precision};
use mmae_sim::robot::VelocityCommand;
use mmae_sim::trial::{Policy, TrialObserver, TrialRun};
use rayon::prelude::*;
use std::time::Instant;

/// The most trials stepped together. A batched engine serves up to 64 of its robots per pass
/// over its weights, so this fills a pass each of an MMAE's engine and an SMAE's (the
/// paper's runs), or two of one model's; a waiting trial costs nothing until it joins.
pub const MAX_BATCH: usize = 128;

/// Where a trial's commands come from.
enum Brain {
    /// Its own policy (the controller core with the dropout policy).
    Own(Box<Driver>),
    /// A robot of a shared batched engine: `pools[pool].engine`, window `robot`.
    Batched { pool: usize, robot: usize },
}

/// The batched engine of one model, precision and confidence.
struct Pool {
    key: PoolKey,
    engine: BatchEngine,
    /// Its free windows.
    free: Vec<usize>,
}

/// The cores of the run: a batched engine's products split into one part per thread of the
/// run's rayon pool.
struct Cores(usize);

impl Parallel for Cores {
    fn parts(&self) -> usize {
        self.0
    }

    fn each<T: Send>(&self, items: &mut [T], work: &(dyn Fn(&mut T) + Sync)) {
        items.par_iter_mut().with_max_len(1).for_each(work);
    }
}

/// What the lockstep runner measured.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LockstepStats {
    /// Robot steps run (trial ticks).
    pub robot_steps: u64,
    /// Robot steps of the engine alone through a batched engine.
    pub batched_steps: u64,
    /// Wall time of the batched engines' phase, seconds.
    pub batched_engine_s: f64,
}

/// A running trial of the batch.
struct Lane<'a, 's> {
    /// The job's place in the run.
    index: usize,
    job: &'a Job<'a>,
    run: TrialRun,
    brain: Brain,
    log: Option<Box<dyn StepLog + 's>>,
    /// The safety governor after a batched engine (`None`: off, or the trial's own policy
    /// has it).
    governor: Option<Governor>,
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
    Ok(run_batched(jobs, threads, MAX_BATCH, progress, observer)?.0)
}

/// As [`run`], with at most `max_batch` trials in the batch at once; also what it measured.
pub fn run_batched<'a>(
    jobs: &'a [Job<'a>],
    threads: usize,
    max_batch: usize,
    progress: &Progress,
    observer: &dyn RunObserver,
) -> Result<(Vec<TrialRecord>, LockstepStats)> {
    let threads = threads.max(1);
    let cores = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("lockstep-{i}"))
        .build()
        .map_err(|e| anyhow!("starting {threads} lockstep threads: {e}"))?;
    // Every phase's parallel work is forked from inside the pool, so its threads take it at once.
    cores.install(|| lockstep(jobs, threads, max_batch.max(1), progress, observer))
}

/// [`run_batched`] on the current rayon pool of `threads` threads.
fn lockstep<'a>(
    jobs: &'a [Job<'a>],
    threads: usize,
    max_batch: usize,
    progress: &Progress,
    observer: &dyn RunObserver,
) -> Result<(Vec<TrialRecord>, LockstepStats)> {
    let mut pools: Vec<Pool> = Vec::new();
    let mut stats = LockstepStats::default();
    // The longest trials join first, so that the batch does not end with one long trial alone.
    let mut waiting: Vec<usize> = (0..jobs.len()).collect();
    waiting.sort_by(|&a, &b| jobs[a].cap_s.total_cmp(&jobs[b].cap_s).then(b.cmp(&a)));
    let mut results: Vec<Option<TrialRecord>> = (0..jobs.len()).map(|_| None).collect();
    let mut batch: Vec<Lane<'a, '_>> = Vec::new();
    loop {
        while batch.len() < max_batch
            && let Some(index) = waiting.pop()
        {
            let job = &jobs[index];
            let log = observer.trial(index, job)?;
            let run = TrialRun::new(job.grid, &job.trial_config());
            let brain = if job.dropout_policy {
                Brain::Own(Box::new(job.driver()?))
            } else {
                join_pool(&mut pools, job, max_batch)?
            };
            let governor = (job.safety && matches!(brain, Brain::Batched { .. })).then(|| Governor::new(&job.body));
            batch.push(Lane { index, job, run, brain, log, governor, command: VelocityCommand::STOP, reported: 0 });
        }
        // Retire the trials that ended (also those that start in a wall), keeping the order.
        let mut k = 0;
        while k < batch.len() {
            if batch[k].run.is_finished() {
                let lane = batch.remove(k);
                if let Brain::Batched { pool, robot } = lane.brain {
                    pools[pool].free.push(robot);
                }
                progress.ticks(ticks_of(lane.job.cap_s).saturating_sub(lane.reported));
                progress.trial_done();
                let limited = match (&lane.brain, &lane.governor) {
                    (Brain::Own(driver), _) => driver.safety_limited_ticks(),
                    (_, Some(governor)) => governor.limited_ticks(),
                    (_, None) => 0,
                };
                results[lane.index] = Some(finish_trial(lane.job, lane.run, limited, lane.log)?);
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
        on_every_core(&mut batch, threads, |lane| {
            if let Brain::Own(driver) = &mut lane.brain {
                lane.command = driver.act(&lane.run.observation());
            }
        });
        let started = Instant::now();
        stats.batched_steps += step_pools(&mut pools, &mut batch, threads) as u64;
        stats.batched_engine_s += started.elapsed().as_secs_f64();
        stats.robot_steps += batch.len() as u64;
        on_every_core(&mut batch, threads, |lane| {
            if let Some(governor) = &mut lane.governor {
                let scan = received(&lane.job.missing, &lane.run);
                let (linear, angular) = (lane.command.linear_mps as f32, lane.command.angular_rps as f32);
                let (linear, angular) = governor.govern(scan.as_ref(), linear, angular);
                lane.command = VelocityCommand::new(linear as f64, angular as f64);
            }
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
    Ok((results.into_iter().map(|r| r.expect("every job ran")).collect(), stats))
}

/// What makes trials share a pool: the model's address (the same loaded model, not merely
/// equal weights), precision and confidence. The mode follows from the model but for an
/// MMAE's two, whose trials share its engine.
type PoolKey = (usize, Precision, Option<u32>);

fn pool_key(job: &Job<'_>) -> PoolKey {
    (std::ptr::from_ref(job.model) as usize, job.precision, job.confidence.map(f32::to_bits))
}

/// A window for `job`, in its mode, in the batched engine of its model and settings (made on
/// first use).
fn join_pool(pools: &mut Vec<Pool>, job: &Job<'_>, max_batch: usize) -> Result<Brain> {
    let key = pool_key(job);
    let pool = match pools.iter().position(|p| p.key == key) {
        Some(p) => p,
        None => {
            let config = engine_config(job.mode, job.precision, job.confidence);
            let engine = match job.mode {
                Mode::Zci | Mode::Pgci => BatchEngine::from_model_mmae(job.model, config, max_batch),
                Mode::Smae => BatchEngine::from_model(job.model, config, max_batch),
            }
            .map_err(|e| anyhow!("{} engine: {e}", job.mode.label()))?;
            pools.push(Pool { key, engine, free: (0..max_batch).rev().collect() });
            pools.len() - 1
        }
    };
    let p = &mut pools[pool];
    let robot = p.free.pop().expect("a pool has a window for every trial of the batch");
    if !p.engine.modes().contains(&job.mode) {
        return Err(anyhow!(
            "a {} trial cannot share the {} engine of its model",
            job.mode.label(),
            p.engine.mode().label()
        ));
    }
    p.engine.reset(robot);
    p.engine.set_mode(robot, job.mode);
    Ok(Brain::Batched { pool, robot })
}

/// One batched engine's work of a tick: its robots' scans in, their commands out.
struct Unit {
    /// Lanes (places in the batch) and their robots.
    lanes: Vec<usize>,
    robots: Vec<usize>,
    /// Each robot's window mask (none missing for a trial without one).
    masks: Vec<[bool; FRAMES]>,
    /// Whether any robot has a window mask.
    masked: bool,
    /// The scans each robot receives (`None`: missing).
    scans: Vec<Option<[f32; BEAMS]>>,
    out: Vec<Output>,
}

/// Steps every batched engine for its lanes of `batch`, one engine after the other, each
/// with its products split over the `threads` cores, and sets those lanes' commands; returns
/// how many lanes it stepped.
fn step_pools(pools: &mut [Pool], batch: &mut [Lane<'_, '_>], threads: usize) -> usize {
    let mut units: Vec<Unit> = (0..pools.len())
        .map(|_| Unit {
            lanes: Vec::new(),
            robots: Vec::new(),
            masks: Vec::new(),
            masked: false,
            scans: Vec::new(),
            out: Vec::new(),
        })
        .collect();
    for (k, lane) in batch.iter().enumerate() {
        let Brain::Batched { pool, robot } = lane.brain else { continue };
        let mask = lane.job.missing.window_mask();
        let unit = &mut units[pool];
        unit.lanes.push(k);
        unit.robots.push(robot);
        unit.scans.push(received(&lane.job.missing, &lane.run));
        unit.masks.push(mask.unwrap_or([false; FRAMES]));
        unit.masked |= mask.is_some();
    }
    let cores = Cores(threads);
    let mut stepped = 0;
    for (pool, unit) in pools.iter_mut().zip(&mut units).filter(|(_, u)| !u.lanes.is_empty()) {
        step_unit(&mut pool.engine, unit, &cores);
        for (&k, out) in unit.lanes.iter().zip(&unit.out) {
            batch[k].command = VelocityCommand::new(out.linear_mps as f64, out.angular_rps as f64);
            stepped += 1;
        }
    }
    stepped
}

/// Steps one engine: its robots' scans in, their commands into `unit.out`.
fn step_unit(engine: &mut BatchEngine, unit: &mut Unit, cores: &Cores) {
    for (&robot, scan) in unit.robots.iter().zip(&unit.scans) {
        match scan {
            // A rejected scan enters as missing inside the engine; the simulator never
            // produces one.
            Some(ranges) => {
                let _ = engine.push_scan(robot, ranges);
            }
            None => engine.push_missing(robot),
        }
    }
    unit.out.resize(unit.robots.len(), Output::default());
    // One pass over the weights for masked and unmasked robots alike: a mask that empties no
    // frame leaves the window as `step` takes it, so those robots get `step`'s bits.
    if unit.masked {
        engine.step_masked_parallel(cores, &unit.robots, &unit.masks, &mut unit.out);
    } else {
        engine.step_parallel(cores, &unit.robots, &mut unit.out);
    }
}

/// The scan a trial's controller receives this tick, as [`Driver`] takes it.
fn received(missing: &Missing, run: &TrialRun) -> Option<[f32; BEAMS]> {
    missing.received(run.tick(), run.observation().scan).copied()
}

/// Applies `f` to every lane, the lanes split into one contiguous part per thread of the
/// current rayon pool.
fn on_every_core<T: Send>(lanes: &mut [T], threads: usize, f: impl Fn(&mut T) + Sync) {
    if threads <= 1 || lanes.len() <= 1 {
        lanes.iter_mut().for_each(f);
        return;
    }
    let part = lanes.len().div_ceil(threads.min(lanes.len()));
    lanes.par_chunks_mut(part).for_each(|part| part.iter_mut().for_each(&f));
}
