//! Deterministic random models for tests of code that consumes models.

use alloc::string::ToString;
use alloc::vec;
use alloc::vec::Vec;

use crate::model::{
    BEAMS, COMMANDS_PER_FRAME, Dims, Layer, MAX_RANGE_M, Model, ModelKind, Normalisation, SEQUENCE_LENGTH,
    TrainingMetadata,
};

/// SplitMix64: tiny, fast and good enough for test weights; keeps the crate free of `rand`.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[-scale, scale)`.
    fn symmetric(&mut self, scale: f32) -> f32 {
        // 24 random bits fill an f32 mantissa exactly.
        let unit = (self.next_u64() >> 40) as f32 / (1u32 << 24) as f32;
        (2.0 * unit - 1.0) * scale
    }
}

/// Square root by Newton's method; `core` has no `f32::sqrt` without `std`.
fn sqrt(x: f32) -> f32 {
    if x.is_nan() || x <= 0.0 {
        return 0.0;
    }
    let mut g = if x > 1.0 { x } else { 1.0 };
    for _ in 0..40 {
        g = 0.5 * (g + x / g);
    }
    g
}

impl Model {
    /// A valid model with small pseudo-random weights, the same for the same arguments:
    /// [`BEAMS`] beams, [`SEQUENCE_LENGTH`] frames, [`MAX_RANGE_M`] and `hidden = (H1, C1, J)`.
    ///
    /// Meant for tests; sizes below 1 are raised to 1 so that the result always validates.
    pub fn random(kind: ModelKind, frame_dropout: bool, hidden: (u32, u32, u32), seed: u64) -> Model {
        Model::random_sized(kind, frame_dropout, BEAMS, SEQUENCE_LENGTH, hidden, seed)
    }

    /// Like [`Model::random`] with other input sizes, for tests that want tiny models.
    ///
    /// Sizes below 1 are raised to 1. The sizes are trusted otherwise: huge ones allocate
    /// accordingly.
    pub fn random_sized(
        kind: ModelKind,
        frame_dropout: bool,
        beams: u32,
        sequence_length: u32,
        hidden: (u32, u32, u32),
        seed: u64,
    ) -> Model {
        let beams = beams.max(1);
        let sequence_length = sequence_length.max(1);
        let (h1, c1, j) = (hidden.0.max(1), hidden.1.max(1), hidden.2.max(1));
        let dims = Dims {
            laser_input: u64::from(beams) * u64::from(sequence_length),
            command_input: u64::from(COMMANDS_PER_FRAME) * u64::from(sequence_length),
            laser_hidden: h1.into(),
            command_hidden: c1.into(),
            joint: j.into(),
        };
        let mut rng = SplitMix64(seed);
        let layers = kind
            .topology()
            .iter()
            .map(|role| {
                let inputs = dims.of(role.inputs) as u32;
                let outputs = dims.of(role.outputs) as u32;
                // Glorot-uniform keeps sigmoid units away from saturation.
                let scale = sqrt(6.0 / (inputs as f32 + outputs as f32));
                let weights: Vec<f32> = match role.tied_to {
                    Some(_) => Vec::new(),
                    None => (0..u64::from(inputs) * u64::from(outputs)).map(|_| rng.symmetric(scale)).collect(),
                };
                let bias = (0..outputs).map(|_| rng.symmetric(0.1)).collect();
                Layer {
                    name: role.name.to_string(),
                    inputs,
                    outputs,
                    activation: role.activation,
                    tied_to: role.tied_to,
                    weights,
                    bias,
                }
            })
            .collect();
        Model {
            kind,
            frame_dropout,
            beams,
            sequence_length,
            max_range_m: MAX_RANGE_M,
            normalisation: Normalisation {
                laser_mean: 2.5,
                laser_std: 1.5,
                linear_mean: 0.25,
                linear_std: 0.1,
                angular_mean: 0.0,
                angular_std: 0.3,
            },
            layers,
            metadata: TrainingMetadata {
                dataset_digests: Vec::new(),
                seed,
                hyperparameters: vec![("init".to_string(), "random".to_string())],
                epochs: 0,
                validation_errors: Vec::new(),
                tool_version: concat!("mmae-weights ", env!("CARGO_PKG_VERSION")).to_string(),
                created_unix_s: 0,
            },
        }
    }
}
