//! What a trained model holds, its fixed topology and helpers to read it.

use alloc::string::String;
use alloc::vec::Vec;
use core::fmt;

use serde::{Deserialize, Serialize};

/// Beams of one SICK LMS200 scan (180° at 1°, both ends included).
pub const BEAMS: u32 = 181;
/// Frames in one input sequence.
pub const SEQUENCE_LENGTH: u32 = 5;
/// Range the laser reports when nothing is in reach (metres).
pub const MAX_RANGE_M: f32 = 10.0;
/// Command values per frame: linear then angular velocity.
pub const COMMANDS_PER_FRAME: u32 = 2;

/// Name of the layer that encodes the laser sequence.
pub const LASER_ENCODER: &str = "laser_encoder";
/// Name of the layer that encodes the command sequence (MMAE only).
pub const COMMAND_ENCODER: &str = "command_encoder";
/// Name of the layer that encodes the joint representation.
pub const JOINT_ENCODER: &str = "joint_encoder";
/// Name of the layer that decodes the joint representation.
pub const JOINT_DECODER: &str = "joint_decoder";
/// Name of the layer that reconstructs the laser sequence.
pub const LASER_DECODER: &str = "laser_decoder";
/// Name of the layer that reconstructs (predicts) the command sequence.
pub const COMMAND_DECODER: &str = "command_decoder";

/// Which of the two network designs a model is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ModelKind {
    /// Multimodal autoencoder: laser and commands are both inputs and both outputs.
    Mmae,
    /// Single-modal autoencoder: the laser is the only input; commands are only an output.
    Smae,
}

impl ModelKind {
    /// The layers a model of this kind must have, in order.
    pub fn topology(self) -> &'static [LayerRole] {
        match self {
            ModelKind::Mmae => MMAE_TOPOLOGY,
            ModelKind::Smae => SMAE_TOPOLOGY,
        }
    }

    /// `"MMAE"` or `"SMAE"`.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Mmae => "MMAE",
            ModelKind::Smae => "SMAE",
        }
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

/// The non-linearity applied after `W x + b`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Activation {
    /// `1 / (1 + e^-z)`.
    Sigmoid,
    /// Identity.
    Linear,
}

impl fmt::Display for Activation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(match self {
            Activation::Sigmoid => "sigmoid",
            Activation::Linear => "linear",
        })
    }
}

/// One fully connected layer: `y = act(W x + b)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Layer {
    /// Fixed name of the layer's role, e.g. [`LASER_ENCODER`].
    pub name: String,
    /// Length of `x`.
    pub inputs: u32,
    /// Length of `y`.
    pub outputs: u32,
    /// Non-linearity after the affine map.
    pub activation: Activation,
    /// Index of the encoder layer whose transposed weights this layer uses, if any.
    pub tied_to: Option<u32>,
    /// `W`, `outputs × inputs`, row-major (row `o` holds the weights into output `o`).
    /// Empty when the layer is tied.
    pub weights: Vec<f32>,
    /// `b`, one value per output.
    pub bias: Vec<f32>,
}

impl Layer {
    /// Whether the layer borrows the transposed weights of another layer.
    pub fn is_tied(&self) -> bool {
        self.tied_to.is_some()
    }

    /// Numbers this layer stores itself (weights and bias).
    pub fn parameter_count(&self) -> usize {
        self.weights.len().saturating_add(self.bias.len())
    }
}

/// How inputs and targets were standardised for training: `z = (x - mean) / std`.
///
/// All laser ranges share one mean and one standard deviation (over every beam of every frame of
/// the training set); each command column has its own.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Normalisation {
    /// Mean laser range (metres).
    pub laser_mean: f32,
    /// Standard deviation of the laser ranges (metres).
    pub laser_std: f32,
    /// Mean linear velocity (m/s).
    pub linear_mean: f32,
    /// Standard deviation of the linear velocity (m/s).
    pub linear_std: f32,
    /// Mean angular velocity (rad/s).
    pub angular_mean: f32,
    /// Standard deviation of the angular velocity (rad/s).
    pub angular_std: f32,
}

/// Where a model came from and how well it did, for people and reports; never checked.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrainingMetadata {
    /// Digests of the data sets the model was trained on.
    pub dataset_digests: Vec<String>,
    /// Seed of the training run.
    pub seed: u64,
    /// Training configuration as `(key, value)` text pairs.
    pub hyperparameters: Vec<(String, String)>,
    /// Epochs trained.
    pub epochs: u32,
    /// Final validation errors as `(metric, value)`, e.g. `("command_zci", 0.012)`.
    pub validation_errors: Vec<(String, f32)>,
    /// Name and version of the program that trained the model.
    pub tool_version: String,
    /// When training finished (seconds since the Unix epoch).
    pub created_unix_s: u64,
}

/// A trained network and everything needed to feed it.
///
/// Inputs are sequences of [`sequence_length`](Model::sequence_length) frames, oldest first.
/// The laser vector is frame-major: `[frame 0 beams 0..beams, frame 1 beams, ...]`. The command
/// vector interleaves per frame: `[v0, w0, v1, w1, ...]`, `v` linear and `w` angular velocity.
/// Both are standardised with [`normalisation`](Model::normalisation) before entering the
/// network, and its outputs are de-standardised the same way.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Model {
    /// Network design.
    pub kind: ModelKind,
    /// Fine-tuned with whole laser frames dropped from the input.
    pub frame_dropout: bool,
    /// Beams per laser frame ([`BEAMS`] for the LMS200).
    pub beams: u32,
    /// Frames per input sequence ([`SEQUENCE_LENGTH`]).
    pub sequence_length: u32,
    /// Range reported for "nothing in reach" (metres); ranges are clamped to it.
    pub max_range_m: f32,
    /// Standardisation of inputs and outputs.
    pub normalisation: Normalisation,
    /// Layers in the order of [`ModelKind::topology`].
    pub layers: Vec<Layer>,
    /// Provenance and results.
    pub metadata: TrainingMetadata,
}

/// A size in the topology, resolved from the model's own layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dim {
    /// `beams * sequence_length`.
    LaserInput,
    /// `2 * sequence_length`.
    CommandInput,
    /// `H1`, the outputs of `laser_encoder`.
    LaserHidden,
    /// `C1`, the outputs of `command_encoder` (MMAE) or inputs of `command_decoder` (SMAE).
    CommandHidden,
    /// `J`, the outputs of `joint_encoder`.
    Joint,
    /// `H1 + C1`: the laser hidden units followed by the command hidden units.
    JointConcat,
}

impl Dim {
    /// How the size is obtained, as text for error messages.
    pub fn expression(self, kind: ModelKind) -> &'static str {
        match (self, kind) {
            (Dim::LaserInput, _) => "beams * sequence_length",
            (Dim::CommandInput, _) => "2 * sequence_length",
            (Dim::LaserHidden, _) => "laser_encoder.outputs",
            (Dim::CommandHidden, ModelKind::Mmae) => "command_encoder.outputs",
            (Dim::CommandHidden, ModelKind::Smae) => "command_decoder.inputs",
            (Dim::Joint, _) => "joint_encoder.outputs",
            (Dim::JointConcat, ModelKind::Mmae) => "laser_encoder.outputs + command_encoder.outputs",
            (Dim::JointConcat, ModelKind::Smae) => "laser_encoder.outputs + command_decoder.inputs",
        }
    }
}

/// What the layer at one index of a topology must be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LayerRole {
    /// Required name.
    pub name: &'static str,
    /// Required input size.
    pub inputs: Dim,
    /// Required output size.
    pub outputs: Dim,
    /// Required activation.
    pub activation: Activation,
    /// Required tie (index of the encoder whose transposed weights are used), if any.
    pub tied_to: Option<u32>,
}

const fn role(
    name: &'static str,
    inputs: Dim,
    outputs: Dim,
    activation: Activation,
    tied_to: Option<u32>,
) -> LayerRole {
    LayerRole { name, inputs, outputs, activation, tied_to }
}

use Activation::{Linear, Sigmoid};
use Dim::{CommandHidden, CommandInput, Joint, JointConcat, LaserHidden, LaserInput};

const MMAE_TOPOLOGY: &[LayerRole] = &[
    role(LASER_ENCODER, LaserInput, LaserHidden, Sigmoid, None),
    role(COMMAND_ENCODER, CommandInput, CommandHidden, Sigmoid, None),
    role(JOINT_ENCODER, JointConcat, Joint, Sigmoid, None),
    role(JOINT_DECODER, Joint, JointConcat, Sigmoid, Some(2)),
    role(LASER_DECODER, LaserHidden, LaserInput, Linear, Some(0)),
    role(COMMAND_DECODER, CommandHidden, CommandInput, Linear, Some(1)),
];

const SMAE_TOPOLOGY: &[LayerRole] = &[
    role(LASER_ENCODER, LaserInput, LaserHidden, Sigmoid, None),
    role(JOINT_ENCODER, LaserHidden, Joint, Sigmoid, None),
    role(JOINT_DECODER, Joint, JointConcat, Sigmoid, None),
    role(LASER_DECODER, LaserHidden, LaserInput, Linear, Some(0)),
    role(COMMAND_DECODER, CommandHidden, CommandInput, Linear, None),
];

/// The sizes a topology refers to, in `u64` so that sums of `u32` cannot overflow.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Dims {
    pub laser_input: u64,
    pub command_input: u64,
    pub laser_hidden: u64,
    pub command_hidden: u64,
    pub joint: u64,
}

impl Dims {
    pub(crate) fn of(self, dim: Dim) -> u64 {
        match dim {
            Dim::LaserInput => self.laser_input,
            Dim::CommandInput => self.command_input,
            Dim::LaserHidden => self.laser_hidden,
            Dim::CommandHidden => self.command_hidden,
            Dim::Joint => self.joint,
            Dim::JointConcat => self.laser_hidden + self.command_hidden,
        }
    }
}

/// The weight matrix a layer multiplies by, with ties resolved.
///
/// The logical matrix is `rows × cols` = this layer's `outputs × inputs`. When `transposed` is
/// false, `data` is that matrix row-major. When it is true, `data` belongs to the tied encoder
/// and is `cols × rows` row-major, so element `(r, c)` is `data[c * rows + r]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeightView<'a> {
    /// Outputs of the layer.
    pub rows: u32,
    /// Inputs of the layer.
    pub cols: u32,
    /// The stored numbers.
    pub data: &'a [f32],
    /// Whether `data` is stored transposed (the layer is tied).
    pub transposed: bool,
}

impl WeightView<'_> {
    /// The weight from input `col` into output `row`, or `None` outside the matrix.
    pub fn get(&self, row: u32, col: u32) -> Option<f32> {
        if row >= self.rows || col >= self.cols {
            return None;
        }
        let (row, col) = (row as usize, col as usize);
        let index = if self.transposed { col * self.rows as usize + row } else { row * self.cols as usize + col };
        self.data.get(index).copied()
    }
}

impl Model {
    /// The layers this model's kind requires.
    pub fn topology(&self) -> &'static [LayerRole] {
        self.kind.topology()
    }

    /// The layer with this name.
    pub fn layer(&self, name: &str) -> Option<&Layer> {
        self.layers.iter().find(|l| l.name == name)
    }

    /// Index of the layer with this name.
    pub fn layer_index(&self, name: &str) -> Option<usize> {
        self.layers.iter().position(|l| l.name == name)
    }

    /// The weight matrix of layer `index`, resolving a tie to the encoder's weights.
    ///
    /// `None` if the index or tie is out of range or the stored numbers do not fit the shape,
    /// which cannot happen for a model that passed [`validate`](Model::validate).
    pub fn weight(&self, index: usize) -> Option<WeightView<'_>> {
        let layer = self.layers.get(index)?;
        let (rows, cols) = (layer.outputs, layer.inputs);
        let expected = (rows as usize).checked_mul(cols as usize)?;
        match layer.tied_to {
            None => (layer.weights.len() == expected).then_some(WeightView {
                rows,
                cols,
                data: &layer.weights,
                transposed: false,
            }),
            Some(target) => {
                let source = self.layers.get(usize::try_from(target).ok()?)?;
                let fits = source.inputs == rows && source.outputs == cols && source.weights.len() == expected;
                fits.then_some(WeightView { rows, cols, data: &source.weights, transposed: true })
            }
        }
    }

    /// `(H1, C1, J)`: laser hidden, command hidden and joint sizes, read from the layers that
    /// define them; `None` if those layers are missing.
    pub fn hidden_sizes(&self) -> Option<(u32, u32, u32)> {
        let h1 = self.layer(LASER_ENCODER)?.outputs;
        let c1 = match self.kind {
            ModelKind::Mmae => self.layer(COMMAND_ENCODER)?.outputs,
            ModelKind::Smae => self.layer(COMMAND_DECODER)?.inputs,
        };
        let j = self.layer(JOINT_ENCODER)?.outputs;
        Some((h1, c1, j))
    }

    /// Length of the laser input vector, `beams * sequence_length`.
    pub fn laser_len(&self) -> usize {
        (self.beams as usize).saturating_mul(self.sequence_length as usize)
    }

    /// Length of the command vector, `2 * sequence_length`.
    pub fn command_len(&self) -> usize {
        (COMMANDS_PER_FRAME as usize).saturating_mul(self.sequence_length as usize)
    }

    /// Numbers stored in all layers; tied layers count only their bias.
    pub fn parameter_count(&self) -> usize {
        self.layers.iter().fold(0usize, |n, l| n.saturating_add(l.parameter_count()))
    }

    /// The sizes the topology refers to, taken from the layers that define them.
    pub(crate) fn dims(&self) -> Option<Dims> {
        let (h1, c1, j) = self.hidden_sizes()?;
        Some(Dims {
            laser_input: u64::from(self.beams) * u64::from(self.sequence_length),
            command_input: u64::from(COMMANDS_PER_FRAME) * u64::from(self.sequence_length),
            laser_hidden: h1.into(),
            command_hidden: c1.into(),
            joint: j.into(),
        })
    }
}
