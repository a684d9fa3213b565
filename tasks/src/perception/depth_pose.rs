//! The 3-D reconstruction network (F3DR, e.g. VGGT): the trait and what it predicts.
//! Backends: the simulator's (`halo_sim::f3dr`, true geometry through a model of the
//! network's errors) and tract's (an ONNX export).

use super::RgbImage;
use crate::Error;

/// Pinhole intrinsics in pixels (OpenCV convention: pixel centres at integer coordinates).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PinholeIntrinsics {
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
}

/// What the network predicts for one frame of a batch. All geometry is up to one unknown
/// scale per batch (the caller recovers it from GPS, REFERENCE.md).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameReconstruction {
    pub width: u32,
    pub height: u32,
    /// Depth along the optical axis per pixel, row-major, in the batch's arbitrary unit.
    pub depth: Vec<f32>,
    /// Per-pixel confidence (higher is better; the caller drops the lowest percentile).
    pub confidence: Vec<f32>,
    pub intrinsics: PinholeIntrinsics,
    /// Pose of this frame's camera in the frame of the batch's first camera (camera frame x
    /// right, y down, z forward), row-major 4x4; the first frame's is the identity.
    pub first_from_camera: [[f32; 4]; 4],
}

/// One frame of a batch: the image and when it was taken. Backends that see the world
/// another way (the simulator's renders it) find the frame by its stamp.
#[derive(Debug, Clone, Copy)]
pub struct BatchImage<'a> {
    pub image: RgbImage<'a>,
    pub stamp_ns: u64,
}

/// A batch of images to per-frame depth, confidence, intrinsics and relative pose.
pub trait DepthPoseModel: Send {
    /// Fills `out` with one reconstruction per image, in order, reusing its buffers.
    fn reconstruct(
        &mut self,
        images: &[BatchImage<'_>],
        out: &mut Vec<FrameReconstruction>,
    ) -> Result<(), Error>;

    /// The frame at `stamp_ns` is a loop-closure keyframe: it may come back in a later batch
    /// (a pair with a new frame). Backends that look frames up by stamp (the simulator's)
    /// keep it until [`release_frame`](Self::release_frame); the others get the image in
    /// the batch and do nothing.
    fn hold_frame(&mut self, _stamp_ns: u64) {}

    /// The keyframe at `stamp_ns` will not come back.
    fn release_frame(&mut self, _stamp_ns: u64) {}
}
