//! What flows down the mission graph from the camera: a frame with the pose the estimator
//! gave it, then with its patch features (and, under learned geometry, its reconstruction).

use std::sync::Arc;

use glam::Affine3A;
use halo_tasks::geometry::MetricFrame;
use halo_tasks::perception::PatchFeatures;

use crate::GpsFix;
use crate::camera::Frame;

/// A frame with the pose the estimator believed when it was taken.
#[derive(Debug)]
pub struct CapturedFrame {
    /// Shared with the simulated F3DR's frame store under learned geometry.
    pub frame: Arc<Frame>,
    pub world_from_camera_estimate: Affine3A,
    /// The fix taken with the frame (`None` in a dropout): the learned geometry's GPS prior.
    pub gps_fix: Option<GpsFix>,
}

/// A frame and its patch features, ready to fuse.
#[derive(Debug)]
pub struct Observation {
    pub captured: std::sync::Arc<CapturedFrame>,
    pub features: PatchFeatures,
    /// Reconstructed depth and pose (`mapping.geometry = "f3dr"`); `None`: the renderer's
    /// depth at the estimated pose.
    pub geometry: Option<MetricFrame>,
}
