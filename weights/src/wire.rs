//! The payload of a version 2 file: the [`Model`] with each weight matrix tagged by its element
//! type, so a matrix of halves takes 2 bytes a weight instead of 4.
//!
//! Version 1 payloads are the [`Model`]'s own serde layout (every matrix `f32`); this module
//! only differs in the `weights` field of each layer.

use alloc::string::String;
use alloc::vec::Vec;
use core::fmt;

use serde::de::{self, Deserializer, Visitor};
use serde::ser::Serializer;
use serde::{Deserialize, Serialize};

use crate::half;
use crate::model::{Activation, Layer, Model, ModelKind, Normalisation, TrainingMetadata};

/// How a layer's weight matrix is stored in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ElementType {
    /// 4-byte IEEE single precision.
    F32,
    /// 2-byte IEEE half precision, widened exactly to `f32` when read.
    F16,
}

impl ElementType {
    /// Bytes one element takes in a file.
    pub fn size(self) -> usize {
        match self {
            ElementType::F32 => 4,
            ElementType::F16 => 2,
        }
    }

    /// `"f32"` or `"f16"`.
    pub fn name(self) -> &'static str {
        match self {
            ElementType::F32 => "f32",
            ElementType::F16 => "f16",
        }
    }
}

impl fmt::Display for ElementType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

impl Layer {
    /// The element type this layer's own weights are written as: [`ElementType::F16`] when every
    /// weight is exactly a half (so nothing is lost), else [`ElementType::F32`]; `None` for a
    /// tied layer, which stores no weights.
    pub fn element_type(&self) -> Option<ElementType> {
        if self.is_tied() {
            return None;
        }
        let halves = !self.weights.is_empty() && self.weights.iter().all(|&w| half::is_exact(w));
        Some(if halves { ElementType::F16 } else { ElementType::F32 })
    }

    /// Rounds every weight of this layer to the nearest half, so that it is stored as
    /// [`ElementType::F16`] (if every weight is finite and within ±65504).
    pub fn round_weights_to_f16(&mut self) {
        for w in &mut self.weights {
            *w = half::round(*w);
        }
    }
}

impl Model {
    /// Bytes the layers' weight matrices take in a file, with each matrix in its
    /// [`Layer::element_type`].
    pub fn stored_weight_bytes(&self) -> usize {
        self.layers
            .iter()
            .map(|l| l.element_type().map_or(0, |t| t.size().saturating_mul(l.weights.len())))
            .fold(0usize, usize::saturating_add)
    }
}

/// A weight matrix as written: `00` + varint count + `f32`s, or `01` + varint byte count +
/// little-endian halves.
#[derive(Serialize)]
enum MatrixOut<'a> {
    F32(&'a [f32]),
    F16(HalfBytes),
}

/// Halves, written as one byte string.
struct HalfBytes(Vec<u8>);

impl Serialize for HalfBytes {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(&self.0)
    }
}

#[derive(Serialize)]
struct LayerOut<'a> {
    name: &'a str,
    inputs: u32,
    outputs: u32,
    activation: Activation,
    tied_to: Option<u32>,
    weights: MatrixOut<'a>,
    bias: &'a [f32],
}

#[derive(Serialize)]
struct ModelOut<'a> {
    kind: ModelKind,
    frame_dropout: bool,
    beams: u32,
    sequence_length: u32,
    max_range_m: f32,
    normalisation: &'a Normalisation,
    layers: Vec<LayerOut<'a>>,
    metadata: &'a TrainingMetadata,
}

/// Encodes `model` as a version 2 payload.
pub(crate) fn encode(model: &Model) -> Result<Vec<u8>, postcard::Error> {
    let layers = model
        .layers
        .iter()
        .map(|l| LayerOut {
            name: &l.name,
            inputs: l.inputs,
            outputs: l.outputs,
            activation: l.activation,
            tied_to: l.tied_to,
            weights: match l.element_type() {
                Some(ElementType::F16) => {
                    MatrixOut::F16(HalfBytes(l.weights.iter().flat_map(|&w| half::narrow(w).to_le_bytes()).collect()))
                }
                _ => MatrixOut::F32(&l.weights),
            },
            bias: &l.bias,
        })
        .collect();
    let out = ModelOut {
        kind: model.kind,
        frame_dropout: model.frame_dropout,
        beams: model.beams,
        sequence_length: model.sequence_length,
        max_range_m: model.max_range_m,
        normalisation: &model.normalisation,
        layers,
        metadata: &model.metadata,
    };
    postcard::to_allocvec(&out)
}

/// A weight matrix as read, widened to `f32`.
#[derive(Deserialize)]
enum MatrixIn {
    F32(Vec<f32>),
    F16(Widened),
}

/// Halves read from a byte string and widened.
struct Widened(Vec<f32>);

impl<'de> Deserialize<'de> for Widened {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct HalvesVisitor;
        impl Visitor<'_> for HalvesVisitor {
            type Value = Widened;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("an even number of bytes of little-endian halves")
            }
            fn visit_bytes<E: de::Error>(self, bytes: &[u8]) -> Result<Widened, E> {
                if !bytes.len().is_multiple_of(2) {
                    return Err(E::invalid_length(bytes.len(), &self));
                }
                Ok(Widened(bytes.chunks_exact(2).map(|p| half::widen(u16::from_le_bytes([p[0], p[1]]))).collect()))
            }
        }
        d.deserialize_bytes(HalvesVisitor)
    }
}

#[derive(Deserialize)]
struct LayerIn {
    name: String,
    inputs: u32,
    outputs: u32,
    activation: Activation,
    tied_to: Option<u32>,
    weights: MatrixIn,
    bias: Vec<f32>,
}

#[derive(Deserialize)]
struct ModelIn {
    kind: ModelKind,
    frame_dropout: bool,
    beams: u32,
    sequence_length: u32,
    max_range_m: f32,
    normalisation: Normalisation,
    layers: Vec<LayerIn>,
    metadata: TrainingMetadata,
}

/// Decodes a version 2 payload; returns the model and the bytes left over.
pub(crate) fn decode(payload: &[u8]) -> Result<(Model, &[u8]), postcard::Error> {
    let (m, rest) = postcard::take_from_bytes::<ModelIn>(payload)?;
    let layers = m
        .layers
        .into_iter()
        .map(|l| Layer {
            name: l.name,
            inputs: l.inputs,
            outputs: l.outputs,
            activation: l.activation,
            tied_to: l.tied_to,
            weights: match l.weights {
                MatrixIn::F32(w) => w,
                MatrixIn::F16(Widened(w)) => w,
            },
            bias: l.bias,
        })
        .collect();
    let model = Model {
        kind: m.kind,
        frame_dropout: m.frame_dropout,
        beams: m.beams,
        sequence_length: m.sequence_length,
        max_range_m: m.max_range_m,
        normalisation: m.normalisation,
        layers,
        metadata: m.metadata,
    };
    Ok((model, rest))
}
