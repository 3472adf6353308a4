//! ARIA `.map` files, the maps of Mapper3, ARNL and MobileSim/AMRISim: read them into a world
//! and write any world as one.
//!
//! A map is a text file: an intro line (`2D-Map`, `2D-Map-Ex`, `2D-Map-Ex2` .. `2D-Map-Ex4`),
//! metadata lines `Key: values`, then data sections: `LINES` (one `x1 y1 x2 y2` a line) and
//! `DATA` (one `x y` a line), every coordinate in millimetres. What is read:
//!
//! - `DATA` points are laser returns at the map's `Resolution` (mm): each is drawn as a square
//!   of that side centred on it, so a wall of points spaced at the scan's resolution is solid.
//! - `LINES` are wall surfaces, drawn without gaps (every cell a line passes through).
//! - `Cairn:` objects (`type x y theta "desc" "icon" "name" [x1 y1 x2 y2]`):
//!   - `RobotHome`, `Dock`, `Goal` and `GoalWithHeading` are start poses (used when no
//!     `.poses` file is beside the map), in that order. A `Goal` has no heading (its theta is
//!     ignored, as ARIA says) and a rectangular `RobotHome` has none either: such a pose looks
//!     the way with the most free space.
//!   - MobileSim's box obstacles are obstacles the laser sees and the robot strikes: the
//!     type `Sim.BoxObstacle` or `BoxObstacle`, and any `SectorType` a `MapInfo:` line declares
//!     with `Sim.Obstacle=yes`. The rectangle's corners are rotated by the object's theta about
//!     the map's origin, as ARIA does. (A box declared `Sim.LaserReflect=0` is invisible to
//!     MobileSim's laser; the grid here has one layer, so the laser here sees it too.)
//!   - `Reflector` lines and `BoundaryType`s declared `IsData=1` are walls.
//!   - `ForbiddenLine` and `ForbiddenArea` are kept as what they are: rules for a navigation
//!     planner, not matter. The laser sees through them and the robot drives across them, as in
//!     MobileSim; [`AriaMap::objects`] lists them and `mmae worlds show` counts them.
//! - `NumPoints` and `NumLines` must agree with the sections; `Resolution` sets the points' size.
//!
//! Everything else is skipped and never refused: `MinPos`/`MaxPos` (the extent is computed from
//! the data, as ARIA recommends), `MapInfo` classes not listed above, `LinesAreSorted`,
//! `PointsAreSorted`, `OriginLatLongAlt`, `ObjectInfo`, `CustomInfo`, `RouteInfo`, `CairnInfo`,
//! other Cairn types, and the sections of other sensors (`Sources:`, `<sensor>_DATA`,
//! `<sensor>_LINES`; only the default sensor's data are walls). Damage is an error naming the
//! line: no `2D-Map` intro, a point or line that is not numbers, a count that disagrees, a used
//! object whose numbers are not numbers.
//!
//! [`AriaMap::rasterise`] draws the map into a [`Grid`](crate::Grid) at 0.05 m ([`DEFAULT_RESOLUTION_M`],
//! configurable), extending 1 m beyond its contents; outside the grid counts as occupied, as for
//! every world. [`write`] turns any grid back into a map MobileSim loads.

mod parse;
mod raster;
mod write;

pub use parse::{parse, read};
pub use raster::RasterOptions;
pub use write::{MIN_LINE_CELLS, format, save};

use crate::geometry::Pose;
use crate::grid::GridError;
use glam::DVec2;
use std::path::PathBuf;

/// Cell size of a rasterised map unless told otherwise, metres.
pub const DEFAULT_RESOLUTION_M: f64 = 0.05;

/// A parsed ARIA map, in metres and radians.
#[derive(Debug, Clone, PartialEq)]
pub struct AriaMap {
    /// The intro line (`2D-Map`, `2D-Map-Ex4`, ...).
    pub intro: String,
    /// `Resolution:` in metres: the spacing of the scan the points come from.
    pub resolution_m: Option<f64>,
    /// The default sensor's `DATA` points.
    pub points: Vec<DVec2>,
    /// The default sensor's `LINES`.
    pub lines: Vec<[DVec2; 2]>,
    /// The `Cairn:` objects, with what each is here.
    pub objects: Vec<MapObject>,
    /// Points and lines of other sensors' sections, left out of the grid.
    pub other_sensor_data: usize,
    /// Metadata lines of kinds not used here, skipped.
    pub skipped_lines: usize,
}

/// A `Cairn:` object of a map.
#[derive(Debug, Clone, PartialEq)]
pub struct MapObject {
    /// The Cairn type (`RobotHome`, `Goal`, `ForbiddenLine`, ...).
    pub kind: String,
    /// What it is in a simulated world.
    pub role: ObjectRole,
    /// Its pose; for rectangles and lines the rotation of `from_to` about the map's origin.
    pub pose: Pose,
    /// Its name (the label, last quoted field).
    pub name: String,
    /// The two corners of a rectangle or the two ends of a line, before rotation.
    pub from_to: Option<[DVec2; 2]>,
    /// Line number in the file (1-based).
    pub line: usize,
}

/// What a map object is in a simulated world.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjectRole {
    /// A start pose (`RobotHome`, `Dock`, `Goal`, `GoalWithHeading`).
    Start {
        /// Whether the object's theta is a heading (not for `Goal` or a rectangular home).
        heading: bool,
    },
    /// A box obstacle the simulator puts into the world.
    Obstacle,
    /// A line that is matter (`Reflector`, a `BoundaryType` with `IsData=1`).
    Wall,
    /// A `ForbiddenLine` or `ForbiddenArea`: a rule for planners, not matter.
    Forbidden,
    /// Anything else, kept but not used.
    Other,
}

impl MapObject {
    /// The corners of a rectangle, rotated about the map's origin by the object's theta, as
    /// ARIA places them (counter-clockwise, starting at `from`).
    pub fn rectangle(&self) -> Option<[DVec2; 4]> {
        let [a, b] = self.from_to?;
        let rot = DVec2::from_angle(self.pose.theta);
        Some([a, DVec2::new(b.x, a.y), b, DVec2::new(a.x, b.y)].map(|p| rot.rotate(p)))
    }

    /// The two ends of a line object, rotated like a rectangle.
    pub fn segment(&self) -> Option<[DVec2; 2]> {
        let [a, b] = self.from_to?;
        let rot = DVec2::from_angle(self.pose.theta);
        Some([rot.rotate(a), rot.rotate(b)])
    }
}

/// Errors reading, rasterising or writing an ARIA map.
#[derive(Debug, thiserror::Error)]
pub enum AriaMapError {
    /// The file could not be read.
    #[error("cannot read map file {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The first line that is not blank is not a `2D-Map` intro.
    #[error("{path}:{line}: not an ARIA map: expected the intro line '2D-Map' (or 2D-Map-Ex..Ex4), found '{text}'")]
    NoIntro {
        /// The file.
        path: PathBuf,
        /// 1-based line number (0 for an empty file).
        line: usize,
        /// What was there.
        text: String,
    },
    /// A line does not hold the numbers it must.
    #[error("{path}:{line}: {what}: expected {expected}, found '{text}'")]
    BadNumbers {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What the line is (a point, a line, `Resolution`, a `RobotHome` object, ...).
        what: String,
        /// What it must hold.
        expected: &'static str,
        /// The offending text.
        text: String,
    },
    /// `NumPoints` or `NumLines` disagrees with the section.
    #[error("{path}:{line}: {field} says {declared} but the {section} section has {found}")]
    CountMismatch {
        /// The file.
        path: PathBuf,
        /// Line of the count.
        line: usize,
        /// `NumPoints` or `NumLines`.
        field: &'static str,
        /// `DATA` or `LINES`.
        section: &'static str,
        /// The count in the header.
        declared: u64,
        /// The entries in the section.
        found: usize,
    },
    /// Nothing in the map is matter.
    #[error("{path}: the map has no points, lines or obstacles to make a world of")]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The raster would be too large.
    #[error(
        "{path}: the map spans {width_m:.0} m x {height_m:.0} m, more than {max_cells} cells a side at \
         {resolution_m} m; rasterise it coarser (e.g. mmae worlds convert --resolution 0.1)"
    )]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Width of the grid in metres.
        width_m: f64,
        /// Height of the grid in metres.
        height_m: f64,
        /// The cell size asked for.
        resolution_m: f64,
        /// The most cells a side.
        max_cells: usize,
    },
    /// The resolution asked for is not a positive number.
    #[error("resolution {0} m is not a positive number of metres")]
    BadResolution(f64),
    /// The grid could not be made.
    #[error("{path}: {source}")]
    Grid {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: GridError,
    },
    /// The map could not be written.
    #[error("cannot write map file {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}
