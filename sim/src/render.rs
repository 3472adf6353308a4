//! PNG pictures of a map with trajectories drawn over it.
//!
//! Free space is light and walls are dark. Each track is a polyline in its colour, with a green
//! disc at its start, the robot's footprint (of [`RenderOptions::body`]) and a heading arrow at its end,
//! and a red cross there if the run ended in a collision. A scale bar (1, 5, 10, ... m) sits in
//! the lower-left corner.

use crate::body::Body;
use crate::grid::Grid;
use crate::trajectory::TrajectoryPoint;
use glam::DVec2;
use image::{Rgb, RgbImage};
use std::path::{Path, PathBuf};

/// Colour of the start marker.
const START_COLOUR: [u8; 3] = [0, 170, 0];
/// Colour of the collision cross.
const COLLISION_COLOUR: [u8; 3] = [220, 0, 0];
/// Colour of the scale bar.
const SCALE_COLOUR: [u8; 3] = [0, 0, 0];

/// How to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Cap on the longer side of the image in pixels (the map is scaled to fit).
    pub max_size_px: u32,
    /// The shorter side is enlarged to at least this many pixels, letting the longer side grow
    /// up to `max_long_side_px`; beyond that the image is padded.
    pub min_short_side_px: u32,
    /// Hard cap on the longer side in pixels when the shorter side is enlarged.
    pub max_long_side_px: u32,
    /// Thickness of track lines in pixels.
    pub line_width_px: u32,
    /// Colour of free space.
    pub free_colour: [u8; 3],
    /// Colour of walls.
    pub wall_colour: [u8; 3],
    /// Colour of padding outside the map.
    pub padding_colour: [u8; 3],
    /// Whether to draw the scale bar.
    pub scale_bar: bool,
    /// The robot whose footprint marks the end of each track.
    pub body: Body,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            max_size_px: 1600,
            min_short_side_px: 60,
            max_long_side_px: 6400,
            line_width_px: 2,
            free_colour: [245, 245, 245],
            wall_colour: [40, 40, 40],
            padding_colour: [190, 190, 190],
            scale_bar: true,
            body: Body::default(),
        }
    }
}

/// A trajectory to draw.
#[derive(Debug, Clone, Copy)]
pub struct Track<'a> {
    /// The poses, in order.
    pub points: &'a [TrajectoryPoint],
    /// Line colour (RGB).
    pub colour: [u8; 3],
    /// Whether the run ended in a collision (a red cross is drawn at its end).
    pub collided: bool,
}

/// Errors writing a picture.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The output folder could not be created.
    #[error("cannot create folder {path} for the picture: {source}")]
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The PNG could not be written.
    #[error("cannot write picture {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: image::ImageError,
    },
}

/// Where the map lands in the picture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// Image width in pixels.
    pub width_px: u32,
    /// Image height in pixels.
    pub height_px: u32,
    /// Pixels per grid cell (below 1 when the map is shrunk).
    pub px_per_cell: f64,
    /// Pixel offset of the map's left edge.
    pub pad_x: u32,
    /// Pixel offset of the map's top edge.
    pub pad_y: u32,
    origin: DVec2,
    resolution: f64,
    map_height_px: f64,
}

impl Layout {
    /// The layout of `grid` under `options`.
    pub fn new(grid: &Grid, options: &RenderOptions) -> Self {
        let (w, h) = (grid.width() as f64, grid.height() as f64);
        let (long, short) = (w.max(h), w.min(h));
        let max_size = options.max_size_px.max(1) as f64;
        let mut scale = max_size / long;
        let min_short = options.min_short_side_px as f64;
        if short * scale < min_short {
            let cap = (options.max_long_side_px.max(options.max_size_px).max(1) as f64) / long;
            scale = (min_short / short).min(cap);
        }
        let map_w = (w * scale).round().max(1.0);
        let map_h = (h * scale).round().max(1.0);
        // Pad the thin side when enlarging hit the cap.
        let width_px = if map_w < min_short && w <= h { min_short } else { map_w };
        let height_px = if map_h < min_short && h < w { min_short } else { map_h };
        Self {
            width_px: width_px as u32,
            height_px: height_px as u32,
            px_per_cell: scale,
            pad_x: ((width_px - map_w) / 2.0) as u32,
            pad_y: ((height_px - map_h) / 2.0) as u32,
            origin: grid.origin(),
            resolution: grid.resolution(),
            map_height_px: map_h,
        }
    }

    /// Pixels per metre.
    pub fn px_per_m(&self) -> f64 {
        self.px_per_cell / self.resolution
    }

    /// Continuous pixel coordinates of a world point (x right, y down; pixel (i, j) covers
    /// `[i, i+1) x [j, j+1)`).
    pub fn to_pixel(&self, p: DVec2) -> DVec2 {
        let q = (p - self.origin) * self.px_per_m();
        DVec2::new(self.pad_x as f64 + q.x, self.pad_y as f64 + self.map_height_px - q.y)
    }

    /// The pixel holding a world point, if it is in the image.
    pub fn pixel_of(&self, p: DVec2) -> Option<(u32, u32)> {
        let q = self.to_pixel(p).floor();
        let inside = q.x >= 0.0 && q.y >= 0.0 && q.x < self.width_px as f64 && q.y < self.height_px as f64;
        inside.then_some((q.x as u32, q.y as u32))
    }
}

/// Draws the map and the tracks into an image.
pub fn render_image(grid: &Grid, tracks: &[Track], options: &RenderOptions) -> RgbImage {
    let layout = Layout::new(grid, options);
    let mut img = RgbImage::from_pixel(layout.width_px, layout.height_px, Rgb(options.padding_colour));
    draw_map(&mut img, grid, &layout, options);
    let width = options.line_width_px.max(1);
    for track in tracks {
        let points: Vec<DVec2> = track
            .points
            .iter()
            .map(|p| p.pose.position())
            .filter(|p| p.is_finite())
            .map(|p| layout.to_pixel(p))
            .collect();
        for pair in points.windows(2) {
            draw_line(&mut img, pair[0], pair[1], width, track.colour);
        }
    }
    // Markers on top of every line.
    let ppm = layout.px_per_m();
    for track in tracks {
        let finite: Vec<&TrajectoryPoint> =
            track.points.iter().filter(|p| p.pose.position().is_finite() && p.pose.theta.is_finite()).collect();
        let (Some(first), Some(last)) = (finite.first(), finite.last()) else { continue };
        fill_disc(&mut img, layout.to_pixel(first.pose.position()), (0.12 * ppm).max(4.0), START_COLOUR);
        let centre = layout.to_pixel(last.pose.position());
        // Image y points down, so the heading turns the other way.
        let ahead = DVec2::new(last.pose.theta.cos(), -last.pose.theta.sin());
        let side = ahead.perp();
        let hl = options.body.length_m() / 2.0 * ppm;
        let corners = options.body.corners(&last.pose).map(|c| layout.to_pixel(c));
        fill_convex(&mut img, &corners, darker(track.colour));
        for k in 0..4 {
            draw_line(&mut img, corners[k], corners[(k + 1) % 4], 1, [0, 0, 0]);
        }
        let arrow = (hl * 1.6).max(10.0);
        let tip = centre + ahead * arrow;
        draw_line(&mut img, centre, tip, width, track.colour);
        let head = (arrow * 0.35).max(4.0);
        draw_line(&mut img, tip, tip - ahead * head + side * head * 0.6, width, track.colour);
        draw_line(&mut img, tip, tip - ahead * head - side * head * 0.6, width, track.colour);
        if track.collided {
            let r = (0.3 * ppm).max(6.0);
            let (a, b) = (DVec2::new(r, r), DVec2::new(r, -r));
            draw_line(&mut img, centre - a, centre + a, width + 1, COLLISION_COLOUR);
            draw_line(&mut img, centre - b, centre + b, width + 1, COLLISION_COLOUR);
        }
    }
    if options.scale_bar {
        draw_scale_bar(&mut img, &layout);
    }
    img
}

/// Draws the map and the tracks and writes a PNG (creating its folder if needed).
pub fn render_png(grid: &Grid, tracks: &[Track], options: &RenderOptions, out: &Path) -> Result<(), RenderError> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| RenderError::CreateDir { path: dir.to_path_buf(), source })?;
    }
    render_image(grid, tracks, options)
        .save_with_format(out, image::ImageFormat::Png)
        .map_err(|source| RenderError::Write { path: out.to_path_buf(), source })
}

fn darker(c: [u8; 3]) -> [u8; 3] {
    c.map(|v| (v as u16 * 3 / 4) as u8)
}

/// Map pixels: a pixel is a wall if any cell under it is occupied, so that thin walls survive
/// shrinking.
fn draw_map(img: &mut RgbImage, grid: &Grid, layout: &Layout, options: &RenderOptions) {
    let s = layout.px_per_cell;
    let map_w = (grid.width() as f64 * s).round().max(1.0) as u32;
    let map_h = (grid.height() as f64 * s).round().max(1.0) as u32;
    let (gw, gh) = (grid.width() as i64, grid.height() as i64);
    for py in 0..map_h {
        // Image rows run top-down, grid rows bottom-up.
        let top = grid.height() as f64 - py as f64 / s;
        let bottom = grid.height() as f64 - (py + 1) as f64 / s;
        let (j0, j1) = ((bottom.floor() as i64).clamp(0, gh - 1), ((top - 1e-9).floor() as i64).clamp(0, gh - 1));
        for px in 0..map_w {
            let (i0, i1) = (
                ((px as f64 / s).floor() as i64).clamp(0, gw - 1),
                (((px + 1) as f64 / s - 1e-9).floor() as i64).clamp(0, gw - 1),
            );
            let wall = (j0..=j1).any(|j| (i0..=i1).any(|i| grid.is_occupied(i, j)));
            let colour = if wall { options.wall_colour } else { options.free_colour };
            let (x, y) = (px + layout.pad_x, py + layout.pad_y);
            if x < img.width() && y < img.height() {
                img.put_pixel(x, y, Rgb(colour));
            }
        }
    }
}

/// A scale bar of 1, 5, 10, 50, ... metres: the shortest that is at least 80 px long.
fn draw_scale_bar(img: &mut RgbImage, layout: &Layout) {
    let ppm = layout.px_per_m();
    let margin = 8.0;
    let room = img.width() as f64 - 2.0 * margin;
    let lengths = [1.0, 5.0, 10.0, 50.0, 100.0, 500.0, 1000.0, 5000.0];
    let Some(len_m) = lengths.iter().copied().find(|l| l * ppm >= 80.0) else { return };
    let len = len_m * ppm;
    if len > room || (img.height() as f64) < 2.0 * margin + 6.0 {
        return;
    }
    let y = img.height() as f64 - margin;
    let (a, b) = (DVec2::new(margin, y), DVec2::new(margin + len, y));
    // A light halo keeps the bar readable over walls.
    draw_line(img, a, b, 7, [255, 255, 255]);
    draw_line(img, a, b, 3, SCALE_COLOUR);
    for x in [a.x, b.x] {
        draw_line(img, DVec2::new(x, y - 5.0), DVec2::new(x, y + 2.0), 2, SCALE_COLOUR);
    }
}

fn put(img: &mut RgbImage, x: i64, y: i64, colour: [u8; 3]) {
    if x >= 0 && y >= 0 && x < img.width() as i64 && y < img.height() as i64 {
        img.put_pixel(x as u32, y as u32, Rgb(colour));
    }
}

/// Clips the segment to a box (Liang–Barsky); `None` if it misses.
fn clip(a: DVec2, b: DVec2, lo: DVec2, hi: DVec2) -> Option<(DVec2, DVec2)> {
    let d = b - a;
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (p, q) in [(-d.x, a.x - lo.x), (d.x, hi.x - a.x), (-d.y, a.y - lo.y), (d.y, hi.y - a.y)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return None;
            }
        }
    }
    Some((a + d * t0, a + d * t1))
}

/// A line `width` pixels thick between continuous pixel coordinates (Bresenham, with a square
/// brush).
fn draw_line(img: &mut RgbImage, a: DVec2, b: DVec2, width: u32, colour: [u8; 3]) {
    if !(a.is_finite() && b.is_finite()) {
        return;
    }
    // Only the part near the image is walked, however far away the ends are.
    let pad = width as f64 + 2.0;
    let lo = DVec2::splat(-pad);
    let hi = DVec2::new(img.width() as f64 + pad, img.height() as f64 + pad);
    let Some((a, b)) = clip(a, b, lo, hi) else { return };
    let (mut x, mut y) = (a.x.floor() as i64, a.y.floor() as i64);
    let (x1, y1) = (b.x.floor() as i64, b.y.floor() as i64);
    let (dx, dy) = ((x1 - x).abs(), -(y1 - y).abs());
    let (sx, sy) = (if x < x1 { 1 } else { -1 }, if y < y1 { 1 } else { -1 });
    let mut err = dx + dy;
    let lo_off = -((width as i64 - 1) / 2);
    let hi_off = width as i64 / 2;
    loop {
        for oy in lo_off..=hi_off {
            for ox in lo_off..=hi_off {
                put(img, x + ox, y + oy, colour);
            }
        }
        if x == x1 && y == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

/// Pixels whose centres are within `r` of `c`.
fn fill_disc(img: &mut RgbImage, c: DVec2, r: f64, colour: [u8; 3]) {
    fill_where(img, c - r, c + r, colour, |p| p.distance_squared(c) <= r * r);
}

/// Pixels whose centres are inside a convex polygon.
fn fill_convex(img: &mut RgbImage, v: &[DVec2], colour: [u8; 3]) {
    if v.len() < 3 {
        return;
    }
    let lo = v.iter().copied().fold(DVec2::INFINITY, DVec2::min);
    let hi = v.iter().copied().fold(DVec2::NEG_INFINITY, DVec2::max);
    fill_where(img, lo, hi, colour, |p| {
        let mut sign = 0.0_f64;
        for k in 0..v.len() {
            let c = (v[(k + 1) % v.len()] - v[k]).perp_dot(p - v[k]);
            if c != 0.0 {
                if sign != 0.0 && c.signum() != sign {
                    return false;
                }
                sign = c.signum();
            }
        }
        true
    });
}

fn fill_where(img: &mut RgbImage, lo: DVec2, hi: DVec2, colour: [u8; 3], inside: impl Fn(DVec2) -> bool) {
    if !(lo.is_finite() && hi.is_finite()) {
        return;
    }
    let x0 = lo.x.floor().max(0.0) as i64;
    let y0 = lo.y.floor().max(0.0) as i64;
    let x1 = hi.x.ceil().min(img.width() as f64) as i64;
    let y1 = hi.y.ceil().min(img.height() as f64) as i64;
    for y in y0..y1 {
        for x in x0..x1 {
            if inside(DVec2::new(x as f64 + 0.5, y as f64 + 0.5)) {
                put(img, x, y, colour);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::canvas::Canvas;
    use crate::geometry::Pose;

    /// A 10 m x 4 m room with 0.2 m walls, centred on the origin, at 5 cm per cell.
    fn room() -> Grid {
        let mut c = Canvas::new(DVec2::new(-5.0, -2.0), DVec2::new(5.0, 2.0), 0.05, true);
        c.rect(DVec2::new(-4.8, -1.8), DVec2::new(4.8, 1.8), false);
        c.into_grid().unwrap()
    }

    fn straight_track() -> Vec<TrajectoryPoint> {
        (0..=60)
            .map(|k| TrajectoryPoint {
                time_s: k as f64 * 0.1,
                pose: Pose::new(-3.0 + k as f64 * 0.1, 0.5, 0.0),
                ..TrajectoryPoint::default()
            })
            .collect()
    }

    #[test]
    fn track_and_walls_land_where_expected() {
        let grid = room();
        let options = RenderOptions::default();
        let points = straight_track();
        let blue = [0, 0, 255];
        let tracks = [Track { points: &points, colour: blue, collided: true }];
        let img = render_image(&grid, &tracks, &options);
        let layout = Layout::new(&grid, &options);
        // 200 x 80 cells fit 1600 px at 8 px per cell.
        assert_eq!((img.width(), img.height()), (1600, 640));
        assert_eq!(layout.px_per_cell, 8.0);
        let at = |x: f64, y: f64| {
            let (i, j) = layout.pixel_of(DVec2::new(x, y)).unwrap();
            img.get_pixel(i, j).0
        };
        for x in [-2.0, -0.55, 0.0, 1.3, 2.0] {
            assert_eq!(at(x, 0.5), blue, "track at x = {x}");
        }
        assert_eq!(at(0.0, 1.0), options.free_colour);
        assert_eq!(at(0.0, 1.9), options.wall_colour);
        assert_eq!(at(4.9, 0.0), options.wall_colour);
        assert_eq!(at(-4.9, 1.95), options.wall_colour);
        assert_eq!(at(4.9, -1.95), options.wall_colour);
        assert_eq!(at(-3.0, 0.5), START_COLOUR);
        // The end carries the collision cross.
        let red = (-10..=10).any(|d| at(3.0 + d as f64 * 0.02, 0.5 + d as f64 * 0.02) == COLLISION_COLOUR);
        assert!(red);
        // Image y grows downwards: a point higher in the world is higher in the image.
        assert!(layout.to_pixel(DVec2::new(0.0, 1.0)).y < layout.to_pixel(DVec2::new(0.0, 0.0)).y);
    }

    #[test]
    fn empty_track_list_and_png_file() {
        let grid = room();
        let img = render_image(&grid, &[], &RenderOptions::default());
        assert!(img.pixels().all(|p| p.0 != [0, 0, 255]));
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("sub/room.png");
        let empty: Vec<TrajectoryPoint> = Vec::new();
        let far = [
            TrajectoryPoint { pose: Pose::new(1e12, -1e12, 0.0), ..TrajectoryPoint::default() },
            TrajectoryPoint::default(),
        ];
        let tracks = [
            Track { points: &empty, colour: [1, 2, 3], collided: true },
            Track { points: &far, colour: [1, 2, 3], collided: false },
        ];
        render_png(&grid, &tracks, &RenderOptions::default(), &out).unwrap();
        let back = image::open(&out).unwrap();
        assert_eq!((back.width(), back.height()), (img.width(), img.height()));
    }

    #[test]
    fn long_thin_corridor_keeps_a_visible_short_side() {
        let world = crate::World::builtin("endless").unwrap();
        let layout = Layout::new(&world.grid, &RenderOptions::default());
        assert!(layout.height_px >= 60, "{layout:?}");
        assert!(layout.width_px <= 6400);
        let img = render_image(&world.grid, &[], &RenderOptions::default());
        assert_eq!((img.width(), img.height()), (layout.width_px, layout.height_px));
        // Big maps shrink to fit the cap, keeping their aspect.
        let big = Grid::new(3000, 1000, 0.05, DVec2::ZERO, vec![false; 3_000_000]).unwrap();
        let layout = Layout::new(&big, &RenderOptions::default());
        assert_eq!((layout.width_px, layout.height_px), (1600, 533));
    }
}
