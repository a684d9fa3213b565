//! The 2.5-D raster a generator paints into, and the shapes it paints.
//!
//! Texel `(i, j)` covers world x in `[i, i + 1) * texel_m` (east) and y in `[j, j + 1) * texel_m`
//! (north); index `j * width + i`, so row 0 is the southern edge. Shapes are given in world
//! metres; each paints the texels whose centre lies inside it.

use glam::Vec2;

use super::classes::ClassId;

/// What a shape writes into each texel it covers.
#[derive(Debug, Clone, Copy)]
pub struct Paint {
    pub class: ClassId,
    /// 0 = no instance (background "stuff" such as grass or canopy).
    pub instance: u32,
    /// Surface height above the ground plane z = 0, metres (water is slightly below).
    pub height_m: f32,
}

/// Height, class and instance per texel.
#[derive(Debug, Clone)]
pub struct Raster {
    pub width: usize,
    pub height: usize,
    pub texel_m: f32,
    pub height_m: Vec<f32>,
    pub class: Vec<ClassId>,
    pub instance: Vec<u32>,
    /// When not empty, shapes only paint over texels of these classes (e.g. a trail is
    /// painted over canopy and clearings but never over a river).
    pub only_over: Vec<ClassId>,
}

impl Raster {
    /// A raster of `width` x `height` texels, all `fill`.
    pub fn new(width: usize, height: usize, texel_m: f32, fill: Paint) -> Self {
        let n = width * height;
        Self {
            width,
            height,
            texel_m,
            height_m: vec![fill.height_m; n],
            class: vec![fill.class; n],
            instance: vec![fill.instance; n],
            only_over: Vec::new(),
        }
    }

    pub fn size_m(&self) -> Vec2 {
        Vec2::new(self.width as f32, self.height as f32) * self.texel_m
    }

    /// World position of the centre of texel `(i, j)`.
    pub fn texel_centre(&self, i: usize, j: usize) -> Vec2 {
        Vec2::new(i as f32 + 0.5, j as f32 + 0.5) * self.texel_m
    }

    /// Texel containing `p`, if inside.
    pub fn texel_of(&self, p: Vec2) -> Option<(usize, usize)> {
        let q = p / self.texel_m;
        if q.x < 0.0 || q.y < 0.0 {
            return None;
        }
        let (i, j) = (q.x as usize, q.y as usize);
        (i < self.width && j < self.height).then_some((i, j))
    }

    pub fn class_at(&self, p: Vec2) -> ClassId {
        self.texel_of(p)
            .map_or(ClassId::VOID, |(i, j)| self.class[j * self.width + i])
    }

    /// Texel index ranges covering the world box `[lo, hi]`, clipped to the raster.
    fn span(&self, lo: Vec2, hi: Vec2) -> Option<(usize, usize, usize, usize)> {
        let t = self.texel_m;
        // A texel is covered when its centre is inside, so round the box inwards by half a texel.
        let i0 = ((lo.x / t) - 0.5).ceil().max(0.0) as usize;
        let j0 = ((lo.y / t) - 0.5).ceil().max(0.0) as usize;
        let i1 = ((hi.x / t) - 0.5).floor();
        let j1 = ((hi.y / t) - 0.5).floor();
        if i1 < 0.0 || j1 < 0.0 {
            return None;
        }
        let i1 = (i1 as usize).min(self.width - 1);
        let j1 = (j1 as usize).min(self.height - 1);
        (i0 <= i1 && j0 <= j1).then_some((i0, i1, j0, j1))
    }

    #[inline]
    fn put(&mut self, k: usize, paint: &Paint) {
        if !self.only_over.is_empty() && !self.only_over.contains(&self.class[k]) {
            return;
        }
        self.height_m[k] = paint.height_m;
        self.class[k] = paint.class;
        self.instance[k] = paint.instance;
    }

    /// Every texel whose centre satisfies `inside`, within the box `[lo, hi]`.
    pub fn fill_where(
        &mut self,
        lo: Vec2,
        hi: Vec2,
        paint: Paint,
        mut inside: impl FnMut(Vec2) -> bool,
    ) {
        let Some((i0, i1, j0, j1)) = self.span(lo, hi) else {
            return;
        };
        for j in j0..=j1 {
            for i in i0..=i1 {
                if inside(self.texel_centre(i, j)) {
                    self.put(j * self.width + i, &paint);
                }
            }
        }
    }

    /// Axis-aligned rectangle `[lo, hi]`.
    pub fn fill_rect(&mut self, lo: Vec2, hi: Vec2, paint: Paint) {
        let Some((i0, i1, j0, j1)) = self.span(lo, hi) else {
            return;
        };
        for j in j0..=j1 {
            let row = j * self.width;
            for k in row + i0..=row + i1 {
                self.put(k, &paint);
            }
        }
    }

    /// Rectangle of half extents `half` (along its own x and y) rotated by `angle_rad`.
    pub fn fill_obb(&mut self, centre: Vec2, half: Vec2, angle_rad: f32, paint: Paint) {
        let axis = Vec2::from_angle(angle_rad);
        let reach = half.length();
        self.fill_where(centre - reach, centre + reach, paint, |p| {
            // Coordinates of p in the box frame: along the axis and across it.
            let d = p - centre;
            d.dot(axis).abs() <= half.x && d.perp_dot(axis).abs() <= half.y
        });
    }

    pub fn fill_disc(&mut self, centre: Vec2, radius: f32, paint: Paint) {
        let r2 = radius * radius;
        self.fill_where(centre - radius, centre + radius, paint, |p| {
            p.distance_squared(centre) <= r2
        });
    }

    /// A blob: a disc whose radius wanders with the angle, `radius * (1 + sum a_k sin(k t + p_k))`.
    pub fn fill_blob(&mut self, blob: &Blob, paint: Paint) {
        let reach = blob.max_radius();
        self.fill_where(blob.centre - reach, blob.centre + reach, paint, |p| {
            blob.contains(p)
        });
    }

    /// A thick polyline: every texel within `half_width` of any segment.
    pub fn fill_polyline(&mut self, points: &[Vec2], half_width: f32, paint: Paint) {
        for pair in points.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            let lo = a.min(b) - half_width;
            let hi = a.max(b) + half_width;
            let hw2 = half_width * half_width;
            self.fill_where(lo, hi, paint, |p| distance_sq_to_segment(p, a, b) <= hw2);
        }
    }

    /// Re-height every texel of `class` with `height(p)` (canopy crowns, water ripples).
    pub fn reheight_class(&mut self, class: ClassId, mut height: impl FnMut(Vec2) -> f32) {
        for j in 0..self.height {
            for i in 0..self.width {
                let k = j * self.width + i;
                if self.class[k] == class {
                    self.height_m[k] = height(self.texel_centre(i, j));
                }
            }
        }
    }

    /// True when every texel centre inside the rotated rectangle (as [`Raster::fill_obb`]
    /// would paint it) has one of `classes`; false when it leaves the raster.
    pub fn obb_is_only(
        &self,
        centre: Vec2,
        half: Vec2,
        angle_rad: f32,
        classes: &[ClassId],
    ) -> bool {
        let axis = Vec2::from_angle(angle_rad);
        let reach = half.length();
        let (lo, hi) = (centre - reach, centre + reach);
        if lo.cmplt(Vec2::ZERO).any() || hi.cmpgt(self.size_m()).any() {
            return false;
        }
        let Some((i0, i1, j0, j1)) = self.span(lo, hi) else {
            return false;
        };
        (j0..=j1).all(|j| {
            (i0..=i1).all(|i| {
                let d = self.texel_centre(i, j) - centre;
                let inside = d.dot(axis).abs() <= half.x && d.perp_dot(axis).abs() <= half.y;
                !inside || classes.contains(&self.class[j * self.width + i])
            })
        })
    }

    /// True when every texel centre in the box has one of `classes`.
    pub fn box_is_only(&self, lo: Vec2, hi: Vec2, classes: &[ClassId]) -> bool {
        let Some((i0, i1, j0, j1)) = self.span(lo, hi) else {
            return false;
        };
        (j0..=j1).all(|j| (i0..=i1).all(|i| classes.contains(&self.class[j * self.width + i])))
    }
}

/// A star-shaped region for lakes, ponds and clearings.
#[derive(Debug, Clone)]
pub struct Blob {
    pub centre: Vec2,
    pub radius: f32,
    /// (amplitude, phase) of harmonics 2, 3, 4, ...; amplitudes sum below 0.5.
    pub harmonics: Vec<(f32, f32)>,
}

impl Blob {
    pub fn radius_at(&self, angle: f32) -> f32 {
        let wobble: f32 = self
            .harmonics
            .iter()
            .enumerate()
            .map(|(k, (a, ph))| a * ((k as f32 + 2.0) * angle + ph).sin())
            .sum();
        self.radius * (1.0 + wobble)
    }

    pub fn max_radius(&self) -> f32 {
        self.radius * (1.0 + self.harmonics.iter().map(|h| h.0.abs()).sum::<f32>())
    }

    pub fn contains(&self, p: Vec2) -> bool {
        let d = p - self.centre;
        d.length() <= self.radius_at(d.y.atan2(d.x))
    }

    /// Distance from `p` to the blob's outline along the ray from the centre (0 inside).
    pub fn distance_outside(&self, p: Vec2) -> f32 {
        let d = p - self.centre;
        (d.length() - self.radius_at(d.y.atan2(d.x))).max(0.0)
    }
}

pub fn distance_sq_to_segment(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.distance_squared(a + ab * t)
}

/// Distance from `p` to a polyline.
pub fn distance_to_polyline(p: Vec2, points: &[Vec2]) -> f32 {
    points
        .windows(2)
        .map(|w| distance_sq_to_segment(p, w[0], w[1]))
        .fold(f32::INFINITY, f32::min)
        .sqrt()
}

/// Intersection point of segments `a0-a1` and `b0-b1`, if they cross.
pub fn segment_intersection(a0: Vec2, a1: Vec2, b0: Vec2, b1: Vec2) -> Option<Vec2> {
    let r = a1 - a0;
    let s = b1 - b0;
    let denom = r.perp_dot(s);
    if denom.abs() < 1e-9 {
        return None;
    }
    let t = (b0 - a0).perp_dot(s) / denom;
    let u = (b0 - a0).perp_dot(r) / denom;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then(|| a0 + r * t)
}

/// Deterministic hash of integer coordinates and a seed to [0, 1).
#[inline]
pub fn hash01(x: i32, y: i32, seed: u32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343)
        ^ (y as u32).wrapping_mul(0xd816_3841)
        ^ seed.wrapping_mul(0xcb1a_b31f);
    h ^= h >> 13;
    h = h.wrapping_mul(0x5bd1_e995);
    h ^= h >> 15;
    (h >> 8) as f32 / (1u32 << 24) as f32
}

/// Smooth value noise in [0, 1) with features of about `scale_m`.
pub fn value_noise(p: Vec2, scale_m: f32, seed: u32) -> f32 {
    let q = p / scale_m;
    let (fx, fy) = (q.x.floor(), q.y.floor());
    let (tx, ty) = (q.x - fx, q.y - fy);
    let (ix, iy) = (fx as i32, fy as i32);
    let s = |t: f32| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (s(tx), s(ty));
    let a = hash01(ix, iy, seed);
    let b = hash01(ix + 1, iy, seed);
    let c = hash01(ix, iy + 1, seed);
    let d = hash01(ix + 1, iy + 1, seed);
    let top = a + (b - a) * sx;
    let bottom = c + (d - c) * sx;
    top + (bottom - top) * sy
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paint(c: u8) -> Paint {
        Paint {
            class: ClassId(c),
            instance: u32::from(c),
            height_m: f32::from(c),
        }
    }

    #[test]
    fn rect_covers_texel_centres_inside() {
        let mut r = Raster::new(8, 8, 0.5, paint(0));
        r.fill_rect(Vec2::new(1.0, 1.0), Vec2::new(2.0, 1.5), paint(3));
        let covered: Vec<_> = (0..64).filter(|k| r.class[*k] == ClassId(3)).collect();
        // Texels 2..=3 in x, 2 in y (centres 1.25, 1.75 and 1.25).
        assert_eq!(covered, vec![2 * 8 + 2, 2 * 8 + 3]);
        assert_eq!(r.class_at(Vec2::new(1.3, 1.2)), ClassId(3));
        assert_eq!(r.class_at(Vec2::new(-1.0, 1.2)), ClassId::VOID);
    }

    #[test]
    fn obb_rotated_quarter_turn_swaps_extents() {
        let mut r = Raster::new(40, 40, 0.25, paint(0));
        r.fill_obb(
            Vec2::new(5.0, 5.0),
            Vec2::new(2.0, 0.5),
            std::f32::consts::FRAC_PI_2,
            paint(1),
        );
        assert_eq!(r.class_at(Vec2::new(5.0, 6.8)), ClassId(1));
        assert_eq!(r.class_at(Vec2::new(6.8, 5.0)), ClassId(0));
        let area = r.class.iter().filter(|c| **c == ClassId(1)).count() as f32 * 0.0625;
        assert!((area - 4.0).abs() < 0.6, "{area}");
    }

    #[test]
    fn segments_cross_where_expected() {
        let p = segment_intersection(
            Vec2::ZERO,
            Vec2::new(2.0, 2.0),
            Vec2::new(0.0, 2.0),
            Vec2::new(2.0, 0.0),
        );
        assert_eq!(p, Some(Vec2::new(1.0, 1.0)));
        assert!(segment_intersection(Vec2::ZERO, Vec2::X, Vec2::Y, Vec2::new(1.0, 1.0)).is_none());
    }

    #[test]
    fn noise_is_deterministic_and_bounded() {
        for k in 0..100 {
            let p = Vec2::new(k as f32 * 0.37, k as f32 * 1.1);
            let v = value_noise(p, 3.0, 7);
            assert!((0.0..1.0).contains(&v));
            assert_eq!(v, value_noise(p, 3.0, 7));
        }
    }
}
