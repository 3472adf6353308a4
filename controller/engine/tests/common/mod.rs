//! Shared helpers: models at the paper's sizes, corridor-like scans and the training crate's
//! forward pass as the reference.
#![allow(dead_code)]

use mmae_engine::{BEAMS, FRAMES, LASER_LEN};
use mmae_train::autoencoder::{Activations, Autoencoder};
use mmae_train::data::Normalise;
use mmae_train::export::from_model;
use mmae_train::matrix::Mat;
use mmae_weights::{Model, ModelKind, Normalisation};

/// `(H1, C1, J)` of the paper: 905 -> 1358, 10 -> 30, 1388 -> 2082.
pub const PAPER: (u32, u32, u32) = (1358, 30, 2082);

pub fn paper_model(kind: ModelKind, seed: u64) -> Model {
    Model::random(kind, false, PAPER, seed)
}

/// The trained model the project ships for `kind`: `mmae.mmae` or `smae.mmae` in
/// `weights/shipped/` (the paper's recipe, `weights/paper-recipe/`, is not what ships).
pub fn shipped_model(kind: ModelKind) -> (String, Model) {
    let name = if kind == ModelKind::Mmae { "mmae.mmae" } else { "smae.mmae" };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights/shipped").join(name);
    let model = mmae_weights::load_path(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (path.display().to_string(), model)
}

/// A random model at the paper's sizes, and the shipped one.
pub fn models(kind: ModelKind, seed: u64) -> Vec<(String, Model)> {
    vec![("random".to_string(), paper_model(kind, seed)), shipped_model(kind)]
}

/// xorshift64*: deterministic and dependency-free.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }
}

/// A scan from inside a 2 m wide corridor: lateral offset `y` (m), heading `theta` (rad).
pub fn corridor_scan(y: f32, theta: f32, rng: &mut Rng) -> [f32; BEAMS] {
    let mut s = [10.0f32; BEAMS];
    for (i, r) in s.iter_mut().enumerate() {
        let phi = theta + (i as f32 - 90.0).to_radians();
        let sin = phi.sin();
        let d = if sin > 1e-6 {
            (1.0 - y) / sin
        } else if sin < -1e-6 {
            (-1.0 - y) / sin
        } else {
            10.0
        };
        *r = (d + rng.range(-0.01, 0.01)).clamp(0.02, 10.0);
    }
    s
}

/// A drive down the corridor: `n` frames, each missing with probability `p_missing`.
pub fn drive(n: usize, p_missing: f32, seed: u64) -> Vec<Option<[f32; BEAMS]>> {
    let mut rng = Rng(seed | 1);
    let (mut y, mut theta) = (0.0f32, 0.0f32);
    (0..n)
        .map(|_| {
            y = (y + rng.range(-0.05, 0.05)).clamp(-0.8, 0.8);
            theta = (theta + rng.range(-0.08, 0.08)).clamp(-0.6, 0.6);
            let scan = corridor_scan(y, theta, &mut rng);
            (rng.unit() >= p_missing).then_some(scan)
        })
        .collect()
}

/// The reference: the training crate's own forward pass on the weights file's model.
pub struct Reference {
    pub ae: Autoencoder,
    pub norm: Normalisation,
    pub max_range_m: f32,
}

/// What the reference produced for one window.
#[derive(Debug, Clone, Copy)]
pub struct RefOut {
    /// Newest generated command, normalised.
    pub command: [f32; 2],
    /// Mean squared laser reconstruction error over the frames present.
    pub error: Option<f32>,
}

impl Reference {
    pub fn new(model: &Model) -> Self {
        Self { ae: from_model(model).expect("imports"), norm: model.normalisation, max_range_m: model.max_range_m }
    }

    /// Normalised windows of a frame sequence as the engine builds them: one per pushed frame,
    /// zeros for missing frames and for slots before the first push.
    pub fn windows(&self, frames: &[Option<[f32; BEAMS]>]) -> Vec<(Vec<f32>, [bool; FRAMES])> {
        let mut laser = vec![0.0f32; LASER_LEN];
        let mut present = [false; FRAMES];
        frames
            .iter()
            .map(|f| {
                laser.copy_within(BEAMS.., 0);
                present.copy_within(1.., 0);
                let newest = &mut laser[LASER_LEN - BEAMS..];
                match f {
                    Some(s) => {
                        for (z, r) in newest.iter_mut().zip(s) {
                            *z = self.norm.laser(r.min(self.max_range_m));
                        }
                        present[FRAMES - 1] = true;
                    }
                    None => {
                        newest.fill(0.0);
                        present[FRAMES - 1] = false;
                    }
                }
                (laser.clone(), present)
            })
            .collect()
    }

    fn error(laser_in: &[f32], laser_out: &[f32], present: &[bool; FRAMES]) -> Option<f32> {
        let n = present.iter().filter(|p| **p).count();
        if n == 0 {
            return None;
        }
        let mut sum = 0.0f64;
        for f in (0..FRAMES).filter(|f| present[*f]) {
            for b in f * BEAMS..(f + 1) * BEAMS {
                sum += ((laser_in[b] - laser_out[b]) as f64).powi(2);
            }
        }
        Some((sum / (n * BEAMS) as f64) as f32)
    }

    /// ZCI or SMAE over a sequence (one batch, commands zero), as `offline::evaluate` runs it.
    pub fn run_batch(&self, frames: &[Option<[f32; BEAMS]>]) -> Vec<RefOut> {
        let w = self.windows(frames);
        let data: Vec<f32> = w.iter().flat_map(|(l, _)| l.iter().copied()).collect();
        let laser = Mat::from_vec(w.len(), LASER_LEN, data);
        let mut act = Activations::default();
        self.ae.forward(&laser, &Mat::zeros(w.len(), 10), &mut act, 1);
        (0..w.len())
            .map(|r| {
                let c = act.command.row(r);
                RefOut { command: [c[8], c[9]], error: Self::error(&w[r].0, act.laser.row(r), &w[r].1) }
            })
            .collect()
    }

    /// PGCI over a sequence: the four older command slots hold the reference's own generated
    /// commands of the previous four windows (zero before the first), as `offline::evaluate`.
    pub fn run_pgci(&self, frames: &[Option<[f32; BEAMS]>]) -> Vec<RefOut> {
        let w = self.windows(frames);
        let mut out: Vec<RefOut> = Vec::with_capacity(w.len());
        let mut act = Activations::default();
        let mut command = Mat::zeros(1, 10);
        for (r, (laser_in, present)) in w.iter().enumerate() {
            for k in 0..FRAMES - 1 {
                let age = FRAMES - 1 - k;
                let c = if r >= age { out[r - age].command } else { [0.0, 0.0] };
                command.data[2 * k..2 * k + 2].copy_from_slice(&c);
            }
            command.data[8] = 0.0;
            command.data[9] = 0.0;
            let laser = Mat::from_vec(1, LASER_LEN, laser_in.clone());
            self.ae.forward(&laser, &command, &mut act, 1);
            out.push(RefOut {
                command: [act.command.data[8], act.command.data[9]],
                error: Self::error(laser_in, &act.laser.data, present),
            });
        }
        out
    }
}

/// The engine's generated command, normalised again.
pub fn normalised(out: &mmae_engine::Output, norm: &Normalisation) -> [f32; 2] {
    [
        (out.generated_linear_mps - norm.linear_mean) / norm.linear_std,
        (out.generated_angular_rps - norm.angular_mean) / norm.angular_std,
    ]
}

/// Pushes a frame, scan or missing.
pub fn push(engine: &mut mmae_engine::Engine, frame: &Option<[f32; BEAMS]>) {
    match frame {
        Some(s) => engine.push_scan(s).expect("valid scan"),
        None => engine.push_missing(),
    }
}

/// The kernels this machine can run, the portable one first.
pub fn kernels() -> Vec<mmae_engine::KernelChoice> {
    let mut k = vec![mmae_engine::KernelChoice::Portable];
    if mmae_engine::avx2_available() {
        k.push(mmae_engine::KernelChoice::Avx2);
    } else {
        eprintln!("this CPU has no AVX2 + FMA + F16C: only the portable kernel is tested");
    }
    k
}
