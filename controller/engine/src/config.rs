//! How an engine runs: mode, number format, kernel, output limits and the confidence measure.

use core::fmt;

/// How the network is run, after Sergeant et al.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// MMAE with zero command input (MMAE-ZCI).
    Zci,
    /// MMAE with the four previously generated commands fed back, the current one zero
    /// (MMAE-PGCI).
    Pgci,
    /// The sensor-only autoencoder: laser in, commands out.
    Smae,
}

impl Mode {
    /// All modes, in the paper's order.
    pub const ALL: [Mode; 3] = [Mode::Zci, Mode::Pgci, Mode::Smae];

    /// Short lower-case name: `"zci"`, `"pgci"` or `"smae"`.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Zci => "zci",
            Mode::Pgci => "pgci",
            Mode::Smae => "smae",
        }
    }

    /// The paper's label: `"MMAE-ZCI"`, `"MMAE-PGCI"` or `"SMAE"`.
    pub fn label(self) -> &'static str {
        match self {
            Mode::Zci => "MMAE-ZCI",
            Mode::Pgci => "MMAE-PGCI",
            Mode::Smae => "SMAE",
        }
    }

    /// The model kind the mode runs on.
    pub fn model_kind(self) -> mmae_weights::ModelKind {
        match self {
            Mode::Zci | Mode::Pgci => mmae_weights::ModelKind::Mmae,
            Mode::Smae => mmae_weights::ModelKind::Smae,
        }
    }
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.label())
    }
}

/// The number format the large weight matrices are kept in.
///
/// The step is limited by how fast the weights stream from memory, so halving their size
/// almost halves its time. Biases, the small command layers and all activations stay `f32`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Precision {
    /// IEEE single precision, as trained.
    #[default]
    F32,
    /// IEEE half precision, rounded to nearest (ties to even) at load; arithmetic is `f32`.
    F16,
}

impl Precision {
    /// `"f32"` or `"f16"`.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F16 => "f16",
        }
    }
}

/// Which matrix-vector kernel to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum KernelChoice {
    /// AVX2 + FMA + F16C when the CPU has all three, else the portable kernel.
    #[default]
    Auto,
    /// The portable kernel, whatever the CPU.
    Portable,
    /// The AVX2 + FMA + F16C kernel; loading fails if the CPU lacks any of them.
    Avx2,
}

/// The kernel an engine runs with, decided at load.
///
/// The AVX2 kernel's `unsafe` calls are sound only on a CPU with AVX2, FMA and F16C, so
/// [`Kernel::Avx2`] carries the proof that the CPU was checked: an [`Avx2Cpu`], which only
/// [`Avx2Cpu::detect`] makes.
///
/// ```compile_fail
/// // Not without the check:
/// let kernel = mmae_engine::Kernel::Avx2(mmae_engine::Avx2Cpu(()));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// Plain Rust in 16-lane chunks that the compiler vectorises for the build target.
    Portable,
    /// x86-64 AVX2 with fused multiply-add, F16C for half-precision weights.
    Avx2(Avx2Cpu),
}

impl Kernel {
    /// `"portable"` or `"avx2"`.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Portable => "portable",
            Kernel::Avx2(_) => "avx2",
        }
    }

    /// The AVX2 kernel if this CPU runs it, else the portable one.
    pub fn best() -> Self {
        Avx2Cpu::detect().map_or(Kernel::Portable, Kernel::Avx2)
    }
}

/// Proof that this CPU has AVX2, FMA and F16C (with the operating system's support): the
/// condition of the AVX2 kernel's `unsafe`. Only [`detect`](Self::detect) makes one.
///
/// ```compile_fail
/// let proof = mmae_engine::Avx2Cpu(());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Avx2Cpu(());

impl Avx2Cpu {
    /// The proof, if this CPU has what the AVX2 kernel needs.
    pub fn detect() -> Option<Self> {
        crate::cpu::avx2_fma_f16c().then_some(Avx2Cpu(()))
    }
}

/// Bounds on the command sent to the motors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Lowest linear velocity (m/s); 0 means the robot never reverses.
    pub linear_min_mps: f32,
    /// Highest linear velocity (m/s).
    pub linear_max_mps: f32,
    /// Largest angular speed either way (rad/s).
    pub angular_max_rps: f32,
    /// A generated command with either component beyond this magnitude (m/s or rad/s) or not
    /// finite is not a command but a broken network; the output is then a stop.
    pub sanity_max_abs: f32,
}

impl Default for Limits {
    fn default() -> Self {
        Self { linear_min_mps: 0.0, linear_max_mps: 0.45, angular_max_rps: 1.0, sanity_max_abs: 10.0 }
    }
}

/// The laser reconstruction error as a measure of how familiar the input is.
///
/// The error `e` is the mean squared difference between the normalised laser window and its
/// reconstruction, over the frames that are present. Above `threshold` the linear velocity is
/// scaled by `1 - (1 - min_linear_scale) * min(1, (e - threshold) / threshold)`: falling
/// linearly from 1 at the threshold to `min_linear_scale` at twice the threshold and staying
/// there beyond. The angular velocity is left alone so the robot can still steer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Confidence {
    /// Error above which the output is flagged and slowed; `f32::INFINITY` measures only.
    pub threshold: f32,
    /// Factor on the linear velocity at twice the threshold and beyond, in `[0, 1]`.
    pub min_linear_scale: f32,
}

impl Confidence {
    /// Computes the error but never flags or slows for a finite error, e.g. to calibrate a
    /// threshold.
    pub fn measure_only() -> Self {
        Self { threshold: f32::INFINITY, min_linear_scale: 1.0 }
    }

    /// The factor on the linear velocity for error `e` (see the type's doc); a NaN error
    /// counts as far above the threshold.
    pub fn linear_scale(&self, e: f32) -> f32 {
        if e <= self.threshold {
            return 1.0;
        }
        let over = if e.is_nan() { 1.0 } else { ((e - self.threshold) / self.threshold).min(1.0) };
        1.0 - (1.0 - self.min_linear_scale) * over
    }
}

/// Everything an engine is told at load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngineConfig {
    /// How the network is run; must fit the model's kind.
    pub mode: Mode,
    /// Number format of the large weight matrices.
    pub precision: Precision,
    /// Matrix-vector kernel.
    pub kernel: KernelChoice,
    /// Bounds on the output.
    pub limits: Limits,
    /// The reconstruction-error measure, or `None` to skip the laser decoder entirely.
    pub confidence: Option<Confidence>,
}

impl EngineConfig {
    /// `f32`, automatic kernel, default limits, no confidence measure.
    pub fn new(mode: Mode) -> Self {
        Self {
            mode,
            precision: Precision::F32,
            kernel: KernelChoice::Auto,
            limits: Limits::default(),
            confidence: None,
        }
    }

    /// The same with another precision.
    pub fn with_precision(self, precision: Precision) -> Self {
        Self { precision, ..self }
    }

    /// The same with another kernel choice.
    pub fn with_kernel(self, kernel: KernelChoice) -> Self {
        Self { kernel, ..self }
    }

    /// The same with the confidence measure on.
    pub fn with_confidence(self, confidence: Confidence) -> Self {
        Self { confidence: Some(confidence), ..self }
    }

    /// The same with other limits.
    pub fn with_limits(self, limits: Limits) -> Self {
        Self { limits, ..self }
    }

    /// Checks that the numbers make sense.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let l = &self.limits;
        if !(l.linear_min_mps.is_finite() && l.linear_max_mps.is_finite() && l.linear_min_mps <= l.linear_max_mps) {
            return Err(ConfigError::LinearLimits { min: l.linear_min_mps, max: l.linear_max_mps });
        }
        if !(l.angular_max_rps.is_finite() && l.angular_max_rps >= 0.0) {
            return Err(ConfigError::AngularLimit { value: l.angular_max_rps });
        }
        if !positive(l.sanity_max_abs) {
            return Err(ConfigError::SanityLimit { value: l.sanity_max_abs });
        }
        if let Some(c) = &self.confidence {
            if !positive(c.threshold) {
                return Err(ConfigError::Threshold { value: c.threshold });
            }
            if !(0.0..=1.0).contains(&c.min_linear_scale) {
                return Err(ConfigError::MinLinearScale { value: c.min_linear_scale });
            }
        }
        Ok(())
    }
}

/// `x > 0`; false for NaN.
fn positive(x: f32) -> bool {
    x > 0.0
}

/// Why an [`EngineConfig`] is not usable; each variant names the field.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The linear limits are not finite or the minimum exceeds the maximum.
    #[error("limits.linear_min_mps = {min} and limits.linear_max_mps = {max} must be finite with min <= max")]
    LinearLimits {
        /// `linear_min_mps`.
        min: f32,
        /// `linear_max_mps`.
        max: f32,
    },
    /// The angular limit is negative or not finite.
    #[error("limits.angular_max_rps is {value} (must be finite and >= 0)")]
    AngularLimit {
        /// The value found.
        value: f32,
    },
    /// The sanity bound is not positive.
    #[error("limits.sanity_max_abs is {value} (must be > 0)")]
    SanityLimit {
        /// The value found.
        value: f32,
    },
    /// The confidence threshold is not positive.
    #[error("confidence.threshold is {value} (must be > 0; infinity measures only)")]
    Threshold {
        /// The value found.
        value: f32,
    },
    /// The minimum linear scale is outside `[0, 1]`.
    #[error("confidence.min_linear_scale is {value} (must be in [0, 1])")]
    MinLinearScale {
        /// The value found.
        value: f32,
    },
}
