//! An MCAP file that every message logged on a Foxglove context goes to, written to
//! `FILE.partial` and renamed to `FILE` once complete, as the data sets are.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context as _, Result};
use foxglove::{Context, McapWriterHandle};

/// Name of the MCAP metadata record that holds a data set's header (`mmae mcap export`).
pub const DATASET_METADATA: &str = "mmae.dataset";
/// Name of the MCAP metadata record that holds an evaluation trial's settings (`mmae eval --mcap`).
pub const TRIAL_METADATA: &str = "mmae.trial";
/// Name of the MCAP metadata record that holds an evaluation trial's result (`mmae eval --mcap`).
pub const OUTCOME_METADATA: &str = "mmae.outcome";

/// An MCAP file being written.
pub struct McapFile {
    handle: McapWriterHandle<BufWriter<File>>,
    partial: PathBuf,
    path: PathBuf,
}

impl McapFile {
    /// Starts recording `context` into `path` (through `path.partial`); zstd-compressed chunks.
    pub fn create(context: &Arc<Context>, path: &Path) -> Result<Self> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let mut partial = path.as_os_str().to_owned();
        partial.push(".partial");
        let partial = PathBuf::from(partial);
        let file = File::create(&partial).with_context(|| format!("creating {}", partial.display()))?;
        let handle = context
            .mcap_writer()
            .create(BufWriter::new(file))
            .with_context(|| format!("starting the MCAP log {}", partial.display()))?;
        Ok(Self { handle, partial, path: path.to_path_buf() })
    }

    /// Adds a metadata record (name and string pairs).
    pub fn metadata(&self, name: &str, values: BTreeMap<String, String>) -> Result<()> {
        self.handle.write_metadata(name, values).with_context(|| format!("writing metadata {name} to the MCAP log"))
    }

    /// Writes the summary, syncs and renames the file to its name; returns the path.
    pub fn finish(self) -> Result<PathBuf> {
        let writer = self.handle.close().with_context(|| format!("finishing {}", self.partial.display()))?;
        let file = writer.into_inner().map_err(|e| e.into_error()).context("flushing the MCAP log")?;
        file.sync_all().context("syncing the MCAP log")?;
        std::fs::rename(&self.partial, &self.path)
            .with_context(|| format!("renaming {} to {}", self.partial.display(), self.path.display()))?;
        Ok(self.path)
    }
}
