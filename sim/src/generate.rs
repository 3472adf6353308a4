//! Random complex worlds, in the spirit of the paper's complex test environment.
//!
//! A world is carved out of solid rock: starting from one straight corridor, a network grows by
//! attaching pieces to the open ends ("ports") of what is already there, or to the side of a
//! straight corridor (making a T-junction) — straight corridors, left and right corners, T- and
//! Y-junctions, S-bends, open areas with pillars, wide corridors with obstacles and corridors
//! with a doorway. A piece is only accepted if it stays inside the
//! map with a solid margin and keeps a solid wall of [`GeneratorConfig::wall_thickness_m`]
//! between itself and everything it is not attached to. Afterwards, dead ends that face other
//! corridors are joined to them by short straight corridors (loops).
//!
//! Since every piece is attached to the network and obstacles, pillars and doorways always leave
//! a passage of at least [`MIN_PASSAGE_M`], the free space is one connected region; a final
//! flood fill from the first corridor fills any pocket that rasterisation may have cut off, so
//! the guarantee holds cell by cell (4-connected).
//!
//! The same seed and configuration give the same world, bit for bit.

use crate::canvas::{Canvas, segment_distance};
use crate::geometry::Pose;
use crate::grid::Grid;
use crate::mapserver::{self, MapError};
use crate::poses;
use glam::DVec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::{Path, PathBuf};

/// The narrowest passage the generator ever leaves, in metres (doorways, beside obstacles and
/// pillars); corridors are at least this wide too.
pub const MIN_PASSAGE_M: f64 = 0.9;

/// The resolution is coarsened so that no side of the grid has more cells than this.
const MAX_CELLS_PER_SIDE: f64 = 5000.0;

/// Passages are planned this much wider than [`MIN_PASSAGE_M`] so that rasterisation cannot
/// narrow them below it.
const PASSAGE_MARGIN_M: f64 = 0.1;

/// Relative weights of the piece kinds the network grows from (0 disables a kind).
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureWeights {
    /// Straight corridors.
    pub corridor: f64,
    /// Left and right corners.
    pub corner: f64,
    /// T-junctions.
    pub t_junction: f64,
    /// Y-junctions.
    pub y_junction: f64,
    /// S-bends.
    pub s_bend: f64,
    /// Open areas with pillars.
    pub open_area: f64,
    /// Wide corridors with obstacles.
    pub obstacle: f64,
    /// Corridors with a doorway.
    pub doorway: f64,
}

impl Default for FeatureWeights {
    fn default() -> Self {
        Self {
            corridor: 2.0,
            corner: 3.0,
            t_junction: 2.0,
            y_junction: 1.5,
            s_bend: 1.5,
            open_area: 1.0,
            obstacle: 1.5,
            doorway: 1.5,
        }
    }
}

/// Parameters of the world generator. Ranges are `(min, max)`; values that make no sense
/// (non-finite, negative, reversed ranges, widths below [`MIN_PASSAGE_M`]) are corrected by
/// [`generate`] rather than refused, and the resolution is coarsened if a side of the map would
/// exceed 5000 cells.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneratorConfig {
    /// Map width in metres (along x); the map is centred on the origin.
    pub width_m: f64,
    /// Map height in metres (along y).
    pub height_m: f64,
    /// Grid resolution in metres per cell.
    pub resolution_m: f64,
    /// Solid margin in metres between any free space and the map's border.
    pub wall_margin_m: f64,
    /// Minimum solid wall in metres between pieces that are not attached to each other.
    pub wall_thickness_m: f64,
    /// Number of pieces to grow the network from (the first corridor is always placed and
    /// counts); fewer are placed when the map is full.
    pub features: usize,
    /// Which kinds of piece to grow, and how often.
    pub weights: FeatureWeights,
    /// Free width of corridors in metres.
    pub corridor_width_m: (f64, f64),
    /// Length of corridor segments in metres.
    pub segment_length_m: (f64, f64),
    /// Heading change at corners in degrees.
    pub corner_turn_deg: (f64, f64),
    /// Angle between a Y-junction's stem and each of its arms in degrees.
    pub branch_spread_deg: (f64, f64),
    /// Centre-line radius of the arcs of S-bends in metres.
    pub bend_radius_m: (f64, f64),
    /// Side (rectangles) or diameter (discs) of open areas in metres.
    pub open_area_size_m: (f64, f64),
    /// Largest number of pillars in an open area.
    pub max_pillars: usize,
    /// Diameter of pillars and obstacles in metres (side length for square ones).
    pub obstacle_size_m: (f64, f64),
    /// Free width of doorways in metres.
    pub doorway_width_m: (f64, f64),
    /// Longest straight corridor in metres that may join a dead end to another corridor
    /// (0 leaves dead ends alone).
    pub max_loop_length_m: f64,
    /// Number of start poses to choose.
    pub start_poses: usize,
    /// Minimum clearance of a start pose in metres (distance to the nearest occupied cell).
    pub start_clearance_m: f64,
}

impl Default for GeneratorConfig {
    fn default() -> Self {
        Self {
            width_m: 40.0,
            height_m: 40.0,
            resolution_m: 0.05,
            wall_margin_m: 1.0,
            wall_thickness_m: 0.5,
            features: 40,
            weights: FeatureWeights::default(),
            corridor_width_m: (1.2, 3.0),
            segment_length_m: (3.0, 9.0),
            corner_turn_deg: (30.0, 135.0),
            branch_spread_deg: (25.0, 60.0),
            bend_radius_m: (2.0, 5.0),
            open_area_size_m: (4.0, 9.0),
            max_pillars: 4,
            obstacle_size_m: (0.3, 0.8),
            doorway_width_m: (0.9, 1.1),
            max_loop_length_m: 8.0,
            start_poses: 10,
            start_clearance_m: 0.6,
        }
    }
}

/// The kind of a placed [`Feature`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum FeatureKind {
    /// A straight corridor.
    Corridor,
    /// A corner.
    Corner,
    /// A T-junction.
    TJunction,
    /// A Y-junction.
    YJunction,
    /// An S-bend.
    SBend,
    /// An open area.
    OpenArea,
    /// An obstacle in a corridor.
    Obstacle,
    /// A doorway.
    Doorway,
    /// A corridor joining a dead end to another corridor.
    Loop,
}

/// Something the generator placed, for logs and tests (positions in metres, map frame).
#[derive(Debug, Clone, PartialEq)]
pub enum Feature {
    /// A straight corridor from `from` to `to` (centre line).
    Corridor {
        /// Start of the centre line.
        from: DVec2,
        /// End of the centre line.
        to: DVec2,
        /// Free width in metres.
        width_m: f64,
    },
    /// A corner.
    Corner {
        /// Where the centre lines meet.
        at: DVec2,
        /// Heading change in degrees (positive = left).
        turn_deg: f64,
        /// Free width in metres.
        width_m: f64,
    },
    /// A T-junction.
    TJunction {
        /// Where the centre lines meet.
        at: DVec2,
        /// Narrowest free width of its corridors in metres.
        width_m: f64,
    },
    /// A Y-junction.
    YJunction {
        /// Where the centre lines meet.
        at: DVec2,
        /// Angle between the two arms in degrees.
        spread_deg: f64,
        /// Narrowest free width of its corridors in metres.
        width_m: f64,
    },
    /// An S-bend: two opposite arcs.
    SBend {
        /// Start of the centre line.
        from: DVec2,
        /// End of the centre line.
        to: DVec2,
        /// Centre-line radius of the arcs in metres.
        radius_m: f64,
        /// Free width in metres.
        width_m: f64,
    },
    /// An open area (rectangle or disc), possibly with pillars.
    OpenArea {
        /// Centre of the area.
        centre: DVec2,
        /// Length and breadth of a rectangle, or the diameter twice for a disc, in metres.
        size_m: DVec2,
        /// Whether it is a disc.
        round: bool,
        /// Number of pillars in it.
        pillars: usize,
    },
    /// An obstacle in a wide corridor.
    Obstacle {
        /// Centre of the obstacle.
        centre: DVec2,
        /// Diameter or side in metres.
        size_m: f64,
        /// The wider of the free gaps beside it, in metres.
        gap_m: f64,
    },
    /// A doorway: a short narrowing with wall on both sides.
    Doorway {
        /// Centre of the opening.
        at: DVec2,
        /// Free width of the opening in metres.
        width_m: f64,
        /// Free width of the corridor it is in, in metres.
        corridor_width_m: f64,
    },
    /// A straight corridor that closes a loop.
    Loop {
        /// The dead end it starts from.
        from: DVec2,
        /// Where it meets the other corridor.
        to: DVec2,
        /// Free width in metres.
        width_m: f64,
    },
}

impl Feature {
    /// The kind of feature.
    pub fn kind(&self) -> FeatureKind {
        match self {
            Feature::Corridor { .. } => FeatureKind::Corridor,
            Feature::Corner { .. } => FeatureKind::Corner,
            Feature::TJunction { .. } => FeatureKind::TJunction,
            Feature::YJunction { .. } => FeatureKind::YJunction,
            Feature::SBend { .. } => FeatureKind::SBend,
            Feature::OpenArea { .. } => FeatureKind::OpenArea,
            Feature::Obstacle { .. } => FeatureKind::Obstacle,
            Feature::Doorway { .. } => FeatureKind::Doorway,
            Feature::Loop { .. } => FeatureKind::Loop,
        }
    }

    /// The narrowest passage the feature leaves, in metres (`None` for open areas, whose
    /// pillars keep at least [`MIN_PASSAGE_M`] from everything by construction).
    pub fn passage_m(&self) -> Option<f64> {
        match *self {
            Feature::Corridor { width_m, .. }
            | Feature::Corner { width_m, .. }
            | Feature::TJunction { width_m, .. }
            | Feature::YJunction { width_m, .. }
            | Feature::SBend { width_m, .. }
            | Feature::Doorway { width_m, .. }
            | Feature::Loop { width_m, .. } => Some(width_m),
            Feature::Obstacle { gap_m, .. } => Some(gap_m),
            Feature::OpenArea { .. } => None,
        }
    }
}

/// A generated world.
#[derive(Debug, Clone)]
pub struct GeneratedWorld {
    /// The occupancy grid (centred on the origin).
    pub grid: Grid,
    /// Start poses on corridor centre lines, heading along the corridor, spread over the map.
    pub start_poses: Vec<Pose>,
    /// What was placed, in order.
    pub features: Vec<Feature>,
}

/// Errors writing a generated world.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The map (YAML and PNG) could not be written.
    #[error(transparent)]
    Map(#[from] MapError),
    /// The poses file could not be written.
    #[error("cannot write poses file {path}: {source}")]
    Poses {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Writes `dir/world.yaml`, `dir/world.png` and `dir/world.poses` and returns the YAML path, so
/// that [`crate::World::load`] of it gets the grid and the start poses.
pub fn write(world: &GeneratedWorld, dir: &Path) -> Result<PathBuf, WriteError> {
    write_map(&world.grid, &world.start_poses, dir)
}

/// Writes `dir/world.yaml`, `dir/world.png` and `dir/world.poses` for any grid and its poses
/// and returns the YAML path.
pub fn write_map(grid: &Grid, start_poses: &[Pose], dir: &Path) -> Result<PathBuf, WriteError> {
    let yaml = mapserver::save(grid, dir, "world")?;
    let path = yaml.with_extension("poses");
    std::fs::write(&path, poses::format(start_poses)).map_err(|source| WriteError::Poses { path, source })?;
    Ok(yaml)
}

/// Generates a world from a seed. The map is `width_m` x `height_m`, centred on the origin.
/// If the map is too small for even one corridor, the grid is solid and there are no poses;
/// fewer than `start_poses` poses are returned when the corridors do not offer enough places
/// with the required clearance.
pub fn generate(seed: u64, config: &GeneratorConfig) -> GeneratedWorld {
    let cfg = config.sanitized();
    let mut builder = Builder::new(seed, &cfg);
    builder.grow();
    builder.close_loops();
    builder.finish()
}

impl GeneratorConfig {
    /// A copy with every value brought into a usable range.
    fn sanitized(&self) -> Self {
        let d = Self::default();
        let positive = |v: f64, default: f64| if v.is_finite() && v > 0.0 { v } else { default };
        let non_negative = |v: f64, default: f64| if v.is_finite() && v >= 0.0 { v } else { default };
        let range = |r: (f64, f64), default: (f64, f64), lo: f64, hi: f64| {
            let (a, b) = if r.0.is_finite() && r.1.is_finite() { r } else { default };
            let (a, b) = (a.min(b).clamp(lo, hi), a.max(b).clamp(lo, hi));
            (a, b)
        };
        let width_m = positive(self.width_m, d.width_m);
        let height_m = positive(self.height_m, d.height_m);
        // Keep the grid (and its clearance field) to a size that fits in memory.
        let resolution_m = positive(self.resolution_m, d.resolution_m).max(width_m.max(height_m) / MAX_CELLS_PER_SIDE);
        let weight = |w: f64| if w.is_finite() && w > 0.0 { w } else { 0.0 };
        let w = &self.weights;
        Self {
            width_m,
            height_m,
            resolution_m,
            wall_margin_m: non_negative(self.wall_margin_m, d.wall_margin_m),
            wall_thickness_m: non_negative(self.wall_thickness_m, d.wall_thickness_m).max(2.0 * resolution_m),
            features: self.features.min(10_000),
            weights: FeatureWeights {
                corridor: weight(w.corridor),
                corner: weight(w.corner),
                t_junction: weight(w.t_junction),
                y_junction: weight(w.y_junction),
                s_bend: weight(w.s_bend),
                open_area: weight(w.open_area),
                obstacle: weight(w.obstacle),
                doorway: weight(w.doorway),
            },
            corridor_width_m: range(self.corridor_width_m, d.corridor_width_m, MIN_PASSAGE_M, 1e3),
            segment_length_m: range(self.segment_length_m, d.segment_length_m, 0.5, 1e4),
            corner_turn_deg: range(self.corner_turn_deg, d.corner_turn_deg, 5.0, 170.0),
            branch_spread_deg: range(self.branch_spread_deg, d.branch_spread_deg, 10.0, 80.0),
            bend_radius_m: range(self.bend_radius_m, d.bend_radius_m, 0.5, 1e4),
            open_area_size_m: range(self.open_area_size_m, d.open_area_size_m, 1.0, 1e4),
            max_pillars: self.max_pillars.min(100),
            obstacle_size_m: range(self.obstacle_size_m, d.obstacle_size_m, 2.0 * resolution_m, 1e3),
            doorway_width_m: range(self.doorway_width_m, d.doorway_width_m, MIN_PASSAGE_M, 1e3),
            max_loop_length_m: non_negative(self.max_loop_length_m, d.max_loop_length_m),
            start_poses: self.start_poses.min(100_000),
            start_clearance_m: non_negative(self.start_clearance_m, d.start_clearance_m),
        }
    }
}

/// Uniform sample in `[lo, hi)`, or `lo` for an empty range.
fn uniform(rng: &mut ChaCha8Rng, (lo, hi): (f64, f64)) -> f64 {
    if hi > lo { rng.random_range(lo..hi) } else { lo }
}

/// Unit vector at angle `a`.
fn dir(a: f64) -> DVec2 {
    DVec2::from_angle(a)
}

/// A region to carve or fill.
#[derive(Debug, Clone)]
enum Shape {
    /// All points within `r` of the segment `a`–`b`.
    Capsule { a: DVec2, b: DVec2, r: f64 },
    /// All points within `r` of `c`.
    Disc { c: DVec2, r: f64 },
    /// A convex polygon.
    Poly(Vec<DVec2>),
}

impl Shape {
    /// A rectangle centred on `c`, `half_len` along `heading` and `half_wid` across it.
    fn rect(c: DVec2, heading: f64, half_len: f64, half_wid: f64) -> Self {
        let (u, v) = (dir(heading) * half_len, dir(heading).perp() * half_wid);
        Shape::Poly(vec![c - u - v, c + u - v, c + u + v, c - u + v])
    }

    /// Distance from `p` to the shape (0 inside).
    fn distance(&self, p: DVec2) -> f64 {
        match self {
            Shape::Capsule { a, b, r } => (segment_distance(p, *a, *b) - r).max(0.0),
            Shape::Disc { c, r } => (p.distance(*c) - r).max(0.0),
            Shape::Poly(v) => {
                let n = v.len();
                let mut sign = 0.0_f64;
                let mut inside = true;
                for k in 0..n {
                    let c = (v[(k + 1) % n] - v[k]).perp_dot(p - v[k]);
                    if c != 0.0 {
                        if sign != 0.0 && c.signum() != sign {
                            inside = false;
                            break;
                        }
                        sign = c.signum();
                    }
                }
                if inside {
                    0.0
                } else {
                    (0..n).map(|k| segment_distance(p, v[k], v[(k + 1) % n])).fold(f64::INFINITY, f64::min)
                }
            }
        }
    }

    /// Axis-aligned bounding box.
    fn bbox(&self) -> (DVec2, DVec2) {
        match self {
            Shape::Capsule { a, b, r } => (a.min(*b) - *r, a.max(*b) + *r),
            Shape::Disc { c, r } => (*c - *r, *c + *r),
            Shape::Poly(v) => (
                v.iter().copied().fold(DVec2::INFINITY, DVec2::min),
                v.iter().copied().fold(DVec2::NEG_INFINITY, DVec2::max),
            ),
        }
    }

    /// Centre and radius of a circle holding the shape.
    fn bounding_circle(&self) -> (DVec2, f64) {
        let (lo, hi) = self.bbox();
        ((lo + hi) * 0.5, (hi - lo).length() * 0.5)
    }

    fn paint(&self, canvas: &mut Canvas, occupied: bool) {
        match self {
            Shape::Capsule { a, b, r } => canvas.capsule(*a, *b, *r, occupied),
            Shape::Disc { c, r } => canvas.disc(*c, *r, occupied),
            Shape::Poly(v) => canvas.convex_polygon(v, occupied),
        }
    }
}

/// An open end of the network that a piece can be attached to.
#[derive(Debug, Clone, Copy)]
struct Port {
    pos: DVec2,
    heading: f64,
    width: f64,
}

/// A stretch of corridor centre line (start poses are chosen on these).
#[derive(Debug, Clone, Copy)]
struct CentreLine {
    a: DVec2,
    b: DVec2,
    /// Free width of the corridor around it.
    width: f64,
    /// Whether side branches may start from it.
    branch: bool,
}

impl CentreLine {
    fn new(a: DVec2, b: DVec2, width: f64) -> Self {
        Self { a, b, width, branch: true }
    }
}

/// A candidate piece of the network.
#[derive(Debug, Default)]
struct Piece {
    /// Regions made free.
    carve: Vec<Shape>,
    /// Painted after all carving, in order: `true` = occupied (obstacles, door walls).
    details: Vec<(Shape, bool)>,
    /// New open ends.
    ports: Vec<Port>,
    /// Corridor centre lines.
    lines: Vec<CentreLine>,
    /// What it is.
    features: Vec<Feature>,
    /// Width of the first region, which starts at the port it is attached to.
    first_width: f64,
}

/// The kinds of piece the network grows from.
const GROWN_KINDS: [FeatureKind; 8] = [
    FeatureKind::Corridor,
    FeatureKind::Corner,
    FeatureKind::TJunction,
    FeatureKind::YJunction,
    FeatureKind::SBend,
    FeatureKind::OpenArea,
    FeatureKind::Obstacle,
    FeatureKind::Doorway,
];

struct Builder<'a> {
    cfg: &'a GeneratorConfig,
    rng: ChaCha8Rng,
    /// Cells are `false` (free) where some piece has carved.
    claimed: Canvas,
    /// Map bounds in metres.
    min: DVec2,
    max: DVec2,
    pieces: Vec<Piece>,
    /// Open ends still to grow from, with their failure counts.
    frontier: Vec<(Port, u32)>,
    /// Open ends given up on.
    dead_ends: Vec<Port>,
    /// Widest first corridor the piece being built may have (set per attempt).
    width_cap: f64,
}

impl<'a> Builder<'a> {
    fn new(seed: u64, cfg: &'a GeneratorConfig) -> Self {
        let half = DVec2::new(cfg.width_m, cfg.height_m) * 0.5;
        let res = cfg.resolution_m;
        let cells = DVec2::new((cfg.width_m / res).round().max(1.0), (cfg.height_m / res).round().max(1.0));
        // Half a cell short of the exact size so that Canvas's ceil() cannot add a cell.
        let claimed = Canvas::new(-half, -half + (cells - 0.5) * res, res, true);
        let max = -half + cells * res;
        Self {
            cfg,
            rng: ChaCha8Rng::seed_from_u64(seed),
            claimed,
            min: -half,
            max,
            pieces: Vec::new(),
            frontier: Vec::new(),
            dead_ends: Vec::new(),
            width_cap: f64::INFINITY,
        }
    }

    /// Grows the network piece by piece.
    fn grow(&mut self) {
        if !self.place_first() {
            return;
        }
        let weights = {
            let w = &self.cfg.weights;
            [w.corridor, w.corner, w.t_junction, w.y_junction, w.s_bend, w.open_area, w.obstacle, w.doorway]
        };
        // Every enabled kind is tried early, so that even small maps show the variety.
        let mut pending: Vec<FeatureKind> =
            GROWN_KINDS.iter().zip(weights).filter(|(_, w)| *w > 0.0).map(|(k, _)| *k).collect();
        for k in (1..pending.len()).rev() {
            let j = self.rng.random_range(0..=k);
            pending.swap(k, j);
        }
        let total: f64 = weights.iter().sum();
        let mut budget = self.cfg.features.saturating_mul(60).max(100);
        let mut placed = 1;
        while placed < self.cfg.features && budget > 0 && total > 0.0 {
            let kind = match pending.pop() {
                Some(kind) => kind,
                None => {
                    let mut x = self.rng.random_range(0.0..total);
                    let mut pick = GROWN_KINDS[0];
                    for (k, w) in GROWN_KINDS.iter().zip(weights) {
                        if w > 0.0 {
                            pick = *k;
                            if x < w {
                                break;
                            }
                            x -= w;
                        }
                    }
                    pick
                }
            };
            for _ in 0..8 {
                if budget == 0 {
                    break;
                }
                budget -= 1;
                // Open ends first; branching off the side of a corridor keeps the network
                // growing once the ends have run into walls or the border.
                if !self.frontier.is_empty() && self.rng.random_bool(0.7) {
                    let idx = self.rng.random_range(0..self.frontier.len());
                    let port = self.frontier[idx].0;
                    self.width_cap = f64::INFINITY;
                    let piece = self.build(kind, port);
                    if let Some(piece) = piece.filter(|p| self.fits(p, Some(port), None)) {
                        self.frontier.remove(idx);
                        self.commit(piece);
                        placed += 1;
                        break;
                    }
                    self.frontier[idx].1 += 1;
                    if self.frontier[idx].1 >= 12 {
                        let (port, _) = self.frontier.remove(idx);
                        self.dead_ends.push(port);
                    }
                } else if let Some((port, junction)) = self.side_port() {
                    // The new corridor's end cap must not bulge through the far wall.
                    self.width_cap = 2.0 * port.width - 0.1;
                    let piece = self.build(kind, port);
                    if let Some(mut piece) = piece.filter(|p| self.fits(p, Some(port), None)) {
                        let width_m = port.width.min(piece.first_width);
                        piece.features.insert(0, Feature::TJunction { at: junction, width_m });
                        self.commit(piece);
                        placed += 1;
                        break;
                    }
                }
            }
        }
        let rest: Vec<Port> = self.frontier.drain(..).map(|(p, _)| p).collect();
        self.dead_ends.extend(rest);
    }

    /// A port on the wall of a random straight corridor, heading away from it, and the point
    /// on its centre line where the branch meets it.
    fn side_port(&mut self) -> Option<(Port, DVec2)> {
        let lines: Vec<CentreLine> =
            self.pieces.iter().flat_map(|p| p.lines.iter()).filter(|l| l.branch).copied().collect();
        if lines.is_empty() {
            return None;
        }
        for _ in 0..8 {
            let line = lines[self.rng.random_range(0..lines.len())];
            let len = line.a.distance(line.b);
            // Away from the ends, where junctions and corners are.
            let keep = line.width / 2.0 + 1.0;
            if len < 2.0 * keep + 0.5 {
                continue;
            }
            let u = (line.b - line.a) / len;
            let junction = line.a + u * self.rng.random_range(keep..len - keep);
            let side = if self.rng.random_bool(0.5) { 1.0 } else { -1.0 };
            let normal = u.perp() * side;
            // A branch that opened next to a doorway could bypass it (next to obstacles it only
            // widens the passage).
            let reach = self.cfg.corridor_width_m.1 / 2.0 + 0.5;
            let near_door = self.pieces.iter().flat_map(|p| p.features.iter()).any(|f| match f {
                Feature::Doorway { at, corridor_width_m, .. } => at.distance(junction) < corridor_width_m / 2.0 + reach,
                _ => false,
            });
            if near_door {
                continue;
            }
            let port =
                Port { pos: junction + normal * (line.width / 2.0), heading: normal.to_angle(), width: line.width };
            return Some((port, junction));
        }
        None
    }

    /// Places the first straight corridor near the middle of the map.
    fn place_first(&mut self) -> bool {
        let size = self.max - self.min;
        let cfg = self.cfg;
        for attempt in 0..60 {
            let w = uniform(&mut self.rng, cfg.corridor_width_m);
            // Shorter and shorter, in case the map is small.
            let shrink = 0.93_f64.powi(attempt);
            // Long, so that it has room for side branches.
            let len = uniform(&mut self.rng, (cfg.segment_length_m.1 * 0.7, cfg.segment_length_m.1)) * shrink;
            let centre =
                self.min + size * DVec2::new(self.rng.random_range(0.35..0.65), self.rng.random_range(0.35..0.65));
            let h = self.rng.random_range(-PI..PI);
            let (a, b) = (centre - dir(h) * len * 0.5, centre + dir(h) * len * 0.5);
            let piece = Piece {
                carve: vec![Shape::Capsule { a, b, r: w / 2.0 }],
                ports: vec![Port { pos: b, heading: h, width: w }, Port { pos: a, heading: h + PI, width: w }],
                lines: vec![CentreLine::new(a, b, w)],
                features: vec![Feature::Corridor { from: a, to: b, width_m: w }],
                first_width: w,
                ..Piece::default()
            };
            if self.fits(&piece, None, None) {
                self.commit(piece);
                return true;
            }
        }
        false
    }

    /// Records a piece: claims its cells and opens its ports.
    fn commit(&mut self, piece: Piece) {
        for shape in &piece.carve {
            shape.paint(&mut self.claimed, false);
        }
        self.frontier.extend(piece.ports.iter().map(|p| (*p, 0)));
        self.pieces.push(piece);
    }

    /// Whether a piece stays inside the map with its margin and keeps a wall of
    /// `wall_thickness_m` from every claimed cell, except near the port it is attached to and
    /// near `target` (where a loop joins).
    fn fits(&self, piece: &Piece, port: Option<Port>, target: Option<(DVec2, f64)>) -> bool {
        let cfg = self.cfg;
        let res = cfg.resolution_m;
        let wall = cfg.wall_thickness_m;
        let exempt = port.map(|p| (p.pos, (piece.first_width / 2.0 + wall).max(p.width / 2.0) + 2.0 * res));
        let margin = DVec2::splat(cfg.wall_margin_m);
        let origin = self.claimed.origin();
        for shape in &piece.carve {
            let (lo, hi) = shape.bbox();
            if !(lo.is_finite() && hi.is_finite())
                || (lo - margin).cmplt(self.min).any()
                || (hi + margin).cmpgt(self.max).any()
            {
                return false;
            }
            let lo = ((lo - wall - origin) / res).floor();
            let hi = ((hi + wall - origin) / res).ceil();
            for j in (lo.y as i64).max(0)..(hi.y as i64).min(self.claimed.height() as i64) {
                for i in (lo.x as i64).max(0)..(hi.x as i64).min(self.claimed.width() as i64) {
                    if self.claimed.get(i, j) {
                        continue;
                    }
                    let c = self.claimed.cell_centre(i, j);
                    let near = |e: Option<(DVec2, f64)>| e.is_some_and(|(p, r)| c.distance(p) <= r);
                    if near(exempt) || near(target) {
                        continue;
                    }
                    if shape.distance(c) <= wall {
                        return false;
                    }
                }
            }
        }
        true
    }

    /// Width for a piece attached to a port: often the same, sometimes different.
    fn next_width(&mut self, port: &Port) -> f64 {
        let (lo, hi) = self.width_range();
        if self.rng.random_bool(0.7) { port.width.clamp(lo, hi) } else { uniform(&mut self.rng, (lo, hi)) }
    }

    /// Corridor widths allowed for the first corridor of the piece being built.
    fn width_range(&self) -> (f64, f64) {
        let (lo, hi) = self.cfg.corridor_width_m;
        (lo, hi.min(self.width_cap).max(lo))
    }

    fn build(&mut self, kind: FeatureKind, port: Port) -> Option<Piece> {
        match kind {
            FeatureKind::Corridor => Some(self.straight(port)),
            FeatureKind::Corner => Some(self.corner(port)),
            FeatureKind::TJunction => Some(self.t_junction(port)),
            FeatureKind::YJunction => Some(self.y_junction(port)),
            FeatureKind::SBend => Some(self.s_bend(port)),
            FeatureKind::OpenArea => self.open_area(port),
            FeatureKind::Obstacle => self.obstacle_corridor(port),
            FeatureKind::Doorway => self.doorway(port),
            FeatureKind::Loop => None,
        }
    }

    fn straight(&mut self, port: Port) -> Piece {
        let w = self.next_width(&port);
        let len = uniform(&mut self.rng, self.cfg.segment_length_m);
        let (a, b) = (port.pos, port.pos + dir(port.heading) * len);
        Piece {
            carve: vec![Shape::Capsule { a, b, r: w / 2.0 }],
            ports: vec![Port { pos: b, heading: port.heading, width: w }],
            lines: vec![CentreLine::new(a, b, w)],
            features: vec![Feature::Corridor { from: a, to: b, width_m: w }],
            first_width: w,
            ..Piece::default()
        }
    }

    /// Length of the lead-in of a junction or corner: long enough to leave the parent behind.
    fn lead_in(&mut self, w: f64) -> f64 {
        let lo = (w + self.cfg.wall_thickness_m).max(self.cfg.segment_length_m.0 * 0.5);
        uniform(&mut self.rng, (lo, lo.max(self.cfg.segment_length_m.1 * 0.6)))
    }

    fn corner(&mut self, port: Port) -> Piece {
        let w = self.next_width(&port);
        let r = w / 2.0;
        let l1 = self.lead_in(w);
        let sign = if self.rng.random_bool(0.5) { 1.0 } else { -1.0 };
        let turn = uniform(&mut self.rng, self.cfg.corner_turn_deg).to_radians();
        let l2 = uniform(&mut self.rng, self.cfg.segment_length_m);
        let h2 = port.heading + sign * turn;
        let p = port.pos + dir(port.heading) * l1;
        let q = p + dir(h2) * l2;
        // Fill the outside of the bend so that the corner is sharp, not rounded.
        let (o1, o2) = (dir(port.heading).perp() * -sign, dir(h2).perp() * -sign);
        let miter = p + (o1 + o2) * r / (1.0 + turn.cos());
        Piece {
            carve: vec![
                Shape::Capsule { a: port.pos, b: p, r },
                Shape::Capsule { a: p, b: q, r },
                Shape::Poly(vec![p, p + o1 * r, miter, p + o2 * r]),
            ],
            ports: vec![Port { pos: q, heading: h2, width: w }],
            lines: vec![CentreLine::new(port.pos, p, w), CentreLine::new(p, q, w)],
            features: vec![Feature::Corner { at: p, turn_deg: (sign * turn).to_degrees(), width_m: w }],
            first_width: w,
            ..Piece::default()
        }
    }

    fn t_junction(&mut self, port: Port) -> Piece {
        let w = self.next_width(&port);
        let l1 = self.lead_in(w);
        let d = dir(port.heading);
        let n = d.perp();
        let j = port.pos + d * l1;
        let wa = uniform(&mut self.rng, self.cfg.corridor_width_m);
        let (la, lb) =
            (uniform(&mut self.rng, self.cfg.segment_length_m), uniform(&mut self.rng, self.cfg.segment_length_m));
        let mut piece = Piece { first_width: w, ..Piece::default() };
        if self.rng.random_bool(0.5) {
            // The stem ends in a crossing corridor; its cap must not bulge past the far wall.
            let stem_end = j - d * (w / 2.0 - wa / 2.0).max(0.0);
            let (left, right) = (j + n * la, j - n * lb);
            piece.carve = vec![
                Shape::Capsule { a: port.pos, b: stem_end, r: w / 2.0 },
                Shape::Capsule { a: right, b: left, r: wa / 2.0 },
            ];
            piece.ports = vec![
                Port { pos: left, heading: port.heading + FRAC_PI_2, width: wa },
                Port { pos: right, heading: port.heading - FRAC_PI_2, width: wa },
            ];
            piece.lines =
                vec![CentreLine::new(port.pos, j, w), CentreLine::new(j, left, wa), CentreLine::new(j, right, wa)];
        } else {
            // The corridor goes on and one arm branches off to the side.
            let sign = if self.rng.random_bool(0.5) { 1.0 } else { -1.0 };
            let u = n * sign;
            let end = j + d * la;
            let arm_start = j + u * (wa / 2.0 - w / 2.0).max(0.0);
            let arm_end = j + u * lb.max(w);
            piece.carve = vec![
                Shape::Capsule { a: port.pos, b: end, r: w / 2.0 },
                Shape::Capsule { a: arm_start, b: arm_end, r: wa / 2.0 },
            ];
            piece.ports = vec![
                Port { pos: end, heading: port.heading, width: w },
                Port { pos: arm_end, heading: port.heading + sign * FRAC_PI_2, width: wa },
            ];
            piece.lines = vec![CentreLine::new(port.pos, end, w), CentreLine::new(j, arm_end, wa)];
        }
        piece.features = vec![Feature::TJunction { at: j, width_m: w.min(wa) }];
        piece
    }

    fn y_junction(&mut self, port: Port) -> Piece {
        let w = self.next_width(&port);
        let l1 = self.lead_in(w);
        let j = port.pos + dir(port.heading) * l1;
        let (sl, sr) = (
            uniform(&mut self.rng, self.cfg.branch_spread_deg).to_radians(),
            uniform(&mut self.rng, self.cfg.branch_spread_deg).to_radians(),
        );
        // Arms no wider than the stem, so that their caps stay inside it.
        let wl = uniform(&mut self.rng, self.cfg.corridor_width_m).min(w);
        let wr = uniform(&mut self.rng, self.cfg.corridor_width_m).min(w);
        let (hl, hr) = (port.heading + sl, port.heading - sr);
        let left = j + dir(hl) * uniform(&mut self.rng, self.cfg.segment_length_m);
        let right = j + dir(hr) * uniform(&mut self.rng, self.cfg.segment_length_m);
        Piece {
            carve: vec![
                Shape::Capsule { a: port.pos, b: j, r: w / 2.0 },
                Shape::Capsule { a: j, b: left, r: wl / 2.0 },
                Shape::Capsule { a: j, b: right, r: wr / 2.0 },
            ],
            ports: vec![Port { pos: left, heading: hl, width: wl }, Port { pos: right, heading: hr, width: wr }],
            lines: vec![CentreLine::new(port.pos, j, w), CentreLine::new(j, left, wl), CentreLine::new(j, right, wr)],
            features: vec![Feature::YJunction {
                at: j,
                spread_deg: (sl + sr).to_degrees(),
                width_m: w.min(wl).min(wr),
            }],
            first_width: w,
            ..Piece::default()
        }
    }

    fn s_bend(&mut self, port: Port) -> Piece {
        let w = self.next_width(&port);
        // The inner wall of each arc keeps a radius of at least half a metre.
        let radius = uniform(&mut self.rng, self.cfg.bend_radius_m).max(w / 2.0 + 0.5);
        let angle = self.rng.random_range(40.0_f64..90.0).to_radians();
        let sign = if self.rng.random_bool(0.5) { 1.0 } else { -1.0 };
        let lead = self.rng.random_range(0.5..2.0);
        let mut points = vec![port.pos, port.pos + dir(port.heading) * lead];
        let mut heading = port.heading;
        for s in [sign, -sign] {
            let start = *points.last().unwrap_or(&port.pos);
            let centre = start + dir(heading + s * FRAC_PI_2) * radius;
            // Short chords (at most 0.4 m) so that the chain of capsules follows the arc.
            let steps = ((radius * angle / 0.4).ceil() as usize).clamp(2, 400);
            for k in 1..=steps {
                let a = heading + s * angle * k as f64 / steps as f64;
                points.push(centre + dir(a - s * FRAC_PI_2) * radius);
            }
            heading += s * angle;
        }
        let out = self.rng.random_range(0.5..2.0);
        let last = *points.last().unwrap_or(&port.pos);
        points.push(last + dir(heading) * out);
        let end = *points.last().unwrap_or(&port.pos);
        let pairs = points.windows(2);
        Piece {
            carve: pairs.clone().map(|p| Shape::Capsule { a: p[0], b: p[1], r: w / 2.0 }).collect(),
            ports: vec![Port { pos: end, heading, width: w }],
            // Branching off a curve is left to straight corridors.
            lines: pairs.map(|p| CentreLine { branch: false, ..CentreLine::new(p[0], p[1], w) }).collect(),
            features: vec![Feature::SBend { from: port.pos, to: end, radius_m: radius, width_m: w }],
            first_width: w,
            ..Piece::default()
        }
    }

    fn open_area(&mut self, port: Port) -> Option<Piece> {
        let cfg = self.cfg;
        let w = self.next_width(&port);
        let d = dir(port.heading);
        let n = d.perp();
        let stub = self.rng.random_range(1.0..2.0);
        let entry = port.pos + d * stub;
        let gap = MIN_PASSAGE_M + PASSAGE_MARGIN_M;
        let round = self.rng.random_bool(0.4);
        let mut piece = Piece { first_width: w, ..Piece::default() };
        let centre;
        let size;
        // Where pillars may go: inside the area, a passage away from its boundary.
        let inside: Box<dyn Fn(DVec2, f64) -> bool>;
        if round {
            let rho = (uniform(&mut self.rng, cfg.open_area_size_m) / 2.0).max(w);
            centre = entry + d * rho;
            size = DVec2::splat(2.0 * rho);
            // The stub reaches into the disc so that the mouth keeps the full width.
            piece.carve.push(Shape::Capsule { a: port.pos, b: entry + d * (w / 2.0), r: w / 2.0 });
            piece.carve.push(Shape::Disc { c: centre, r: rho });
            let mut exits = vec![0.0, self.rng.random_range(60.0_f64..100.0), -self.rng.random_range(60.0_f64..100.0)];
            self.shuffle(&mut exits);
            let count = self.rng.random_range(1..=3);
            for phi in exits.into_iter().take(count) {
                let h = port.heading + phi.to_radians();
                let wn = uniform(&mut self.rng, cfg.corridor_width_m).min(rho);
                piece.ports.push(Port { pos: centre + dir(h) * rho, heading: h, width: wn });
            }
            inside = Box::new(move |p, r| p.distance(centre) <= rho - r - gap);
        } else {
            let (len, breadth) =
                (uniform(&mut self.rng, cfg.open_area_size_m), uniform(&mut self.rng, cfg.open_area_size_m));
            let (len, breadth) = (len.max(w), breadth.max(w + 1.0));
            let slack = (breadth / 2.0 - w / 2.0 - 0.5).max(0.0);
            let offset = uniform(&mut self.rng, (-slack, slack));
            centre = entry + d * (len / 2.0) - n * offset;
            size = DVec2::new(len, breadth);
            piece.carve.push(Shape::Capsule { a: port.pos, b: entry, r: w / 2.0 });
            piece.carve.push(Shape::rect(centre, port.heading, len / 2.0, breadth / 2.0));
            let mut sides = vec![0u8, 1, 2];
            self.shuffle(&mut sides);
            let count = self.rng.random_range(1..=3);
            for side in sides.into_iter().take(count) {
                let wn = uniform(&mut self.rng, cfg.corridor_width_m);
                let (h, half_side, along, out) = match side {
                    0 => (port.heading, breadth / 2.0, n, len / 2.0),
                    1 => (port.heading + FRAC_PI_2, len / 2.0, d, breadth / 2.0),
                    _ => (port.heading - FRAC_PI_2, len / 2.0, d, breadth / 2.0),
                };
                let room = half_side - wn / 2.0 - 0.3;
                if room < 0.0 {
                    continue;
                }
                let t = uniform(&mut self.rng, (-room, room));
                piece.ports.push(Port { pos: centre + dir(h) * out + along * t, heading: h, width: wn });
            }
            let (hl, hb, heading) = (len / 2.0, breadth / 2.0, port.heading);
            inside = Box::new(move |p, r| {
                let q = p - centre;
                let (x, y) = (q.dot(dir(heading)), q.dot(dir(heading).perp()));
                x.abs() <= hl - r - gap && y.abs() <= hb - r - gap
            });
        }
        // Pillars: a passage from the boundary, from each other and from every mouth.
        let mut mouths: Vec<(DVec2, f64)> = piece.ports.iter().map(|p| (p.pos, p.width / 2.0)).collect();
        mouths.push((entry, w / 2.0));
        let wanted = if cfg.max_pillars == 0 { 0 } else { self.rng.random_range(1..=cfg.max_pillars) };
        let mut pillars: Vec<(DVec2, f64)> = Vec::new();
        for _ in 0..wanted * 15 {
            if pillars.len() == wanted {
                break;
            }
            let s = uniform(&mut self.rng, cfg.obstacle_size_m);
            let square = self.rng.random_bool(0.5);
            let bound = if square { s / 2.0 * std::f64::consts::SQRT_2 } else { s / 2.0 };
            let (u, v) = (self.rng.random_range(-0.5..0.5) * size.x, self.rng.random_range(-0.5..0.5) * size.y);
            let p = centre + d * u + n * v;
            let clear = inside(p, bound)
                && pillars.iter().all(|(q, rq)| p.distance(*q) >= bound + rq + gap)
                && mouths.iter().all(|(m, rm)| p.distance(*m) >= bound + rm + gap);
            if !clear {
                continue;
            }
            let shape = if square {
                Shape::rect(p, self.rng.random_range(0.0..FRAC_PI_2), s / 2.0, s / 2.0)
            } else {
                Shape::Disc { c: p, r: s / 2.0 }
            };
            piece.details.push((shape, true));
            pillars.push((p, bound));
        }
        if piece.ports.is_empty() {
            return None;
        }
        piece.lines = vec![CentreLine { branch: false, ..CentreLine::new(port.pos, entry, w) }];
        piece.features = vec![Feature::OpenArea { centre, size_m: size, round, pillars: pillars.len() }];
        Some(piece)
    }

    fn obstacle_corridor(&mut self, port: Port) -> Option<Piece> {
        let cfg = self.cfg;
        let gap = MIN_PASSAGE_M + PASSAGE_MARGIN_M;
        // Wide enough for the smallest obstacle and a passage beside it.
        let need = cfg.obstacle_size_m.0 + gap + 0.2;
        let (lo, hi) = self.width_range();
        if hi < need {
            return None;
        }
        let w = uniform(&mut self.rng, (lo.max(need), hi));
        // Obstacles keep away from both ends, where other pieces attach.
        let end_keep = cfg.corridor_width_m.1 / 2.0 + 1.0;
        let min_len = 2.0 * end_keep + cfg.obstacle_size_m.1;
        let len = uniform(&mut self.rng, (cfg.segment_length_m.0.max(min_len), cfg.segment_length_m.1.max(min_len)));
        let d = dir(port.heading);
        let n = d.perp();
        let (a, b) = (port.pos, port.pos + d * len);
        let mut piece = Piece {
            carve: vec![Shape::Capsule { a, b, r: w / 2.0 }],
            ports: vec![Port { pos: b, heading: port.heading, width: w }],
            lines: vec![CentreLine::new(a, b, w)],
            features: vec![Feature::Corridor { from: a, to: b, width_m: w }],
            first_width: w,
            ..Piece::default()
        };
        let usable = len - 2.0 * end_keep;
        let count = if usable >= 3.0 && self.rng.random_bool(0.4) { 2 } else { 1 };
        for k in 0..count {
            let t = end_keep + usable * (k as f64 + self.rng.random_range(0.3..0.7)) / count as f64;
            let s = uniform(&mut self.rng, (cfg.obstacle_size_m.0, cfg.obstacle_size_m.1.min(w - gap - 0.1)));
            let r = s / 2.0;
            let side = if self.rng.random_bool(0.5) { 1.0 } else { -1.0 };
            // Either against one wall, or free-standing with a passage on both sides.
            let both = w - 2.0 * r >= 2.0 * gap && self.rng.random_bool(0.5);
            let (offset, big_gap) = if both {
                let g = uniform(&mut self.rng, (gap, w - 2.0 * r - gap));
                (w / 2.0 - g - r, g.max(w - 2.0 * r - g))
            } else {
                // Into the wall a little, so that no sliver of free space is left behind it.
                (-(w / 2.0 - r + 0.1), w - 2.0 * r + 0.1)
            };
            let c = a + d * t + n * (side * offset);
            let shape =
                if self.rng.random_bool(0.5) { Shape::Disc { c, r } } else { Shape::rect(c, port.heading, r, r) };
            piece.details.push((shape, true));
            piece.features.push(Feature::Obstacle { centre: c, size_m: s, gap_m: big_gap.min(w) });
        }
        Some(piece)
    }

    fn doorway(&mut self, port: Port) -> Option<Piece> {
        let cfg = self.cfg;
        let door = uniform(&mut self.rng, cfg.doorway_width_m);
        // Wall of at least 0.15 m on both sides of the opening.
        let (lo, hi) = self.width_range();
        let w = uniform(&mut self.rng, (lo.max(door + 0.3), hi.max(door + 0.3)));
        if w > hi + 1e-9 {
            return None;
        }
        let thickness = self.rng.random_range(0.15..0.35);
        // The door keeps away from both ends, so that no piece attached there can bypass it.
        let end_keep = cfg.corridor_width_m.1 / 2.0 + 0.6;
        let min_len = 2.0 * end_keep + thickness;
        let len = uniform(&mut self.rng, (cfg.segment_length_m.0.max(min_len), cfg.segment_length_m.1.max(min_len)));
        let t = uniform(&mut self.rng, (end_keep, len - end_keep));
        let slack = (w / 2.0 - door / 2.0 - 0.15).max(0.0);
        let offset = uniform(&mut self.rng, (-slack, slack));
        let d = dir(port.heading);
        let (a, b) = (port.pos, port.pos + d * len);
        let at = a + d * t;
        let opening = at + d.perp() * offset;
        Some(Piece {
            carve: vec![Shape::Capsule { a, b, r: w / 2.0 }],
            details: vec![
                (Shape::rect(at, port.heading, thickness / 2.0, w / 2.0 + 0.15), true),
                (Shape::rect(opening, port.heading, thickness / 2.0, door / 2.0), false),
            ],
            ports: vec![Port { pos: b, heading: port.heading, width: w }],
            lines: vec![CentreLine::new(a, at - d * 0.6, w), CentreLine::new(at + d * 0.6, b, w)],
            features: vec![
                Feature::Corridor { from: a, to: b, width_m: w },
                Feature::Doorway { at: opening, width_m: door, corridor_width_m: w },
            ],
            first_width: w,
        })
    }

    fn shuffle<T>(&mut self, v: &mut [T]) {
        for k in (1..v.len()).rev() {
            let j = self.rng.random_range(0..=k);
            v.swap(k, j);
        }
    }

    /// Joins dead ends to the corridor straight ahead of them, when it is near and the join
    /// keeps clear of everything else.
    fn close_loops(&mut self) {
        let max_len = self.cfg.max_loop_length_m;
        if max_len <= 0.0 || self.pieces.is_empty() {
            return;
        }
        let res = self.cfg.resolution_m;
        let wall = self.cfg.wall_thickness_m;
        let ends = std::mem::take(&mut self.dead_ends);
        for port in ends {
            let d = dir(port.heading);
            let mut hit = None;
            let mut s = port.width / 2.0 + res;
            while s <= max_len {
                let p = port.pos + d * s;
                if p.cmplt(self.min).any() || p.cmpgt(self.max).any() {
                    break;
                }
                let (i, j) = self.cell_of(p);
                if !self.claimed.get(i, j) {
                    hit = Some(p);
                    break;
                }
                s += res;
            }
            let Some(hit) = hit else { continue };
            let w = port.width;
            let solids_near = self.pieces.iter().flat_map(|p| p.details.iter()).any(|(shape, _)| {
                let (c, r) = shape.bounding_circle();
                c.distance(hit) < r + w / 2.0 + 1.5
            });
            if solids_near {
                continue;
            }
            let to = hit + d * 0.3;
            let piece = Piece {
                carve: vec![Shape::Capsule { a: port.pos, b: to, r: w / 2.0 }],
                lines: vec![CentreLine::new(port.pos, hit, w)],
                features: vec![Feature::Loop { from: port.pos, to: hit, width_m: w }],
                first_width: w,
                ..Piece::default()
            };
            let target = (hit, (w / 2.0 + wall + 0.5) * 1.5);
            if self.fits(&piece, Some(port), Some(target)) {
                self.commit(piece);
            }
        }
        self.frontier.clear();
    }

    fn cell_of(&self, p: DVec2) -> (i64, i64) {
        let c = (p - self.claimed.origin()) / self.cfg.resolution_m;
        (c.x.floor() as i64, c.y.floor() as i64)
    }

    /// Paints the details, keeps only the region connected to the first corridor and picks the
    /// start poses.
    fn finish(mut self) -> GeneratedWorld {
        let mut canvas = self.claimed.clone();
        for piece in &self.pieces {
            for (shape, occupied) in &piece.details {
                shape.paint(&mut canvas, *occupied);
            }
        }
        if let Some(first) = self.pieces.first().and_then(|p| p.lines.first()) {
            let (i, j) = self.cell_of((first.a + first.b) * 0.5);
            keep_connected(&mut canvas, (i, j));
        }
        let features = self.pieces.iter().flat_map(|p| p.features.iter().cloned()).collect();
        // The sanitised configuration gives a positive resolution, finite bounds and at least
        // one cell, which is all a grid needs.
        let grid = canvas.into_grid().expect("sanitised generator configuration makes a valid grid");
        let start_poses = self.start_poses(&grid);
        GeneratedWorld { grid, start_poses, features }
    }

    /// Start poses on the centre lines, with the required clearance and a clear stretch
    /// ahead, spread over the map by farthest-point sampling.
    fn start_poses(&mut self, grid: &Grid) -> Vec<Pose> {
        let cfg = self.cfg;
        let mut candidates: Vec<Pose> = Vec::new();
        let lines: Vec<CentreLine> = self.pieces.iter().flat_map(|p| p.lines.iter().copied()).collect();
        for line in lines {
            let len = line.a.distance(line.b);
            if len < 1e-9 {
                continue;
            }
            let steps = (len / 0.5).floor() as usize;
            let heading = (line.b - line.a).to_angle();
            for k in 0..=steps {
                let p = line.a + (line.b - line.a) * (k as f64 * 0.5 / len);
                // Rounded to what the poses file keeps, so that the file gives the same poses.
                let (x, y) = ((p.x * 1000.0).round() / 1000.0, (p.y * 1000.0).round() / 1000.0);
                let q = DVec2::new(x, y);
                if grid.is_occupied_at(q) || grid.clearance_at(q) < cfg.start_clearance_m {
                    continue;
                }
                let flip = self.rng.random_bool(0.5);
                for h in [if flip { heading + PI } else { heading }, if flip { heading } else { heading + PI }] {
                    let deg = (crate::geometry::wrap_angle(h).to_degrees() * 10.0).round() / 10.0;
                    let pose = Pose::from_degrees(x, y, deg);
                    if clear_ahead(grid, &pose, 1.5) {
                        candidates.push(pose);
                        break;
                    }
                }
            }
        }
        if candidates.is_empty() || cfg.start_poses == 0 {
            return Vec::new();
        }
        let first = self.rng.random_range(0..candidates.len());
        poses::spread(&candidates, first, cfg.start_poses)
    }
}

/// Whether the straight stretch of `length` metres ahead of a pose is free with some clearance.
fn clear_ahead(grid: &Grid, pose: &Pose, length: f64) -> bool {
    let d = dir(pose.theta);
    let step = grid.resolution();
    let mut s = 0.0;
    while s <= length {
        if grid.clearance_at(pose.position() + d * s) < 0.3 {
            return false;
        }
        s += step;
    }
    true
}

/// Fills every free cell not 4-connected to `seed`.
fn keep_connected(canvas: &mut Canvas, seed: (i64, i64)) {
    let (w, h) = (canvas.width(), canvas.height());
    let mut reached = vec![false; w * h];
    let mut queue = VecDeque::new();
    if !canvas.get(seed.0, seed.1) {
        reached[seed.1 as usize * w + seed.0 as usize] = true;
        queue.push_back(seed);
    }
    while let Some((i, j)) = queue.pop_front() {
        for (di, dj) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
            let (ni, nj) = (i + di, j + dj);
            if !canvas.get(ni, nj) {
                let k = nj as usize * w + ni as usize;
                if !reached[k] {
                    reached[k] = true;
                    queue.push_back((ni, nj));
                }
            }
        }
    }
    for j in 0..h {
        for i in 0..w {
            if !reached[j * w + i] {
                canvas.set(i as i64, j as i64, true);
            }
        }
    }
}
