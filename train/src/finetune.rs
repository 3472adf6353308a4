//! Fine-tuning an autoencoder with dropout, and its validation error.
//!
//! Each epoch shuffles the training windows (for the MMAE with whole-mode dropout, every
//! window three times: complete, laser zeroed, command zeroed), corrupts the inputs of each
//! minibatch (optional whole laser frames zeroed, then every feature kept with probability
//! `keep_probability` and scaled by its inverse), and takes one SGD step with momentum towards
//! reconstructing the complete window. Zero is the value of missing data after normalisation,
//! the same the engine feeds for a missing scan or an unknown command.

use crate::autoencoder::{Activations, Autoencoder, BackwardScratch, Kind, backward};
use crate::config::Finetune;
use crate::data::{COMMAND_DIM, LASER_DIM, Normalisation, Normalise, SEQUENCE_LENGTH, Windows};
use crate::matrix::Mat;
use mmae_sim::laser::{BEAMS, RANGE_MAX_M};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How a training sample's input is presented.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
enum Presentation {
    Complete,
    LaserZeroed,
    CommandZeroed,
}

/// Validation errors, mean squared errors in normalised units.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ValidationErrors {
    /// Error of the newest command of the window (what the robot is given), with the input the
    /// model gets on the robot (MMAE: laser and zero commands; SMAE: laser).
    pub command_newest: f32,
    /// Error over all 10 command outputs, same input.
    pub command_all: f32,
    /// Error of the laser reconstruction, same input.
    pub laser: f32,
}

/// One epoch's record.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// Epoch number from 1.
    pub epoch: usize,
    /// Learning rate of the epoch.
    pub learning_rate: f32,
    /// Mean training loss (with dropout).
    pub train_loss: f64,
    /// Validation errors after the epoch.
    pub validation: ValidationErrors,
    /// Wall time of the epoch in seconds.
    pub seconds: f64,
}

/// The state of a fine-tuning run (all of it goes into a checkpoint).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FinetuneState {
    /// The model being trained.
    pub model: Autoencoder,
    /// SGD momentum.
    pub velocity: Autoencoder,
    /// Epochs done.
    pub epoch: usize,
    /// The best model so far by validation newest-command error.
    pub best: Autoencoder,
    /// Its error.
    pub best_error: f32,
    /// Its epoch (0: the initial model).
    pub best_epoch: usize,
    /// Whether frames are dropped (the frame-dropout model).
    pub frame_dropout: bool,
    /// Every epoch so far.
    pub history: Vec<EpochRecord>,
}

impl FinetuneState {
    /// A fresh run from `model`, with its initial validation error as the one to beat.
    pub fn new(model: Autoencoder, frame_dropout: bool, validation: &Windows, threads: usize) -> Self {
        let initial = validate(&model, validation, threads);
        Self {
            velocity: model.zeros_like(),
            best: model.clone(),
            model,
            epoch: 0,
            best_error: if validation.is_empty() { f32::INFINITY } else { initial.command_newest },
            best_epoch: 0,
            frame_dropout,
            history: Vec::new(),
        }
    }

    /// Whether the run has stopped: epochs used up, or no improvement for `patience` epochs.
    pub fn finished(&self, config: &Finetune) -> bool {
        self.epoch >= config.max_epochs || (self.epoch - self.best_epoch) >= config.patience.max(1)
    }

    /// The learning rate of the next epoch: geometric from `learning_rate` to `learning_rate_end`.
    pub fn learning_rate(&self, config: &Finetune) -> f32 {
        let span = config.max_epochs.saturating_sub(1).max(1) as f32;
        let t = (self.epoch as f32 / span).min(1.0);
        config.learning_rate * (config.learning_rate_end / config.learning_rate).powf(t)
    }
}

/// Gaussian range noise on the laser input, in normalised units: the noise the simulator's
/// laser adds (clamped to the range of the sensor), applied to windows that were recorded clean.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LaserNoise {
    probability: f32,
    /// Largest standard deviation, normalised.
    sigma_max: f32,
    /// Normalised 0 m and the sensor's range.
    lo: f32,
    hi: f32,
}

impl LaserNoise {
    /// The configured noise, or `None` when it is off.
    fn new(config: &Finetune, norm: &Normalisation) -> Option<Self> {
        (config.laser_noise_probability > 0.0 && config.laser_noise_sigma_m > 0.0).then(|| Self {
            probability: config.laser_noise_probability,
            sigma_max: config.laser_noise_sigma_m / norm.laser_std,
            lo: norm.laser(0.0),
            hi: norm.laser(RANGE_MAX_M as f32),
        })
    }

    /// Adds noise to one window's laser input, with the probability configured.
    fn apply(&self, laser: &mut [f32], rng: &mut ChaCha8Rng) {
        if rng.random::<f32>() >= self.probability {
            return;
        }
        let sigma = self.sigma_max * rng.random::<f32>();
        for x in laser.iter_mut() {
            let n: f32 = StandardNormal.sample(rng);
            *x = (*x + sigma * n).clamp(self.lo, self.hi);
        }
    }
}

/// Trains one epoch; `progress(batch, batches, loss)` is called after every minibatch. `norm`
/// is the normalisation of the windows, which laser noise in metres needs.
#[allow(clippy::too_many_arguments)]
pub fn train_epoch(
    state: &mut FinetuneState,
    train: &Windows,
    validation: &Windows,
    config: &Finetune,
    norm: &Normalisation,
    seed: u64,
    threads: usize,
    mut progress: impl FnMut(usize, usize, f64),
) -> EpochRecord {
    let started = std::time::Instant::now();
    // A fresh stream per epoch, so that a resumed run draws exactly what it would have drawn.
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (state.epoch as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let presentations: &[Presentation] = match (state.model.kind, config.mode_dropout) {
        (Kind::Mmae, true) => &[Presentation::Complete, Presentation::LaserZeroed, Presentation::CommandZeroed],
        _ => &[Presentation::Complete],
    };
    let mut order: Vec<(usize, Presentation)> =
        (0..train.len()).flat_map(|r| presentations.iter().map(move |&p| (r, p))).collect();
    order.shuffle(&mut rng);
    let lr = state.learning_rate(config);
    let batches = order.len().div_ceil(config.batch_size.max(1));
    let (mut xl, mut xc, mut tl, mut tc) = (Mat::default(), Mat::default(), Mat::default(), Mat::default());
    let mut act = Activations::default();
    let mut scratch = BackwardScratch::default();
    let mut grad = state.model.zeros_like();
    let mut total_loss = 0.0;
    let noise = LaserNoise::new(config, norm);
    for (k, chunk) in order.chunks(config.batch_size.max(1)).enumerate() {
        fill_batch(train, chunk, &mut tl, &mut tc);
        xl.clone_from(&tl);
        xc.clone_from(&tc);
        corrupt(&mut xl, &mut xc, chunk, state.frame_dropout, noise.as_ref(), config, &mut rng);
        state.model.forward(&xl, &xc, &mut act, threads);
        for p in grad.params_mut() {
            in_chunks(threads, p.chunks_mut(UPDATE_CHUNK), |p| p.fill(0.0));
        }
        let loss =
            backward(&state.model, &xl, &xc, &act, &tl, &tc, config.command_weight, &mut grad, &mut scratch, threads);
        total_loss += loss;
        let m = config.momentum;
        for ((p, v), g) in state.model.params_mut().into_iter().zip(state.velocity.params_mut()).zip(grad.params_mut())
        {
            let chunks = p.chunks_mut(UPDATE_CHUNK).zip(v.chunks_mut(UPDATE_CHUNK)).zip(g.chunks(UPDATE_CHUNK));
            in_chunks(threads, chunks, |((p, v), g)| {
                for ((p, v), g) in p.iter_mut().zip(v.iter_mut()).zip(g.iter()) {
                    *v = m * *v - lr * g;
                    *p += *v;
                }
            });
        }
        progress(k + 1, batches, loss);
    }
    state.epoch += 1;
    let errors = validate(&state.model, validation, threads);
    if errors.command_newest < state.best_error {
        state.best_error = errors.command_newest;
        state.best = state.model.clone();
        state.best_epoch = state.epoch;
    }
    let record = EpochRecord {
        epoch: state.epoch,
        learning_rate: lr,
        train_loss: total_loss / batches.max(1) as f64,
        validation: errors,
        seconds: started.elapsed().as_secs_f64(),
    };
    state.history.push(record);
    record
}

/// Parameters per task of the momentum step (each parameter's arithmetic is the same on any
/// number of threads).
const UPDATE_CHUNK: usize = 1 << 16;

/// Applies `f` to every chunk, on the thread pool unless `threads` is 1.
fn in_chunks<I>(threads: usize, chunks: I, f: impl Fn(I::Item) + Sync + Send)
where
    I: Iterator + Send,
    I::Item: Send,
{
    if threads == 1 {
        chunks.for_each(f);
    } else {
        chunks.par_bridge().for_each(f);
    }
}

fn fill_batch(data: &Windows, chunk: &[(usize, Presentation)], laser: &mut Mat, command: &mut Mat) {
    laser.resize(chunk.len(), LASER_DIM);
    command.resize(chunk.len(), COMMAND_DIM);
    for (k, &(row, _)) in chunk.iter().enumerate() {
        laser.row_mut(k).copy_from_slice(data.laser.row(row));
        command.row_mut(k).copy_from_slice(data.command.row(row));
    }
}

/// Input corruption: whole modes, range noise, whole laser frames, then single features.
fn corrupt(
    xl: &mut Mat,
    xc: &mut Mat,
    chunk: &[(usize, Presentation)],
    frame_dropout: bool,
    noise: Option<&LaserNoise>,
    config: &Finetune,
    rng: &mut ChaCha8Rng,
) {
    let keep = config.keep_probability;
    let scale = 1.0 / keep;
    for (k, &(_, presentation)) in chunk.iter().enumerate() {
        let laser = xl.row_mut(k);
        if presentation == Presentation::LaserZeroed {
            laser.fill(0.0);
        } else {
            if let Some(noise) = noise {
                noise.apply(laser, rng);
            }
            if frame_dropout {
                for f in 0..SEQUENCE_LENGTH {
                    if rng.random::<f32>() < config.frame_dropout_probability {
                        laser[f * BEAMS..(f + 1) * BEAMS].fill(0.0);
                    }
                }
            }
            for x in laser.iter_mut() {
                *x = if rng.random::<f32>() < keep { *x * scale } else { 0.0 };
            }
        }
        let command = xc.row_mut(k);
        if presentation == Presentation::CommandZeroed {
            command.fill(0.0);
        } else {
            for x in command.iter_mut() {
                *x = if rng.random::<f32>() < keep { *x * scale } else { 0.0 };
            }
        }
    }
}

/// Errors of `model` on `windows` with the input it gets on the robot: the complete laser and,
/// for the MMAE, zero commands (ZCI).
pub fn validate(model: &Autoencoder, windows: &Windows, threads: usize) -> ValidationErrors {
    if windows.is_empty() {
        return ValidationErrors::default();
    }
    let mut act = Activations::default();
    let (mut newest, mut all, mut laser) = (0.0f64, 0.0f64, 0.0f64);
    for start in (0..windows.len()).step_by(500) {
        let rows: Vec<usize> = (start..(start + 500).min(windows.len())).collect();
        let batch = windows.select(&rows);
        let zeros = Mat::zeros(rows.len(), COMMAND_DIM);
        model.forward(&batch.laser, &zeros, &mut act, threads);
        for r in 0..rows.len() {
            let (y, t) = (act.command.row(r), batch.command.row(r));
            for c in 0..COMMAND_DIM {
                let e = (y[c] - t[c]) as f64;
                all += e * e;
                if c >= COMMAND_DIM - 2 {
                    newest += e * e;
                }
            }
        }
        laser += act.laser.data.iter().zip(&batch.laser.data).map(|(y, t)| ((y - t) as f64).powi(2)).sum::<f64>();
    }
    let n = windows.len() as f64;
    ValidationErrors {
        command_newest: (newest / (2.0 * n)) as f32,
        command_all: (all / (COMMAND_DIM as f64 * n)) as f32,
        laser: (laser / (LASER_DIM as f64 * n)) as f32,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn norm() -> Normalisation {
        Normalisation {
            laser_mean: 4.0,
            laser_std: 2.0,
            linear_mean: 0.0,
            linear_std: 1.0,
            angular_mean: 0.0,
            angular_std: 1.0,
        }
    }

    #[test]
    fn laser_noise_is_off_by_default() {
        assert_eq!(LaserNoise::new(&crate::config::TrainConfig::default().finetune, &norm()), None);
    }

    #[test]
    fn laser_noise_is_in_metres_and_clamped_to_the_sensor_range() {
        let mut config = crate::config::TrainConfig::default().finetune;
        config.laser_noise_probability = 1.0;
        config.laser_noise_sigma_m = 1.5;
        let noise = LaserNoise::new(&config, &norm()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        // Ranges of 3 m, in the middle of the sensor's range: nothing is clamped.
        let clean = (3.0 - 4.0) / 2.0;
        let (mut sum_sq, mut n) = (0.0f64, 0usize);
        for _ in 0..2000 {
            let mut laser = vec![clean; LASER_DIM];
            noise.apply(&mut laser, &mut rng);
            sum_sq += laser.iter().map(|&x| ((x - clean) as f64 * 2.0).powi(2)).sum::<f64>();
            n += laser.len();
        }
        // sigma uniform in 0..1.5 m: E[sigma^2] = 1.5^2 / 3 = 0.75 m^2, less what 3 m clamps off.
        let variance = sum_sq / n as f64;
        assert!((0.6..0.76).contains(&variance), "variance {variance} m^2");
        // At 0 m and at the sensor's range the noise is clamped, as the simulator's laser does.
        let mut laser = vec![norm().laser_mean / -2.0; BEAMS];
        laser.extend(vec![(RANGE_MAX_M as f32 - 4.0) / 2.0; BEAMS]);
        noise.apply(&mut laser, &mut rng);
        assert!(laser[..BEAMS].iter().all(|&x| (-2.0..1.0).contains(&x)));
        assert!(laser[BEAMS..].iter().all(|&x| x > 0.0 && x <= 3.0));
        // Without noise for the window, the input is left as it is.
        config.laser_noise_probability = 1e-9;
        let rare = LaserNoise::new(&config, &norm()).unwrap();
        let mut laser = vec![clean; BEAMS];
        rare.apply(&mut laser, &mut rng);
        assert!(laser.iter().all(|&x| x == clean));
    }
}
