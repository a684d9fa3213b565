//! Ray casting the nadir camera into the world's height field.
//!
//! Each pixel's ray walks the grid of 2 m height blocks (Amanatides-Woo), skipping blocks whose
//! highest surface is below the ray, and walks texels only inside blocks it could hit. Every
//! texel is a flat-topped column, so a hit is either its top or one of its walls, exactly.

use glam::{Affine3A, Vec3A};

use super::{Intrinsics, NadirCamera};
use crate::SimError;
use crate::world::raster::hash01;
use crate::world::{CLASSES, ClassId, World};

/// Lowest surface any generator paints (water is a little below the ground plane).
const FLOOR_M: f32 = -1.0;

/// One rendered image, row-major, `width * height` entries per channel. Allocate once with
/// [`Frame::new`] and reuse: rendering writes every entry and allocates nothing.
#[derive(Debug, Clone)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// When the image was taken (virtual clock), nanoseconds.
    pub t_ns: u64,
    /// The camera pose the frame was rendered from.
    pub world_from_camera: Affine3A,
    /// Metres along the optical axis (camera z); NaN where nothing is hit within range.
    pub depth_m: Vec<f32>,
    /// Surface class per pixel; [`ClassId::VOID`] outside the world or with no hit.
    pub class: Vec<ClassId>,
    /// Instance id per pixel; 0 for background surfaces and no hit.
    pub instance: Vec<u32>,
    /// sRGB colour per pixel.
    pub rgb: Vec<[u8; 3]>,
}

impl Frame {
    pub fn new(intrinsics: &Intrinsics) -> Self {
        let n = intrinsics.pixel_count();
        Self {
            width: intrinsics.width,
            height: intrinsics.height,
            t_ns: 0,
            world_from_camera: Affine3A::IDENTITY,
            depth_m: vec![f32::NAN; n],
            class: vec![ClassId::VOID; n],
            instance: vec![0; n],
            rgb: vec![[0; 3]; n],
        }
    }

    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Row-major index of column `u`, row `v`.
    pub fn index(&self, u: u32, v: u32) -> usize {
        v as usize * self.width as usize + u as usize
    }
}

/// Where a ray stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Hit {
    t: f32,
    /// Texel index, or `None` for the ground plane outside the world.
    texel: Option<usize>,
    wall: bool,
}

struct Caster<'w> {
    heights: &'w [f32],
    width: usize,
    height: usize,
    inv_texel: f32,
    block_shift: u32,
    block_cols: usize,
    block_rows: usize,
    block_max: &'w [f32],
    size_x: f32,
    size_y: f32,
    top_m: f32,
    origin: Vec3A,
    max_t: f32,
}

impl NadirCamera {
    /// Renders depth, class, instance and colour seen from `world_from_camera` into `frame`.
    pub fn render(
        &self,
        world: &World,
        world_from_camera: &Affine3A,
        t_ns: u64,
        frame: &mut Frame,
    ) -> Result<(), SimError> {
        let n = self.intrinsics.pixel_count();
        if frame.width != self.intrinsics.width
            || frame.height != self.intrinsics.height
            || frame.depth_m.len() != n
        {
            return Err(SimError::Size(format!(
                "frame is {}x{}, camera is {}x{}",
                frame.width, frame.height, self.intrinsics.width, self.intrinsics.height
            )));
        }
        let raster = world.raster();
        let blocks = &world.blocks;
        let size = world.bounds().max;
        let caster = Caster {
            heights: &raster.height_m,
            width: raster.width,
            height: raster.height,
            inv_texel: 1.0 / raster.texel_m,
            block_shift: blocks.shift,
            block_cols: blocks.cols,
            block_rows: blocks.rows,
            block_max: &blocks.max_m,
            size_x: size.x,
            size_y: size.y,
            top_m: world.max_height_m(),
            origin: world_from_camera.translation,
            max_t: self.max_range_m,
        };
        let rotation = world_from_camera.matrix3;
        frame.t_ns = t_ns;
        frame.world_from_camera = *world_from_camera;
        let outputs = frame
            .depth_m
            .iter_mut()
            .zip(frame.class.iter_mut())
            .zip(frame.instance.iter_mut())
            .zip(frame.rgb.iter_mut());
        for (ray, (((depth, class), instance), rgb)) in self.rays_in_camera.iter().zip(outputs) {
            match caster.cast(rotation * *ray) {
                Some(hit) => {
                    *depth = hit.t;
                    match hit.texel {
                        Some(k) => {
                            *class = raster.class[k];
                            *instance = raster.instance[k];
                            *rgb = shade(*class, k, raster.width, raster.height_m[k], hit.wall);
                        }
                        None => {
                            *class = ClassId::VOID;
                            *instance = 0;
                            *rgb = [90, 90, 90];
                        }
                    }
                }
                None => {
                    *depth = f32::NAN;
                    *class = ClassId::VOID;
                    *instance = 0;
                    *rgb = [0, 0, 0];
                }
            }
        }
        Ok(())
    }
}

/// Class colour with per-texel texture (so colour-based registration has gradients), darker
/// walls, canopy brightness by crown height, and zebra stripes.
fn shade(class: ClassId, k: usize, width: usize, height_m: f32, wall: bool) -> [u8; 3] {
    let (i, j) = ((k % width) as i32, (k / width) as i32);
    let base = CLASSES[usize::from(class.0)].colour;
    let mut f = 0.85 + 0.3 * hash01(i, j, 17);
    if wall {
        f *= 0.65;
    }
    match class.name() {
        "forest_canopy" | "tree" => f *= 0.7 + 0.025 * height_m,
        "pedestrian_crossing" if (i + j) / 3 % 2 == 0 => return [60, 60, 64],
        _ => {}
    }
    base.map(|c| (f32::from(c) * f).clamp(0.0, 255.0) as u8)
}

/// Grid walk state along one ray for cells of size `cell` (in world metres).
struct Dda {
    i: i64,
    j: i64,
    step_i: i64,
    step_j: i64,
    next_i: f32,
    next_j: f32,
    delta_i: f32,
    delta_j: f32,
}

impl Dda {
    fn new(origin: Vec3A, dir: Vec3A, t: f32, inv_cell: f32) -> Self {
        let p = (origin + dir * t) * inv_cell;
        let (i, j) = (p.x.floor() as i64, p.y.floor() as i64);
        let axis = |pos: f32, cellf: i64, d: f32| -> (i64, f32, f32) {
            if d > 0.0 {
                let delta = 1.0 / (d * inv_cell);
                (1, t + ((cellf + 1) as f32 - pos) * delta, delta)
            } else if d < 0.0 {
                let delta = -1.0 / (d * inv_cell);
                (-1, t + (pos - cellf as f32) * delta, delta)
            } else {
                (0, f32::INFINITY, f32::INFINITY)
            }
        };
        let (step_i, next_i, delta_i) = axis(p.x, i, dir.x);
        let (step_j, next_j, delta_j) = axis(p.y, j, dir.y);
        Self {
            i,
            j,
            step_i,
            step_j,
            next_i,
            next_j,
            delta_i,
            delta_j,
        }
    }

    /// Parameter where the ray leaves the current cell.
    #[inline]
    fn exit(&self) -> f32 {
        self.next_i.min(self.next_j)
    }

    #[inline]
    fn advance(&mut self) {
        if self.next_i < self.next_j {
            self.i += self.step_i;
            self.next_i += self.delta_i;
        } else {
            self.j += self.step_j;
            self.next_j += self.delta_j;
        }
    }
}

impl Caster<'_> {
    /// `dir` is the world-frame ray of a pixel, scaled so that `t` is depth along the optical axis.
    #[inline]
    fn cast(&self, dir: Vec3A) -> Option<Hit> {
        let o = self.origin;
        if dir.z >= -1e-6 {
            return None; // Level or upward rays leave over the horizon.
        }
        let inv_dz = 1.0 / dir.z;
        let t_top = if o.z > self.top_m {
            (self.top_m - o.z) * inv_dz
        } else {
            0.0
        };
        let t_floor = (FLOOR_M - o.z) * inv_dz;
        let t_ground = -o.z * inv_dz;
        let (t_in, t_out) = self.clip_to_world(o, dir);
        let ground_outside = Hit {
            t: t_ground,
            texel: None,
            wall: false,
        };
        if t_ground < t_in {
            return (t_ground <= self.max_t).then_some(ground_outside);
        }
        let (a, b) = (t_top.max(t_in), t_floor.min(t_out).min(self.max_t));
        if a < b
            && let Some(hit) = self.walk_blocks(dir, a, b)
        {
            return Some(hit);
        }
        (t_ground >= t_out && t_ground <= self.max_t).then_some(ground_outside)
    }

    /// Ray parameters where the ray is over the world rectangle.
    fn clip_to_world(&self, o: Vec3A, d: Vec3A) -> (f32, f32) {
        let slab = |o: f32, d: f32, size: f32| -> (f32, f32) {
            if d.abs() < 1e-9 {
                if (0.0..size).contains(&o) {
                    (f32::NEG_INFINITY, f32::INFINITY)
                } else {
                    (f32::INFINITY, f32::NEG_INFINITY)
                }
            } else {
                let (a, b) = ((0.0 - o) / d, (size - o) / d);
                (a.min(b), a.max(b))
            }
        };
        let (x0, x1) = slab(o.x, d.x, self.size_x);
        let (y0, y1) = slab(o.y, d.y, self.size_y);
        (x0.max(y0), x1.min(y1))
    }

    fn walk_blocks(&self, dir: Vec3A, a: f32, b: f32) -> Option<Hit> {
        let block_m = (1u32 << self.block_shift) as f32 / self.inv_texel;
        // Start a hair inside so a start on a cell edge picks the cell the ray enters.
        let start = a + 1e-4;
        let mut dda = Dda::new(self.origin, dir, start, 1.0 / block_m);
        let mut ta = a;
        loop {
            if dda.i < 0
                || dda.j < 0
                || dda.i as usize >= self.block_cols
                || dda.j as usize >= self.block_rows
            {
                return None;
            }
            let tb = dda.exit().min(b);
            let lowest_z = self.origin.z + dir.z * tb;
            if self.block_max[dda.j as usize * self.block_cols + dda.i as usize] >= lowest_z
                && let Some(hit) = self.walk_texels(dir, ta, tb, a)
            {
                return Some(hit);
            }
            if tb >= b {
                return None;
            }
            ta = tb;
            dda.advance();
        }
    }

    fn walk_texels(&self, dir: Vec3A, ta: f32, tb: f32, t_first: f32) -> Option<Hit> {
        let o = self.origin;
        let mut dda = Dda::new(o, dir, ta + 1e-4, self.inv_texel);
        let mut ua = ta;
        loop {
            if dda.i < 0
                || dda.j < 0
                || dda.i as usize >= self.width
                || dda.j as usize >= self.height
            {
                return None;
            }
            let ub = dda.exit().min(tb);
            let k = dda.j as usize * self.width + dda.i as usize;
            let h = self.heights[k];
            if h >= o.z + dir.z * ub {
                let z_entry = o.z + dir.z * ua;
                return Some(if z_entry <= h && ua > t_first {
                    Hit {
                        t: ua,
                        texel: Some(k),
                        wall: true,
                    }
                } else {
                    Hit {
                        t: ((h - o.z) / dir.z).max(ua),
                        texel: Some(k),
                        wall: false,
                    }
                });
            }
            if ub >= tb {
                return None;
            }
            ua = ub;
            dda.advance();
        }
    }
}
