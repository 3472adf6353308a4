//! Where the shipped models are: the one place that turns "the default model for this mode"
//! into a file.
//!
//! The repository keeps two sets of models with the same file names, so the folder says which:
//! `weights/shipped/` holds the models the robot runs (trained on the reactive demonstrator,
//! compacted) and `weights/paper-recipe/` the paper's recipe, kept for comparison. Only the
//! shipped ones are installed, to [`INSTALL_DIR`].
//!
//! [`path`] looks, in this order ([`search_dirs`]), in
//!
//! 1. `weights/shipped/` under the working directory (a checkout, where `mmae` is usually run);
//! 2. the `shipped/` folder of this crate's source, fixed at compile time (a binary built
//!    from a checkout finds its models from any working directory);
//! 3. [`INSTALL_DIR`], where the install instructions and the systemd units put them,
//!
//! and names every place it looked when the file is in none of them.

use std::format;
use std::path::{Path, PathBuf};
use std::string::String;
use std::vec::Vec;

use crate::ModelKind;

/// Where an installed robot keeps the shipped models (the units' `--weights` point here).
pub const INSTALL_DIR: &str = "/usr/local/share/mmae/weights";
/// The shipped models' folder, relative to a checkout's root.
pub const SHIPPED_DIR: &str = "weights/shipped";
/// The paper-recipe models' folder, relative to a checkout's root; never a default.
pub const PAPER_RECIPE_DIR: &str = "weights/paper-recipe";

/// One of the shipped models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Shipped {
    /// `mmae.mmae`: the MMAE, run in ZCI or PGCI mode.
    Mmae,
    /// `smae.mmae`: the SMAE, the controller's default.
    Smae,
    /// `smae-frame-dropout.mmae`: the SMAE fine-tuned with whole frames dropped.
    SmaeFrameDropout,
}

impl Shipped {
    /// Every shipped model.
    pub const ALL: [Shipped; 3] = [Shipped::Mmae, Shipped::Smae, Shipped::SmaeFrameDropout];

    /// The default model of a kind: [`Shipped::Mmae`] or [`Shipped::Smae`].
    pub fn of_kind(kind: ModelKind) -> Self {
        match kind {
            ModelKind::Mmae => Shipped::Mmae,
            ModelKind::Smae => Shipped::Smae,
        }
    }

    /// Its file name.
    pub fn file_name(self) -> &'static str {
        match self {
            Shipped::Mmae => "mmae.mmae",
            Shipped::Smae => "smae.mmae",
            Shipped::SmaeFrameDropout => "smae-frame-dropout.mmae",
        }
    }

    /// Its kind and whether it was fine-tuned with frame dropout.
    pub fn kind(self) -> (ModelKind, bool) {
        match self {
            Shipped::Mmae => (ModelKind::Mmae, false),
            Shipped::Smae => (ModelKind::Smae, false),
            Shipped::SmaeFrameDropout => (ModelKind::Smae, true),
        }
    }
}

/// A shipped model is in none of the places searched.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the shipped model {file} is not in any of {}; pass --weights FILE, or install the shipped models to {INSTALL_DIR}/", list(.looked))]
pub struct NotFound {
    /// The file name looked for.
    pub file: &'static str,
    /// Every path tried, in order.
    pub looked: Vec<PathBuf>,
}

fn list(paths: &[PathBuf]) -> String {
    let names: Vec<String> = paths.iter().map(|p| format!("{}", p.display())).collect();
    names.join(", ")
}

/// The folders [`path`] searches, in order (see the module's documentation).
pub fn search_dirs() -> Vec<PathBuf> {
    // The first is relative, so that errors show the path as the user would type it.
    std::vec![
        PathBuf::from(SHIPPED_DIR),
        Path::new(env!("CARGO_MANIFEST_DIR")).join("shipped"),
        PathBuf::from(INSTALL_DIR),
    ]
}

/// The first of `dirs` holding `model`'s file.
pub fn find_in(model: Shipped, dirs: &[PathBuf]) -> Result<PathBuf, NotFound> {
    let file = model.file_name();
    let looked: Vec<PathBuf> = dirs.iter().map(|d| d.join(file)).collect();
    match looked.iter().find(|p| p.is_file()) {
        Some(p) => Ok(p.clone()),
        None => Err(NotFound { file, looked }),
    }
}

/// The shipped model's file, from the first of [`search_dirs`] that has it.
pub fn path(model: Shipped) -> Result<PathBuf, NotFound> {
    find_in(model, &search_dirs())
}

/// The shipped model a command defaults to for a kind ([`Shipped::of_kind`]).
pub fn path_for_kind(kind: ModelKind) -> Result<PathBuf, NotFound> {
    path(Shipped::of_kind(kind))
}

/// The shipped model in this checkout (the crate's `shipped/` folder), for tests and tools
/// that must use the repository's copy rather than an installed one.
pub fn workspace_path(model: Shipped) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("shipped").join(model.file_name())
}

/// The paper-recipe model of this checkout with that file name (the crate's `paper-recipe/`
/// folder); it is never a default, so there is no search.
pub fn paper_recipe_path(model: Shipped) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("paper-recipe").join(model.file_name())
}
