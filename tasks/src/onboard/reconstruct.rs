//! The reconstruct task's own state, outside the shared flight state: the network takes
//! seconds per batch onboard, and no other task may wait on a lock that long.

use std::collections::BTreeMap;

use super::state::GatedFrame;
use crate::Error;
use crate::geometry::{GeometryFrame, GeometryReport, MetricFrame, Reconstructor};
use crate::perception::{PatchFeatures, place_descriptor};

/// Frames made metric, with their features.
pub type Ready = Vec<(MetricFrame, PatchFeatures)>;

#[derive(Debug)]
pub struct Reconstruction {
    reconstructor: Reconstructor,
    /// Perceived frames' features until the reconstructor makes their frame metric.
    waiting: BTreeMap<u64, PatchFeatures>,
}

impl Reconstruction {
    pub fn new(reconstructor: Reconstructor) -> Self {
        Self {
            reconstructor,
            waiting: BTreeMap::new(),
        }
    }

    pub fn report(&self) -> GeometryReport {
        self.reconstructor.report()
    }

    /// One perceived frame in; the frames that became metric out.
    pub fn push(&mut self, gated: &GatedFrame, features: PatchFeatures) -> Result<Ready, Error> {
        let frame = &gated.frame;
        let geometry_frame = GeometryFrame {
            stamp_ns: frame.t_ns,
            width: frame.width,
            height: frame.height,
            rgb: std::sync::Arc::clone(&frame.rgb),
            gps_in_world: gated.gps_in_world,
            descriptor: place_descriptor(&features),
        };
        self.waiting.insert(frame.t_ns, features);
        let metric = self
            .reconstructor
            .push(geometry_frame, gated.world_from_camera_hint)?;
        let mut ready = Vec::with_capacity(metric.len());
        for m in metric {
            // Overlap frames come back once per batch they are in: fused the first time.
            if let Some(features) = self.waiting.remove(&m.stamp_ns) {
                ready.push((m, features));
            }
        }
        Ok(ready)
    }
}
