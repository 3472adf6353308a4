//! Trajectory pictures: every trial of one setting drawn over its map.

use crate::trial::TrialRecord;
use anyhow::{Context, Result};
use mmae_sim::Grid;
use mmae_sim::render::{RenderOptions, Track, render_png};
use std::path::Path;

/// Ten distinct colours, one per start pose (tab10).
const COLOURS: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];

/// Draws the paths of `trials` over `grid` into the PNG `out`, a colour per trial; a red cross
/// marks a collision.
pub fn trajectories_png(grid: &Grid, trials: &[TrialRecord], out: &Path) -> Result<()> {
    let tracks: Vec<Track<'_>> = trials
        .iter()
        .enumerate()
        .map(|(k, t)| Track { points: &t.trajectory, colour: COLOURS[k % COLOURS.len()], collided: t.collided() })
        .collect();
    render_png(grid, &tracks, &RenderOptions::default(), out).with_context(|| format!("writing {}", out.display()))
}
