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
//! (see `kernels::gemm_rows`), and everything around the products (normalisation, command
//! feedback, masking, confidence, limits) is the same code, so each robot's [`Output`] is bit
//! for bit what its own [`Engine`] would give for the same history.
//!
//! On several cores, [`BatchEngine::step_parallel`] splits every product's rows (outputs)
//! into one part per thread of the caller's [`Parallel`]: each core streams its share of
//! the weights once for every window, so one pass over the weights serves the whole batch on
//! all cores. Every output is still accumulated on its own, so the split changes no bit.

use alloc::vec::Vec;

use mmae_weights::{Model, Normalisation};

use core::ops::Range;

use crate::buf::Buf;
use crate::config::{EngineConfig, Kernel, Mode};
use crate::engine::{
    BEAMS, COMMAND_LEN, Engine, FRAMES, JointLaserDecoder, LASER_LEN, Output, decode_command, encode_commands,
    feedback, finish, reconstruction_mse,
};
use crate::error::{EngineError, ScanError};
use crate::kernels::{self, Batch, BatchMut, LANES, Matrix, padded};
use crate::window::Window;

/// Windows stepped per pass over the weights. The activations of a block (up to about 5 KiB
/// a window per layer) must stay in L2 while the weights stream past, so longer lists are
/// stepped in blocks of this many.
const BLOCK: usize = 64;

/// Threads for the products of [`BatchEngine::step_parallel`]; the crate has none of its own,
/// so the caller brings its pool (rayon, scoped threads).
pub trait Parallel: Sync {
    /// How many parts each product is split into (at least 1).
    fn parts(&self) -> usize;

    /// Calls `work` once on every item, possibly on several threads at once, and returns
    /// when every call has returned.
    fn each<T: Send>(&self, items: &mut [T], work: &(dyn Fn(&mut T) + Sync));
}

/// Every product in one part, on the calling thread: [`BatchEngine::step`].
#[derive(Debug, Clone, Copy, Default)]
pub struct OneThread;

impl Parallel for OneThread {
    fn parts(&self) -> usize {
        1
    }

    fn each<T: Send>(&self, items: &mut [T], work: &(dyn Fn(&mut T) + Sync)) {
        items.iter_mut().for_each(work);
    }
}

/// One part of a split product: which part it is, and its outputs for every window.
struct Part {
    index: usize,
    parts: usize,
    /// Window `k`'s outputs of this part at `k * len`, `len` the part's share of the outputs.
    out: Vec<f32>,
}

/// Part `part` of `parts` of `0..total`, cut at multiples of `align`.
fn share(total: usize, part: usize, parts: usize, align: usize) -> Range<usize> {
    let units = total.div_ceil(align);
    let cut = |p: usize| (units * p / parts * align).min(total);
    cut(part)..cut(part + 1)
}

/// Rows of a part of a split `gemm`: a multiple of the AVX2 kernel's row tile.
const ROW_ALIGN: usize = 6;

/// One product of a step: `W x + bias` (the rows of `gemm`), or `Wᵀ x + bias` (the columns of
/// `gemm_t`).
#[derive(Clone, Copy)]
enum Product<'a> {
    Rows { m: &'a Matrix, bias: Batch<'a> },
    Columns { m: &'a Matrix, bias: &'a [f32] },
}

impl Product<'_> {
    /// How many outputs a window gets.
    fn outputs(&self) -> usize {
        match self {
            Product::Rows { m, .. } => m.rows,
            Product::Columns { m, .. } => m.stride,
        }
    }

    /// The outputs of part `part` of `parts`.
    fn share(&self, part: usize, parts: usize) -> Range<usize> {
        match self {
            Product::Rows { m, .. } => share(m.rows, part, parts, ROW_ALIGN),
            Product::Columns { m, .. } => {
                let c = share(m.stride / LANES, part, parts, 1);
                c.start * LANES..c.end * LANES
            }
        }
    }

    /// Outputs `range` (from [`Self::share`]) of windows `0..n` into `y`, window `k`'s at
    /// `k * y.stride`.
    fn compute(&self, kernel: Kernel, range: Range<usize>, n: usize, x: Batch<'_>, y: BatchMut<'_>) {
        match *self {
            Product::Rows { m, bias } => kernels::gemm_rows(kernel, m, range, n, x, bias, y),
            Product::Columns { m, bias } => {
                kernels::gemm_t_chunks(kernel, m, range.start / LANES..range.end / LANES, n, x, bias, y)
            }
        }
    }
}

/// `y = product(x)` for windows `0..n`, then, with `sigmoid = Some(len)`, `sigmoid` of each
/// window's first `len` outputs. With more than one part, each part computes its share of the
/// outputs (in `parts[p].out`) on `par`'s threads and the shares are copied into `y`.
#[allow(clippy::too_many_arguments)]
fn product<P: Parallel>(
    par: &P,
    parts: &mut [Part],
    kernel: Kernel,
    product: Product<'_>,
    n: usize,
    x: Batch<'_>,
    y: BatchMut<'_>,
    sigmoid: Option<usize>,
) {
    let activate = |out: &mut [f32], stride: usize, range: Range<usize>| {
        let Some(len) = sigmoid else { return };
        let end = range.end.min(len);
        if range.start < end {
            for k in 0..n {
                kernels::sigmoid(kernel, &mut out[k * stride..][..end - range.start]);
            }
        }
    };
    if parts.len() <= 1 {
        let stride = y.stride;
        product.compute(kernel, 0..product.outputs(), n, x, BatchMut { data: &mut *y.data, stride });
        activate(y.data, stride, 0..product.outputs());
        return;
    }
    par.each(parts, &|part: &mut Part| {
        let range = product.share(part.index, part.parts);
        let len = range.len();
        let out = &mut part.out[..n * len];
        product.compute(kernel, range.clone(), n, x, BatchMut { data: &mut *out, stride: len });
        activate(out, len, range);
    });
    for part in parts.iter() {
        let range = product.share(part.index, part.parts);
        let len = range.len();
        for k in 0..n {
            y.data[k * y.stride + range.start..][..len].copy_from_slice(&part.out[k * len..][..len]);
        }
    }
}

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
    /// The parts of a split product (none until a step is split).
    parts: Vec<Part>,
    /// Both MMAE modes: the list sorted PGCI robots first.
    sorted: Sorted,
}

/// A list of robots sorted PGCI first (see `BatchEngine::step_pgci_first`), kept between
/// steps so that a step allocates nothing once they have grown to the list's length.
#[derive(Default)]
struct Sorted {
    /// The places in the list, PGCI robots first.
    order: Vec<usize>,
    robots: Vec<usize>,
    masks: Vec<[bool; FRAMES]>,
    out: Vec<Output>,
}

/// Padded widths of the activations: `(laser window, H1, C1, J)`.
fn widths((h1, c1, j): (usize, usize, usize)) -> (usize, usize, usize, usize) {
    (padded(LASER_LEN), padded(h1), padded(c1), padded(j))
}

/// One vector for every window.
fn shared(b: &Buf<f32>) -> Batch<'_> {
    Batch { data: b.as_slice(), stride: 0 }
}

/// Outputs for every window, `stride` apart.
fn out_of(b: &mut Buf<f32>, stride: usize) -> BatchMut<'_> {
    BatchMut { data: b.as_mut_slice(), stride }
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
            parts: Vec::new(),
            sorted: Sorted::default(),
        }
    }

    /// `parts` parts (none for one), each with room for any product's share.
    fn split(&mut self, parts: usize, sizes: (usize, usize, usize)) {
        let parts = if parts <= 1 { 0 } else { parts };
        if self.parts.len() == parts {
            return;
        }
        let (pl, ph, pc, pj) = widths(sizes);
        let widest = pl.max(ph).max(pc).max(pj);
        // A part's share is at most its fraction of the outputs plus one alignment unit.
        let len = (widest.div_ceil(parts.max(1)) + LANES.max(ROW_ALIGN)).min(widest);
        self.parts =
            (0..parts).map(|index| Part { index, parts, out: alloc::vec![0.0; self.capacity * len] }).collect();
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
/// unless it lists a robot more than once and so needs more than `robots` windows, is the
/// first split into a new number of parts, or is the first to list so many robots in both
/// MMAE modes.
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
    /// The weights, laid out for the kernel; its own window is not used. PGCI's network when
    /// the engine runs both MMAE modes.
    net: Engine,
    /// Built by [`BatchEngine::from_model_mmae`]: ZCI's joint bias (the command branch's
    /// constant share folded in, as ZCI's own engine folds it), for the robots in ZCI.
    zci_bias: Option<Buf<f32>>,
    /// Each robot's mode.
    modes: Vec<Mode>,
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

    /// An MMAE engine whose robots each run ZCI or PGCI ([`set_mode`](Self::set_mode);
    /// `config.mode` at first): the two modes share every weight but the joint bias, so one
    /// pass over the weights serves the robots of both. Each robot's output is bit for bit
    /// its own [`Engine`]'s in its mode. Errors as [`BatchEngine::from_model`] in either mode.
    pub fn from_model_mmae(model: &Model, config: EngineConfig, robots: usize) -> Result<Self, EngineError> {
        if config.mode == Mode::Smae {
            return Err(EngineError::ModeMismatch { mode: config.mode, kind: model.kind });
        }
        let zci = Engine::from_model(model, EngineConfig { mode: Mode::Zci, ..config })?;
        let net = Engine::from_model(model, EngineConfig { mode: Mode::Pgci, ..config })?;
        let mut engine = Self::with_network(net, robots);
        engine.zci_bias = Some(zci.joint.bias);
        engine.modes.fill(config.mode);
        Ok(engine)
    }

    fn with_network(net: Engine, robots: usize) -> Self {
        let capacity = robots.clamp(1, BLOCK);
        let scratch = Scratch::new(capacity, net.sizes, net.joint.command.is_some(), net.confidence.is_some());
        let modes = alloc::vec![net.config.mode; robots];
        Self { net, zci_bias: None, modes, windows: (0..robots).map(|_| Window::new()).collect(), scratch }
    }

    /// How many robots (windows) the engine holds.
    pub fn robots(&self) -> usize {
        self.windows.len()
    }

    /// The configuration the engine was loaded with.
    pub fn config(&self) -> &EngineConfig {
        self.net.config()
    }

    /// The mode the engine was loaded with (see [`mode_of`](Self::mode_of) for each robot's).
    pub fn mode(&self) -> Mode {
        self.net.config.mode
    }

    /// The modes a robot can run: both MMAE modes for [`BatchEngine::from_model_mmae`], else
    /// the engine's one mode.
    pub fn modes(&self) -> &'static [Mode] {
        match (self.zci_bias.is_some(), self.net.config.mode) {
            (true, _) => &[Mode::Zci, Mode::Pgci],
            (false, Mode::Zci) => &[Mode::Zci],
            (false, Mode::Pgci) => &[Mode::Pgci],
            (false, Mode::Smae) => &[Mode::Smae],
        }
    }

    /// `robot`'s mode. Panics if `robot >= robots()`.
    pub fn mode_of(&self, robot: usize) -> Mode {
        self.window(robot);
        self.modes[robot]
    }

    /// Sets `robot`'s mode from its next step; its window stays as it is (reset it for a new
    /// trial). Panics if `robot >= robots()` or the engine does not run `mode` (see
    /// [`modes`](Self::modes)).
    pub fn set_mode(&mut self, robot: usize, mode: Mode) {
        self.window(robot);
        assert!(self.modes().contains(&mode), "the engine runs {:?}, not {}", self.modes(), mode.name());
        self.modes[robot] = mode;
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
        if self.modes[robot] == Mode::Pgci { w.command_input() } else { [0.0; COMMAND_LEN] }
    }

    /// Steps the listed robots together; `out[i]` is robot `robots[i]`'s [`Output`], bit for
    /// bit what [`Engine::step`] gives for the same history, and each robot's PGCI feedback
    /// advances as there. Any subset in any order; a robot listed twice is stepped twice, as
    /// two calls of `Engine::step` (same output).
    ///
    /// Panics if `out.len() != robots.len()` or a robot is out of range.
    pub fn step(&mut self, robots: &[usize], out: &mut [Output]) {
        self.step_lists(&OneThread, robots, None, out);
    }

    /// [`Engine::step_masked`] for each listed robot: `missing[i]` (oldest frame first)
    /// empties those slots of robot `robots[i]`'s window for this step only.
    ///
    /// Panics if `missing.len()` or `out.len()` differs from `robots.len()`, or a robot is out
    /// of range.
    pub fn step_masked(&mut self, robots: &[usize], missing: &[[bool; FRAMES]], out: &mut [Output]) {
        assert_eq!(missing.len(), robots.len(), "step_masked: one mask per listed robot");
        self.step_lists(&OneThread, robots, Some(missing), out);
    }

    /// [`step`](Self::step) with every product split into `par.parts()` shares of its
    /// outputs, computed on `par`'s threads: the same outputs, bit for bit, with each core
    /// reading only its share of the weights. The first step with a new number of parts
    /// allocates the parts' buffers.
    pub fn step_parallel<P: Parallel>(&mut self, par: &P, robots: &[usize], out: &mut [Output]) {
        self.step_lists(par, robots, None, out);
    }

    /// [`step_masked`](Self::step_masked) split as [`step_parallel`](Self::step_parallel).
    pub fn step_masked_parallel<P: Parallel>(
        &mut self,
        par: &P,
        robots: &[usize],
        missing: &[[bool; FRAMES]],
        out: &mut [Output],
    ) {
        assert_eq!(missing.len(), robots.len(), "step_masked: one mask per listed robot");
        self.step_lists(par, robots, Some(missing), out);
    }

    fn step_lists<P: Parallel>(
        &mut self,
        par: &P,
        robots: &[usize],
        missing: Option<&[[bool; FRAMES]]>,
        out: &mut [Output],
    ) {
        assert_eq!(out.len(), robots.len(), "step: one output per listed robot");
        let n = self.windows.len();
        if let Some(&r) = robots.iter().find(|&&r| r >= n) {
            panic!("robot {r} out of range: the engine has {n} robots");
        }
        let zci = |r: &usize| self.modes[*r] == Mode::Zci;
        if self.zci_bias.is_some() && robots.iter().any(zci) && !robots.iter().all(zci) {
            return self.step_pgci_first(par, robots, missing, out);
        }
        for start in (0..robots.len()).step_by(BLOCK) {
            let end = (start + BLOCK).min(robots.len());
            self.step_block(par, &robots[start..end], missing.map(|m| &m[start..end]), &mut out[start..end]);
        }
    }

    /// Steps a list of robots in both MMAE modes with the PGCI robots first, so that each
    /// block's command branch runs over its PGCI robots alone; the outputs go back to the
    /// list's order.
    fn step_pgci_first<P: Parallel>(
        &mut self,
        par: &P,
        robots: &[usize],
        missing: Option<&[[bool; FRAMES]]>,
        out: &mut [Output],
    ) {
        let mut sorted = core::mem::take(&mut self.scratch.sorted);
        sorted.order.clear();
        sorted.order.extend((0..robots.len()).filter(|&i| self.modes[robots[i]] == Mode::Pgci));
        sorted.order.extend((0..robots.len()).filter(|&i| self.modes[robots[i]] == Mode::Zci));
        let Sorted { order, robots: listed, masks, out: stepped } = &mut sorted;
        listed.clear();
        listed.extend(order.iter().map(|&i| robots[i]));
        masks.clear();
        if let Some(m) = missing {
            masks.extend(order.iter().map(|&i| m[i]));
        }
        stepped.clear();
        stepped.resize(robots.len(), Output::default());
        for start in (0..listed.len()).step_by(BLOCK) {
            let end = (start + BLOCK).min(listed.len());
            let masks = missing.map(|_| &masks[start..end]);
            self.step_block(par, &listed[start..end], masks, &mut stepped[start..end]);
        }
        for (&i, o) in order.iter().zip(stepped.iter()) {
            out[i] = *o;
        }
        self.scratch.sorted = sorted;
    }

    /// Steps at most [`BLOCK`] robots.
    fn step_block<P: Parallel>(
        &mut self,
        par: &P,
        robots: &[usize],
        missing: Option<&[[bool; FRAMES]]>,
        out: &mut [Output],
    ) {
        let n = robots.len();
        let net = &self.net;
        if n > self.scratch.capacity {
            self.scratch = Scratch::new(n, net.sizes, net.joint.command.is_some(), net.confidence.is_some());
        }
        let s = &mut self.scratch;
        s.split(par.parts(), net.sizes);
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

        let parts = &mut s.parts;
        let laser_encoder = Product::Rows { m: &net.laser_encoder, bias: shared(&net.laser_encoder_bias) };
        product(par, parts, k, laser_encoder, n, rows(&s.laser, pl), out_of(&mut s.h_laser, ph), Some(h1));

        let joint_laser = |bias| Product::Rows { m: &net.joint.laser, bias };
        let zci = |r: usize| self.modes[r] == Mode::Zci;
        match (&net.joint.command, &self.zci_bias) {
            (None, _) => {
                let joint = joint_laser(shared(&net.joint.bias));
                product(par, parts, k, joint, n, rows(&s.h_laser, ph), out_of(&mut s.joint_out, pj), Some(j));
            }
            // Every robot in ZCI: no command branch, as in ZCI's own engine.
            (Some(_), Some(zci_bias)) if robots.iter().all(|&r| zci(r)) => {
                let joint = joint_laser(shared(zci_bias));
                product(par, parts, k, joint, n, rows(&s.h_laser, ph), out_of(&mut s.joint_out, pj), Some(j));
            }
            (Some(branch), zci_bias) => {
                // The PGCI robots come first (`step_pgci_first`); the command branch runs over them.
                let pgci = robots.iter().take_while(|&&r| !zci(r)).count();
                for (i, &r) in robots[..pgci].iter().enumerate() {
                    let input = self.windows[r].command_input();
                    let hidden = &mut s.command_hidden.as_mut_slice()[i * pc..i * pc + c1];
                    encode_commands(&branch.encoder, &branch.encoder_bias, &input, hidden);
                }
                let command = Product::Rows { m: &branch.joint, bias: shared(&net.joint.bias) };
                let partial = out_of(&mut s.joint_partial, pj);
                product(par, parts, k, command, pgci, rows(&s.command_hidden, pc), partial, None);
                // A robot in ZCI takes its folded bias where PGCI takes the command branch's
                // share: the joint product adds either after its sum, so the bits are ZCI's.
                if let Some(zci_bias) = zci_bias {
                    for i in pgci..n {
                        s.joint_partial.as_mut_slice()[i * pj..i * pj + j].copy_from_slice(&zci_bias.as_slice()[..j]);
                    }
                }
                let joint = joint_laser(rows(&s.joint_partial, pj));
                product(par, parts, k, joint, n, rows(&s.h_laser, ph), out_of(&mut s.joint_out, pj), Some(j));
            }
        }

        let decoder = Product::Rows { m: &net.joint_decoder_command, bias: shared(&net.joint_decoder_command_bias) };
        product(par, parts, k, decoder, n, rows(&s.joint_out, pj), out_of(&mut s.z_command, pc), Some(c1));

        if let Some(path) = &net.confidence {
            let joint_decoder = match &path.joint_decoder {
                JointLaserDecoder::Tied => {
                    Product::Columns { m: &net.joint.laser, bias: path.joint_decoder_bias.as_slice() }
                }
                JointLaserDecoder::Own(m) => Product::Rows { m, bias: shared(&path.joint_decoder_bias) },
            };
            let hidden = out_of(&mut s.decoder_hidden, ph);
            product(par, parts, k, joint_decoder, n, rows(&s.joint_out, pj), hidden, Some(h1));
            let laser_decoder = Product::Columns { m: &net.laser_encoder, bias: path.laser_bias.as_slice() };
            let reconstruction = out_of(&mut s.reconstruction, pl);
            product(par, parts, k, laser_decoder, n, rows(&s.decoder_hidden, ph), reconstruction, None);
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
