//! Offline evaluation: the command a model generates for every window of recorded data, in
//! the way it is used on the robot, against the command the demonstrator gave.
//!
//! - MMAE-ZCI: laser window in, all commands zero (unknown); the newest generated command out.
//! - MMAE-PGCI: as ZCI, but the four older command slots hold the commands the model itself
//!   generated at the previous four frames (zero before the first), so this runs in order.
//! - SMAE: laser window in.

use crate::autoencoder::Activations;
use crate::data::{COMMAND_DIM, LASER_DIM, Normalise, SEQUENCE_LENGTH, windows};
use crate::export::{ImportError, from_model};
use crate::matrix::Mat;
use mmae_sim::dataset::Frame;
use mmae_weights::Model;
use serde::Serialize;

/// How a model is run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Mode {
    /// MMAE with zero command input.
    Zci,
    /// MMAE with the previously generated commands fed back.
    Pgci,
    /// Sensor-only autoencoder.
    Smae,
}

impl Mode {
    /// The paper's name of the mode.
    pub fn label(&self) -> &'static str {
        match self {
            Mode::Zci => "MMAE-ZCI",
            Mode::Pgci => "MMAE-PGCI",
            Mode::Smae => "SMAE",
        }
    }

    /// The modes a model can run in.
    pub fn of(model: &Model) -> &'static [Mode] {
        match model.kind {
            mmae_weights::ModelKind::Mmae => &[Mode::Zci, Mode::Pgci],
            mmae_weights::ModelKind::Smae => &[Mode::Smae],
        }
    }
}

/// What a model generated over a stretch of frames.
#[derive(Debug, Clone, Serialize)]
pub struct OfflineResult {
    /// The mode.
    pub mode: Mode,
    /// Index of the frame each prediction belongs to (the newest of its window).
    pub frame_index: Vec<usize>,
    /// Generated (linear m/s, angular rad/s), one per window.
    pub generated: Vec<(f32, f32)>,
    /// Root mean squared error of the linear velocity, m/s.
    pub linear_rmse_mps: f32,
    /// Root mean squared error of the angular velocity, rad/s.
    pub angular_rmse_rps: f32,
    /// Mean squared error of the newest command in normalised units (the training criterion).
    pub normalised_mse: f32,
}

/// Runs `model` in `mode` over every window of `frames` (one unbroken recording).
pub fn evaluate(
    model: &Model,
    frames: &[Frame],
    period_s: f64,
    mode: Mode,
    threads: usize,
) -> Result<OfflineResult, ImportError> {
    let ae = from_model(model)?;
    let norm = model.normalisation;
    let w = windows(frames, period_s, &norm);
    let n = w.len();
    let mut generated_norm = vec![(0.0f32, 0.0f32); n];
    let mut act = Activations::default();
    match mode {
        Mode::Zci | Mode::Smae => {
            for start in (0..n).step_by(500) {
                let rows = (start + 500).min(n) - start;
                let laser = Mat::from_vec(
                    rows,
                    LASER_DIM,
                    w.laser.data[start * LASER_DIM..(start + rows) * LASER_DIM].to_vec(),
                );
                ae.forward(&laser, &Mat::zeros(rows, COMMAND_DIM), &mut act, threads);
                for r in 0..rows {
                    let c = act.command.row(r);
                    generated_norm[start + r] = (c[COMMAND_DIM - 2], c[COMMAND_DIM - 1]);
                }
            }
        }
        Mode::Pgci => {
            let mut command = Mat::zeros(1, COMMAND_DIM);
            for r in 0..n {
                let laser = Mat::from_vec(1, LASER_DIM, w.laser.row(r).to_vec());
                // Slots 0..4 hold the generated commands of the four previous windows.
                for k in 0..SEQUENCE_LENGTH - 1 {
                    let age = SEQUENCE_LENGTH - 1 - k;
                    let (v, wv) = if r >= age { generated_norm[r - age] } else { (0.0, 0.0) };
                    command.data[2 * k] = v;
                    command.data[2 * k + 1] = wv;
                }
                command.data[COMMAND_DIM - 2] = 0.0;
                command.data[COMMAND_DIM - 1] = 0.0;
                ae.forward(&laser, &command, &mut act, threads);
                generated_norm[r] = (act.command.data[COMMAND_DIM - 2], act.command.data[COMMAND_DIM - 1]);
            }
        }
    }
    let mut result = OfflineResult {
        mode,
        frame_index: Vec::with_capacity(n),
        generated: Vec::with_capacity(n),
        linear_rmse_mps: 0.0,
        angular_rmse_rps: 0.0,
        normalised_mse: 0.0,
    };
    let (mut sv, mut sw, mut sn) = (0.0f64, 0.0f64, 0.0f64);
    // Windows are consecutive within unbroken runs; find each window's newest frame again.
    let mut frame = SEQUENCE_LENGTH - 1;
    let mut run_start = 0;
    for &(gv, gw) in &generated_norm {
        while frame < frames.len() {
            if frame > 0 && frames[frame].stamp_s - frames[frame - 1].stamp_s > 1.5 * period_s {
                run_start = frame;
            }
            if frame + 1 - run_start >= SEQUENCE_LENGTH {
                break;
            }
            frame += 1;
        }
        let truth = &frames[frame];
        let (tv, tw) = norm.command(truth.linear_mps, truth.angular_rps);
        sn += ((gv - tv) as f64).powi(2) + ((gw - tw) as f64).powi(2);
        let (v, wv) = norm.command_inverse(gv, gw);
        sv += ((v - truth.linear_mps) as f64).powi(2);
        sw += ((wv - truth.angular_rps) as f64).powi(2);
        result.frame_index.push(frame);
        result.generated.push((v, wv));
        frame += 1;
    }
    let nf = n.max(1) as f64;
    result.linear_rmse_mps = (sv / nf).sqrt() as f32;
    result.angular_rmse_rps = (sw / nf).sqrt() as f32;
    result.normalised_mse = (sn / (2.0 * nf)) as f32;
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autoencoder::Autoencoder;
    use crate::export::to_model;
    use crate::rbm::{PcdConfig, Rbm, Visible};
    use mmae_sim::laser::BEAMS;
    use rand::SeedableRng;

    #[test]
    fn pgci_feeds_back_and_indices_follow_the_frames() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut cfg = PcdConfig::paper(0.01);
        // Large weights, so that the fed-back commands visibly change the output.
        cfg.init_scale = 1.0;
        cfg.hidden_bias_init = 0.0;
        let laser = Rbm::new(Visible::Gaussian, LASER_DIM, 8, &cfg, &mut rng);
        let command = Rbm::new(Visible::Gaussian, COMMAND_DIM, 4, &cfg, &mut rng);
        let joint = Rbm::new(Visible::Binary, 12, 6, &cfg, &mut rng);
        let norm = crate::data::Normalisation {
            laser_mean: 2.0,
            laser_std: 1.0,
            linear_mean: 0.3,
            linear_std: 0.1,
            angular_mean: 0.0,
            angular_std: 0.5,
        };
        let model = to_model(&Autoencoder::mmae_from_rbms(&laser, &command, &joint), false, norm, Default::default());
        let mut frames: Vec<Frame> = (0..12)
            .map(|k| {
                let mut f = Frame::zeroed();
                f.stamp_s = k as f64 * 0.1;
                f.ranges_m = [1.0 + k as f32 * 0.1; BEAMS];
                f
            })
            .collect();
        // A lost frame: the windows restart after it.
        frames.remove(7);
        let zci = evaluate(&model, &frames, 0.1, Mode::Zci, 1).unwrap();
        let pgci = evaluate(&model, &frames, 0.1, Mode::Pgci, 1).unwrap();
        // Runs 0..=6 (3 windows) and 8..=11 (0 windows of 5).
        assert_eq!(zci.frame_index, vec![4, 5, 6]);
        assert_eq!(pgci.frame_index, zci.frame_index);
        // The first window has nothing to feed back: PGCI equals ZCI there (up to the order of
        // summation of a batch), then differs.
        let diff = |a: (f32, f32), b: (f32, f32)| (a.0 - b.0).abs() + (a.1 - b.1).abs();
        assert!(diff(zci.generated[0], pgci.generated[0]) < 1e-6);
        assert!(diff(zci.generated[2], pgci.generated[2]) > 1e-6);
    }
}
