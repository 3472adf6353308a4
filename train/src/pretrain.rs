//! Pretraining one RBM epoch by epoch, keeping the best by validation reconstruction error.

use crate::config::RbmStage;
use crate::matrix::Mat;
use crate::rbm::{PcdScratch, PcdState, Rbm, Visible, pcd_update};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// One epoch's record.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RbmEpoch {
    /// Epoch number from 1.
    pub epoch: usize,
    /// Learning rate at the end of the epoch.
    pub learning_rate: f32,
    /// Reconstruction error (mean squared, per unit) on the training data.
    pub train_error: f32,
    /// Reconstruction error on the validation data.
    pub validation_error: f32,
    /// Wall time of the epoch in seconds.
    pub seconds: f64,
}

/// The state of pretraining one RBM (all of it goes into a checkpoint).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RbmTraining {
    /// The RBM being trained.
    pub rbm: Rbm,
    /// Chains, momentum and learning-rate schedule.
    pub pcd: PcdState,
    /// Epochs done.
    pub epoch: usize,
    /// The best RBM so far.
    pub best: Rbm,
    /// Its validation error.
    pub best_error: f32,
    /// Its epoch.
    pub best_epoch: usize,
    /// Every epoch so far.
    pub history: Vec<RbmEpoch>,
}

impl RbmTraining {
    /// A fresh RBM for `train` data.
    pub fn new(visible: Visible, train: &Mat, config: &RbmStage, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let rbm = Rbm::new(visible, train.cols, config.hidden, &config.pcd, &mut rng);
        // Chains start at data rows spread over the set.
        let step = (train.rows / config.pcd.chains.max(1)).max(1);
        let rows: Vec<usize> = (0..config.pcd.chains).map(|c| (c * step) % train.rows.max(1)).collect();
        let mut init = Mat::zeros(rows.len(), train.cols);
        if train.rows > 0 {
            for (k, &r) in rows.iter().enumerate() {
                init.row_mut(k).copy_from_slice(train.row(r));
            }
        }
        let pcd = PcdState::new(&rbm, &config.pcd, &init);
        Self { best: rbm.clone(), rbm, pcd, epoch: 0, best_error: f32::INFINITY, best_epoch: 0, history: Vec::new() }
    }

    /// Whether training has stopped.
    pub fn finished(&self, config: &RbmStage) -> bool {
        self.epoch >= config.max_epochs || (self.epoch > 0 && self.epoch - self.best_epoch >= config.patience.max(1))
    }

    /// Trains one epoch; `progress(batch, batches)` after every minibatch.
    pub fn train_epoch(
        &mut self,
        train: &Mat,
        validation: &Mat,
        config: &RbmStage,
        seed: u64,
        threads: usize,
        mut progress: impl FnMut(usize, usize),
    ) -> RbmEpoch {
        let started = std::time::Instant::now();
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (self.epoch as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15));
        let mut order: Vec<usize> = (0..train.rows).collect();
        order.shuffle(&mut rng);
        let bs = config.pcd.batch_size.max(1);
        let batches = order.len() / bs; // a short last batch would be a noisy gradient
        let mut batch = Mat::zeros(bs, train.cols);
        let mut scratch = PcdScratch::default();
        for k in 0..batches {
            for (i, &r) in order[k * bs..(k + 1) * bs].iter().enumerate() {
                batch.row_mut(i).copy_from_slice(train.row(r));
            }
            pcd_update(&mut self.rbm, &mut self.pcd, &config.pcd, &batch, &mut rng, &mut scratch, threads);
            progress(k + 1, batches);
        }
        self.epoch += 1;
        // A sample of the training set is enough to follow the training error.
        let sample_rows = train.rows.min(2000);
        let sample = Mat::from_vec(sample_rows, train.cols, train.data[..sample_rows * train.cols].to_vec());
        let train_error = self.rbm.reconstruction_error(&sample, threads);
        let validation_error =
            if validation.rows > 0 { self.rbm.reconstruction_error(validation, threads) } else { train_error };
        if validation_error < self.best_error {
            self.best_error = validation_error;
            self.best = self.rbm.clone();
            self.best_epoch = self.epoch;
        }
        let record = RbmEpoch {
            epoch: self.epoch,
            learning_rate: self.pcd.learning_rate(&config.pcd),
            train_error,
            validation_error,
            seconds: started.elapsed().as_secs_f64(),
        };
        self.history.push(record);
        record
    }
}
