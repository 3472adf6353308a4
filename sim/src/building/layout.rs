//! The floor plan: corridors, rooms, doors, alcoves and pillars as geometry, before drawing.

use super::furniture;
use super::{BuildingConfig, Contents, Rect};
use glam::DVec2;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A wall to draw, along its centre line.
#[derive(Debug, Clone, Copy)]
pub(super) struct Wall {
    pub a: DVec2,
    pub b: DVec2,
    pub thickness: f64,
    /// Whether gaps may be drawn through it.
    pub gaps: bool,
    /// Whether it is the outer wall.
    pub outer: bool,
}

/// A pillar, drawn solid.
#[derive(Debug, Clone, Copy)]
pub(super) enum Pillar {
    Square { centre: DVec2, half: f64 },
    Round { centre: DVec2, radius: f64 },
}

impl Pillar {
    fn bounds(&self) -> Rect {
        let (c, r) = match *self {
            Pillar::Square { centre, half } => (centre, half),
            Pillar::Round { centre, radius } => (centre, radius),
        };
        Rect::new(c - r, c + r)
    }
}

/// Everything to draw.
#[derive(Debug, Clone, Default)]
pub(super) struct Plan {
    /// The outer wall's centre line.
    pub interior: Rect,
    pub outer_thickness: f64,
    pub walls: Vec<Wall>,
    /// Door leaves, drawn as thin solid lines.
    pub leaves: Vec<[DVec2; 2]>,
    pub pillars: Vec<Pillar>,
    /// Desks and cabinets, as their corners.
    pub boxes: Vec<[DVec2; 4]>,
    /// Legs of tables and chairs.
    pub legs: Vec<DVec2>,
    pub contents: Contents,
}

/// Uniform sample in `[lo, hi)`, or `lo` for an empty range.
pub(super) fn uniform(rng: &mut ChaCha8Rng, (lo, hi): (f64, f64)) -> f64 {
    if hi > lo { rng.random_range(lo..hi) } else { lo }
}

/// One side of a block: from `a` to `b`, the block lying towards `inward`.
#[derive(Debug, Clone, Copy)]
struct Side {
    a: DVec2,
    b: DVec2,
    inward: DVec2,
    corridor: bool,
}

impl Side {
    fn length(&self) -> f64 {
        self.a.distance(self.b)
    }

    fn dir(&self) -> DVec2 {
        (self.b - self.a) / self.length().max(1e-9)
    }

    fn at(&self, t: f64) -> DVec2 {
        self.a + self.dir() * t
    }
}

struct Builder<'a> {
    cfg: &'a BuildingConfig,
    rng: &'a mut ChaCha8Rng,
    plan: Plan,
    /// Door openings: middle on the wall line, width, and the room side's inward normal.
    doors: Vec<(DVec2, f64, DVec2)>,
    /// Where furniture must not go, per room: door approaches, alcoves, hall pillars.
    keep_out: Vec<Rect>,
}

/// Plans a building.
pub(super) fn plan(cfg: &BuildingConfig, rng: &mut ChaCha8Rng) -> Plan {
    let size = DVec2::new(uniform(rng, cfg.width_m), uniform(rng, cfg.height_m));
    let outer = uniform(rng, cfg.outer_wall_thickness_m);
    let half = size / 2.0 - outer / 2.0;
    let interior = Rect::new(-half, half);
    let mut b = Builder {
        cfg,
        rng,
        plan: Plan { interior, outer_thickness: outer, ..Plan::default() },
        doors: Vec::new(),
        keep_out: Vec::new(),
    };
    let corners = [
        interior.min,
        DVec2::new(interior.max.x, interior.min.y),
        interior.max,
        DVec2::new(interior.min.x, interior.max.y),
    ];
    for k in 0..4 {
        b.plan.walls.push(Wall { a: corners[k], b: corners[(k + 1) % 4], thickness: outer, gaps: true, outer: true });
    }
    let mut leaves = Vec::new();
    b.split(interior, 0, &mut leaves);
    for block in leaves {
        b.rooms(block);
    }
    b.corridor_pillars();
    b.plan
}

impl Builder<'_> {
    /// Splits `block` by a corridor across its longer side while it is longer than a block may be.
    fn split(&mut self, block: Rect, depth: u32, leaves: &mut Vec<Rect>) {
        let size = block.size();
        let long = usize::from(size.y > size.x);
        let max_leaf = uniform(self.rng, self.cfg.block_m);
        // The first corridor is always drawn: a building has one.
        if (depth > 0 && size[long] <= max_leaf) || depth >= 6 {
            leaves.push(block);
            return;
        }
        let w = uniform(self.rng, self.cfg.corridor_width_m) + if depth == 0 { 0.3 } else { 0.0 };
        let min_child = 3.5;
        let (lo, hi) = (block.min[long] + min_child + w / 2.0, block.max[long] - min_child - w / 2.0);
        if lo >= hi {
            leaves.push(block);
            return;
        }
        let pos = lo + (hi - lo) * self.rng.random_range(0.25..0.75);
        let (mut a, mut corridor, mut c) = (block, block, block);
        a.max[long] = pos - w / 2.0;
        corridor.min[long] = pos - w / 2.0;
        corridor.max[long] = pos + w / 2.0;
        c.min[long] = pos + w / 2.0;
        self.plan.contents.corridors.push(corridor);
        self.split(a, depth + 1, leaves);
        self.split(c, depth + 1, leaves);
    }

    /// The sides of a block, bottom, top, left, right.
    fn sides(&self, r: Rect) -> [Side; 4] {
        let i = self.plan.interior;
        let on = |v: f64, edge: f64| (v - edge).abs() < 1e-6;
        let (bl, br, tl, tr) = (r.min, DVec2::new(r.max.x, r.min.y), DVec2::new(r.min.x, r.max.y), r.max);
        [
            Side { a: bl, b: br, inward: DVec2::Y, corridor: !on(r.min.y, i.min.y) },
            Side { a: tl, b: tr, inward: DVec2::NEG_Y, corridor: !on(r.max.y, i.max.y) },
            Side { a: bl, b: tl, inward: DVec2::X, corridor: !on(r.min.x, i.min.x) },
            Side { a: br, b: tr, inward: DVec2::NEG_X, corridor: !on(r.max.x, i.max.x) },
        ]
    }

    fn thickness(&mut self) -> f64 {
        uniform(self.rng, self.cfg.wall_thickness_m)
    }

    fn wall(&mut self, a: DVec2, b: DVec2) {
        let thickness = self.thickness();
        if a.distance(b) > 1e-6 {
            self.plan.walls.push(Wall { a, b, thickness, gaps: true, outer: false });
        }
    }

    /// Cuts a block into rooms along its longest corridor side, each with a door onto it.
    fn rooms(&mut self, block: Rect) {
        let sides = self.sides(block);
        let Some(front) = (0..4)
            .filter(|&k| sides[k].corridor)
            .max_by(|&a, &b| sides[a].length().total_cmp(&sides[b].length()).then(b.cmp(&a)))
        else {
            return;
        };
        let s = sides[front];
        let depth = match front {
            0 | 1 => block.size().y,
            _ => block.size().x,
        };
        let len = s.length();
        // Cut positions along the front side.
        let mut cuts = vec![0.0];
        let (lo, _) = self.cfg.room_width_m;
        let mut t = 0.0;
        loop {
            let w = uniform(self.rng, self.cfg.room_width_m);
            if t + w + lo > len {
                break;
            }
            t += w;
            cuts.push(t);
        }
        cuts.push(len);
        let back = (front ^ 1, sides[front ^ 1]);
        for pair in cuts.windows(2) {
            let (t0, t1) = (pair[0], pair[1]);
            let room = Rect::new(s.at(t0), s.at(t1) + s.inward * depth);
            self.plan.contents.rooms.push(room);
            let keep_from = self.keep_out.len();
            self.door_wall(&s, t0, t1, true);
            // The side opposite the front: a second door if it is a corridor, sometimes.
            let b = back.1;
            if b.corridor {
                // The back side runs the same way as the front, from the same end.
                let with_door = self.rng.random_bool(0.3);
                self.door_wall(&b, t0, t1, with_door);
            }
            // The ends of the block are walls of the first and last rooms.
            for (k, side) in sides.iter().enumerate() {
                if k == front || k == back.0 || !side.corridor {
                    continue;
                }
                let first = (side.a - s.a).dot(s.dir()).abs() < 1e-6;
                if (first && t0 == 0.0) || (!first && t1 == len) {
                    self.plain_wall(side, 0.0, side.length());
                }
            }
            if pair[0] > 0.0 {
                self.wall(s.at(t0), s.at(t0) + s.inward * depth);
            }
            self.hall_pillars(room);
            let keep_out = self.keep_out[keep_from..].to_vec();
            let doors: Vec<(DVec2, f64, DVec2)> =
                self.doors.iter().copied().filter(|(c, _, _)| room.grown(0.3).contains(*c)).collect();
            let inner = room.grown(-(self.cfg.wall_thickness_m.1 / 2.0 + 0.05));
            let furnished = furniture::furnish(inner, &doors, &keep_out, self.rng);
            self.plan.contents.boxes += furnished.boxes.len();
            self.plan.contents.leg_clusters += furnished.clusters;
            self.plan.boxes.extend(furnished.boxes);
            self.plan.legs.extend(furnished.legs);
        }
    }

    /// The wall of one room along side `s` from `t0` to `t1`: with a door if `door`, else plain
    /// (maybe with an alcove).
    fn door_wall(&mut self, s: &Side, t0: f64, t1: f64, door: bool) {
        let dw = uniform(self.rng, self.cfg.door_width_m);
        let (lo, hi) = (t0 + 0.35 + dw / 2.0, t1 - 0.35 - dw / 2.0);
        if !door || lo >= hi {
            self.plain_wall(s, t0, t1);
            return;
        }
        let tc = uniform(self.rng, (lo, hi));
        self.wall(s.at(t0), s.at(tc - dw / 2.0));
        self.wall(s.at(tc + dw / 2.0), s.at(t1));
        let (j0, j1) = (s.at(tc - dw / 2.0), s.at(tc + dw / 2.0));
        if self.rng.random_bool(self.cfg.closed_door_probability) {
            self.plan.leaves.push([j0, j1]);
            self.plan.contents.closed_doors += 1;
        } else {
            // Hinged at one jamb, swung into the room.
            let (hinge, towards) = if self.rng.random_bool(0.5) { (j0, s.dir()) } else { (j1, -s.dir()) };
            let swing = self.rng.random_range(80f64..105.0).to_radians();
            let leaf = towards * swing.cos() + s.inward * swing.sin();
            self.plan.leaves.push([hinge, hinge + leaf * dw * 0.95]);
            self.plan.contents.open_doors += 1;
        }
        let middle = s.at(tc);
        self.doors.push((middle, dw, s.inward));
        // Nothing stands in the way of a door, inside or out.
        let along = s.dir() * (dw / 2.0 + 0.4);
        self.keep_out.push(Rect::new(middle - along - s.inward * 1.2, middle + along + s.inward * 1.5));
    }

    /// A wall along `s` from `t0` to `t1`, with an alcove now and then.
    fn plain_wall(&mut self, s: &Side, t0: f64, t1: f64) {
        let width = uniform(self.rng, (0.8, 1.6));
        let depth = uniform(self.rng, (0.4, 0.9));
        if !s.corridor || t1 - t0 < width + 2.0 || !self.rng.random_bool(0.35) {
            self.wall(s.at(t0), s.at(t1));
            return;
        }
        let n0 = uniform(self.rng, (t0 + 0.8, t1 - 0.8 - width));
        let (p0, p1) = (s.at(n0), s.at(n0 + width));
        let d = s.inward * depth;
        self.wall(s.at(t0), p0);
        self.wall(p0, p0 + d);
        self.wall(p0 + d, p1 + d);
        self.wall(p1 + d, p1);
        self.wall(p1, s.at(t1));
        self.keep_out.push(Rect::new(p0, p1 + d).grown(0.3));
        self.plan.contents.alcoves += 1;
    }

    /// A grid of pillars in a hall (a room at least 7.5 m both ways).
    fn hall_pillars(&mut self, room: Rect) {
        let size = room.size();
        if size.x < 7.5 || size.y < 7.5 {
            return;
        }
        let spacing = uniform(self.rng, (3.5, 4.5));
        let round = self.rng.random_bool(0.5);
        let r = uniform(self.rng, (0.15, 0.3));
        let inner = room.grown(-1.8);
        let n = (inner.size() / spacing).floor() + 1.0;
        let offset = (inner.size() - (n - 1.0) * spacing) / 2.0;
        for i in 0..n.x as usize {
            for j in 0..n.y as usize {
                let centre = inner.min + offset + DVec2::new(i as f64, j as f64) * spacing;
                let pillar =
                    if round { Pillar::Round { centre, radius: r } } else { Pillar::Square { centre, half: r } };
                if self.keep_out.iter().any(|k| k.overlaps(&pillar.bounds())) {
                    continue;
                }
                self.keep_out.push(pillar.bounds().grown(0.5));
                self.plan.pillars.push(pillar);
                self.plan.contents.pillars += 1;
            }
        }
    }

    /// Pillars against both walls of corridors wide enough to keep 1.5 m free beside them.
    fn corridor_pillars(&mut self) {
        let corridors = self.plan.contents.corridors.clone();
        for (k, c) in corridors.iter().enumerate() {
            let size = c.size();
            let (long, short) = if size.x >= size.y { (0, 1) } else { (1, 0) };
            let half = uniform(self.rng, (0.15, 0.25));
            if size[short] - self.cfg.wall_thickness_m.1 - 2.0 * half < 1.5 || !self.rng.random_bool(0.6) {
                continue;
            }
            let spacing = uniform(self.rng, (3.5, 6.0));
            let mut t = c.min[long] + 1.5;
            while t < c.max[long] - 1.5 {
                for edge in [c.min[short], c.max[short]] {
                    let mut centre = DVec2::ZERO;
                    centre[long] = t;
                    centre[short] = edge;
                    let bounds = Rect::new(centre - half, centre + half);
                    let at_junction =
                        corridors.iter().enumerate().any(|(m, o)| m != k && o.overlaps(&bounds.grown(0.8)));
                    let at_door = self.doors.iter().any(|(d, w, _)| d.distance(centre) < w / 2.0 + half + 0.6);
                    if at_junction || at_door || !self.plan.interior.grown(-0.5).contains(centre) {
                        continue;
                    }
                    self.plan.pillars.push(Pillar::Square { centre, half });
                    self.plan.contents.pillars += 1;
                }
                t += spacing;
            }
        }
    }
}
