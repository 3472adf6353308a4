//! A human-readable description of a model.

use alloc::string::String;
use core::fmt::Write;

use crate::model::Model;

impl Model {
    /// Several lines describing the model for people, e.g. for `mmae inspect`: kind, variant,
    /// input sizes, each layer with its size and tie, parameter count, normalisation, metadata
    /// and validation errors. Works on invalid models too.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        // Writing to a String cannot fail.
        let _ = self.write_summary(&mut s);
        s
    }

    fn write_summary(&self, s: &mut String) -> core::fmt::Result {
        let variant = if self.frame_dropout { "frame dropout" } else { "standard" };
        writeln!(s, "{} model ({variant})", self.kind)?;
        writeln!(
            s,
            "input: {} frames x {} beams ({} laser values, {} command values), max range {} m",
            self.sequence_length,
            self.beams,
            self.laser_len(),
            self.command_len(),
            self.max_range_m
        )?;
        writeln!(s, "layers:")?;
        let width = self.layers.iter().map(|l| l.name.len()).max().unwrap_or(0);
        for (i, l) in self.layers.iter().enumerate() {
            write!(s, "  {i} {:width$}  {:>5} -> {:<5} {:<7}  ", l.name, l.inputs, l.outputs, l.activation)?;
            match l.tied_to {
                Some(t) => {
                    let target = self.layers.get(t as usize).map_or("?", |target| target.name.as_str());
                    write!(s, "weights tied to {t} ({target}, transposed)")?;
                }
                None => {
                    let stored = l.element_type().unwrap_or(crate::ElementType::F32);
                    write!(s, "{} weights ({stored})", l.weights.len())?;
                }
            }
            writeln!(s, ", {} bias", l.bias.len())?;
        }
        writeln!(s, "parameters: {}", self.parameter_count())?;
        let n = &self.normalisation;
        writeln!(
            s,
            "normalisation: laser mean {} std {}; linear mean {} std {}; angular mean {} std {}",
            n.laser_mean, n.laser_std, n.linear_mean, n.linear_std, n.angular_mean, n.angular_std
        )?;
        let m = &self.metadata;
        writeln!(
            s,
            "training: {} epochs, seed {}, by {}, created {} (unix s)",
            m.epochs, m.seed, m.tool_version, m.created_unix_s
        )?;
        if m.dataset_digests.is_empty() {
            writeln!(s, "datasets: none recorded")?;
        } else {
            writeln!(s, "datasets:")?;
            for d in &m.dataset_digests {
                writeln!(s, "  {d}")?;
            }
        }
        if !m.hyperparameters.is_empty() {
            writeln!(s, "hyperparameters:")?;
            for (k, v) in &m.hyperparameters {
                writeln!(s, "  {k} = {v}")?;
            }
        }
        if m.validation_errors.is_empty() {
            writeln!(s, "validation errors: none recorded")?;
        } else {
            writeln!(s, "validation errors:")?;
            for (k, v) in &m.validation_errors {
                writeln!(s, "  {k} = {v}")?;
            }
        }
        Ok(())
    }
}
