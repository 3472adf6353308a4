//! Worlds: a grid, a name and the starting poses that make sense in it.
//!
//! A world is named on the command line by a built-in name ([`BUILTIN_WORLDS`]), the path of a
//! ROS map_server YAML file or the path of an ARIA `.map` file; [`World::resolve`] takes all three.

use crate::ariamap::{self, AriaMapError, RasterOptions};
use crate::canvas::Canvas;
use crate::geometry::Pose;
use crate::grid::Grid;
use crate::mapserver::{self, MapError};
use crate::poses::{self, PosesError};
use glam::DVec2;
use std::path::{Path, PathBuf};

/// Resolution of the built-in worlds in metres per cell.
pub const BUILTIN_RESOLUTION_M: f64 = 0.02;
/// Free width of every built-in corridor in metres.
pub const CORRIDOR_WIDTH_M: f64 = 2.0;
/// Thickness of the walls drawn around the built-in worlds in metres.
const WALL_M: f64 = 0.1;

/// The built-in worlds: name and one-line description.
pub const BUILTIN_WORLDS: &[(&str, &str)] = &[
    ("endless", "straight corridor 100 m x 2 m, closed at both ends (pretraining data)"),
    ("short", "straight corridor 13 m x 2 m, closed at both ends (fine-tuning data)"),
    ("long", "straight corridor 30 m x 2 m, closed at both ends"),
    ("curved", "ring corridor 2 m wide, 19 m radius of curvature at the centre line"),
];

/// What kind of world it is, which decides the demonstrator that suits it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WorldKind {
    /// A straight corridor along x, centred on the origin, of the given length in metres.
    Corridor {
        /// Free length in metres.
        length_m: f64,
    },
    /// A ring corridor centred on the origin.
    Ring {
        /// Radius of the centre line in metres.
        radius_m: f64,
    },
    /// Any other map (loaded from a file or generated).
    Map,
}

/// Errors resolving or loading a world.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// Neither a built-in name nor an existing file.
    #[error("unknown world '{0}': not a built-in world ({names}) and no such file", names = builtin_names())]
    Unknown(String),
    /// The map file could not be loaded.
    #[error(transparent)]
    Map(#[from] MapError),
    /// The ARIA map file could not be loaded.
    #[error(transparent)]
    AriaMap(#[from] AriaMapError),
    /// The poses file beside the map could not be read.
    #[error(transparent)]
    Poses(#[from] PosesError),
}

/// Whether a path names an ARIA map (its extension is `map`, in any case).
pub fn is_aria_map(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("map"))
}

fn builtin_names() -> String {
    BUILTIN_WORLDS.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
}

/// A world to drive in.
#[derive(Debug, Clone)]
pub struct World {
    /// The built-in name, or the file stem of the map.
    pub name: String,
    /// What kind of world it is.
    pub kind: WorldKind,
    /// The occupancy grid.
    pub grid: Grid,
    /// Sensible starting poses (may be empty for a map without a poses file).
    pub start_poses: Vec<Pose>,
    /// The map file the world came from, if any.
    pub source: Option<PathBuf>,
}

impl World {
    /// A built-in world by name, or a map file by path: an ARIA map if its name ends in `.map`
    /// (rasterised with [`RasterOptions::default`]), else a map_server YAML file.
    pub fn resolve(spec: &str) -> Result<Self, WorldError> {
        if let Some(world) = Self::builtin(spec) {
            return Ok(world);
        }
        let path = Path::new(spec);
        if path.exists() {
            return Self::load(path);
        }
        Err(WorldError::Unknown(spec.to_string()))
    }

    /// Loads a map file: an ARIA map if its name ends in `.map`, else a map_server YAML file.
    /// Starting poses come from `<stem>.poses` beside it, if present; else an ARIA map's own
    /// (`RobotHome`, `Dock`, `Goal` objects).
    pub fn load(path: &Path) -> Result<Self, WorldError> {
        Self::load_with(path, &RasterOptions::default())
    }

    /// As [`World::load`], an ARIA map rasterised with `options`.
    pub fn load_with(path: &Path, options: &RasterOptions) -> Result<Self, WorldError> {
        let poses_path = path.with_extension("poses");
        let beside = if poses_path.exists() { Some(poses::read(&poses_path)?) } else { None };
        let (grid, start_poses) = if is_aria_map(path) {
            let map = ariamap::read(path)?;
            let grid = map.rasterise(options, path)?;
            let poses = beside.unwrap_or_else(|| map.start_poses(&grid));
            (grid, poses)
        } else {
            (mapserver::load(path)?, beside.unwrap_or_default())
        };
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        Ok(Self { name, kind: WorldKind::Map, grid, start_poses, source: Some(path.to_path_buf()) })
    }

    /// A built-in world, or `None` for an unknown name.
    pub fn builtin(name: &str) -> Option<Self> {
        match name {
            "endless" => Some(corridor("endless", 100.0)),
            "short" => Some(corridor("short", 13.0)),
            "long" => Some(corridor("long", 30.0)),
            "curved" => Some(ring("curved", 19.0)),
            _ => None,
        }
    }
}

/// A straight corridor along x, centred on the origin, 2 m wide, closed at both ends.
fn corridor(name: &str, length_m: f64) -> World {
    let half = DVec2::new(length_m / 2.0, CORRIDOR_WIDTH_M / 2.0);
    let wall = DVec2::splat(WALL_M);
    let mut canvas = Canvas::new(-half - wall, half + wall, BUILTIN_RESOLUTION_M, true);
    canvas.rect(-half, half, false);
    let end = length_m / 2.0 - 1.5;
    let start_poses = vec![
        Pose::from_degrees(-end, 0.0, 0.0),
        Pose::from_degrees(end, 0.0, 180.0),
        Pose::from_degrees(0.0, 0.0, 0.0),
        Pose::from_degrees(0.0, 0.4, 15.0),
        Pose::from_degrees(0.0, -0.4, -165.0),
    ];
    World {
        name: name.to_string(),
        kind: WorldKind::Corridor { length_m },
        grid: canvas.into_grid().expect("built-in corridor is a valid grid"),
        start_poses,
        source: None,
    }
}

/// A ring corridor 2 m wide around the origin with centre-line radius `radius_m`.
fn ring(name: &str, radius_m: f64) -> World {
    let outer = radius_m + CORRIDOR_WIDTH_M / 2.0;
    let inner = radius_m - CORRIDOR_WIDTH_M / 2.0;
    let extent = DVec2::splat(outer + WALL_M);
    let mut canvas = Canvas::new(-extent, extent, BUILTIN_RESOLUTION_M, true);
    canvas.annulus(DVec2::ZERO, inner, outer, false);
    let on_ring = |deg: f64, ccw: bool| {
        let a = deg.to_radians();
        let heading = if ccw { deg + 90.0 } else { deg - 90.0 };
        Pose::from_degrees(radius_m * a.cos(), radius_m * a.sin(), heading)
    };
    let start_poses = vec![
        on_ring(0.0, true),
        on_ring(90.0, true),
        on_ring(180.0, true),
        on_ring(270.0, false),
        on_ring(45.0, false),
    ];
    World {
        name: name.to_string(),
        kind: WorldKind::Ring { radius_m },
        grid: canvas.into_grid().expect("built-in ring is a valid grid"),
        start_poses,
        source: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_corridors_are_two_metres_wide_and_closed() {
        for (name, length) in [("short", 13.0), ("long", 30.0), ("endless", 100.0)] {
            let w = World::builtin(name).unwrap();
            let g = &w.grid;
            // Free just inside the walls, occupied just outside.
            assert!(!g.is_occupied_at(DVec2::new(0.0, 0.99)));
            assert!(!g.is_occupied_at(DVec2::new(0.0, -0.99)));
            assert!(g.is_occupied_at(DVec2::new(0.0, 1.01)));
            assert!(g.is_occupied_at(DVec2::new(0.0, -1.01)));
            assert!(!g.is_occupied_at(DVec2::new(length / 2.0 - 0.01, 0.0)));
            assert!(g.is_occupied_at(DVec2::new(length / 2.0 + 0.01, 0.0)));
            assert!(g.is_occupied_at(DVec2::new(-length / 2.0 - 0.01, 0.0)));
            for p in &w.start_poses {
                assert!(g.clearance_at(p.position()) > 0.5, "{name}: {p:?}");
            }
        }
    }

    #[test]
    fn ring_has_nineteen_metre_centre_line() {
        let w = World::builtin("curved").unwrap();
        for deg in (0..360).step_by(7) {
            let a = (deg as f64).to_radians();
            let d = DVec2::new(a.cos(), a.sin());
            assert!(!w.grid.is_occupied_at(d * 18.05));
            assert!(!w.grid.is_occupied_at(d * 19.95));
            assert!(w.grid.is_occupied_at(d * 17.95));
            assert!(w.grid.is_occupied_at(d * 20.05));
        }
    }

    #[test]
    fn unknown_world_names_the_choices() {
        let err = World::resolve("nowhere").unwrap_err().to_string();
        assert!(err.contains("nowhere") && err.contains("endless") && err.contains("curved"), "{err}");
    }
}
