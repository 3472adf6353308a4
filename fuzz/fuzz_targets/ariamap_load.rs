//! Arbitrary bytes through the ARIA `.map` parser (`mmae_sim::ariamap::parse`, after the same
//! lossy UTF-8 decoding as `ariamap::read`), then rasterised and searched for start poses as a
//! world is loaded. Nothing may panic; the grid must hold every point of the map in an occupied
//! cell, and the start poses must be finite.
//!
//! The cell size is chosen from the map's extent so that the grid stays within about 64 cells a
//! side: the loader's own limit (10,000 cells a side) is checked by the tests, and grids of 10^8
//! cells would make each input take seconds.

#![no_main]

use glam::DVec2;
use libfuzzer_sys::fuzz_target;
use mmae_sim::ariamap::{self, RasterOptions};
use std::path::Path;

/// Cells a side the chosen resolution aims at.
const CELLS: f64 = 64.0;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("fuzz.map");
    let Ok(map) = ariamap::parse(&String::from_utf8_lossy(data), path) else { return };
    let Some(extent) = extent(&map) else { return };
    let options = RasterOptions { resolution_m: (extent / CELLS).max(0.05), ..RasterOptions::default() };
    let Ok(grid) = map.rasterise(&options, path) else { return };
    assert_eq!(grid.occupancy().len(), grid.width() * grid.height());
    for p in &map.points {
        assert!(grid.is_occupied_at(*p), "point {p} must lie in an occupied cell");
    }
    for pose in map.start_poses(&grid) {
        assert!(pose.x.is_finite() && pose.y.is_finite() && pose.theta.is_finite(), "start pose {pose:?}");
    }
});

/// The larger side of the box around everything the map holds, in metres; `None` if the map is
/// empty or the size is not finite (the rasteriser refuses such maps itself).
fn extent(map: &ariamap::AriaMap) -> Option<f64> {
    let corners = map.objects.iter().flat_map(|o| o.rectangle().into_iter().flatten());
    let positions = map.objects.iter().map(|o| o.pose.position());
    let all = map.points.iter().copied().chain(map.lines.iter().flatten().copied()).chain(corners).chain(positions);
    let (mut lo, mut hi) = (DVec2::INFINITY, DVec2::NEG_INFINITY);
    for p in all {
        (lo, hi) = (lo.min(p), hi.max(p));
    }
    // Each point is drawn as a square of the map's own resolution, which may be far larger
    // than the spread of the points (a one-point map of `Resolution: 225225` is 225 m wide).
    let size = hi - lo + DVec2::splat(map.resolution_m.unwrap_or(0.0));
    let side = size.x.max(size.y);
    side.is_finite().then_some(side)
}
