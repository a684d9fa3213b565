//! The simulated platform's endpoints for the mission graph: the rendered camera with the
//! GPS fix and IMU attitude of its moment, the simulated image encoder, the renderer's depth
//! or the simulated F3DR as the geometry source, and the simulated vehicle.

use std::sync::{Arc, Mutex};

use glam::Vec2;
use halo_onboard::{
    Camera, Captured, GeometrySource, ImageFrame, MissionState, Observation, Perception,
    Reconstructed, Reconstruction, Vehicle,
};
use halo_tasks::geometry::{GeometryReport, MetricFrame};
use halo_tasks::perception::{PatchFeatures, PinholeIntrinsics};

use super::body::{SimBody, publish_estimate};
use super::replay::SequenceWriter;
use crate::camera::Frame;
use crate::conversions::{isometry, vector};
use crate::f3dr::FrameStore;
use crate::image_encoder::SimImageEncoder;
use crate::{Intrinsics, SimError};

impl ImageFrame for Frame {
    fn rgb(&self) -> Arc<Vec<u8>> {
        Arc::new(self.rgb.as_flattened().to_vec())
    }
}

/// The nadir camera: once the estimate moved far enough, a frame rendered at the true pose,
/// stamped with the pose the estimator gives it.
pub(super) struct SimCamera {
    pub frame: Frame,
    /// `--save-replay`: each frame and its fix.
    pub replay: Arc<Mutex<Option<SequenceWriter>>>,
}

impl Camera<SimBody> for SimCamera {
    fn capture(
        &mut self,
        state: &Mutex<MissionState<SimBody>>,
        now_ns: u64,
    ) -> Result<Option<Captured<Arc<Frame>>>, SimError> {
        let mut s = state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let Some(here) = s.here_m else {
            return Ok(None);
        };
        if s.task().is_none() || !s.gate(here) {
            return Ok(None);
        }
        s.platform.render(now_ns, &mut self.frame)?;
        s.counts.taken += 1;
        let (world_from_camera, world_from_body, fix) =
            s.platform.estimated_world_from_camera(now_ns);
        publish_estimate(&mut s, fix.as_ref(), Some(world_from_body));
        if fix.is_none() {
            s.counts.without_fix += 1;
        }
        if let Some(writer) = self
            .replay
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .as_mut()
        {
            writer.write(&self.frame, fix.as_ref())?;
        }
        Ok(Some(Captured {
            frame: Arc::new(self.frame.clone()),
            stamp_ns: self.frame.t_ns,
            width: self.frame.width,
            height: self.frame.height,
            gps_in_world: fix.map(|f| vector(f.position_in_world)),
            world_from_camera_estimate: isometry(&world_from_camera),
        }))
    }
}

/// The simulated dense encoder (features from what the renderer saw, through the real text
/// encoder's space).
pub(super) struct SimPerception(pub SimImageEncoder);

impl Perception<SimBody> for SimPerception {
    fn input_pixels(&self, frame: &Captured<Arc<Frame>>) -> f64 {
        f64::from(frame.width) * f64::from(frame.height)
    }

    fn encode(
        &mut self,
        frame: &Captured<Arc<Frame>>,
        out: &mut PatchFeatures,
    ) -> Result<(), SimError> {
        self.0.encode(&frame.frame, out)
    }
}

/// `mapping.geometry = "truth"`: a depth sensor, the renderer's depth at the estimated pose.
pub(super) struct RenderedDepth {
    pub intrinsics: Intrinsics,
}

impl GeometrySource<SimBody> for RenderedDepth {
    fn push(
        &mut self,
        frame: Captured<Arc<Frame>>,
        features: PatchFeatures,
    ) -> Result<Reconstructed, SimError> {
        let i = self.intrinsics;
        // The captured frame is this task's alone (no store keeps rendered frames under true
        // geometry): its depth moves on without a copy.
        let depth_m = match Arc::try_unwrap(frame.frame) {
            Ok(rendered) => rendered.depth_m,
            Err(shared) => shared.depth_m.clone(),
        };
        let metric = MetricFrame {
            stamp_ns: frame.stamp_ns,
            width: frame.width,
            height: frame.height,
            intrinsics: PinholeIntrinsics {
                fx: i.fx,
                fy: i.fy,
                cx: i.cx,
                cy: i.cy,
            },
            depth_m,
            world_from_camera: frame.world_from_camera_estimate,
        };
        Ok(Reconstructed {
            ready: vec![Observation { metric, features }],
            network_frames: 0.0,
        })
    }

    fn report(&self) -> Option<GeometryReport> {
        None
    }

    fn needs_motion_to_start(&self) -> bool {
        false
    }
}

/// `mapping.geometry = "f3dr"`: the learned pipeline, its network the simulated F3DR (or a
/// tract model), which finds the rendered frames it needs in the store.
pub(super) struct Learned {
    pub reconstruction: Reconstruction,
    pub store: Option<FrameStore>,
}

impl GeometrySource<SimBody> for Learned {
    fn push(
        &mut self,
        frame: Captured<Arc<Frame>>,
        features: PatchFeatures,
    ) -> Result<Reconstructed, SimError> {
        if let Some(store) = &self.store {
            store.remember(Arc::clone(&frame.frame));
        }
        Ok(self.reconstruction.push(&frame, features)?)
    }

    fn report(&self) -> Option<GeometryReport> {
        Some(self.reconstruction.report())
    }

    fn needs_motion_to_start(&self) -> bool {
        true
    }
}

/// The kinematic vehicle: it flies the route by the estimate, as an autopilot by its EKF.
#[derive(Default)]
pub(super) struct SimVehicle {
    route_version: u64,
}

impl Vehicle<SimBody> for SimVehicle {
    fn step(
        &mut self,
        s: &mut MissionState<SimBody>,
        period_ns: u64,
        now_ns: u64,
    ) -> Result<(), SimError> {
        if s.route_version() != self.route_version {
            self.route_version = s.route_version();
            let waypoints: Vec<Vec2> = s.route.iter().map(|p| Vec2::from_array(*p)).collect();
            s.platform.vehicle.set_waypoints(&waypoints);
            s.platform.sample_signal(&s.core.map, &s.core.relevancy);
        }
        let fix = s.platform.step(period_ns, now_ns);
        publish_estimate(s, fix.as_ref(), None);
        s.route_done = s.platform.vehicle.route_done();
        Ok(())
    }
}
