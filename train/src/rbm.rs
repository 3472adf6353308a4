//! Restricted Boltzmann machines trained by persistent contrastive divergence (PCD).
//!
//! Two kinds: Gaussian-Bernoulli (real-valued visible units of unit variance, for the
//! normalised laser and command windows) and binary-binary (for the joint layer, trained on the
//! posteriors of the first two). Weights are stored visible x hidden, so `h = sigmoid(v W + c)`
//! and the visible mean is `h W^T + b`.
//!
//! One update on a minibatch `V` (B rows) with persistent chains `X` (C rows):
//! 1. positive phase `P = sigmoid(V W + c)`;
//! 2. `k` Gibbs steps on the chains: `H ~ Bernoulli(sigmoid(X W + c))`, then
//!    `X ~ N(H W^T + b, 1)` (Gaussian) or `X ~ Bernoulli(sigmoid(H W^T + b))` (binary); each
//!    sampling pass draws a key from the training's generator, and rows `8k..8k+8` of the pass
//!    draw their numbers row-major from stream `k` of that key ([`RowStreams`]), so the rows
//!    can be sampled on any number of threads with the same result;
//! 3. negative phase `Q = sigmoid(X W + c)`;
//! 4. gradients `dW = V^T P / B - X^T Q / C`, `db = mean(V) - mean(X)`, `dc = mean(P) - mean(Q)`
//!    plus the sparsity term `cost * (target - q)` on `dc`, where `q` is a running mean (0.9)
//!    of the hidden activation on the data;
//! 5. momentum steps `U = m U + lr (dW - decay W)`, `W += U` (decay on weights only), the same
//!    for the biases without decay;
//! 6. the learning rate decays per minibatch, `lr = max(base / decay^batches, floor)`.

use crate::matrix::{Mat, Op, gemm, sigmoid};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// What the visible units are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Visible {
    /// Real-valued with unit variance (normalised data).
    Gaussian,
    /// Binary (or probabilities in 0..1).
    Binary,
}

/// An RBM's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rbm {
    /// Kind of visible units.
    pub visible: Visible,
    /// Weights, visible x hidden.
    pub w: Mat,
    /// Visible biases.
    pub vbias: Vec<f32>,
    /// Hidden biases.
    pub hbias: Vec<f32>,
}

/// Hyperparameters of PCD training.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PcdConfig {
    /// Base learning rate.
    pub learning_rate: f32,
    /// Per-minibatch decay divisor of the learning rate (`lr = base / decay^batches`).
    pub learning_rate_decay: f64,
    /// Smallest learning rate.
    pub learning_rate_floor: f32,
    /// Momentum of the parameter updates.
    pub momentum: f32,
    /// L2 weight decay, on weights only.
    pub weight_decay: f32,
    /// Number of persistent chains.
    pub chains: usize,
    /// Gibbs steps per update.
    pub gibbs_steps: usize,
    /// Minibatch size.
    pub batch_size: usize,
    /// Target mean activation of the hidden units.
    pub sparsity_target: f32,
    /// Weight of the sparsity penalty on the hidden biases.
    pub sparsity_cost: f32,
    /// Initial weights are uniform in `-init_scale..init_scale`.
    pub init_scale: f32,
    /// Initial hidden biases.
    pub hidden_bias_init: f32,
}

impl PcdConfig {
    /// The paper's settings with the given base learning rate.
    pub fn paper(learning_rate: f32) -> Self {
        Self {
            learning_rate,
            learning_rate_decay: 1.000015,
            learning_rate_floor: learning_rate / 10.0,
            momentum: 0.5,
            weight_decay: 1e-4,
            chains: 100,
            gibbs_steps: 5,
            batch_size: 100,
            sparsity_target: 0.2,
            sparsity_cost: 0.1,
            init_scale: 0.05,
            hidden_bias_init: -2.0,
        }
    }
}

impl Rbm {
    /// A new RBM: weights uniform in +-`init_scale`, visible biases 0, hidden biases
    /// `hidden_bias_init`.
    pub fn new(visible: Visible, n_visible: usize, n_hidden: usize, config: &PcdConfig, rng: &mut ChaCha8Rng) -> Self {
        let s = config.init_scale;
        let data = (0..n_visible * n_hidden).map(|_| rng.random_range(-s..=s)).collect();
        Self {
            visible,
            w: Mat::from_vec(n_visible, n_hidden, data),
            vbias: vec![0.0; n_visible],
            hbias: vec![config.hidden_bias_init; n_hidden],
        }
    }

    /// Number of visible units.
    pub fn n_visible(&self) -> usize {
        self.w.rows
    }

    /// Number of hidden units.
    pub fn n_hidden(&self) -> usize {
        self.w.cols
    }

    /// Hidden probabilities `sigmoid(v W + c)` into `out`.
    pub fn hidden_probs(&self, v: &Mat, out: &mut Mat, threads: usize) {
        gemm(out, false, v, Op::N, &self.w, Op::N, 1.0, threads);
        let c = &self.hbias;
        out.for_each_row(threads, |_, row| row.iter_mut().zip(c).for_each(|(x, c)| *x = sigmoid(*x + c)));
    }

    /// Visible means `h W^T + b` (Gaussian) or `sigmoid(h W^T + b)` (binary) into `out`.
    pub fn visible_means(&self, h: &Mat, out: &mut Mat, threads: usize) {
        gemm(out, false, h, Op::N, &self.w, Op::T, 1.0, threads);
        let (b, binary) = (&self.vbias, self.visible == Visible::Binary);
        out.for_each_row(threads, |_, row| {
            for (x, b) in row.iter_mut().zip(b) {
                *x = if binary { sigmoid(*x + b) } else { *x + b };
            }
        });
    }

    /// Hidden states `H ~ Bernoulli(sigmoid(v W + c))` into `out`.
    fn sample_hidden(&self, v: &Mat, out: &mut Mat, streams: RowStreams, threads: usize) {
        gemm(out, false, v, Op::N, &self.w, Op::N, 1.0, threads);
        let c = &self.hbias;
        out.for_each_row_block(threads, STREAM_ROWS, |k, block| {
            let mut rng = streams.block(k);
            let mut words = vec![0u32; c.len()];
            for row in block.chunks_exact_mut(c.len()) {
                row.iter_mut().zip(c).for_each(|(x, c)| *x = sigmoid(*x + c));
                bernoulli_in_place(&mut rng, row, &mut words);
            }
        });
    }

    /// Visible states `X ~ N(h W^T + b, 1)` (Gaussian) or `Bernoulli(sigmoid(h W^T + b))`
    /// (binary) into `out`.
    fn sample_visible(&self, h: &Mat, out: &mut Mat, streams: RowStreams, threads: usize) {
        gemm(out, false, h, Op::N, &self.w, Op::T, 1.0, threads);
        let (b, visible) = (&self.vbias, self.visible);
        out.for_each_row_block(threads, STREAM_ROWS, |k, block| {
            let mut rng = streams.block(k);
            let mut words = vec![0u32; b.len()];
            for row in block.chunks_exact_mut(b.len()) {
                match visible {
                    Visible::Gaussian => {
                        for (x, b) in row.iter_mut().zip(b) {
                            let n: f32 = StandardNormal.sample(&mut rng);
                            *x = *x + b + n;
                        }
                    }
                    Visible::Binary => {
                        row.iter_mut().zip(b).for_each(|(x, b)| *x = sigmoid(*x + b));
                        bernoulli_in_place(&mut rng, row, &mut words);
                    }
                }
            }
        });
    }

    /// Mean squared error per visible unit of a deterministic up-down pass over `data`.
    pub fn reconstruction_error(&self, data: &Mat, threads: usize) -> f32 {
        if data.rows == 0 {
            return 0.0;
        }
        let (mut h, mut v) = (Mat::zeros(0, 0), Mat::zeros(0, 0));
        let mut total = 0.0f64;
        for start in (0..data.rows).step_by(1000) {
            let rows = (data.rows - start).min(1000);
            let chunk =
                Mat::from_vec(rows, data.cols, data.data[start * data.cols..(start + rows) * data.cols].to_vec());
            self.hidden_probs(&chunk, &mut h, threads);
            self.visible_means(&h, &mut v, threads);
            total += v.data.iter().zip(&chunk.data).map(|(a, b)| ((a - b) as f64).powi(2)).sum::<f64>();
        }
        (total / (data.rows * data.cols) as f64) as f32
    }
}

/// The state of PCD training that must survive between updates (and in checkpoints).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PcdState {
    /// The persistent chains' visible states, chains x visible.
    pub chains: Mat,
    /// Momentum of the weights.
    pub dw: Mat,
    /// Momentum of the visible biases.
    pub dvbias: Vec<f32>,
    /// Momentum of the hidden biases.
    pub dhbias: Vec<f32>,
    /// Running mean of the hidden activations on the data.
    pub q: Vec<f32>,
    /// Minibatches done so far (drives the learning-rate decay).
    pub batches: u64,
}

impl PcdState {
    /// Fresh state: chains started at the given rows of the data (cycled), zero momentum.
    pub fn new(rbm: &Rbm, config: &PcdConfig, init_rows: &Mat) -> Self {
        let (nv, nh) = (rbm.n_visible(), rbm.n_hidden());
        let mut chains = Mat::zeros(config.chains, nv);
        if init_rows.rows > 0 {
            for c in 0..config.chains {
                chains.row_mut(c).copy_from_slice(init_rows.row(c % init_rows.rows));
            }
        }
        Self {
            chains,
            dw: Mat::zeros(nv, nh),
            dvbias: vec![0.0; nv],
            dhbias: vec![0.0; nh],
            q: vec![config.sparsity_target; nh],
            batches: 0,
        }
    }

    /// The learning rate of the next minibatch.
    pub fn learning_rate(&self, config: &PcdConfig) -> f32 {
        let decayed = config.learning_rate as f64 / config.learning_rate_decay.powf(self.batches as f64);
        (decayed as f32).max(config.learning_rate_floor)
    }
}

/// The random numbers of one sampling pass: a key drawn from the training's generator, and
/// for block `k` of [`STREAM_ROWS`] rows of the sampled matrix, stream `k` of that key, drawn
/// row-major through the block.
#[derive(Debug, Clone, Copy)]
struct RowStreams([u8; 32]);

/// Rows that share a random stream in a sampling pass: enough that a short row (the command
/// RBM's 10 or 30 units) does not start a stream of its own.
const STREAM_ROWS: usize = 8;

impl RowStreams {
    fn draw(rng: &mut ChaCha8Rng) -> Self {
        let mut key = [0u8; 32];
        rng.fill_bytes(&mut key);
        Self(key)
    }

    fn block(&self, k: usize) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::from_seed(self.0);
        rng.set_stream(k as u64);
        rng
    }
}

/// Replaces each probability `p` of `row` by 1 with probability `p`, else 0: the next word
/// `u` of `rng` for each, in order, compared as the uniform `(u >> 8) / 2^24` (what
/// `rng.random::<f32>()` draws). The words are drawn first, so that the loop is vector code.
fn bernoulli_in_place(rng: &mut ChaCha8Rng, row: &mut [f32], words: &mut [u32]) {
    let words = &mut words[..row.len()];
    rng.fill(words);
    for (p, &u) in row.iter_mut().zip(words.iter()) {
        let uniform = (u >> 8) as f32 * (1.0 / (1u32 << 24) as f32);
        *p = if uniform < *p { 1.0 } else { 0.0 };
    }
}

/// Scratch buffers of a PCD update, reused between updates.
#[derive(Debug, Default)]
pub struct PcdScratch {
    pos: Mat,
    hid: Mat,
    neg: Mat,
    grad: Mat,
}

/// One PCD update of `rbm` on the minibatch `batch`.
pub fn pcd_update(
    rbm: &mut Rbm,
    state: &mut PcdState,
    config: &PcdConfig,
    batch: &Mat,
    rng: &mut ChaCha8Rng,
    scratch: &mut PcdScratch,
    threads: usize,
) {
    let lr = state.learning_rate(config);
    let (b, c) = (batch.rows as f32, state.chains.rows as f32);
    // Positive phase.
    rbm.hidden_probs(batch, &mut scratch.pos, threads);
    // Gibbs steps on the persistent chains.
    for _ in 0..config.gibbs_steps {
        rbm.sample_hidden(&state.chains, &mut scratch.hid, RowStreams::draw(rng), threads);
        rbm.sample_visible(&scratch.hid, &mut state.chains, RowStreams::draw(rng), threads);
    }
    // Negative phase.
    rbm.hidden_probs(&state.chains, &mut scratch.neg, threads);

    // Weight gradient: V^T P / B - X^T Q / C.
    gemm(&mut scratch.grad, false, batch, Op::T, &scratch.pos, Op::N, 1.0 / b, threads);
    gemm(&mut scratch.grad, true, &state.chains, Op::T, &scratch.neg, Op::N, -1.0 / c, threads);
    let (m, decay, grad) = (config.momentum, config.weight_decay, &scratch.grad);
    state.dw.for_each_row_with(&mut rbm.w, threads, |r, momentum, w| {
        for ((u, g), w) in momentum.iter_mut().zip(grad.row(r)).zip(w) {
            *u = m * *u + lr * (g - decay * *w);
            *w += *u;
        }
    });
    // Visible biases: mean(V) - mean(X).
    let mut dvb = vec![0.0f32; rbm.n_visible()];
    batch.add_column_sums_into(1.0 / b, &mut dvb);
    state.chains.add_column_sums_into(-1.0 / c, &mut dvb);
    for ((u, g), bias) in state.dvbias.iter_mut().zip(&dvb).zip(&mut rbm.vbias) {
        *u = m * *u + lr * g;
        *bias += *u;
    }
    // Hidden biases: mean(P) - mean(Q) + sparsity.
    let mut mean_pos = vec![0.0f32; rbm.n_hidden()];
    scratch.pos.add_column_sums_into(1.0 / b, &mut mean_pos);
    let mut dhb = mean_pos.clone();
    scratch.neg.add_column_sums_into(-1.0 / c, &mut dhb);
    for j in 0..rbm.n_hidden() {
        state.q[j] = 0.9 * state.q[j] + 0.1 * mean_pos[j];
        let g = dhb[j] + config.sparsity_cost * (config.sparsity_target - state.q[j]);
        state.dhbias[j] = m * state.dhbias[j] + lr * g;
        rbm.hbias[j] += state.dhbias[j];
    }
    state.batches += 1;
}

/// Hidden probabilities of every row of `data`, computed in chunks.
pub fn posteriors(rbm: &Rbm, data: &Mat, threads: usize) -> Mat {
    let mut out = Mat::zeros(data.rows, rbm.n_hidden());
    let mut h = Mat::zeros(0, 0);
    for start in (0..data.rows).step_by(1000) {
        let rows = (data.rows - start).min(1000);
        let chunk = Mat::from_vec(rows, data.cols, data.data[start * data.cols..(start + rows) * data.cols].to_vec());
        rbm.hidden_probs(&chunk, &mut h, threads);
        out.data[start * rbm.n_hidden()..(start + rows) * rbm.n_hidden()].copy_from_slice(&h.data);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same update written out with loops, drawing the random numbers in the documented
    /// order.
    fn direct_update(rbm: &mut Rbm, state: &mut PcdState, cfg: &PcdConfig, v: &Mat, rng: &mut ChaCha8Rng) {
        let (nv, nh) = (rbm.n_visible(), rbm.n_hidden());
        let lr = (cfg.learning_rate as f64 / cfg.learning_rate_decay.powf(state.batches as f64)) as f32;
        let lr = lr.max(cfg.learning_rate_floor);
        let up = |rbm: &Rbm, x: &[f32], j: usize| {
            let mut a = rbm.hbias[j];
            for i in 0..nv {
                a += x[i] * rbm.w.data[i * nh + j];
            }
            sigmoid(a)
        };
        let pos: Vec<Vec<f32>> = (0..v.rows).map(|r| (0..nh).map(|j| up(rbm, v.row(r), j)).collect()).collect();
        // Rows 8k..8k+8 of a sampling pass draw from stream k of a key from `rng`.
        let row_rngs = |rng: &mut ChaCha8Rng, rows: usize| {
            let mut key = [0u8; 32];
            rng.fill_bytes(&mut key);
            (0..rows.div_ceil(8))
                .map(|k| {
                    let mut g = ChaCha8Rng::from_seed(key);
                    g.set_stream(k as u64);
                    g
                })
                .collect::<Vec<_>>()
        };
        for _ in 0..cfg.gibbs_steps {
            let mut h = vec![vec![0.0f32; nh]; state.chains.rows];
            let mut rngs = row_rngs(rng, state.chains.rows);
            for (c, hc) in h.iter_mut().enumerate() {
                for (j, hj) in hc.iter_mut().enumerate() {
                    let p = up(rbm, state.chains.row(c), j);
                    *hj = if rngs[c / 8].random::<f32>() < p { 1.0 } else { 0.0 };
                }
            }
            let mut rngs = row_rngs(rng, state.chains.rows);
            for (c, hc) in h.iter().enumerate() {
                for i in 0..nv {
                    let mut a = rbm.vbias[i];
                    for j in 0..nh {
                        a += hc[j] * rbm.w.data[i * nh + j];
                    }
                    let n: f32 = StandardNormal.sample(&mut rngs[c / 8]);
                    state.chains.row_mut(c)[i] = a + n;
                }
            }
        }
        let neg: Vec<Vec<f32>> =
            (0..state.chains.rows).map(|c| (0..nh).map(|j| up(rbm, state.chains.row(c), j)).collect()).collect();
        let (b, cn) = (v.rows as f32, state.chains.rows as f32);
        let w_old = rbm.w.clone();
        for i in 0..nv {
            for j in 0..nh {
                let mut g = 0.0;
                for r in 0..v.rows {
                    g += v.row(r)[i] * pos[r][j] / b;
                }
                for c in 0..state.chains.rows {
                    g -= state.chains.row(c)[i] * neg[c][j] / cn;
                }
                let k = i * nh + j;
                state.dw.data[k] = cfg.momentum * state.dw.data[k] + lr * (g - cfg.weight_decay * w_old.data[k]);
                rbm.w.data[k] += state.dw.data[k];
            }
        }
        for i in 0..nv {
            let g = (0..v.rows).map(|r| v.row(r)[i]).sum::<f32>() / b
                - (0..state.chains.rows).map(|c| state.chains.row(c)[i]).sum::<f32>() / cn;
            state.dvbias[i] = cfg.momentum * state.dvbias[i] + lr * g;
            rbm.vbias[i] += state.dvbias[i];
        }
        for j in 0..nh {
            let mp = (0..v.rows).map(|r| pos[r][j]).sum::<f32>() / b;
            let mn = (0..state.chains.rows).map(|c| neg[c][j]).sum::<f32>() / cn;
            state.q[j] = 0.9 * state.q[j] + 0.1 * mp;
            let g = mp - mn + cfg.sparsity_cost * (cfg.sparsity_target - state.q[j]);
            state.dhbias[j] = cfg.momentum * state.dhbias[j] + lr * g;
            rbm.hbias[j] += state.dhbias[j];
        }
        state.batches += 1;
    }

    #[test]
    fn one_pcd_update_matches_the_direct_computation() {
        let mut cfg = PcdConfig::paper(0.05);
        // Ten chains: two blocks of rows, so two random streams per sampling pass.
        cfg.chains = 10;
        cfg.gibbs_steps = 2;
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut rbm = Rbm::new(Visible::Gaussian, 4, 3, &cfg, &mut rng);
        let v = Mat::from_vec(5, 4, (0..20).map(|k| ((k * 7) % 11) as f32 / 5.0 - 1.0).collect());
        let mut state = PcdState::new(&rbm, &cfg, &v);
        // Two updates so that momentum and the learning-rate decay take part.
        let (mut rbm2, mut state2) = (rbm.clone(), state.clone());
        let (mut rng_a, mut rng_b) = (ChaCha8Rng::seed_from_u64(9), ChaCha8Rng::seed_from_u64(9));
        let mut scratch = PcdScratch::default();
        for _ in 0..2 {
            pcd_update(&mut rbm, &mut state, &cfg, &v, &mut rng_a, &mut scratch, 1);
            direct_update(&mut rbm2, &mut state2, &cfg, &v, &mut rng_b);
        }
        let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5);
        assert!(close(&rbm.w.data, &rbm2.w.data), "{:?} vs {:?}", rbm.w.data, rbm2.w.data);
        assert!(close(&rbm.vbias, &rbm2.vbias));
        assert!(close(&rbm.hbias, &rbm2.hbias));
        assert!(close(&state.chains.data, &state2.chains.data));
        assert_eq!(state.batches, 2);
    }

    /// Large enough for the sampling passes to run on the pool: the same bits as on one thread.
    #[test]
    fn pcd_updates_are_the_same_bits_on_any_number_of_threads() {
        for visible in [Visible::Gaussian, Visible::Binary] {
            let mut cfg = PcdConfig::paper(0.01);
            cfg.gibbs_steps = 2;
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let rbm = Rbm::new(visible, 300, 200, &cfg, &mut rng);
            let batch = Mat::from_vec(100, 300, (0..100 * 300).map(|_| rng.random::<f32>()).collect());
            let run = |threads: usize| {
                let (mut rbm, mut state) = (rbm.clone(), PcdState::new(&rbm, &cfg, &batch));
                let (mut rng, mut scratch) = (ChaCha8Rng::seed_from_u64(6), PcdScratch::default());
                for _ in 0..3 {
                    pcd_update(&mut rbm, &mut state, &cfg, &batch, &mut rng, &mut scratch, threads);
                }
                (rbm, state)
            };
            let one = run(1);
            for threads in [2, 3, 0] {
                assert_eq!(run(threads), one, "{visible:?} on {threads} threads");
            }
        }
    }

    #[test]
    fn rbm_on_toy_data_lowers_its_reconstruction_error() {
        // Two prototypes plus noise in 12 dimensions.
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let protos = [[1.5f32; 12], [-1.5f32; 12]];
        let data: Vec<f32> = (0..400)
            .flat_map(|r| {
                let p = protos[r % 2];
                (0..12)
                    .map(|i| {
                        let n: f32 = StandardNormal.sample(&mut rng);
                        p[i] * if i % 3 == 0 { -1.0 } else { 1.0 } + 0.2 * n
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
        let data = Mat::from_vec(400, 12, data);
        let mut cfg = PcdConfig::paper(0.01);
        cfg.chains = 20;
        cfg.batch_size = 20;
        let mut rbm = Rbm::new(Visible::Gaussian, 12, 8, &cfg, &mut rng);
        let before = rbm.reconstruction_error(&data, 1);
        let mut state = PcdState::new(&rbm, &cfg, &data);
        let mut scratch = PcdScratch::default();
        for _epoch in 0..30 {
            for start in (0..400).step_by(20) {
                let batch = Mat::from_vec(20, 12, data.data[start * 12..(start + 20) * 12].to_vec());
                pcd_update(&mut rbm, &mut state, &cfg, &batch, &mut rng, &mut scratch, 1);
            }
        }
        let after = rbm.reconstruction_error(&data, 1);
        assert!(after < 0.5 * before, "reconstruction error {before} -> {after}");
    }
}
