//! The two deep autoencoders, their forward pass and their exact gradients.
//!
//! MMAE: sigmoid encoders laser `905 -> H1` and command `10 -> C1`, a joint sigmoid layer
//! `H1 + C1 -> J`, and a decoder `J -> H1 + C1 -> (905, 10)` with linear outputs in which every
//! weight is the transpose of its encoder (tied). SMAE: laser input only, `905 -> H1 -> J`,
//! an untied decoder `J -> H1 + C1`, the laser output tied to the first layer and an untied
//! command output `C1 -> 10`.
//!
//! Weights are stored input x output, so a layer computes `y = act(x W + b)`; a tied decoder
//! computes `x W^T + b'` with the encoder's `W` and a bias of its own.
//!
//! The loss of a batch of B windows is `1/(2B) * (sum (laser_out - laser_target)^2 +
//! command_weight * sum (command_out - command_target)^2)`.

use crate::matrix::{Mat, Op, gemm, sigmoid};
use crate::rbm::Rbm;
use serde::{Deserialize, Serialize};

/// Which autoencoder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Kind {
    /// Multimodal: laser and command in, laser and command out, all weights tied.
    Mmae,
    /// Sensor only: laser in, laser and command out.
    Smae,
}

/// A dense layer's parameters: `y = act(x W + b)`, `W` input x output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dense {
    /// Weights, input x output.
    pub w: Mat,
    /// Bias, one per output.
    pub b: Vec<f32>,
}

impl Dense {
    fn zeros_like(&self) -> Self {
        Self { w: Mat::zeros(self.w.rows, self.w.cols), b: vec![0.0; self.b.len()] }
    }
}

/// A decoder layer: tied to an encoder (only a bias of its own) or with weights of its own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Decoder {
    /// Uses the transpose of its encoder's weights.
    Tied {
        /// Bias, one per output.
        b: Vec<f32>,
    },
    /// Has its own weights.
    Own(Dense),
}

impl Decoder {
    fn bias(&self) -> &[f32] {
        match self {
            Decoder::Tied { b } => b,
            Decoder::Own(d) => &d.b,
        }
    }

    fn zeros_like(&self) -> Self {
        match self {
            Decoder::Tied { b } => Decoder::Tied { b: vec![0.0; b.len()] },
            Decoder::Own(d) => Decoder::Own(d.zeros_like()),
        }
    }
}

/// An autoencoder's parameters (also used for its gradient and momentum).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Autoencoder {
    /// MMAE or SMAE.
    pub kind: Kind,
    /// Laser encoder, 905 x H1.
    pub laser_encoder: Dense,
    /// Command encoder, 10 x C1 (MMAE only).
    pub command_encoder: Option<Dense>,
    /// Joint encoder, (H1 [+ C1]) x J.
    pub joint_encoder: Dense,
    /// Joint decoder to H1 + C1 (tied in the MMAE).
    pub joint_decoder: Decoder,
    /// Bias of the laser output (its weights are the laser encoder's, transposed).
    pub laser_decoder_bias: Vec<f32>,
    /// Command output from C1 (tied in the MMAE).
    pub command_decoder: Decoder,
}

/// The activations of a forward pass, kept for the backward pass.
#[derive(Debug, Default, Clone)]
pub struct Activations {
    /// Laser hidden, B x H1.
    pub h_laser: Mat,
    /// Command hidden, B x C1 (MMAE).
    pub h_command: Mat,
    /// Input of the joint encoder, B x (H1 [+ C1]).
    pub z: Mat,
    /// Joint code, B x J.
    pub joint: Mat,
    /// Decoded hidden, B x (H1 + C1).
    pub z_out: Mat,
    /// Its laser part, B x H1.
    pub z_out_laser: Mat,
    /// Its command part, B x C1.
    pub z_out_command: Mat,
    /// Laser output, B x 905.
    pub laser: Mat,
    /// Command output, B x 10.
    pub command: Mat,
}

/// Concatenates two matrices with the same number of rows side by side.
pub fn hconcat(a: &Mat, b: &Mat, out: &mut Mat) {
    assert_eq!(a.rows, b.rows);
    out.resize(a.rows, a.cols + b.cols);
    for r in 0..a.rows {
        let row = out.row_mut(r);
        row[..a.cols].copy_from_slice(a.row(r));
        row[a.cols..].copy_from_slice(b.row(r));
    }
}

/// Splits the columns of `m` at `at` into `left` and `right`.
pub fn split_cols(m: &Mat, at: usize, left: &mut Mat, right: &mut Mat) {
    left.resize(m.rows, at);
    right.resize(m.rows, m.cols - at);
    for r in 0..m.rows {
        let row = m.row(r);
        left.row_mut(r).copy_from_slice(&row[..at]);
        right.row_mut(r).copy_from_slice(&row[at..]);
    }
}

fn sigmoid_layer(x: &Mat, w: &Mat, op: Op, b: &[f32], out: &mut Mat, threads: usize) {
    gemm(out, false, x, Op::N, w, op, 1.0, threads);
    out.for_each_row(threads, |_, row| row.iter_mut().zip(b).for_each(|(x, b)| *x = sigmoid(*x + b)));
}

fn linear_layer(x: &Mat, w: &Mat, op: Op, b: &[f32], out: &mut Mat, threads: usize) {
    gemm(out, false, x, Op::N, w, op, 1.0, threads);
    out.for_each_row(threads, |_, row| row.iter_mut().zip(b).for_each(|(x, b)| *x += b));
}

/// `g *= y (1 - y)`: the sigmoid's derivative at its output.
fn times_sigmoid_derivative(g: &mut Mat, y: &Mat, threads: usize) {
    g.for_each_row(threads, |r, g| {
        for (g, y) in g.iter_mut().zip(y.row(r)) {
            *g *= y * (1.0 - y);
        }
    });
}

impl Autoencoder {
    /// The MMAE initialised from the pretrained RBMs: encoders from the RBMs' weights and
    /// hidden biases, decoders tied with the RBMs' visible biases.
    pub fn mmae_from_rbms(laser: &Rbm, command: &Rbm, joint: &Rbm) -> Self {
        Self {
            kind: Kind::Mmae,
            laser_encoder: Dense { w: laser.w.clone(), b: laser.hbias.clone() },
            command_encoder: Some(Dense { w: command.w.clone(), b: command.hbias.clone() }),
            joint_encoder: Dense { w: joint.w.clone(), b: joint.hbias.clone() },
            joint_decoder: Decoder::Tied { b: joint.vbias.clone() },
            laser_decoder_bias: laser.vbias.clone(),
            command_decoder: Decoder::Tied { b: command.vbias.clone() },
        }
    }

    /// The SMAE initialised from the pretrained RBMs: the joint encoder takes the laser rows
    /// of the joint RBM, the decoders start as the transposes (untied but for the laser output).
    pub fn smae_from_rbms(laser: &Rbm, command: &Rbm, joint: &Rbm) -> Self {
        let h1 = laser.n_hidden();
        let laser_rows = Mat::from_vec(h1, joint.n_hidden(), joint.w.data[..h1 * joint.n_hidden()].to_vec());
        Self {
            kind: Kind::Smae,
            laser_encoder: Dense { w: laser.w.clone(), b: laser.hbias.clone() },
            command_encoder: None,
            joint_encoder: Dense { w: laser_rows, b: joint.hbias.clone() },
            joint_decoder: Decoder::Own(Dense { w: joint.w.transposed(), b: joint.vbias.clone() }),
            laser_decoder_bias: laser.vbias.clone(),
            command_decoder: Decoder::Own(Dense { w: command.w.transposed(), b: command.vbias.clone() }),
        }
    }

    /// Laser hidden size H1.
    pub fn laser_hidden(&self) -> usize {
        self.laser_encoder.w.cols
    }

    /// Command hidden size C1.
    pub fn command_hidden(&self) -> usize {
        self.joint_decoder.bias().len() - self.laser_hidden()
    }

    /// Forward pass. `command_in` is ignored by the SMAE.
    pub fn forward(&self, laser_in: &Mat, command_in: &Mat, act: &mut Activations, threads: usize) {
        let h1 = self.laser_hidden();
        sigmoid_layer(laser_in, &self.laser_encoder.w, Op::N, &self.laser_encoder.b, &mut act.h_laser, threads);
        match &self.command_encoder {
            Some(enc) => {
                sigmoid_layer(command_in, &enc.w, Op::N, &enc.b, &mut act.h_command, threads);
                hconcat(&act.h_laser, &act.h_command, &mut act.z);
            }
            None => act.z.clone_from(&act.h_laser),
        }
        sigmoid_layer(&act.z, &self.joint_encoder.w, Op::N, &self.joint_encoder.b, &mut act.joint, threads);
        match &self.joint_decoder {
            Decoder::Tied { b } => sigmoid_layer(&act.joint, &self.joint_encoder.w, Op::T, b, &mut act.z_out, threads),
            Decoder::Own(d) => sigmoid_layer(&act.joint, &d.w, Op::N, &d.b, &mut act.z_out, threads),
        }
        split_cols(&act.z_out, h1, &mut act.z_out_laser, &mut act.z_out_command);
        linear_layer(&act.z_out_laser, &self.laser_encoder.w, Op::T, &self.laser_decoder_bias, &mut act.laser, threads);
        match (&self.command_decoder, &self.command_encoder) {
            (Decoder::Tied { b }, Some(enc)) => {
                linear_layer(&act.z_out_command, &enc.w, Op::T, b, &mut act.command, threads)
            }
            (Decoder::Own(d), _) => linear_layer(&act.z_out_command, &d.w, Op::N, &d.b, &mut act.command, threads),
            (Decoder::Tied { .. }, None) => unreachable!("a tied command decoder needs a command encoder"),
        }
    }

    /// A zero gradient of the same shape.
    pub fn zeros_like(&self) -> Self {
        Self {
            kind: self.kind,
            laser_encoder: self.laser_encoder.zeros_like(),
            command_encoder: self.command_encoder.as_ref().map(Dense::zeros_like),
            joint_encoder: self.joint_encoder.zeros_like(),
            joint_decoder: self.joint_decoder.zeros_like(),
            laser_decoder_bias: vec![0.0; self.laser_decoder_bias.len()],
            command_decoder: self.command_decoder.zeros_like(),
        }
    }

    /// Every parameter array, in a fixed order (the same for a model and its gradient).
    pub fn params_mut(&mut self) -> Vec<&mut [f32]> {
        let mut p: Vec<&mut [f32]> = vec![&mut self.laser_encoder.w.data, &mut self.laser_encoder.b];
        if let Some(enc) = &mut self.command_encoder {
            p.push(&mut enc.w.data);
            p.push(&mut enc.b);
        }
        p.push(&mut self.joint_encoder.w.data);
        p.push(&mut self.joint_encoder.b);
        match &mut self.joint_decoder {
            Decoder::Tied { b } => p.push(b),
            Decoder::Own(d) => {
                p.push(&mut d.w.data);
                p.push(&mut d.b);
            }
        }
        p.push(&mut self.laser_decoder_bias);
        match &mut self.command_decoder {
            Decoder::Tied { b } => p.push(b),
            Decoder::Own(d) => {
                p.push(&mut d.w.data);
                p.push(&mut d.b);
            }
        }
        p
    }

    /// Number of parameters.
    pub fn parameter_count(&mut self) -> usize {
        self.params_mut().iter().map(|p| p.len()).sum()
    }
}

/// Scratch buffers of the backward pass.
#[derive(Debug, Default)]
pub struct BackwardScratch {
    g_laser: Mat,
    g_command: Mat,
    g_z_laser: Mat,
    g_z_command: Mat,
    g_z_out: Mat,
    g_joint: Mat,
    g_z: Mat,
    g_h_laser: Mat,
    g_h_command: Mat,
}

/// The loss of the batch (see the module doc) and its gradient added into `grad`.
#[allow(clippy::too_many_arguments)]
pub fn backward(
    model: &Autoencoder,
    laser_in: &Mat,
    command_in: &Mat,
    act: &Activations,
    laser_target: &Mat,
    command_target: &Mat,
    command_weight: f32,
    grad: &mut Autoencoder,
    s: &mut BackwardScratch,
    threads: usize,
) -> f64 {
    let b = laser_in.rows as f32;
    let h1 = model.laser_hidden();
    // Output errors.
    let mut loss = 0.0f64;
    s.g_laser.resize(act.laser.rows, act.laser.cols);
    for ((g, y), t) in s.g_laser.data.iter_mut().zip(&act.laser.data).zip(&laser_target.data) {
        let e = y - t;
        loss += 0.5 * (e as f64) * (e as f64);
        *g = e / b;
    }
    s.g_command.resize(act.command.rows, act.command.cols);
    for ((g, y), t) in s.g_command.data.iter_mut().zip(&act.command.data).zip(&command_target.data) {
        let e = y - t;
        loss += 0.5 * command_weight as f64 * (e as f64) * (e as f64);
        *g = command_weight * e / b;
    }
    // Laser output (tied to the laser encoder): l = z_l W^T + a.
    s.g_laser.add_column_sums_into(1.0, &mut grad.laser_decoder_bias);
    gemm(&mut grad.laser_encoder.w, true, &s.g_laser, Op::T, &act.z_out_laser, Op::N, 1.0, threads);
    gemm(&mut s.g_z_laser, false, &s.g_laser, Op::N, &model.laser_encoder.w, Op::N, 1.0, threads);
    // Command output.
    match (&model.command_decoder, &mut grad.command_decoder) {
        (Decoder::Tied { .. }, Decoder::Tied { b: gb }) => {
            let enc = model.command_encoder.as_ref().expect("tied command decoder has an encoder");
            let genc = grad.command_encoder.as_mut().expect("gradient has the same shape");
            s.g_command.add_column_sums_into(1.0, gb);
            gemm(&mut genc.w, true, &s.g_command, Op::T, &act.z_out_command, Op::N, 1.0, threads);
            gemm(&mut s.g_z_command, false, &s.g_command, Op::N, &enc.w, Op::N, 1.0, threads);
        }
        (Decoder::Own(d), Decoder::Own(gd)) => {
            s.g_command.add_column_sums_into(1.0, &mut gd.b);
            gemm(&mut gd.w, true, &act.z_out_command, Op::T, &s.g_command, Op::N, 1.0, threads);
            gemm(&mut s.g_z_command, false, &s.g_command, Op::N, &d.w, Op::T, 1.0, threads);
        }
        _ => unreachable!("model and gradient differ in shape"),
    }
    // Joint decoder (sigmoid): z_out = sigmoid(j D + d).
    hconcat(&s.g_z_laser, &s.g_z_command, &mut s.g_z_out);
    times_sigmoid_derivative(&mut s.g_z_out, &act.z_out, threads);
    match (&model.joint_decoder, &mut grad.joint_decoder) {
        (Decoder::Tied { .. }, Decoder::Tied { b: gb }) => {
            s.g_z_out.add_column_sums_into(1.0, gb);
            // D = W_j^T, so dW_j += g^T j.
            gemm(&mut grad.joint_encoder.w, true, &s.g_z_out, Op::T, &act.joint, Op::N, 1.0, threads);
            gemm(&mut s.g_joint, false, &s.g_z_out, Op::N, &model.joint_encoder.w, Op::N, 1.0, threads);
        }
        (Decoder::Own(d), Decoder::Own(gd)) => {
            s.g_z_out.add_column_sums_into(1.0, &mut gd.b);
            gemm(&mut gd.w, true, &act.joint, Op::T, &s.g_z_out, Op::N, 1.0, threads);
            gemm(&mut s.g_joint, false, &s.g_z_out, Op::N, &d.w, Op::T, 1.0, threads);
        }
        _ => unreachable!("model and gradient differ in shape"),
    }
    // Joint encoder: j = sigmoid(z W_j + b_j).
    times_sigmoid_derivative(&mut s.g_joint, &act.joint, threads);
    s.g_joint.add_column_sums_into(1.0, &mut grad.joint_encoder.b);
    gemm(&mut grad.joint_encoder.w, true, &act.z, Op::T, &s.g_joint, Op::N, 1.0, threads);
    gemm(&mut s.g_z, false, &s.g_joint, Op::N, &model.joint_encoder.w, Op::T, 1.0, threads);
    // Encoders.
    match &model.command_encoder {
        Some(_) => split_cols(&s.g_z, h1, &mut s.g_h_laser, &mut s.g_h_command),
        None => s.g_h_laser.clone_from(&s.g_z),
    }
    times_sigmoid_derivative(&mut s.g_h_laser, &act.h_laser, threads);
    s.g_h_laser.add_column_sums_into(1.0, &mut grad.laser_encoder.b);
    gemm(&mut grad.laser_encoder.w, true, laser_in, Op::T, &s.g_h_laser, Op::N, 1.0, threads);
    if let Some(genc) = &mut grad.command_encoder {
        times_sigmoid_derivative(&mut s.g_h_command, &act.h_command, threads);
        s.g_h_command.add_column_sums_into(1.0, &mut genc.b);
        gemm(&mut genc.w, true, command_in, Op::T, &s.g_h_command, Op::N, 1.0, threads);
    }
    loss / b as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rbm::{PcdConfig, Visible};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn tiny(kind: Kind, rng: &mut ChaCha8Rng) -> Autoencoder {
        let mut cfg = PcdConfig::paper(0.01);
        cfg.init_scale = 0.5;
        cfg.hidden_bias_init = 0.1;
        let laser = Rbm::new(Visible::Gaussian, 6, 5, &cfg, rng);
        let command = Rbm::new(Visible::Gaussian, 4, 3, &cfg, rng);
        let joint = Rbm::new(Visible::Binary, 8, 4, &cfg, rng);
        let mut m = match kind {
            Kind::Mmae => Autoencoder::mmae_from_rbms(&laser, &command, &joint),
            Kind::Smae => Autoencoder::smae_from_rbms(&laser, &command, &joint),
        };
        // Non-zero biases everywhere, so that their gradients are checked too.
        for p in m.params_mut() {
            for x in p.iter_mut() {
                *x += rng.random_range(-0.3..0.3);
            }
        }
        m
    }

    fn loss(m: &Autoencoder, xl: &Mat, xc: &Mat, tl: &Mat, tc: &Mat) -> f64 {
        let mut act = Activations::default();
        m.forward(xl, xc, &mut act, 1);
        let mut l = 0.0;
        for (y, t) in act.laser.data.iter().zip(&tl.data) {
            l += 0.5 * ((y - t) as f64).powi(2);
        }
        for (y, t) in act.command.data.iter().zip(&tc.data) {
            l += 0.5 * 3.0 * ((y - t) as f64).powi(2);
        }
        l / xl.rows as f64
    }

    fn check_gradients(kind: Kind) {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let model = tiny(kind, &mut rng);
        let mut rand_mat = |r, c| Mat::from_vec(r, c, (0..r * c).map(|_| rng.random_range(-1.0..1.0)).collect());
        let (xl, xc, tl, tc) = (rand_mat(3, 6), rand_mat(3, 4), rand_mat(3, 6), rand_mat(3, 4));
        let mut act = Activations::default();
        model.forward(&xl, &xc, &mut act, 1);
        let mut grad = model.zeros_like();
        let l = backward(&model, &xl, &xc, &act, &tl, &tc, 3.0, &mut grad, &mut BackwardScratch::default(), 1);
        assert!((l - loss(&model, &xl, &xc, &tl, &tc)).abs() < 1e-5);
        let analytic: Vec<Vec<f32>> = grad.params_mut().into_iter().map(|p| p.to_vec()).collect();
        let n_arrays = analytic.len();
        for a in 0..n_arrays {
            for k in 0..analytic[a].len() {
                let eps = 1e-2f32;
                let mut plus = model.clone();
                plus.params_mut()[a][k] += eps;
                let mut minus = model.clone();
                minus.params_mut()[a][k] -= eps;
                let numeric = (loss(&plus, &xl, &xc, &tl, &tc) - loss(&minus, &xl, &xc, &tl, &tc)) / (2.0 * eps as f64);
                let an = analytic[a][k] as f64;
                assert!(
                    (numeric - an).abs() <= 2e-3 + 1e-2 * numeric.abs(),
                    "{kind:?} parameter array {a} index {k}: analytic {an}, numeric {numeric}"
                );
            }
        }
    }

    #[test]
    fn mmae_gradients_match_finite_differences() {
        check_gradients(Kind::Mmae);
    }

    #[test]
    fn smae_gradients_match_finite_differences() {
        check_gradients(Kind::Smae);
    }

    #[test]
    fn tied_mmae_has_fewer_parameters_than_smae() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut mmae = tiny(Kind::Mmae, &mut rng);
        let mut smae = tiny(Kind::Smae, &mut rng);
        // MMAE: 6*5+5 + 4*3+3 + 8*4+4 + 8 + 6 + 4.
        assert_eq!(mmae.parameter_count(), 35 + 15 + 36 + 8 + 6 + 4);
        // SMAE: 6*5+5 + 5*4+4 + 4*8+8 + 6 + 3*4+4.
        assert_eq!(smae.parameter_count(), 35 + 24 + 40 + 6 + 16);
    }
}
