//! The engine: weights laid out for the command path, the 5-frame window and the step.

use mmae_weights::{
    COMMAND_DECODER, COMMAND_ENCODER, JOINT_DECODER, JOINT_ENCODER, LASER_DECODER, LASER_ENCODER, Model, ModelKind,
    Normalisation, WeightView,
};

use crate::buf::Buf;
use crate::config::{EngineConfig, Kernel, KernelChoice, Mode, Precision};
use crate::error::{EngineError, ScanError};
use crate::kernels::{self, Matrix, padded};
use crate::math;
use crate::window::Window;

/// Beams of one LMS200 scan.
pub const BEAMS: usize = 181;
/// Frames in the window.
pub const FRAMES: usize = 5;
/// Laser values in the window.
pub const LASER_LEN: usize = BEAMS * FRAMES;
/// Command values in the window: `[v0, w0, ..., v4, w4]`.
pub const COMMAND_LEN: usize = 2 * FRAMES;

/// What one step produced.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Output {
    /// Linear velocity to send (m/s): generated, scaled by the confidence, clamped.
    pub linear_mps: f32,
    /// Angular velocity to send (rad/s): generated, clamped.
    pub angular_rps: f32,
    /// The network's newest linear velocity, de-normalised, before scaling and clamping.
    pub generated_linear_mps: f32,
    /// The network's newest angular velocity, de-normalised, before clamping.
    pub generated_angular_rps: f32,
    /// Mean squared laser reconstruction error over the frames present (normalised units);
    /// `None` when the measure is off or no frame of the window is present.
    pub confidence: Option<f32>,
    /// The error is above the threshold (or cannot be measured because no frame is present);
    /// the linear velocity was scaled down.
    pub low_confidence: bool,
    /// A limit changed the command (always set together with `rejected`).
    pub clamped: bool,
    /// The generated command was not finite or beyond `Limits::sanity_max_abs`; the output is
    /// a stop (0, 0).
    pub rejected: bool,
}

/// The joint encoder, split so that the command path reads contiguous rows.
pub(crate) struct Joint {
    /// `J × H1`: the columns fed by the laser branch.
    pub(crate) laser: Matrix,
    /// `J` biases; in MMAE-ZCI the command branch's constant share is folded in.
    pub(crate) bias: Buf<f32>,
    /// The command branch, MMAE-PGCI only.
    pub(crate) command: Option<CommandBranch>,
}

/// The command encoder and its share of the joint encoder (MMAE-PGCI).
pub(crate) struct CommandBranch {
    /// `J × C1`: the columns of the joint encoder fed by the command branch.
    pub(crate) joint: Matrix,
    /// `C1 × 10` command encoder weights, row-major.
    pub(crate) encoder: Buf<f32>,
    /// `C1` command encoder biases.
    pub(crate) encoder_bias: Buf<f32>,
    /// The command encoder's output, padded.
    hidden: Buf<f32>,
    /// `joint.bias + joint × hidden`, padded.
    joint_partial: Buf<f32>,
}

/// How the laser half of the joint decoder is stored.
pub(crate) enum JointLaserDecoder {
    /// MMAE: the transpose of the joint encoder's laser columns, read from [`Joint::laser`].
    Tied,
    /// SMAE: `H1 × J` rows of its own.
    Own(Matrix),
}

/// The laser decoder, present only when the confidence measure is on.
pub(crate) struct ConfidencePath {
    pub(crate) joint_decoder: JointLaserDecoder,
    /// `H1` biases of the joint decoder's laser half, padded.
    pub(crate) joint_decoder_bias: Buf<f32>,
    /// The laser decoder's 905 biases, padded.
    pub(crate) laser_bias: Buf<f32>,
    /// The joint decoder's laser half output, padded.
    hidden: Buf<f32>,
    /// The reconstructed laser window, padded.
    reconstruction: Buf<f32>,
}

/// A loaded network that turns 5-frame laser windows into velocity commands without
/// allocating.
///
/// Everything is allocated in [`Engine::load`] / [`Engine::from_model`]; [`push_scan`],
/// [`push_missing`], [`step`] and [`reset`] only write into those buffers.
///
/// [`push_scan`]: Engine::push_scan
/// [`push_missing`]: Engine::push_missing
/// [`step`]: Engine::step
/// [`reset`]: Engine::reset
pub struct Engine {
    pub(crate) config: EngineConfig,
    pub(crate) kernel: Kernel,
    frame_dropout: bool,
    /// `(H1, C1, J)`.
    pub(crate) sizes: (usize, usize, usize),
    pub(crate) norm: Normalisation,
    pub(crate) max_range_m: f32,

    /// The window the next step sees.
    window: Window,

    /// `H1 × 905`.
    pub(crate) laser_encoder: Matrix,
    pub(crate) laser_encoder_bias: Buf<f32>,
    pub(crate) joint: Joint,
    /// `C1 × J`: the joint decoder rows that feed the command decoder.
    pub(crate) joint_decoder_command: Matrix,
    pub(crate) joint_decoder_command_bias: Buf<f32>,
    /// The two command decoder rows of the newest command, `2 × C1`, then their two biases.
    pub(crate) command_decoder: Buf<f32>,
    pub(crate) confidence: Option<ConfidencePath>,

    h_laser: Buf<f32>,
    joint_out: Buf<f32>,
    z_command: Buf<f32>,
}

impl core::fmt::Debug for Engine {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Engine")
            .field("mode", &self.config.mode)
            .field("precision", &self.config.precision)
            .field("kernel", &self.kernel)
            .field("hidden_sizes", &self.sizes)
            .field("confidence", &self.config.confidence)
            .field("frames_present", &self.window.present)
            .field("step_weight_bytes", &self.step_weight_bytes())
            .finish_non_exhaustive()
    }
}

/// The weight view of a layer, checked against the shape the engine expects.
fn view<'a>(model: &'a Model, name: &'static str, rows: usize, cols: usize) -> Result<WeightView<'a>, EngineError> {
    let v = model.layer_index(name).and_then(|i| model.weight(i));
    match v {
        Some(v) if v.rows as usize == rows && v.cols as usize == cols => Ok(v),
        _ => Err(EngineError::Inconsistent { layer: name }),
    }
}

/// The biases of a layer, checked against their expected count.
fn bias<'a>(model: &'a Model, name: &'static str, len: usize) -> Result<&'a [f32], EngineError> {
    match model.layer(name) {
        Some(l) if l.bias.len() == len => Ok(&l.bias),
        _ => Err(EngineError::Inconsistent { layer: name }),
    }
}

/// `values` in a zeroed buffer of `len >= values.len()`.
fn padded_buf(values: &[f32], len: usize) -> Buf<f32> {
    let mut b = Buf::zeroed(len);
    b.as_mut_slice()[..values.len()].copy_from_slice(values);
    b
}

fn build(
    name: &'static str,
    rows: usize,
    cols: usize,
    (precision, kernel): (Precision, Kernel),
    get: impl Fn(usize, usize) -> f32,
) -> Result<Matrix, EngineError> {
    Matrix::build(rows, cols, precision, kernel, get).map_err(|(row, col, value)| EngineError::F16Overflow {
        layer: name,
        row,
        col,
        value,
    })
}

pub(crate) fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(a, b)| a * b).sum()
}

impl Engine {
    /// Loads a `.mmae` file's bytes (see [`Engine::from_model`]).
    pub fn load(bytes: &[u8], config: EngineConfig) -> Result<Self, EngineError> {
        let model = mmae_weights::from_bytes(bytes)?;
        Self::build(&model, config)
    }

    /// Reads and loads a `.mmae` file.
    #[cfg(feature = "std")]
    pub fn load_path(path: impl AsRef<std::path::Path>, config: EngineConfig) -> Result<Self, EngineError> {
        let model = mmae_weights::load_path(path)?;
        Self::build(&model, config)
    }

    /// Builds an engine for `model`: validates it, checks that `config.mode` fits its kind
    /// (ZCI and PGCI need an MMAE, SMAE an SMAE; frame-dropout models are either), lays out
    /// the weights the mode needs and allocates every buffer.
    pub fn from_model(model: &Model, config: EngineConfig) -> Result<Self, EngineError> {
        model.validate()?;
        Self::build(model, config)
    }

    fn build(model: &Model, config: EngineConfig) -> Result<Self, EngineError> {
        config.validate()?;
        let kernel = match config.kernel {
            KernelChoice::Portable => Kernel::Portable,
            KernelChoice::Auto => Kernel::best(),
            KernelChoice::Avx2 => Kernel::Avx2(crate::config::Avx2Cpu::detect().ok_or(EngineError::KernelUnavailable)?),
        };
        if model.kind != config.mode.model_kind() {
            return Err(EngineError::ModeMismatch { mode: config.mode, kind: model.kind });
        }
        if model.beams as usize != BEAMS || model.sequence_length as usize != FRAMES {
            return Err(EngineError::Sizes { beams: model.beams, sequence_length: model.sequence_length });
        }
        let Some((h1, c1, j)) = model.hidden_sizes() else {
            return Err(EngineError::Inconsistent { layer: LASER_ENCODER });
        };
        let (h1, c1, j) = (h1 as usize, c1 as usize, j as usize);
        let p = (config.precision, kernel);
        let newest = COMMAND_LEN - 2;

        let le = view(model, LASER_ENCODER, h1, LASER_LEN)?;
        let laser_encoder = build(LASER_ENCODER, h1, LASER_LEN, p, |r, c| le.get(r as u32, c as u32).unwrap_or(0.0))?;
        let laser_encoder_bias = Buf::from_slice(bias(model, LASER_ENCODER, h1)?);

        let joint_inputs = if model.kind == ModelKind::Mmae { h1 + c1 } else { h1 };
        let je = view(model, JOINT_ENCODER, j, joint_inputs)?;
        let get_je = |r: usize, c: usize| je.get(r as u32, c as u32).unwrap_or(0.0);
        let joint_bias = bias(model, JOINT_ENCODER, j)?;
        let joint_laser = build(JOINT_ENCODER, j, h1, p, get_je)?;
        let joint = match config.mode {
            Mode::Smae => Joint { laser: joint_laser, bias: Buf::from_slice(joint_bias), command: None },
            Mode::Zci => {
                // With all commands zero the command encoder outputs sigmoid(b_c): a constant,
                // whose contribution to the joint layer joins its bias.
                let cb = bias(model, COMMAND_ENCODER, c1)?;
                let mut folded = Buf::<f32>::zeroed(j);
                for (r, out) in folded.as_mut_slice().iter_mut().enumerate() {
                    *out = joint_bias[r] + (0..c1).map(|k| get_je(r, h1 + k) * math::sigmoid(cb[k])).sum::<f32>();
                }
                Joint { laser: joint_laser, bias: folded, command: None }
            }
            Mode::Pgci => {
                let ce = view(model, COMMAND_ENCODER, c1, COMMAND_LEN)?;
                let mut encoder = Buf::<f32>::zeroed(c1 * COMMAND_LEN);
                for (i, w) in encoder.as_mut_slice().iter_mut().enumerate() {
                    *w = ce.get((i / COMMAND_LEN) as u32, (i % COMMAND_LEN) as u32).unwrap_or(0.0);
                }
                let branch = CommandBranch {
                    joint: build(JOINT_ENCODER, j, c1, p, |r, c| get_je(r, h1 + c))?,
                    encoder,
                    encoder_bias: Buf::from_slice(bias(model, COMMAND_ENCODER, c1)?),
                    hidden: Buf::zeroed(padded(c1)),
                    joint_partial: Buf::zeroed(padded(j)),
                };
                Joint { laser: joint_laser, bias: Buf::from_slice(joint_bias), command: Some(branch) }
            }
        };

        let jd = view(model, JOINT_DECODER, h1 + c1, j)?;
        let jd_bias = bias(model, JOINT_DECODER, h1 + c1)?;
        // Only the rows that feed the command decoder are on the command path.
        let joint_decoder_command =
            build(JOINT_DECODER, c1, j, p, |r, c| jd.get((h1 + r) as u32, c as u32).unwrap_or(0.0))?;
        let joint_decoder_command_bias = Buf::from_slice(&jd_bias[h1..]);

        // Of the command decoder, only the two outputs of the newest command are needed.
        let cd = view(model, COMMAND_DECODER, COMMAND_LEN, c1)?;
        let cd_bias = bias(model, COMMAND_DECODER, COMMAND_LEN)?;
        let mut command_decoder = Buf::<f32>::zeroed(2 * c1 + 2);
        {
            let s = command_decoder.as_mut_slice();
            for o in 0..2 {
                for k in 0..c1 {
                    s[o * c1 + k] = cd.get((newest + o) as u32, k as u32).unwrap_or(0.0);
                }
                s[2 * c1 + o] = cd_bias[newest + o];
            }
        }

        let confidence = match config.confidence {
            None => None,
            Some(_) => {
                let joint_decoder = match model.kind {
                    ModelKind::Mmae => JointLaserDecoder::Tied,
                    ModelKind::Smae => JointLaserDecoder::Own(build(JOINT_DECODER, h1, j, p, |r, c| {
                        jd.get(r as u32, c as u32).unwrap_or(0.0)
                    })?),
                };
                Some(ConfidencePath {
                    joint_decoder,
                    joint_decoder_bias: padded_buf(&jd_bias[..h1], padded(h1)),
                    laser_bias: padded_buf(bias(model, LASER_DECODER, LASER_LEN)?, padded(LASER_LEN)),
                    hidden: Buf::zeroed(padded(h1)),
                    reconstruction: Buf::zeroed(padded(LASER_LEN)),
                })
            }
        };

        Ok(Self {
            config,
            kernel,
            frame_dropout: model.frame_dropout,
            sizes: (h1, c1, j),
            norm: model.normalisation,
            max_range_m: model.max_range_m,
            window: Window::new(),
            laser_encoder,
            laser_encoder_bias,
            joint,
            joint_decoder_command,
            joint_decoder_command_bias,
            command_decoder,
            confidence,
            h_laser: Buf::zeroed(padded(h1)),
            joint_out: Buf::zeroed(padded(j)),
            z_command: Buf::zeroed(padded(c1)),
        })
    }

    /// The configuration the engine was loaded with.
    pub fn config(&self) -> &EngineConfig {
        &self.config
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.config.mode
    }

    /// The kernel chosen at load.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Whether the model was fine-tuned with whole laser frames dropped.
    pub fn frame_dropout(&self) -> bool {
        self.frame_dropout
    }

    /// `(H1, C1, J)`: laser hidden, command hidden and joint sizes.
    pub fn hidden_sizes(&self) -> (usize, usize, usize) {
        self.sizes
    }

    /// The model's normalisation statistics.
    pub fn normalisation(&self) -> &Normalisation {
        &self.norm
    }

    /// The model's maximum range, metres: what it was trained with for "nothing in reach";
    /// [`push_scan`](Engine::push_scan) clamps every range to it.
    pub fn max_range_m(&self) -> f32 {
        self.max_range_m
    }

    /// Adds a scan as the newest frame (ranges in metres, beam 0 first).
    ///
    /// Ranges beyond the model's `max_range_m` are clamped to it, as in training. A negative,
    /// NaN or infinite range rejects the scan: the frame then enters as missing (see
    /// [`push_missing`](Engine::push_missing)) and the first bad beam is reported.
    pub fn push_scan(&mut self, ranges_m: &[f32; BEAMS]) -> Result<(), ScanError> {
        self.window.push_scan(&self.norm, self.max_range_m, ranges_m)
    }

    /// Adds a missing frame: it enters as zeros after normalisation, the value the network
    /// was trained with for missing data.
    pub fn push_missing(&mut self) {
        self.window.push_missing();
    }

    /// Forgets every frame and fed-back command, as after load.
    pub fn reset(&mut self) {
        self.window.reset();
    }

    /// The normalised laser window the next step sees, oldest frame first (905 values).
    pub fn laser_window(&self) -> &[f32] {
        &self.window.laser.as_slice()[..LASER_LEN]
    }

    /// The normalised command input the next step sees: in PGCI the generated commands of the
    /// four older frames and zero for the newest; all zeros in ZCI; in SMAE, which has no
    /// command input, zeros too.
    pub fn command_window(&self) -> [f32; COMMAND_LEN] {
        if self.config.mode == Mode::Pgci { self.window.command_input() } else { [0.0; COMMAND_LEN] }
    }

    /// Which frames of the window are real scans, oldest first.
    pub fn frames_present(&self) -> [bool; FRAMES] {
        self.window.present
    }

    /// Runs the network on the current window and returns the command for the motors.
    ///
    /// Only the command path is computed: laser encoder, joint encoder, the joint decoder rows
    /// of the command half and the two outputs of the newest command; the laser decoder runs
    /// only when the confidence measure is on.
    pub fn step(&mut self) -> Output {
        let k = self.kernel;
        let (h1, c1, j) = self.sizes;

        kernels::gemv(
            k,
            &self.laser_encoder,
            self.window.laser.as_slice(),
            self.laser_encoder_bias.as_slice(),
            self.h_laser.as_mut_slice(),
        );
        kernels::sigmoid(k, &mut self.h_laser.as_mut_slice()[..h1]);

        let joint = &mut self.joint;
        match &mut joint.command {
            None => kernels::gemv(
                k,
                &joint.laser,
                self.h_laser.as_slice(),
                joint.bias.as_slice(),
                self.joint_out.as_mut_slice(),
            ),
            Some(branch) => {
                let input = self.window.command_input();
                encode_commands(&branch.encoder, &branch.encoder_bias, &input, &mut branch.hidden.as_mut_slice()[..c1]);
                kernels::gemv(
                    k,
                    &branch.joint,
                    branch.hidden.as_slice(),
                    joint.bias.as_slice(),
                    branch.joint_partial.as_mut_slice(),
                );
                kernels::gemv(
                    k,
                    &joint.laser,
                    self.h_laser.as_slice(),
                    branch.joint_partial.as_slice(),
                    self.joint_out.as_mut_slice(),
                );
            }
        }
        kernels::sigmoid(k, &mut self.joint_out.as_mut_slice()[..j]);

        kernels::gemv(
            k,
            &self.joint_decoder_command,
            self.joint_out.as_slice(),
            self.joint_decoder_command_bias.as_slice(),
            self.z_command.as_mut_slice(),
        );
        kernels::sigmoid(k, &mut self.z_command.as_mut_slice()[..c1]);
        let (v, w) = decode_command(&self.command_decoder, &self.z_command.as_slice()[..c1]);

        let error = self.reconstruction_error();
        self.window.generated = Some(feedback(v, w));
        finish(&self.config, &self.norm, v, w, error)
    }

    /// Runs [`step`](Engine::step) as if the window slots flagged in `missing` (oldest first)
    /// held missing frames, and leaves the window as it was.
    ///
    /// This is the missing-frame experiment of Sergeant et al. (Table 4), in which the same
    /// slots of every window are empty. A stream of scans cannot lose frames that way, since a
    /// frame that arrives passes through every slot, so [`push_missing`](Engine::push_missing)
    /// cannot express it. The PGCI command feedback is kept. Allocates nothing: the masked
    /// frames wait on the stack.
    pub fn step_masked(&mut self, missing: [bool; FRAMES]) -> Output {
        let mut saved = [[0.0f32; BEAMS]; FRAMES];
        let present = self.window.present;
        let x = self.window.laser.as_mut_slice();
        for f in (0..FRAMES).filter(|&f| missing[f]) {
            let frame = &mut x[f * BEAMS..(f + 1) * BEAMS];
            saved[f].copy_from_slice(frame);
            frame.fill(0.0);
            self.window.present[f] = false;
        }
        let out = self.step();
        let x = self.window.laser.as_mut_slice();
        for f in (0..FRAMES).filter(|&f| missing[f]) {
            x[f * BEAMS..(f + 1) * BEAMS].copy_from_slice(&saved[f]);
        }
        self.window.present = present;
        out
    }

    /// The mean squared laser reconstruction error over the present frames; `None` if the
    /// measure is off, `Some(None)` if no frame is present.
    fn reconstruction_error(&mut self) -> Option<Option<f32>> {
        let k = self.kernel;
        let h1 = self.sizes.0;
        let path = self.confidence.as_mut()?;
        let frames = self.window.present.iter().filter(|p| **p).count();
        if frames == 0 {
            return Some(None);
        }
        match &path.joint_decoder {
            JointLaserDecoder::Tied => kernels::gemv_t(
                k,
                &self.joint.laser,
                self.joint_out.as_slice(),
                path.joint_decoder_bias.as_slice(),
                path.hidden.as_mut_slice(),
            ),
            JointLaserDecoder::Own(m) => kernels::gemv(
                k,
                m,
                self.joint_out.as_slice(),
                path.joint_decoder_bias.as_slice(),
                path.hidden.as_mut_slice(),
            ),
        }
        kernels::sigmoid(k, &mut path.hidden.as_mut_slice()[..h1]);
        kernels::gemv_t(
            k,
            &self.laser_encoder,
            path.hidden.as_slice(),
            path.laser_bias.as_slice(),
            path.reconstruction.as_mut_slice(),
        );
        Some(Some(reconstruction_mse(
            self.window.laser.as_slice(),
            path.reconstruction.as_slice(),
            &self.window.present,
        )))
    }

    /// Calls `f` with every block of weights one [`step`](Engine::step) reads, in the order it
    /// reads them (a block read twice is passed twice). With the sizes of the paper these are
    /// the bytes that bound the step's time.
    pub fn for_each_step_weight(&self, mut f: impl FnMut(&[u8])) {
        f(self.laser_encoder.bytes());
        f(self.laser_encoder_bias.as_bytes());
        if let Some(b) = &self.joint.command {
            f(b.encoder.as_bytes());
            f(b.encoder_bias.as_bytes());
            f(b.joint.bytes());
        }
        f(self.joint.bias.as_bytes());
        f(self.joint.laser.bytes());
        f(self.joint_decoder_command.bytes());
        f(self.joint_decoder_command_bias.as_bytes());
        f(self.command_decoder.as_bytes());
        if let Some(path) = &self.confidence {
            match &path.joint_decoder {
                JointLaserDecoder::Tied => f(self.joint.laser.bytes()),
                JointLaserDecoder::Own(m) => f(m.bytes()),
            }
            f(path.joint_decoder_bias.as_bytes());
            f(self.laser_encoder.bytes());
            f(path.laser_bias.as_bytes());
        }
    }

    /// Total bytes of [`for_each_step_weight`](Engine::for_each_step_weight).
    pub fn step_weight_bytes(&self) -> usize {
        let mut n = 0;
        self.for_each_step_weight(|b| n += b.len());
        n
    }
}

/// De-normalises, applies the confidence scaling, the sanity check and the limits.
pub(crate) fn finish(config: &EngineConfig, n: &Normalisation, v: f32, w: f32, error: Option<Option<f32>>) -> Output {
    let (gv, gw) = (v * n.linear_std + n.linear_mean, w * n.angular_std + n.angular_mean);
    let (confidence, low_confidence, scale) = match (error, &config.confidence) {
        (Some(Some(e)), Some(c)) => (Some(e), e.is_nan() || e > c.threshold, c.linear_scale(e)),
        (Some(None), Some(c)) => (None, true, c.min_linear_scale),
        _ => (None, false, 1.0),
    };
    let l = &config.limits;
    let sane = gv.is_finite() && gw.is_finite() && gv.abs() <= l.sanity_max_abs && gw.abs() <= l.sanity_max_abs;
    if !sane {
        return Output {
            linear_mps: 0.0,
            angular_rps: 0.0,
            generated_linear_mps: gv,
            generated_angular_rps: gw,
            confidence,
            low_confidence,
            clamped: true,
            rejected: true,
        };
    }
    let scaled = gv * scale;
    let linear = scaled.clamp(l.linear_min_mps, l.linear_max_mps);
    let angular = gw.clamp(-l.angular_max_rps, l.angular_max_rps);
    Output {
        linear_mps: linear,
        angular_rps: angular,
        generated_linear_mps: gv,
        generated_angular_rps: gw,
        confidence,
        low_confidence,
        clamped: linear != scaled || angular != gw,
        rejected: false,
    }
}

/// The newest command as fed back to PGCI: a broken output must not poison the next four
/// windows through the feedback.
pub(crate) fn feedback(v: f32, w: f32) -> [f32; 2] {
    if v.is_finite() && w.is_finite() { [v, w] } else { [0.0; 2] }
}

/// The command encoder of PGCI: `hidden[u] = sigmoid(b[u] + W[u] · input)` for `u < C1`.
pub(crate) fn encode_commands(encoder: &Buf<f32>, bias: &Buf<f32>, input: &[f32; COMMAND_LEN], hidden: &mut [f32]) {
    let (enc, enc_bias) = (encoder.as_slice(), bias.as_slice());
    for (u, h) in hidden.iter_mut().enumerate() {
        *h = math::sigmoid(enc_bias[u] + dot(&enc[u * COMMAND_LEN..(u + 1) * COMMAND_LEN], input));
    }
}

/// The two outputs of the newest command from the command decoder's rows (`2 × C1`, then two
/// biases) and the joint decoder's command half `z` (`C1` values).
pub(crate) fn decode_command(command_decoder: &Buf<f32>, z: &[f32]) -> (f32, f32) {
    let c1 = z.len();
    let cd = command_decoder.as_slice();
    (cd[2 * c1] + dot(&cd[..c1], z), cd[2 * c1 + 1] + dot(&cd[c1..2 * c1], z))
}

/// The mean squared difference of the window `x` and its reconstruction `y` over the present
/// frames; at least one must be present.
pub(crate) fn reconstruction_mse(x: &[f32], y: &[f32], present: &[bool; FRAMES]) -> f32 {
    let mut sum = 0.0f32;
    for f in (0..FRAMES).filter(|f| present[*f]) {
        let range = f * BEAMS..(f + 1) * BEAMS;
        sum += x[range.clone()].iter().zip(&y[range]).map(|(a, b)| (a - b) * (a - b)).sum::<f32>();
    }
    let frames = present.iter().filter(|p| **p).count();
    sum / (frames * BEAMS) as f32
}
