//! Drawing geometry the way a map made from laser scans shows it.
//!
//! A wall is a run of returns along a line that wanders a few centimetres either side, as
//! registration error and uneven surfaces make it; its thickness varies along it; now and then a
//! return or two is missing (a hole of about a cell), and, a few times per ten metres, a gap goes
//! through the wall (up to [`MAX_GAP_M`], where a scan saw through glass or an open duct). Legs of
//! tables and chairs are a cell or two; furniture boxes are thin outlines, as a laser sees their
//! sides.

use super::MAX_GAP_M;
use super::layout::Pillar;
use crate::canvas::Canvas;
use glam::DVec2;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// How far a wall's line wanders either side, metres.
const JAG_M: f64 = 0.04;
/// No gap within this distance of a wall's ends, metres (corners stay closed).
const END_KEEP_M: f64 = 0.3;
/// Narrowest gap drawn through a wall, metres.
const MIN_GAP_M: f64 = 0.12;

/// Draws onto a canvas with its own random stream.
pub(super) struct Scanner<'a> {
    canvas: &'a mut Canvas,
    rng: &'a mut ChaCha8Rng,
    gaps_per_m: f64,
}

impl<'a> Scanner<'a> {
    /// A scanner drawing onto `canvas`, with `gaps_per_m` gaps per metre of wall.
    pub(super) fn new(canvas: &'a mut Canvas, rng: &'a mut ChaCha8Rng, gaps_per_m: f64) -> Self {
        Self { canvas, rng, gaps_per_m }
    }

    /// A wall along `a`–`b` about `thickness` thick; with `gaps`, gaps go through it now and
    /// then. Returns each gap's middle and length.
    pub(super) fn wall(&mut self, a: DVec2, b: DVec2, thickness: f64, gaps: bool) -> Vec<(DVec2, f64)> {
        let res = self.canvas.resolution();
        let len = a.distance(b);
        let mut made = Vec::new();
        if len < 1e-9 {
            return made;
        }
        let u = (b - a) / len;
        let n = u.perp();
        let step = res * 0.5;
        let (mut offset, mut thick) = (0.0_f64, thickness);
        let (lo, hi) = ((thickness * 0.6).max(res), thickness * 1.5);
        let mut skip = 0.0_f64;
        // Holes never touch: a gap or a missing return only starts after a drawn return, so no
        // hole is longer than the gap drawn.
        let mut drawn_last = true;
        let mut s = 0.0;
        while s <= len + 1e-9 {
            offset = (offset + self.rng.random_range(-1.0..1.0) * res * 0.25).clamp(-JAG_M, JAG_M);
            thick = (thick + self.rng.random_range(-1.0..1.0) * res * 0.2).clamp(lo, hi);
            let here = s;
            s += step;
            if skip > 0.0 {
                skip -= step;
                continue;
            }
            let room = len - END_KEEP_M - MAX_GAP_M;
            let may_skip = std::mem::replace(&mut drawn_last, false);
            if may_skip
                && gaps
                && here > END_KEEP_M
                && here < room
                && self.rng.random_bool((self.gaps_per_m * step).min(1.0))
            {
                let width = self.rng.random_range(MIN_GAP_M..MAX_GAP_M);
                made.push((a + u * (here + width / 2.0), width));
                // Nothing is drawn from here to here + width.
                skip = width - step;
                continue;
            }
            if may_skip && self.rng.random_bool(0.06) {
                // A missing return or two.
                skip = step * f64::from(self.rng.random_range(1..=2u8));
                continue;
            }
            let p = a + u * here + n * offset;
            self.canvas.capsule(p - n * (thick / 2.0), p + n * (thick / 2.0), res * 0.5, true);
            drawn_last = true;
        }
        made
    }

    /// A thin solid line (a door leaf), `thickness` thick.
    pub(super) fn solid(&mut self, a: DVec2, b: DVec2, thickness: f64) {
        let r = (thickness / 2.0).max(self.canvas.resolution() * 0.6);
        self.canvas.capsule(a, b, r, true);
    }

    /// The sides of a box, as thin walls with holes of a cell at most.
    pub(super) fn outline(&mut self, corners: &[DVec2; 4]) {
        let thin = self.canvas.resolution();
        for k in 0..4 {
            self.wall(corners[k], corners[(k + 1) % 4], thin, false);
        }
    }

    /// A pillar, solid.
    pub(super) fn pillar(&mut self, pillar: &Pillar) {
        match *pillar {
            Pillar::Square { centre, half } => self.canvas.rect(centre - half, centre + half, true),
            Pillar::Round { centre, radius } => self.canvas.disc(centre, radius, true),
        }
    }

    /// A leg: a cell or a small cluster of them.
    pub(super) fn leg(&mut self, at: DVec2) {
        let res = self.canvas.resolution();
        let r = self.rng.random_range(0.015..0.04);
        let jitter = DVec2::new(self.rng.random_range(-0.01..0.01), self.rng.random_range(-0.01..0.01));
        let c = at + jitter;
        self.canvas.disc(c, r, true);
        let cell = ((c - self.canvas.origin()) / res).floor();
        self.canvas.set(cell.x as i64, cell.y as i64, true);
    }
}
