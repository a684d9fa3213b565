//! What goes into the reconstructor and what comes out of it.

use std::sync::Arc;

use nalgebra::{Isometry3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::perception::{FrameReconstruction, PinholeIntrinsics};
use crate::{Error, GeometryError};

/// A gated camera frame with the GPS fix taken with it.
#[derive(Debug, Clone)]
pub struct GeometryFrame {
    pub stamp_ns: u64,
    pub width: u32,
    pub height: u32,
    /// RGB8, row-major.
    pub rgb: Arc<Vec<u8>>,
    /// The fix at the frame, world metres (x east, y north, z up); `None` in a dropout.
    pub gps_in_world: Option<Vector3<f64>>,
    /// Place descriptor for loop-closure candidates
    /// ([`place_descriptor`](crate::perception::place_descriptor) of the encoder's patch
    /// features); `None` without an encoder, when candidates are chosen by position alone.
    pub descriptor: Option<Vec<f32>>,
}

/// A frame with metric depth and its pose in the world, ready to fuse into the map.
#[derive(Debug, Clone)]
pub struct MetricFrame {
    pub stamp_ns: u64,
    pub width: u32,
    pub height: u32,
    pub intrinsics: PinholeIntrinsics,
    /// Metres along the optical axis; NaN where the network saw nothing or was least sure.
    pub depth_m: Vec<f32>,
    pub world_from_camera: Isometry3<f64>,
}

impl MetricFrame {
    /// The frame as the map kernels take it. The reconstructor's pixel (u, v) has its
    /// centre at (u, v); the kernels' at (u + 0.5, v + 0.5).
    pub fn depth_frame(&self, max_range_m: f32) -> halo_kernels::DepthFrame<'_> {
        let m = self.world_from_camera.to_homogeneous().cast::<f32>();
        halo_kernels::DepthFrame {
            depth: &self.depth_m,
            width: self.width,
            height: self.height,
            intrinsics: halo_kernels::Intrinsics {
                fx: self.intrinsics.fx,
                fy: self.intrinsics.fy,
                cx: self.intrinsics.cx + 0.5,
                cy: self.intrinsics.cy + 0.5,
            },
            world_from_camera: glam::Mat4::from_cols_slice(m.as_slice()),
            max_range: max_range_m,
        }
    }
}

/// The network's `first_from_camera` as an isometry, after checking it is one.
pub fn isometry_of(rec: &FrameReconstruction, what: &str) -> Result<Isometry3<f64>, Error> {
    let m = Matrix4::from_fn(|r, c| f64::from(rec.first_from_camera[r][c]));
    if m.iter().any(|v| !v.is_finite()) {
        return Err(model_output(what, "pose is not finite".to_owned()));
    }
    let r = m.fixed_view::<3, 3>(0, 0).into_owned();
    if (r.transpose() * r - nalgebra::Matrix3::identity())
        .abs()
        .max()
        > 1e-2
    {
        return Err(model_output(
            what,
            "pose rotation is not orthonormal".to_owned(),
        ));
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let t = m.fixed_view::<3, 1>(0, 3).into_owned();
    Ok(Isometry3::from_parts(Translation3::from(t), rotation))
}

/// Checks a reconstruction's buffers against its size.
pub fn check_reconstruction(rec: &FrameReconstruction, what: &str) -> Result<(), Error> {
    let n = rec.width as usize * rec.height as usize;
    if n == 0 || rec.depth.len() != n || rec.confidence.len() != n {
        return Err(model_output(
            what,
            format!(
                "{}x{} frame with {} depths and {} confidences",
                rec.width,
                rec.height,
                rec.depth.len(),
                rec.confidence.len()
            ),
        ));
    }
    let k = rec.intrinsics;
    if !(k.fx.is_finite() && k.fy.is_finite() && k.fx > 0.0 && k.fy > 0.0) {
        return Err(model_output(
            what,
            format!("focal lengths {} {}", k.fx, k.fy),
        ));
    }
    Ok(())
}

/// A network output that cannot be a reconstruction of its input.
pub(super) fn model_output(what: &str, reason: String) -> Error {
    GeometryError::ModelOutput {
        what: what.to_owned(),
        reason,
    }
    .into()
}

/// Confidence below which the lowest `percentile` % of a frame's valid pixels fall.
pub fn confidence_threshold(depth: &[f32], confidence: &[f32], percentile: f64) -> f32 {
    let mut valid: Vec<f32> = depth
        .iter()
        .zip(confidence)
        .filter(|(d, c)| d.is_finite() && **d > 0.0 && c.is_finite())
        .map(|(_, c)| *c)
        .collect();
    if valid.is_empty() || percentile <= 0.0 {
        return f32::NEG_INFINITY;
    }
    let k = ((percentile / 100.0) * valid.len() as f64) as usize;
    let k = k.min(valid.len() - 1);
    let (_, t, _) = valid.select_nth_unstable_by(k, f32::total_cmp);
    *t
}

/// A pixel's point in the camera frame (pixel centres at integer coordinates).
pub fn point_in_camera(k: &PinholeIntrinsics, u: u32, v: u32, depth: f32) -> Vector3<f64> {
    let d = f64::from(depth);
    Vector3::new(
        (f64::from(u) - f64::from(k.cx)) / f64::from(k.fx) * d,
        (f64::from(v) - f64::from(k.cy)) / f64::from(k.fy) * d,
        d,
    )
}
