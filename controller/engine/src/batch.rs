//! The batched engine: many robots' windows stepped in one pass over the weights.
//!
//! A closed-loop evaluation steps one network per trial. Stepped one by one, every trial
//! streams all the weights (8-16 MB) from memory per tick, so the step is memory-bound.
//! [`BatchEngine`] keeps the weights once (laid out exactly as [`Engine`] lays them out) and
//! one [`Window`] per robot, and steps a list of robots together: each chunk of weights is
//! loaded once for a tile of windows and applied to all of them, which makes the step
//! compute-bound.
//!
//! Every output is accumulated in the same order as the single-window kernel accumulates it
//! (see `kernels::gemm`), and everything around the products (normalisation, command
//! feedback, masking, confidence, limits) is the same code, so each robot's [`Output`] is bit
//! for bit what its own [`Engine`] would give for the same history.

use alloc::vec::Vec;

use mmae_weights::{Model, Normalisation};

use crate::buf::Buf;
use crate::config::{EngineConfig, Kernel, Mode};
use crate::engine::{
    BEAMS, COMMAND_LEN, Engine, FRAMES, JointLaserDecoder, LASER_LEN, Output, decode_command, encode_commands,
    feedback, finish, reconstruction_mse,
};
use crate::error::{EngineError, ScanError};
use crate::kernels::{self, Batch, BatchMut, padded};
use crate::window::Window;

/// Windows stepped per pass over the weights. The activations of a block (up to about 5 KiB
/// a window per layer) must stay in L2 while the weights stream past, so longer lists are
/// stepped in blocks of this many.
const BLOCK: usize = 64;

/// The activations of one block of windows, each window padded like [`Engine`]'s buffers
/// so that their padding stays zero.
struct Scratch {
    /// Windows the buffers hold.
    capacity: usize,
    /// The gathered laser windows, masked for `step_masked`.
    laser: Buf<f32>,
    /// Which frames of each gathered window are present after masking.
    present: Vec<[bool; FRAMES]>,
    /// The laser encoder's output.
    h_laser: Buf<f32>,
    /// PGCI: the command encoder's output.
    command_hidden: Buf<f32>,
    /// PGCI: the joint bias plus the command branch's share.
    joint_partial: Buf<f32>,
    joint_out: Buf<f32>,
    z_command: Buf<f32>,
    /// Confidence: the joint decoder's laser half.
    decoder_hidden: Buf<f32>,
    /// Confidence: the reconstructed laser windows.
    reconstruction: Buf<f32>,
}

/// Padded widths of the activations: `(laser window, H1, C1, J)`.
fn widths((h1, c1, j): (usize, usize, usize)) -> (usize, usize, usize, usize) {
    (padded(LASER_LEN), padded(h1), padded(c1), padded(j))
}

/// One vector for every window.
fn shared(b: &Buf<f32>) -> Batch<'_> {
    Batch { data: b.as_slice(), stride: 0 }
}

/// A vector per window, `stride` apart.
fn rows(b: &Buf<f32>, stride: usize) -> Batch<'_> {
    Batch { data: b.as_slice(), stride }
}

impl Scratch {
    fn new(capacity: usize, sizes: (usize, usize, usize), pgci: bool, confidence: bool) -> Self {
        let (pl, ph, pc, pj) = widths(sizes);
        let only = |on: bool, len: usize| Buf::zeroed(if on { capacity * len } else { 0 });
        Self {
            capacity,
            laser: Buf::zeroed(capacity * pl),
            present: alloc::vec![[false; FRAMES]; capacity],
            h_laser: Buf::zeroed(capacity * ph),
            command_hidden: only(pgci, pc),
            joint_partial: only(pgci, pj),
            joint_out: Buf::zeroed(capacity * pj),
            z_command: Buf::zeroed(capacity * pc),
            decoder_hidden: only(confidence, ph),
            reconstruction: only(confidence, pl),
        }
    }
}

/// One network, many robots: the weights once, a window per robot, and a step that serves a
/// whole list of robots with one pass over the weights.
///
/// Each robot behaves exactly as its own [`Engine`] loaded with the same model and
/// configuration: [`push_scan`](Self::push_scan), [`push_missing`](Self::push_missing) and
/// [`reset`](Self::reset) act on that robot's window, and [`step`](Self::step) gives every
/// listed robot the [`Output`] its `Engine::step` would give, bit for bit, in every mode,
/// precision and kernel, PGCI's fed-back commands included.
///
/// Buffers are allocated at load for a block of up to 64 windows; a step allocates nothing
/// unless it lists a robot more than once and so needs more than `robots` windows.
///
/// ```
/// use mmae_engine::{BatchEngine, BEAMS, Engine, EngineConfig, Mode, Output};
/// use mmae_weights::{Model, ModelKind};
///
/// let model = Model::random(ModelKind::Mmae, false, (64, 8, 32), 1);
/// let config = EngineConfig::new(Mode::Pgci);
/// let mut batch = BatchEngine::from_model(&model, config, 3)?;
/// let mut single = Engine::from_model(&model, config)?;
///
/// let scan = [1.5f32; BEAMS];
/// let mut out = [Output::default(); 3];
/// for _ in 0..6 {
///     for robot in 0..3 {
///         batch.push_scan(robot, &scan)?;
///     }
///     single.push_scan(&scan)?;
///     batch.step(&[0, 1, 2], &mut out);
///     let expected = single.step();
///     assert!(out.iter().all(|o| o.linear_mps.to_bits() == expected.linear_mps.to_bits()));
/// }
/// # Ok::<(), Box<dyn core::error::Error>>(())
/// ```
pub struct BatchEngine {
    /// The weights, laid out for the kernel; its own window is not used.
    net: Engine,
    windows: Vec<Window>,
    scratch: Scratch,
}

impl core::fmt::Debug for BatchEngine {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("BatchEngine")
            .field("robots", &self.windows.len())
            .field("network", &self.net)
            .finish_non_exhaustive()
    }
}

impl BatchEngine {
    /// Builds the network as [`Engine::from_model`] does (same checks, same errors) with
    /// `robots` empty windows.
    pub fn from_model(model: &Model, config: EngineConfig, robots: usize) -> Result<Self, EngineError> {
        Ok(Self::with_network(Engine::from_model(model, config)?, robots))
    }

    /// Loads a `.mmae` file's bytes (see [`BatchEngine::from_model`]).
    pub fn load(bytes: &[u8], config: EngineConfig, robots: usize) -> Result<Self, EngineError> {
        Ok(Self::with_network(Engine::load(bytes, config)?, robots))
    }

    fn with_network(net: Engine, robots: usize) -> Self {
        let capacity = robots.clamp(1, BLOCK);
        let scratch = Scratch::new(capacity, net.sizes, net.joint.command.is_some(), net.confidence.is_some());
        Self { net, windows: (0..robots).map(|_| Window::new()).collect(), scratch }
    }

    /// How many robots (windows) the engine holds.
    pub fn robots(&self) -> usize {
        self.windows.len()
    }

    /// The configuration the engine was loaded with.
    pub fn config(&self) -> &EngineConfig {
        self.net.config()
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.net.mode()
    }

    /// The kernel chosen at load.
    pub fn kernel(&self) -> Kernel {
        self.net.kernel()
    }

    /// Whether the model was fine-tuned with whole laser frames dropped.
    pub fn frame_dropout(&self) -> bool {
        self.net.frame_dropout()
    }

    /// `(H1, C1, J)`: laser hidden, command hidden and joint sizes.
    pub fn hidden_sizes(&self) -> (usize, usize, usize) {
        self.net.hidden_sizes()
    }

    /// The model's normalisation statistics.
    pub fn normalisation(&self) -> &Normalisation {
        self.net.normalisation()
    }

    /// The model's maximum range, metres (see [`Engine::max_range_m`]).
    pub fn max_range_m(&self) -> f32 {
        self.net.max_range_m()
    }

    fn window(&self, robot: usize) -> &Window {
        let robots = self.windows.len();
        self.windows.get(robot).unwrap_or_else(|| panic!("robot {robot} out of range: the engine has {robots} robots"))
    }

    fn window_mut(&mut self, robot: usize) -> &mut Window {
        let robots = self.windows.len();
        self.windows
            .get_mut(robot)
            .unwrap_or_else(|| panic!("robot {robot} out of range: the engine has {robots} robots"))
    }

    /// [`Engine::push_scan`] for `robot`'s window. Panics if `robot >= robots()`.
    pub fn push_scan(&mut self, robot: usize, ranges_m: &[f32; BEAMS]) -> Result<(), ScanError> {
        let (norm, max) = (self.net.norm, self.net.max_range_m);
        self.window_mut(robot).push_scan(&norm, max, ranges_m)
    }

    /// [`Engine::push_missing`] for `robot`'s window. Panics if `robot >= robots()`.
    pub fn push_missing(&mut self, robot: usize) {
        self.window_mut(robot).push_missing();
    }

    /// [`Engine::reset`] for `robot`'s window. Panics if `robot >= robots()`.
    pub fn reset(&mut self, robot: usize) {
        self.window_mut(robot).reset();
    }

    /// [`Engine::laser_window`] of `robot`.
    pub fn laser_window(&self, robot: usize) -> &[f32] {
        &self.window(robot).laser.as_slice()[..LASER_LEN]
    }

    /// [`Engine::frames_present`] of `robot`.
    pub fn frames_present(&self, robot: usize) -> [bool; FRAMES] {
        self.window(robot).present
    }

    /// [`Engine::command_window`] of `robot`.
    pub fn command_window(&self, robot: usize) -> [f32; COMMAND_LEN] {
        let w = self.window(robot);
        if self.net.config.mode == Mode::Pgci { w.command_input() } else { [0.0; COMMAND_LEN] }
    }

    /// Steps the listed robots together; `out[i]` is robot `robots[i]`'s [`Output`], bit for
    /// bit what [`Engine::step`] gives for the same history, and each robot's PGCI feedback
    /// advances as there. Any subset in any order; a robot listed twice is stepped twice, as
    /// two calls of `Engine::step` (same output).
    ///
    /// Panics if `out.len() != robots.len()` or a robot is out of range.
    pub fn step(&mut self, robots: &[usize], out: &mut [Output]) {
        self.step_lists(robots, None, out);
    }

    /// [`Engine::step_masked`] for each listed robot: `missing[i]` (oldest frame first)
    /// empties those slots of robot `robots[i]`'s window for this step only.
    ///
    /// Panics if `missing.len()` or `out.len()` differs from `robots.len()`, or a robot is out
    /// of range.
    pub fn step_masked(&mut self, robots: &[usize], missing: &[[bool; FRAMES]], out: &mut [Output]) {
        assert_eq!(missing.len(), robots.len(), "step_masked: one mask per listed robot");
        self.step_lists(robots, Some(missing), out);
    }

    fn step_lists(&mut self, robots: &[usize], missing: Option<&[[bool; FRAMES]]>, out: &mut [Output]) {
        assert_eq!(out.len(), robots.len(), "step: one output per listed robot");
        let n = self.windows.len();
        if let Some(&r) = robots.iter().find(|&&r| r >= n) {
            panic!("robot {r} out of range: the engine has {n} robots");
        }
        for start in (0..robots.len()).step_by(BLOCK) {
            let end = (start + BLOCK).min(robots.len());
            self.step_block(&robots[start..end], missing.map(|m| &m[start..end]), &mut out[start..end]);
        }
    }

    /// Steps at most [`BLOCK`] robots.
    fn step_block(&mut self, robots: &[usize], missing: Option<&[[bool; FRAMES]]>, out: &mut [Output]) {
        let n = robots.len();
        let net = &self.net;
        if n > self.scratch.capacity {
            self.scratch = Scratch::new(n, net.sizes, net.joint.command.is_some(), net.confidence.is_some());
        }
        let s = &mut self.scratch;
        let k = net.kernel;
        let (h1, c1, j) = net.sizes;
        let (pl, ph, pc, pj) = widths(net.sizes);

        // Gather the windows (and mask them as `Engine::step_masked` does).
        for (i, &r) in robots.iter().enumerate() {
            let w = &self.windows[r];
            let x = &mut s.laser.as_mut_slice()[i * pl..(i + 1) * pl];
            x.copy_from_slice(w.laser.as_slice());
            s.present[i] = w.present;
            if let Some(m) = missing {
                for f in (0..FRAMES).filter(|&f| m[i][f]) {
                    x[f * BEAMS..(f + 1) * BEAMS].fill(0.0);
                    s.present[i][f] = false;
                }
            }
        }

        let sigmoid_each = |buf: &mut Buf<f32>, width: usize, len: usize| {
            for i in 0..n {
                kernels::sigmoid(k, &mut buf.as_mut_slice()[i * width..i * width + len]);
            }
        };

        kernels::gemm(
            k,
            &net.laser_encoder,
            n,
            rows(&s.laser, pl),
            shared(&net.laser_encoder_bias),
            BatchMut { data: s.h_laser.as_mut_slice(), stride: ph },
        );
        sigmoid_each(&mut s.h_laser, ph, h1);

        match &net.joint.command {
            None => kernels::gemm(
                k,
                &net.joint.laser,
                n,
                rows(&s.h_laser, ph),
                shared(&net.joint.bias),
                BatchMut { data: s.joint_out.as_mut_slice(), stride: pj },
            ),
            Some(branch) => {
                for (i, &r) in robots.iter().enumerate() {
                    let input = self.windows[r].command_input();
                    let hidden = &mut s.command_hidden.as_mut_slice()[i * pc..i * pc + c1];
                    encode_commands(&branch.encoder, &branch.encoder_bias, &input, hidden);
                }
                kernels::gemm(
                    k,
                    &branch.joint,
                    n,
                    rows(&s.command_hidden, pc),
                    shared(&net.joint.bias),
                    BatchMut { data: s.joint_partial.as_mut_slice(), stride: pj },
                );
                kernels::gemm(
                    k,
                    &net.joint.laser,
                    n,
                    rows(&s.h_laser, ph),
                    rows(&s.joint_partial, pj),
                    BatchMut { data: s.joint_out.as_mut_slice(), stride: pj },
                );
            }
        }
        sigmoid_each(&mut s.joint_out, pj, j);

        kernels::gemm(
            k,
            &net.joint_decoder_command,
            n,
            rows(&s.joint_out, pj),
            shared(&net.joint_decoder_command_bias),
            BatchMut { data: s.z_command.as_mut_slice(), stride: pc },
        );
        sigmoid_each(&mut s.z_command, pc, c1);

        if let Some(path) = &net.confidence {
            let hidden = BatchMut { data: s.decoder_hidden.as_mut_slice(), stride: ph };
            match &path.joint_decoder {
                JointLaserDecoder::Tied => kernels::gemm_t(
                    k,
                    &net.joint.laser,
                    n,
                    rows(&s.joint_out, pj),
                    path.joint_decoder_bias.as_slice(),
                    hidden,
                ),
                JointLaserDecoder::Own(m) => {
                    kernels::gemm(k, m, n, rows(&s.joint_out, pj), shared(&path.joint_decoder_bias), hidden)
                }
            }
            sigmoid_each(&mut s.decoder_hidden, ph, h1);
            kernels::gemm_t(
                k,
                &net.laser_encoder,
                n,
                rows(&s.decoder_hidden, ph),
                path.laser_bias.as_slice(),
                BatchMut { data: s.reconstruction.as_mut_slice(), stride: pl },
            );
        }

        for (i, (&r, out)) in robots.iter().zip(out.iter_mut()).enumerate() {
            let (v, w) = decode_command(&net.command_decoder, &s.z_command.as_slice()[i * pc..i * pc + c1]);
            let error = net.confidence.as_ref().map(|_| {
                let present = &s.present[i];
                present.iter().any(|p| *p).then(|| {
                    let x = &s.laser.as_slice()[i * pl..(i + 1) * pl];
                    let y = &s.reconstruction.as_slice()[i * pl..(i + 1) * pl];
                    reconstruction_mse(x, y, present)
                })
            });
            self.windows[r].generated = Some(feedback(v, w));
            *out = finish(&net.config, &net.norm, v, w, error);
        }
    }
}
