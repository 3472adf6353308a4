//! Checks that a model is complete and consistent before it is written or after it is read.

use alloc::string::String;

use crate::Activation;
use crate::model::{COMMANDS_PER_FRAME, Dims, Layer, LayerRole, Model, ModelKind};

/// Why a [`Model`] is not usable. Every variant names the offending field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// `beams` or `sequence_length` is 0.
    #[error("{field} is 0 (must be at least 1)")]
    Zero {
        /// `"beams"` or `"sequence_length"`.
        field: &'static str,
    },
    /// An input vector would be longer than a layer size can say.
    #[error("{field} = {value} does not fit in a u32 layer size")]
    InputTooLarge {
        /// `"beams * sequence_length"` or `"2 * sequence_length"`.
        field: &'static str,
        /// The product.
        value: u64,
    },
    /// `max_range_m` is not a positive finite number.
    #[error("max_range_m is {value} (must be finite and positive)")]
    MaxRange {
        /// The value found.
        value: f32,
    },
    /// A standard deviation in the normalisation is not a positive finite number.
    #[error("normalisation.{field} is {value} (must be finite and positive)")]
    NormalisationStd {
        /// E.g. `"laser_std"`.
        field: &'static str,
        /// The value found.
        value: f32,
    },
    /// A mean in the normalisation is not finite.
    #[error("normalisation.{field} is {value} (must be finite)")]
    NormalisationMean {
        /// E.g. `"linear_mean"`.
        field: &'static str,
        /// The value found.
        value: f32,
    },
    /// The number of layers is not the kind's.
    #[error("layers: a {kind} model has {expected} layers, found {found}")]
    LayerCount {
        /// The model's kind.
        kind: ModelKind,
        /// Layers the kind has.
        expected: usize,
        /// Layers found.
        found: usize,
    },
    /// A layer is not the one the topology has at its index.
    #[error("layer {index}: name '{found}' but a {kind} model has '{expected}' there")]
    LayerName {
        /// The model's kind.
        kind: ModelKind,
        /// Index of the layer.
        index: usize,
        /// Name the topology requires.
        expected: &'static str,
        /// Name found.
        found: String,
    },
    /// A layer has the wrong activation.
    #[error("layer {index} '{layer}': activation {found} but the topology requires {expected}")]
    Activation {
        /// Index of the layer.
        index: usize,
        /// Name of the layer.
        layer: &'static str,
        /// Activation the topology requires.
        expected: Activation,
        /// Activation found.
        found: Activation,
    },
    /// A layer has no inputs or no outputs.
    #[error("layer {index} '{layer}': {field} is 0 (must be at least 1)")]
    EmptyLayer {
        /// Index of the layer.
        index: usize,
        /// Name of the layer.
        layer: &'static str,
        /// `"inputs"` or `"outputs"`.
        field: &'static str,
    },
    /// A layer size does not fit the sizes around it.
    #[error("layer {index} '{layer}': {field} {found} but {expression} = {expected}")]
    Shape {
        /// Index of the layer.
        index: usize,
        /// Name of the layer.
        layer: &'static str,
        /// `"inputs"` or `"outputs"`.
        field: &'static str,
        /// Size found.
        found: u32,
        /// Where the required size comes from, e.g. `"laser_encoder.outputs"`.
        expression: &'static str,
        /// Size required.
        expected: u64,
    },
    /// `tied_to` names a layer that does not exist.
    #[error("layer {index} '{layer}': tied_to {tied_to} is out of range (the model has {layers} layers)")]
    TieOutOfRange {
        /// Index of the layer.
        index: usize,
        /// Name of the layer.
        layer: &'static str,
        /// The index found.
        tied_to: u32,
        /// Number of layers.
        layers: usize,
    },
    /// `tied_to` is not what the topology prescribes.
    #[error("layer {index} '{layer}': tied_to is {} but a {kind} model has {} there", tie(.found), tie(.expected))]
    Tie {
        /// The model's kind.
        kind: ModelKind,
        /// Index of the layer.
        index: usize,
        /// Name of the layer.
        layer: &'static str,
        /// Tie the topology requires.
        expected: Option<u32>,
        /// Tie found.
        found: Option<u32>,
    },
    /// A tied layer stores weights of its own, which would be ignored.
    #[error("layer {index} '{layer}': tied to layer {tied_to} but weights has {found} values (must be empty)")]
    TiedWithWeights {
        /// Index of the layer.
        index: usize,
        /// Name of the layer.
        layer: &'static str,
        /// The layer it is tied to.
        tied_to: u32,
        /// Weights found.
        found: usize,
    },
    /// `weights` does not hold `outputs × inputs` numbers.
    #[error("layer {index} '{layer}': weights has {found} values but outputs x inputs = {expected}")]
    WeightsLength {
        /// Index of the layer.
        index: usize,
        /// Name of the layer.
        layer: &'static str,
        /// `outputs × inputs`.
        expected: u64,
        /// Values found.
        found: usize,
    },
    /// `bias` does not hold `outputs` numbers.
    #[error("layer {index} '{layer}': bias has {found} values but outputs = {expected}")]
    BiasLength {
        /// Index of the layer.
        index: usize,
        /// Name of the layer.
        layer: &'static str,
        /// `outputs`.
        expected: u32,
        /// Values found.
        found: usize,
    },
    /// A weight or bias is NaN or infinite.
    #[error("layer {index} '{layer}': {field}[{position}] is {value} (must be finite)")]
    NonFinite {
        /// Index of the layer.
        index: usize,
        /// Name of the layer.
        layer: &'static str,
        /// `"weights"` or `"bias"`.
        field: &'static str,
        /// Index into that vector.
        position: usize,
        /// The value found.
        value: f32,
    },
}

/// Renders a tie for messages.
struct TieText(Option<u32>);

impl core::fmt::Display for TieText {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.0 {
            Some(i) => write!(f, "layer {i}"),
            None => f.write_str("none"),
        }
    }
}

fn tie(t: &Option<u32>) -> TieText {
    TieText(*t)
}

impl Model {
    /// Checks everything a consumer relies on: fixed fields, the kind's topology (layer count,
    /// names, activations, ties), that every size fits its neighbours, that every vector has the
    /// right length and that every number is finite. Both [`crate::to_bytes`] and
    /// [`crate::from_bytes`] call it. [`metadata`](Model::metadata) is not checked.
    pub fn validate(&self) -> Result<(), ModelError> {
        self.validate_fields()?;
        let topology = self.topology();
        if self.layers.len() != topology.len() {
            return Err(ModelError::LayerCount { kind: self.kind, expected: topology.len(), found: self.layers.len() });
        }
        // Names first, so that every later message can use the canonical name.
        for (index, (layer, role)) in self.layers.iter().zip(topology).enumerate() {
            if layer.name != role.name {
                return Err(ModelError::LayerName {
                    kind: self.kind,
                    index,
                    expected: role.name,
                    found: layer.name.clone(),
                });
            }
        }
        // The names are right, so the layers that define the hidden sizes exist.
        let dims = self.dims().ok_or(ModelError::LayerCount {
            kind: self.kind,
            expected: topology.len(),
            found: self.layers.len(),
        })?;
        for (index, (layer, role)) in self.layers.iter().zip(topology).enumerate() {
            self.validate_layer(index, layer, role, dims)?;
        }
        Ok(())
    }

    fn validate_fields(&self) -> Result<(), ModelError> {
        if self.beams == 0 {
            return Err(ModelError::Zero { field: "beams" });
        }
        if self.sequence_length == 0 {
            return Err(ModelError::Zero { field: "sequence_length" });
        }
        let laser = u64::from(self.beams) * u64::from(self.sequence_length);
        if laser > u64::from(u32::MAX) {
            return Err(ModelError::InputTooLarge { field: "beams * sequence_length", value: laser });
        }
        let command = u64::from(COMMANDS_PER_FRAME) * u64::from(self.sequence_length);
        if command > u64::from(u32::MAX) {
            return Err(ModelError::InputTooLarge { field: "2 * sequence_length", value: command });
        }
        if !(self.max_range_m.is_finite() && self.max_range_m > 0.0) {
            return Err(ModelError::MaxRange { value: self.max_range_m });
        }
        let n = &self.normalisation;
        let pairs = [
            ("laser_mean", n.laser_mean, "laser_std", n.laser_std),
            ("linear_mean", n.linear_mean, "linear_std", n.linear_std),
            ("angular_mean", n.angular_mean, "angular_std", n.angular_std),
        ];
        for (mean_field, mean, std_field, std) in pairs {
            if !mean.is_finite() {
                return Err(ModelError::NormalisationMean { field: mean_field, value: mean });
            }
            if !(std.is_finite() && std > 0.0) {
                return Err(ModelError::NormalisationStd { field: std_field, value: std });
            }
        }
        Ok(())
    }

    fn validate_layer(&self, index: usize, layer: &Layer, role: &LayerRole, dims: Dims) -> Result<(), ModelError> {
        let name = role.name;
        if layer.activation != role.activation {
            return Err(ModelError::Activation {
                index,
                layer: name,
                expected: role.activation,
                found: layer.activation,
            });
        }
        for (field, value) in [("inputs", layer.inputs), ("outputs", layer.outputs)] {
            if value == 0 {
                return Err(ModelError::EmptyLayer { index, layer: name, field });
            }
        }
        for (field, found, dim) in [("inputs", layer.inputs, role.inputs), ("outputs", layer.outputs, role.outputs)] {
            let expected = dims.of(dim);
            if u64::from(found) != expected {
                return Err(ModelError::Shape {
                    index,
                    layer: name,
                    field,
                    found,
                    expression: dim.expression(self.kind),
                    expected,
                });
            }
        }
        if let Some(tied_to) = layer.tied_to
            && usize::try_from(tied_to).map_or(true, |t| t >= self.layers.len())
        {
            return Err(ModelError::TieOutOfRange { index, layer: name, tied_to, layers: self.layers.len() });
        }
        if layer.tied_to != role.tied_to {
            return Err(ModelError::Tie {
                kind: self.kind,
                index,
                layer: name,
                expected: role.tied_to,
                found: layer.tied_to,
            });
        }
        // The topology ties each decoder to the encoder of the mirrored shape, so the shape
        // checks above already guarantee that the transposed matrix fits.
        match layer.tied_to {
            Some(tied_to) if !layer.weights.is_empty() => {
                return Err(ModelError::TiedWithWeights { index, layer: name, tied_to, found: layer.weights.len() });
            }
            Some(_) => {}
            None => {
                let expected = u64::from(layer.outputs) * u64::from(layer.inputs);
                if layer.weights.len() as u64 != expected {
                    return Err(ModelError::WeightsLength { index, layer: name, expected, found: layer.weights.len() });
                }
            }
        }
        if layer.bias.len() as u64 != u64::from(layer.outputs) {
            return Err(ModelError::BiasLength {
                index,
                layer: name,
                expected: layer.outputs,
                found: layer.bias.len(),
            });
        }
        for (field, values) in [("weights", &layer.weights), ("bias", &layer.bias)] {
            if let Some((position, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(ModelError::NonFinite { index, layer: name, field, position, value });
            }
        }
        Ok(())
    }
}
