//! What can go wrong when loading an engine or feeding it.

use mmae_weights::{LoadError, ModelError, ModelKind};

use crate::config::{ConfigError, Mode};

/// Why an engine cannot be built from bytes or a model.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// The bytes are not a valid `.mmae` file.
    #[error("cannot load the weights: {0}")]
    Load(#[from] LoadError),
    /// The model handed to [`Engine::from_model`](crate::Engine::from_model) is inconsistent.
    #[error("invalid model: {0}")]
    InvalidModel(#[from] ModelError),
    /// The configuration is not usable.
    #[error("invalid engine configuration: {0}")]
    Config(#[from] ConfigError),
    /// The mode needs another kind of model.
    #[error("mode {mode} needs an {} model, but the weights are an {kind}", .mode.model_kind())]
    ModeMismatch {
        /// The mode asked for.
        mode: Mode,
        /// The model's kind.
        kind: ModelKind,
    },
    /// The model does not take the LMS200's 181 beams over 5 frames.
    #[error("the model takes {beams} beams x {sequence_length} frames; the engine runs 181 x 5")]
    Sizes {
        /// `beams` of the model.
        beams: u32,
        /// `sequence_length` of the model.
        sequence_length: u32,
    },
    /// A weight does not fit in half precision (its magnitude exceeds 65504).
    #[error("layer '{layer}' weight ({row}, {col}) = {value} overflows f16; load it as f32")]
    F16Overflow {
        /// The layer the weight belongs to.
        layer: &'static str,
        /// Output index.
        row: usize,
        /// Input index.
        col: usize,
        /// The weight.
        value: f32,
    },
    /// A layer the engine reads is missing or has another shape than its topology says;
    /// [`Model::validate`](mmae_weights::Model::validate) rules this out.
    #[error("layer '{layer}' is missing or does not have the shape its topology requires")]
    Inconsistent {
        /// The layer's name.
        layer: &'static str,
    },
    /// The AVX2 kernel was asked for on a CPU without AVX2, FMA and F16C (or not x86-64).
    #[error("the AVX2 kernel needs AVX2, FMA and F16C, which this CPU does not offer")]
    KernelUnavailable,
}

/// Why a scan was not accepted; the window still advances by one missing frame.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ScanError {
    /// A range is negative, NaN or infinite.
    #[error("beam {beam} has range {value} m (must be finite and >= 0); the frame counts as missing")]
    BadRange {
        /// Index of the first bad beam.
        beam: usize,
        /// Its value.
        value: f32,
    },
}

/// Why confidence values could not be collected.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CalibrateError {
    /// The engine was loaded without a confidence measure, so its laser decoder is absent.
    #[error("the engine was loaded without a confidence measure (EngineConfig::confidence is None)")]
    ConfidenceOff,
    /// A scan of the sequence was rejected.
    #[error("scan {index}: {source}")]
    Scan {
        /// Position of the scan in the sequence.
        index: usize,
        /// Why it was rejected.
        source: ScanError,
    },
}
