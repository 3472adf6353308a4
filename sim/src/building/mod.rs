//! Random office buildings that look to a laser like maps made from real scans.
//!
//! A building is a rectangle cut into blocks by corridors (each corridor runs the whole length of
//! the block it splits, so every corridor meets the outer wall or another corridor), and each
//! block into rooms along its longest corridor side, each room with a door onto it (most open,
//! the leaf swung into the room; some closed). Corridor walls have alcoves, wide corridors
//! pillars against their walls, halls pillars in a grid. Rooms are furnished: desks and cabinets
//! as boxes, against the walls and in the middle of rooms, tables and chairs as the small clusters
//! of points their legs make.
//!
//! Everything is drawn the way a scanned map draws it: walls as runs of points along
//! a jagged line, their thickness varying, with dropouts of a cell and, now and then, a gap
//! through the wall of up to [`MAX_GAP_M`]. A gap is narrower than any robot body here (the
//! narrowest, the paper's Stage robot, is 0.381 m wide), so the laser sees through it but the
//! robot cannot leave the building, nor enter a room but by its door.
//!
//! Start poses follow the rule of a trial in a real building: in a corridor, 0.7 to 1.5 m from
//! the nearest wall, with at least 5 m free ahead for the P3-DX's footprint ([`poses`]).
//!
//! The same seed and configuration give the same building, bit for bit.

mod furniture;
mod layout;
pub mod poses;
mod scan;

use crate::canvas::Canvas;
use crate::geometry::Pose;
use crate::grid::Grid;
use glam::DVec2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The widest gap a wall is drawn with, metres: narrower than any robot body.
pub const MAX_GAP_M: f64 = 0.3;

/// Parameters of the building generator; ranges are `(min, max)`, drawn per building.
#[derive(Debug, Clone, PartialEq)]
pub struct BuildingConfig {
    /// Outer width of the building, metres.
    pub width_m: (f64, f64),
    /// Outer height of the building, metres.
    pub height_m: (f64, f64),
    /// Free space around the building inside the map, metres.
    pub margin_m: f64,
    /// Cell size, metres.
    pub resolution_m: f64,
    /// Width of corridors between wall centres, metres.
    pub corridor_width_m: (f64, f64),
    /// A block is split by a corridor while its longer side exceeds a length drawn from this,
    /// metres.
    pub block_m: (f64, f64),
    /// Width of rooms along their corridor, metres.
    pub room_width_m: (f64, f64),
    /// Free width of doors, metres.
    pub door_width_m: (f64, f64),
    /// Share of doors that are closed.
    pub closed_door_probability: f64,
    /// Thickness of the walls inside, metres.
    pub wall_thickness_m: (f64, f64),
    /// Thickness of the outer wall, metres.
    pub outer_wall_thickness_m: (f64, f64),
    /// Gaps through a wall, per metre of wall.
    pub gaps_per_m: f64,
    /// Number of start poses to choose.
    pub start_poses: usize,
}

impl Default for BuildingConfig {
    fn default() -> Self {
        Self {
            width_m: (30.0, 48.0),
            height_m: (22.0, 34.0),
            margin_m: 2.0,
            resolution_m: 0.05,
            corridor_width_m: (1.8, 2.8),
            block_m: (9.0, 15.0),
            room_width_m: (3.0, 6.5),
            door_width_m: (0.8, 1.1),
            closed_door_probability: 0.3,
            wall_thickness_m: (0.08, 0.2),
            outer_wall_thickness_m: (0.25, 0.4),
            gaps_per_m: 0.12,
            start_poses: 10,
        }
    }
}

/// An axis-aligned rectangle, metres.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rect {
    /// Lower-left corner.
    pub min: DVec2,
    /// Upper-right corner.
    pub max: DVec2,
}

impl Rect {
    /// The rectangle between two corners.
    pub fn new(min: DVec2, max: DVec2) -> Self {
        Self { min: min.min(max), max: min.max(max) }
    }

    /// Width and height.
    pub fn size(&self) -> DVec2 {
        self.max - self.min
    }

    /// The centre.
    pub fn centre(&self) -> DVec2 {
        (self.min + self.max) * 0.5
    }

    /// Whether `p` lies inside (boundary included).
    pub fn contains(&self, p: DVec2) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// The rectangle grown by `d` on every side (shrunk for negative `d`).
    pub fn grown(&self, d: f64) -> Self {
        Self { min: self.min - d, max: self.max + d }
    }

    /// Whether two rectangles overlap (touching counts).
    pub fn overlaps(&self, other: &Rect) -> bool {
        self.min.cmple(other.max).all() && other.min.cmple(self.max).all()
    }
}

/// A gap drawn through a wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gap {
    /// Its middle on the wall's line, metres.
    pub at: DVec2,
    /// Its length along the wall, metres (at most [`MAX_GAP_M`]).
    pub width_m: f64,
    /// Whether it is in the outer wall.
    pub outer: bool,
}

/// What a building holds, for logs and tests.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Contents {
    /// The corridors, between wall centres.
    pub corridors: Vec<Rect>,
    /// The rooms, between wall centres.
    pub rooms: Vec<Rect>,
    /// Doors drawn open (leaf swung into the room).
    pub open_doors: usize,
    /// Doors drawn closed.
    pub closed_doors: usize,
    /// Alcoves in corridor walls.
    pub alcoves: usize,
    /// Pillars, against corridor walls and in halls.
    pub pillars: usize,
    /// Desks and cabinets (boxes).
    pub boxes: usize,
    /// Tables and chairs (leg clusters).
    pub leg_clusters: usize,
    /// The gaps drawn through walls.
    pub gaps: Vec<Gap>,
}

/// A generated building.
#[derive(Debug, Clone)]
pub struct GeneratedBuilding {
    /// The occupancy grid, the building centred on the origin.
    pub grid: Grid,
    /// Start poses by the corridor rule.
    pub start_poses: Vec<Pose>,
    /// The outer face of the outer wall.
    pub outline: Rect,
    /// What was drawn.
    pub contents: Contents,
}

/// Generates a building from a seed.
pub fn generate(seed: u64, config: &BuildingConfig) -> GeneratedBuilding {
    let cfg = config.sanitized();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let plan = layout::plan(&cfg, &mut rng);
    let outer_half = plan.outer_thickness / 2.0;
    let outline = plan.interior.grown(outer_half);
    let extent = outline.grown(cfg.margin_m);
    let res = cfg.resolution_m;
    let cells = (extent.size() / res).round().max(DVec2::ONE);
    // Half a cell short of the exact size so that Canvas's ceil() cannot add a cell.
    let mut canvas = Canvas::new(extent.min, extent.min + (cells - 0.5) * res, res, false);
    let mut contents = plan.contents.clone();
    let mut scanner = scan::Scanner::new(&mut canvas, &mut rng, cfg.gaps_per_m);
    for wall in &plan.walls {
        let gaps = scanner.wall(wall.a, wall.b, wall.thickness, wall.gaps);
        contents.gaps.extend(gaps.into_iter().map(|(at, width_m)| Gap { at, width_m, outer: wall.outer }));
    }
    for [a, b] in &plan.leaves {
        scanner.solid(*a, *b, 0.04);
    }
    for pillar in &plan.pillars {
        scanner.pillar(pillar);
    }
    for corners in &plan.boxes {
        scanner.outline(corners);
    }
    for leg in &plan.legs {
        scanner.leg(*leg);
    }
    // The configuration is sanitised: a positive resolution and at least one cell.
    let grid = canvas.into_grid().expect("sanitised building configuration makes a valid grid");
    let start_poses = poses::choose(&grid, &plan.contents.corridors, cfg.start_poses, &mut rng);
    GeneratedBuilding { grid, start_poses, outline, contents }
}

impl BuildingConfig {
    /// A copy with every value brought into a usable range.
    fn sanitized(&self) -> Self {
        let d = Self::default();
        let range = |r: (f64, f64), default: (f64, f64), lo: f64, hi: f64| {
            let (a, b) = if r.0.is_finite() && r.1.is_finite() { r } else { default };
            (a.min(b).clamp(lo, hi), a.max(b).clamp(lo, hi))
        };
        let positive =
            |v: f64, default: f64, lo: f64, hi: f64| if v.is_finite() && v > 0.0 { v.clamp(lo, hi) } else { default };
        let resolution_m = positive(self.resolution_m, d.resolution_m, 0.01, 0.2);
        Self {
            width_m: range(self.width_m, d.width_m, 12.0, 200.0),
            height_m: range(self.height_m, d.height_m, 12.0, 200.0),
            margin_m: positive(self.margin_m, d.margin_m, 0.5, 20.0),
            resolution_m,
            corridor_width_m: range(self.corridor_width_m, d.corridor_width_m, 1.6, 5.0),
            block_m: range(self.block_m, d.block_m, 7.0, 50.0),
            room_width_m: range(self.room_width_m, d.room_width_m, 2.5, 20.0),
            door_width_m: range(self.door_width_m, d.door_width_m, 0.7, 2.0),
            closed_door_probability: if self.closed_door_probability.is_finite() {
                self.closed_door_probability.clamp(0.0, 1.0)
            } else {
                d.closed_door_probability
            },
            wall_thickness_m: range(self.wall_thickness_m, d.wall_thickness_m, resolution_m, 0.5),
            outer_wall_thickness_m: range(self.outer_wall_thickness_m, d.outer_wall_thickness_m, resolution_m, 1.0),
            gaps_per_m: if self.gaps_per_m.is_finite() { self.gaps_per_m.clamp(0.0, 2.0) } else { d.gaps_per_m },
            start_poses: self.start_poses.min(10_000),
        }
    }
}
