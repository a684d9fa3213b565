//! Rasterizing the world's texel columns into the camera's depth buffer.
//!
//! The world is a height field of flat-topped 0.25 m columns, seen from above: every surface
//! a pixel can see is a column's top or a wall between two columns of unequal height. So
//! instead of marching 307,200 rays through the field, each column in the camera's footprint
//! draws its top quad and the walls that face the camera, keeping the nearest depth per pixel.
//! At 40 m a texel covers about 2.6 x 2.6 pixels, so that is ~48,000 small quads a frame.
//!
//! The quads share their corners bit for bit (one function computes every lattice corner) and
//! every shared edge is evaluated in one canonical direction, so a pixel centre on an edge
//! belongs to exactly one face: no cracks, no double cover. Depths are computed per pixel from
//! that pixel's ray, as the ray caster does, so the two renderers agree to rounding.
//!
//! Taken only when the camera is over the world, above its highest surface and looking down
//! (every corner ray descends, every corner of the footprint is in front of the camera):
//! otherwise [`render`] says no and the caller ray casts. Pixels no face covers (rays that
//! leave the world) are ray cast too.

use glam::{Affine3A, Vec2, Vec3A};

use super::NadirCamera;
use super::ray_cast::Caster;
use super::render::{FLOOR_M, Frame, Hit, Shading, Surface};
use crate::world::World;

/// `Frame::instance` holds, while rasterizing, the texel a pixel sees with this bit for a wall.
const WALL: u32 = 1 << 31;
const NOTHING: u32 = u32::MAX;
/// Closest the camera may be to any surface it rasterizes (metres along the optical axis).
const NEAR_M: f32 = 0.05;
/// Footprints larger than this many texels per pixel (a camera pitched towards the horizon)
/// are cheaper to ray cast.
const MAX_TEXELS_PER_PIXEL: usize = 4;

/// How far (pixels) a face reaches past its edges, so that no pixel centre falls between
/// two faces through rounding, however the camera is aligned with the texel grid.
const REACH_PX: f32 = 1e-3;
/// Quads narrower than this (pixels) are scanned over their bounding box.
const NARROW_PX: usize = 8;
/// Margin (pixels) around a quad's span on a row within which the exact edge tests run.
const SPAN_MARGIN_PX: f32 = 0.01;
/// How far (metres) above or below a wall a hit may lie and still count, so that no ray
/// passes between a wall and the top it meets through rounding (20 times f32's rounding at
/// 40 m). Along the wall there is no
/// slack: a ray that only grazes a column's corner must miss it. A top owns exactly the
/// points over its texel (half-open, as the texel grid divides the world), so the tops of
/// one height tile the plane without gaps or overlaps.
const SLACK_M: f32 = 1e-4;

/// A face: the plane its depth is measured against, its extent in that plane, and how a hit
/// names its texel. Tops and the walls along a texel row are merged over runs of texels of
/// the same heights, so a flat street is one quad, not hundreds.
#[derive(Debug, Clone, Copy)]
enum Face {
    /// Column tops at height `z` over `[x0, x1) x [y0, y1)`: texels `row + i0 ..= row + i1`.
    Top {
        z: f32,
        x0: f32,
        x1: f32,
        y0: f32,
        y1: f32,
        row: u32,
        i0: u32,
        i1: u32,
    },
    /// One wall in the plane x = `x` over `[y0, y1]`, from `lo` up to `hi`, of texel `owner`.
    WallX {
        x: f32,
        y0: f32,
        y1: f32,
        lo: f32,
        hi: f32,
        owner: u32,
    },
    /// Walls in the plane y = `y` over `[x0, x1]`, from `lo` up to `hi`, of texels
    /// `row + i0 ..= row + i1`.
    WallY {
        y: f32,
        x0: f32,
        x1: f32,
        lo: f32,
        hi: f32,
        row: u32,
        i0: u32,
        i1: u32,
    },
}

impl Face {
    /// Depth at which `dir` (from `origin`) meets this face, and what it sees there (texel,
    /// with [`WALL`] on walls), if it does.
    #[inline]
    fn hit(&self, origin: Vec3A, dir: Vec3A, inv_texel: f32) -> Option<(f32, u32)> {
        let within = |z: f32, lo: f32, hi: f32| z >= lo - SLACK_M && z <= hi + SLACK_M;
        let column = |x: f32, i0: u32, i1: u32| ((x * inv_texel) as u32).clamp(i0, i1);
        match *self {
            Face::Top {
                z,
                x0,
                x1,
                y0,
                y1,
                row,
                i0,
                i1,
            } => {
                let t = (z - origin.z) / dir.z;
                let p = origin + dir * t;
                (p.x >= x0 && p.x < x1 && p.y >= y0 && p.y < y1)
                    .then(|| (t, row + column(p.x, i0, i1)))
            }
            Face::WallX {
                x,
                y0,
                y1,
                lo,
                hi,
                owner,
            } => {
                let t = (x - origin.x) / dir.x;
                let p = origin + dir * t;
                (p.y >= y0 && p.y <= y1 && within(p.z, lo, hi)).then_some((t, owner | WALL))
            }
            Face::WallY {
                y,
                x0,
                x1,
                lo,
                hi,
                row,
                i0,
                i1,
            } => {
                let t = (y - origin.y) / dir.y;
                let p = origin + dir * t;
                (p.x >= x0 && p.x <= x1 && within(p.z, lo, hi))
                    .then(|| (t, (row + column(p.x, i0, i1)) | WALL))
            }
        }
    }
}

struct Raster<'a> {
    origin: Vec3A,
    /// Camera-frame point of lattice corner (i, j) at height h: base + i ex + j ey + h ez.
    base: Vec3A,
    ex: Vec3A,
    ey: Vec3A,
    ez: Vec3A,
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    width: usize,
    height: usize,
    inv_texel: f32,
    /// World-frame ray of pixel (c, r) is `ray_origin + c * ray_per_column + r * ray_per_row`
    /// (scaled so that its camera z is 1): computed, not read from the 4.9 MB table of rays,
    /// whose scattered reads cost more than the arithmetic.
    ray_origin: Vec3A,
    ray_per_column: Vec3A,
    ray_per_row: Vec3A,
    rays: &'a [Vec3A],
}

/// Rasterizes `world` into `frame` (depth, class, instance, colour); false, with the frame
/// untouched, where the pose is not one it takes.
pub(super) fn render(
    camera: &NadirCamera,
    world: &World,
    world_from_camera: &Affine3A,
    frame: &mut Frame,
) -> bool {
    let Some(texels) = footprint(camera, world, world_from_camera) else {
        return false;
    };
    let intrinsics = &camera.intrinsics;
    let rotation = world_from_camera.matrix3;
    let origin = world_from_camera.translation;
    let camera_from_world = rotation.transpose();
    let texel_m = world.texel_m();
    let raster = Raster {
        origin,
        base: camera_from_world * -origin,
        ex: camera_from_world * Vec3A::new(texel_m, 0.0, 0.0),
        ey: camera_from_world * Vec3A::new(0.0, texel_m, 0.0),
        ez: camera_from_world * Vec3A::Z,
        fx: intrinsics.fx,
        fy: intrinsics.fy,
        cx: intrinsics.cx,
        cy: intrinsics.cy,
        width: intrinsics.width as usize,
        height: intrinsics.height as usize,
        inv_texel: 1.0 / texel_m,
        ray_origin: rotation.z_axis
            - rotation.x_axis * (intrinsics.cx / intrinsics.fx)
            - rotation.y_axis * (intrinsics.cy / intrinsics.fy),
        ray_per_column: rotation.x_axis / intrinsics.fx,
        ray_per_row: rotation.y_axis / intrinsics.fy,
        rays: camera.rays_in_camera(),
    };
    frame.depth_m.fill(f32::INFINITY);
    frame.instance.fill(NOTHING);
    raster.draw_columns(world, texels, &mut frame.depth_m, &mut frame.instance);

    let caster = Caster::new(world, world_from_camera, camera.max_range_m);
    let size = world.bounds().max;
    let shading = Shading::new(world.raster());
    // The depth buffer already holds the depths. Neighbouring pixels mostly see the same
    // texel (2.6 pixels a texel at 40 m), so its surface is looked up once for a run of them.
    let mut last: Option<(u32, Surface)> = None;
    for pixel in 0..frame.pixel_count() {
        let seen = frame.instance[pixel];
        let t = frame.depth_m[pixel];
        if seen == NOTHING || t > camera.max_range_m {
            let hit = (seen == NOTHING).then(|| {
                let dir = rotation * raster.rays[pixel];
                // Every face over the world was drawn, so a ray that met none and comes down
                // outside the world meets the ground there; one that comes down inside went
                // through a crack between faces, and the caster settles it.
                let t_ground = -origin.z / dir.z;
                let ground = origin + dir * t_ground;
                if ground.x < 0.0 || ground.y < 0.0 || ground.x >= size.x || ground.y >= size.y {
                    (t_ground <= camera.max_range_m).then_some(Hit {
                        t: t_ground,
                        texel: None,
                        wall: false,
                    })
                } else {
                    caster.cast(dir)
                }
            });
            shading.write(frame, pixel, hit.flatten());
            last = None;
            continue;
        }
        let (class, instance, rgb) = match last {
            Some((id, surface)) if id == seen => surface,
            _ => {
                let surface = shading.surface((seen & !WALL) as usize, seen & WALL != 0);
                last = Some((seen, surface));
                surface
            }
        };
        frame.class[pixel] = class;
        frame.instance[pixel] = instance;
        frame.rgb[pixel] = rgb;
    }
    true
}

/// Inclusive texel ranges `(i0, i1, j0, j1)` the camera can see, if the pose is one the
/// rasterizer takes.
fn footprint(
    camera: &NadirCamera,
    world: &World,
    world_from_camera: &Affine3A,
) -> Option<(usize, usize, usize, usize)> {
    let origin = world_from_camera.translation;
    let top_m = world.max_height_m();
    let size = world.bounds().max;
    let over_world = origin.x >= 0.0 && origin.y >= 0.0 && origin.x < size.x && origin.y < size.y;
    if !over_world || origin.z <= top_m + NEAR_M {
        return None;
    }
    let intrinsics = &camera.intrinsics;
    let (w, h) = (intrinsics.width as f32, intrinsics.height as f32);
    let mut lo = Vec2::splat(f32::INFINITY);
    let mut hi = Vec2::splat(f32::NEG_INFINITY);
    for corner in [
        Vec2::new(-0.5, -0.5),
        Vec2::new(w - 0.5, -0.5),
        Vec2::new(-0.5, h - 0.5),
        Vec2::new(w - 0.5, h - 0.5),
    ] {
        let dir = world_from_camera.matrix3 * Vec3A::from(intrinsics.ray_in_camera(corner));
        if dir.z > -1e-3 {
            return None;
        }
        for z in [top_m, FLOOR_M] {
            let p = origin + dir * ((z - origin.z) / dir.z);
            lo = lo.min(Vec2::new(p.x, p.y));
            hi = hi.max(Vec2::new(p.x, p.y));
        }
    }
    let texel_m = world.texel_m();
    let (columns, rows) = world.size_texels();
    // One texel of margin, so the walls on the footprint's edge are drawn.
    let first = |v: f32| ((v / texel_m).floor() - 1.0).max(0.0) as usize;
    let last = |v: f32, n: usize| ((v / texel_m).floor() + 1.0).clamp(0.0, (n - 1) as f32) as usize;
    let (i0, i1) = (first(lo.x), last(hi.x, columns));
    let (j0, j1) = (first(lo.y), last(hi.y, rows));
    let count = (i1 + 1 - i0) * (j1 + 1 - j0);
    if count > MAX_TEXELS_PER_PIXEL * intrinsics.pixel_count() {
        return None;
    }
    // Depth along the optical axis is linear in the point, so its least over the footprint's
    // box is at one of the box's corners.
    let axis = world_from_camera.matrix3.z_axis;
    for x in [i0 as f32 * texel_m, (i1 + 1) as f32 * texel_m] {
        for y in [j0 as f32 * texel_m, (j1 + 1) as f32 * texel_m] {
            for z in [FLOOR_M, top_m] {
                if axis.dot(Vec3A::new(x, y, z) - origin) < NEAR_M {
                    return None;
                }
            }
        }
    }
    Some((i0, i1, j0, j1))
}

impl Raster<'_> {
    /// Pixel coordinates of lattice corner `(i, j)` (texel edges) at height `h`. Every face
    /// that shares a corner calls this with the same arguments, so shared corners are equal
    /// bit for bit.
    #[inline]
    fn corner(&self, i: usize, j: usize, h: f32) -> Vec2 {
        let p = self.base + self.ex * i as f32 + self.ey * j as f32 + self.ez * h;
        let inv_z = 1.0 / p.z;
        Vec2::new(
            self.fx * p.x * inv_z + self.cx,
            self.fy * p.y * inv_z + self.cy,
        )
    }

    fn draw_columns(
        &self,
        world: &World,
        (i0, i1, j0, j1): (usize, usize, usize, usize),
        depth: &mut [f32],
        seen: &mut [u32],
    ) {
        let heights = world.heights();
        let (columns, rows) = world.size_texels();
        let texel_m = world.texel_m();
        let o = self.origin;
        for j in j0..=j1 {
            let row = j * columns;
            let (y0, y1) = (j as f32 * texel_m, (j + 1) as f32 * texel_m);
            // Runs of equal height along the row: one top each, and a wall at each end
            // between unequal columns, drawn by the higher one and only from the side of the
            // lower (the other side is hidden under the top). The world's rim needs none: a
            // camera over the world only ever sees its inner side.
            let mut start = i0;
            while start <= i1 {
                let h = heights[row + start];
                let mut end = start;
                while end < i1 && heights[row + end + 1] == h {
                    end += 1;
                }
                let top = [
                    self.corner(start, j, h),
                    self.corner(end + 1, j, h),
                    self.corner(end + 1, j + 1, h),
                    self.corner(start, j + 1, h),
                ];
                let x1 = (end + 1) as f32 * texel_m;
                let face = Face::Top {
                    z: h,
                    x0: start as f32 * texel_m,
                    x1,
                    y0,
                    y1,
                    row: row as u32,
                    i0: start as u32,
                    i1: end as u32,
                };
                self.draw_quad(top, face, depth, seen);
                if end + 1 < columns && heights[row + end + 1] != h {
                    let east = heights[row + end + 1];
                    let (lo, hi, owner, faces_east) = if h > east {
                        (east, h, row + end, true)
                    } else {
                        (h, east, row + end + 1, false)
                    };
                    if (o.x > x1) == faces_east {
                        let wall = [
                            self.corner(end + 1, j, lo),
                            self.corner(end + 1, j + 1, lo),
                            self.corner(end + 1, j + 1, hi),
                            self.corner(end + 1, j, hi),
                        ];
                        let face = Face::WallX {
                            x: x1,
                            y0,
                            y1,
                            lo,
                            hi,
                            owner: owner as u32,
                        };
                        self.draw_quad(wall, face, depth, seen);
                    }
                }
                start = end + 1;
            }
            if j + 1 >= rows {
                continue;
            }
            // The walls between this row and the next, over runs of the same pair of heights.
            let north_row = row + columns;
            let faces_north = o.y > y1;
            let mut start = i0;
            while start <= i1 {
                let pair = (heights[row + start], heights[north_row + start]);
                let mut end = start;
                while end < i1 && (heights[row + end + 1], heights[north_row + end + 1]) == pair {
                    end += 1;
                }
                let (h, north) = pair;
                // Seen from the north, a wall whose south column is higher, and vice versa.
                if h != north && (h > north) == faces_north {
                    let (lo, hi, owner_row) = if h > north {
                        (north, h, row)
                    } else {
                        (h, north, north_row)
                    };
                    let wall = [
                        self.corner(start, j + 1, lo),
                        self.corner(end + 1, j + 1, lo),
                        self.corner(end + 1, j + 1, hi),
                        self.corner(start, j + 1, hi),
                    ];
                    let face = Face::WallY {
                        y: y1,
                        x0: start as f32 * texel_m,
                        x1: (end + 1) as f32 * texel_m,
                        lo,
                        hi,
                        row: owner_row as u32,
                        i0: start as u32,
                        i1: end as u32,
                    };
                    self.draw_quad(wall, face, depth, seen);
                }
                start = end + 1;
            }
        }
    }

    /// Fills the pixels whose centres lie inside the convex quad `v` (pixel coordinates, the
    /// face's corners) where the face is nearer than what the pixel holds.
    #[inline]
    fn draw_quad(&self, v: [Vec2; 4], face: Face, depth: &mut [f32], seen: &mut [u32]) {
        // Which side is inside depends on the quad's winding in the image; a face seen edge
        // on covers nothing (its neighbours reach over the line).
        let area = (v[2] - v[0]).perp_dot(v[3] - v[1]);
        if area == 0.0 || !area.is_finite() {
            return;
        }
        let lo = v[0].min(v[1]).min(v[2].min(v[3])) - REACH_PX;
        let hi = v[0].max(v[1]).max(v[2].max(v[3])) + REACH_PX;
        let Some((r0, r1)) = pixel_span(lo.y, hi.y, self.height) else {
            return;
        };
        let inside_sign = area.signum();
        let edges = [
            Edge::new(v[0], v[1], inside_sign),
            Edge::new(v[1], v[2], inside_sign),
            Edge::new(v[2], v[3], inside_sign),
            Edge::new(v[3], v[0], inside_sign),
        ];
        let Some((box_c0, box_c1)) = pixel_span(lo.x, hi.x, self.width) else {
            return;
        };
        let narrow = box_c1 - box_c0 < NARROW_PX;
        for r in r0..=r1 {
            let y = r as f32;
            // A wide quad (a long run seen at an angle) has a bounding box many times its
            // area: only the pixels near its span on this row are tested.
            let (c0, c1) = if narrow {
                (box_c0, box_c1)
            } else {
                let (mut x_lo, mut x_hi) = (f32::INFINITY, f32::NEG_INFINITY);
                for (a, b) in [(v[0], v[1]), (v[1], v[2]), (v[2], v[3]), (v[3], v[0])] {
                    let (y_lo, y_hi) = (a.y.min(b.y), a.y.max(b.y));
                    if y < y_lo - SPAN_MARGIN_PX || y > y_hi + SPAN_MARGIN_PX {
                        continue;
                    }
                    if y_hi - y_lo < 1e-6 {
                        x_lo = x_lo.min(a.x.min(b.x));
                        x_hi = x_hi.max(a.x.max(b.x));
                    } else {
                        let s = ((y - a.y) / (b.y - a.y)).clamp(0.0, 1.0);
                        let x = a.x + (b.x - a.x) * s;
                        x_lo = x_lo.min(x);
                        x_hi = x_hi.max(x);
                    }
                }
                match pixel_span(x_lo - SPAN_MARGIN_PX, x_hi + SPAN_MARGIN_PX, self.width) {
                    Some(span) => span,
                    None => continue,
                }
            };
            let row = r * self.width;
            let row_ray = self.ray_origin + self.ray_per_row * y;
            for c in c0..=c1 {
                let p = Vec2::new(c as f32, y);
                if !edges.iter().all(|e| e.reaches(p)) {
                    continue;
                }
                let pixel = row + c;
                let dir = row_ray + self.ray_per_column * p.x;
                if let Some((t, id)) = face.hit(self.origin, dir, self.inv_texel)
                    && t < depth[pixel]
                {
                    depth[pixel] = t;
                    seen[pixel] = id;
                }
            }
        }
    }
}

/// The pixel centres `first..=last` (along one image axis of `size` pixels) that lie within
/// `[lo, hi]`; `None` if none do. Without libm's floor and ceil: the x86-64 baseline has no
/// rounding instruction, and this runs for every quad.
#[inline]
fn pixel_span(lo: f32, hi: f32, size: usize) -> Option<(usize, usize)> {
    // Past the image on either side (this also refuses NaN).
    if !(hi >= 0.0 && lo <= (size - 1) as f32) {
        return None;
    }
    let first = if lo <= 0.0 {
        0
    } else {
        let i = lo as usize;
        if (i as f32) < lo { i + 1 } else { i }
    };
    let last = (hi as usize).min(size - 1);
    (first <= last).then_some((first, last))
}

/// One edge of a face, evaluated from its lexicographically smaller end, so that the two faces
/// sharing it compute the same value with opposite signs.
struct Edge {
    from: Vec2,
    along: Vec2,
    /// +1 or -1: makes `along.perp_dot(p - from)` positive inside the face.
    sign: f32,
    /// `(REACH_PX * |along|)^2`: how far outside (squared, in the same units) still counts.
    reach_squared: f32,
}

impl Edge {
    #[inline]
    fn new(a: Vec2, b: Vec2, inside_sign: f32) -> Self {
        let forward = (a.x, a.y) < (b.x, b.y);
        let (from, to) = if forward { (a, b) } else { (b, a) };
        let along = to - from;
        Self {
            from,
            along,
            sign: if forward { inside_sign } else { -inside_sign },
            reach_squared: REACH_PX * REACH_PX * along.length_squared(),
        }
    }

    /// Whether `p` is inside the face or within [`REACH_PX`] of this edge's line.
    #[inline]
    fn reaches(&self, p: Vec2) -> bool {
        let e = self.along.perp_dot(p - self.from) * self.sign;
        e >= 0.0 || e * e <= self.reach_squared
    }
}
