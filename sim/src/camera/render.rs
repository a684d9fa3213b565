//! Rendering the nadir camera's depth, class, instance and colour images.
//!
//! Two renderers give the same images: [`super::rasterize`] draws the world's texel columns
//! (tops and the walls between unequal neighbours) into a depth buffer, which is what a camera
//! above a 2.5-D world needs, and [`super::ray_cast`] walks each pixel's ray through the
//! height field. `render` rasterizes and falls back to the ray caster for the poses the
//! rasterizer does not take; `render_ray_cast` is the reference the tests hold it against.

use glam::{Affine3A, Vec3A};

use super::rasterize;
use super::ray_cast::Caster;
use super::{Intrinsics, NadirCamera};
use crate::SimError;
use crate::world::raster::{Raster, hash01};
use crate::world::{CLASSES, ClassId, World};

/// Lowest surface any generator paints (water is a little below the ground plane).
pub(super) const FLOOR_M: f32 = -1.0;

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

/// What a pixel sees first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Hit {
    /// Depth along the optical axis.
    pub t: f32,
    /// Texel index, or `None` for the ground plane outside the world.
    pub texel: Option<usize>,
    pub wall: bool,
}

/// What a pixel shows of a texel: its class, instance and colour.
pub(super) type Surface = (ClassId, u32, [u8; 3]);

/// Which renderer drew a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Renderer {
    Rasterized,
    RayCast,
}

impl NadirCamera {
    /// Renders depth, class, instance and colour seen from `world_from_camera` into `frame`,
    /// by rasterizing where it can and by ray casting where it cannot (see the module doc).
    pub fn render(
        &self,
        world: &World,
        world_from_camera: &Affine3A,
        t_ns: u64,
        frame: &mut Frame,
    ) -> Result<Renderer, SimError> {
        self.check_frame(frame)?;
        frame.t_ns = t_ns;
        frame.world_from_camera = *world_from_camera;
        if rasterize::render(self, world, world_from_camera, frame) {
            Ok(Renderer::Rasterized)
        } else {
            self.cast_every_ray(world, world_from_camera, frame);
            Ok(Renderer::RayCast)
        }
    }

    /// Renders by casting every pixel's ray: the reference for [`Self::render`].
    pub fn render_ray_cast(
        &self,
        world: &World,
        world_from_camera: &Affine3A,
        t_ns: u64,
        frame: &mut Frame,
    ) -> Result<(), SimError> {
        self.check_frame(frame)?;
        frame.t_ns = t_ns;
        frame.world_from_camera = *world_from_camera;
        self.cast_every_ray(world, world_from_camera, frame);
        Ok(())
    }

    fn check_frame(&self, frame: &Frame) -> Result<(), SimError> {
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
        Ok(())
    }

    fn cast_every_ray(&self, world: &World, world_from_camera: &Affine3A, frame: &mut Frame) {
        let caster = Caster::new(world, world_from_camera, self.max_range_m);
        let shading = Shading::new(world.raster());
        let rotation = world_from_camera.matrix3;
        for (k, ray) in self.rays_in_camera.iter().enumerate() {
            let hit = caster.cast(rotation * *ray);
            shading.write(frame, k, hit);
        }
    }

    /// Per-pixel rays in the camera frame (z = 1), row-major.
    pub(super) fn rays_in_camera(&self) -> &[Vec3A] {
        &self.rays_in_camera
    }
}

/// How a class is shaded beyond its colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Tint {
    Plain,
    /// Canopy and trees: brighter with crown height.
    ByHeight,
    /// Zebra stripes.
    Stripes,
}

/// Writes a pixel's class, instance, colour and depth from what it hit.
pub(super) struct Shading<'w> {
    raster: &'w Raster,
    tint: [Tint; 256],
}

impl<'w> Shading<'w> {
    pub(super) fn new(raster: &'w Raster) -> Self {
        let mut tint = [Tint::Plain; 256];
        for (t, class) in tint.iter_mut().zip(CLASSES.iter()) {
            *t = match class.name {
                "forest_canopy" | "tree" => Tint::ByHeight,
                "pedestrian_crossing" => Tint::Stripes,
                _ => Tint::Plain,
            };
        }
        Self { raster, tint }
    }

    #[inline]
    pub(super) fn write(&self, frame: &mut Frame, pixel: usize, hit: Option<Hit>) {
        let (depth, class, instance, rgb) = match hit {
            Some(Hit {
                t,
                texel: Some(k),
                wall,
            }) => {
                let class = self.raster.class[k];
                (
                    t,
                    class,
                    self.raster.instance[k],
                    self.shade(class, k, wall),
                )
            }
            Some(Hit { t, texel: None, .. }) => (t, ClassId::VOID, 0, [90, 90, 90]),
            None => (f32::NAN, ClassId::VOID, 0, [0, 0, 0]),
        };
        frame.depth_m[pixel] = depth;
        frame.class[pixel] = class;
        frame.instance[pixel] = instance;
        frame.rgb[pixel] = rgb;
    }

    /// Class, instance and colour of texel `k`'s top, or of its wall.
    #[inline]
    pub(super) fn surface(&self, k: usize, wall: bool) -> Surface {
        let class = self.raster.class[k];
        (class, self.raster.instance[k], self.shade(class, k, wall))
    }

    /// Class colour with per-texel texture (so colour-based registration has gradients), darker
    /// walls, canopy brightness by crown height, and zebra stripes.
    fn shade(&self, class: ClassId, k: usize, wall: bool) -> [u8; 3] {
        let width = self.raster.width;
        let (i, j) = ((k % width) as i32, (k / width) as i32);
        let base = CLASSES[usize::from(class.0)].colour;
        let mut f = 0.85 + 0.3 * hash01(i, j, 17);
        if wall {
            f *= 0.65;
        }
        match self.tint[usize::from(class.0)] {
            Tint::ByHeight => f *= 0.7 + 0.025 * self.raster.height_m[k],
            Tint::Stripes if (i + j) / 3 % 2 == 0 => return [60, 60, 64],
            _ => {}
        }
        base.map(|c| (f32::from(c) * f).clamp(0.0, 255.0) as u8)
    }
}
