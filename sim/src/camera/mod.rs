//! The pinhole camera, its frames, and the nadir camera's renderers (a rasterizer of the
//! world's columns, and a ray caster for the poses it does not take).
//!
//! Frames (all right-handed, metres):
//! - world: x east, y north, z up (see [`crate::world`]).
//! - body: x forward, y left, z up (FLU); `world_from_body` comes from the vehicle's position
//!   and attitude (see [`world_from_body`]).
//! - camera: x right in the image, y down in the image, z forward along the optical axis
//!   (OpenCV). For the nadir camera (pitch 90 deg) `body_from_camera` has rows
//!   (0,-1,0), (-1,0,0), (0,0,-1), as in HALO: the camera looks down (-z body) and the top of
//!   the image points forward (+x body).
//!
//! Pixels: `u` is the column (right), `v` the row (down); the centre of the pixel in column `c`,
//! row `r` is at `(u, v) = (c, r)` (OpenCV convention). A point in the camera frame projects to
//! `u = fx * x / z + cx`, `v = fy * y / z + cy`; depth is `z`, metres along the optical axis.

mod rasterize;
mod ray_cast;
mod render;

use glam::{Affine3A, Mat3, Quat, Vec2, Vec3, Vec3A};
use halo_tasks::config::CameraConfig;

pub use render::{Frame, Renderer};

use crate::SimError;

/// Pinhole intrinsics in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
}

impl Intrinsics {
    pub fn from_config(config: &CameraConfig) -> Self {
        Self {
            width: config.width_px,
            height: config.height_px,
            fx: config.fx_px as f32,
            fy: config.fy_px as f32,
            cx: config.cx_px as f32,
            cy: config.cy_px as f32,
        }
    }

    /// Pixel `(u, v)` of a point in the camera frame; `None` at or behind the camera.
    /// The pixel may lie outside the image.
    pub fn project(&self, point_in_camera: Vec3) -> Option<Vec2> {
        (point_in_camera.z > 0.0).then(|| {
            Vec2::new(
                self.fx * point_in_camera.x / point_in_camera.z + self.cx,
                self.fy * point_in_camera.y / point_in_camera.z + self.cy,
            )
        })
    }

    /// The point in the camera frame seen at `pixel` with depth `depth_m` along the optical axis.
    pub fn back_project(&self, pixel: Vec2, depth_m: f32) -> Vec3 {
        self.ray_in_camera(pixel) * depth_m
    }

    /// Direction through `pixel` scaled so its z is 1 (so `ray * depth` is the point).
    pub fn ray_in_camera(&self, pixel: Vec2) -> Vec3 {
        Vec3::new(
            (pixel.x - self.cx) / self.fx,
            (pixel.y - self.cy) / self.fy,
            1.0,
        )
    }

    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

/// Rotation from the camera frame to the body frame for a camera looking forward and down by
/// `pitch_down_deg` (90 = nadir: rows (0,-1,0), (-1,0,0), (0,0,-1)).
pub fn body_from_camera(pitch_down_deg: f32) -> Mat3 {
    let p = pitch_down_deg.to_radians();
    let x = Vec3::new(0.0, -1.0, 0.0); // image right = body right
    let z = Vec3::new(p.cos(), 0.0, -p.sin()); // optical axis: forward, tipped down
    let y = z.cross(x); // image down
    Mat3::from_cols(x, y, z)
}

/// Pose of the body in the world from its position and attitude (FLU body, ENU world).
pub fn world_from_body(position_in_world: Vec3, world_from_body_rotation: Quat) -> Affine3A {
    Affine3A::from_rotation_translation(world_from_body_rotation, position_in_world)
}

/// Attitude of a level body heading `yaw_rad` (counter-clockwise from east: 0 = body x east,
/// pi/2 = body x north).
pub fn level_attitude(yaw_rad: f32) -> Quat {
    Quat::from_rotation_z(yaw_rad)
}

/// A camera rigidly mounted on the body at its origin, with a ray-cast renderer.
#[derive(Debug, Clone)]
pub struct NadirCamera {
    pub intrinsics: Intrinsics,
    pub body_from_camera: Affine3A,
    pub max_range_m: f32,
    /// Per-pixel rays in the camera frame (z = 1), row-major; computed once.
    rays_in_camera: Vec<Vec3A>,
}

impl NadirCamera {
    pub fn new(config: &CameraConfig) -> Result<Self, SimError> {
        let intrinsics = Intrinsics::from_config(config);
        if intrinsics.width == 0
            || intrinsics.height == 0
            || !(intrinsics.fx > 0.0 && intrinsics.fy > 0.0)
        {
            return Err(SimError::Config(format!(
                "camera needs a size and positive focal lengths, got {intrinsics:?}"
            )));
        }
        let mut rays_in_camera = Vec::with_capacity(intrinsics.pixel_count());
        for v in 0..intrinsics.height {
            for u in 0..intrinsics.width {
                rays_in_camera.push(Vec3A::from(
                    intrinsics.ray_in_camera(Vec2::new(u as f32, v as f32)),
                ));
            }
        }
        Ok(Self {
            intrinsics,
            body_from_camera: Affine3A::from_mat3(body_from_camera(config.pitch_down_deg as f32)),
            max_range_m: config.max_range_m as f32,
            rays_in_camera,
        })
    }

    pub fn world_from_camera(&self, world_from_body: &Affine3A) -> Affine3A {
        *world_from_body * self.body_from_camera
    }

    /// Pixel and depth of a world point; `None` behind the camera.
    pub fn project(
        &self,
        world_from_camera: &Affine3A,
        point_in_world: Vec3,
    ) -> Option<(Vec2, f32)> {
        let point_in_camera = world_from_camera.inverse().transform_point3(point_in_world);
        self.intrinsics
            .project(point_in_camera)
            .map(|px| (px, point_in_camera.z))
    }

    /// The world point seen at `pixel` with depth `depth_m` (inverse of [`Self::project`]).
    pub fn back_project(&self, world_from_camera: &Affine3A, pixel: Vec2, depth_m: f32) -> Vec3 {
        world_from_camera.transform_point3(self.intrinsics.back_project(pixel, depth_m))
    }

    /// A frame buffer of this camera's size, to be reused for every render.
    pub fn new_frame(&self) -> Frame {
        Frame::new(&self.intrinsics)
    }
}

#[cfg(test)]
mod tests;
