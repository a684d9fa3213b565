//! Ray casting the camera into the world's height field: the reference renderer, and the
//! fallback for poses the rasterizer does not take (a camera below the highest surface, or one
//! that sees the horizon).
//!
//! Each pixel's ray walks the grid of 2 m height blocks (Amanatides-Woo), skipping blocks whose
//! highest surface is below the ray, and walks texels only inside blocks it could hit. Every
//! texel is a flat-topped column, so a hit is either its top or one of its walls, exactly.

use glam::{Affine3A, Vec3A};

use super::render::{FLOOR_M, Hit};
use crate::world::World;

pub(super) struct Caster<'w> {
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

impl<'w> Caster<'w> {
    pub(super) fn new(world: &'w World, world_from_camera: &Affine3A, max_t: f32) -> Self {
        let raster = world.raster();
        let blocks = &world.blocks;
        let size = world.bounds().max;
        Caster {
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
            max_t,
        }
    }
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
    pub(super) fn cast(&self, dir: Vec3A) -> Option<Hit> {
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
