//! Default files of an evaluation: the shipped weights, and loading a model naming its file.

use anyhow::{Context, Result, bail};
use mmae_engine::Mode;
use mmae_weights::Model;
use std::path::{Path, PathBuf};

/// The shipped weights a mode runs by default, found by [`mmae_weights::shipped::path`]
/// (weights/shipped/ of a checkout, else the installed models).
pub fn default_weights(mode: Mode) -> Result<PathBuf> {
    Ok(mmae_weights::shipped::path_for_kind(mode.model_kind())?)
}

/// A default path, relative to the current folder or else to the workspace this crate was
/// built in (so that it works from anywhere in a checkout); `instead` names the flag that gives
/// it explicitly.
pub fn find(relative: &Path, instead: &str) -> Result<PathBuf> {
    if relative.exists() {
        return Ok(relative.to_path_buf());
    }
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap_or(Path::new("."));
    let there = workspace.join(relative);
    if there.exists() {
        return Ok(there);
    }
    bail!("{} not found here or in {}: give {instead}", relative.display(), workspace.display())
}

/// Loads a weights file; an error names it.
pub fn load_model(path: &Path) -> Result<Model> {
    mmae_weights::load_path(path).with_context(|| format!("loading the weights {}", path.display()))
}
