//! `mapping.geometry = "f3dr"`: the mission maps with the learned-geometry pipeline instead
//! of the renderer's true depth. Perceived frames wait here until the reconstructor has put
//! them in a batch and made them metric; then they go on to the fuse task with the
//! reconstructed depth and pose.

use std::collections::BTreeMap;
use std::sync::Arc;

use halo_tasks::config::HaloConfig;
use halo_tasks::geometry::{GeometryFrame, GeometryReport, Reconstructor};
use halo_tasks::perception::place_descriptor;

use super::observation::Observation;
use crate::conversions::{isometry, vector};
use crate::f3dr::{FrameStore, f3dr_model};
use crate::{Intrinsics, SimError};

pub struct LearnedGeometry {
    reconstructor: Reconstructor,
    /// A steady batch's frames (new + overlap).
    steady_frames: f64,
    /// The simulated network renders the world itself and finds each frame by its stamp.
    store: Option<FrameStore>,
    waiting: BTreeMap<u64, Arc<Observation>>,
}

impl std::fmt::Debug for LearnedGeometry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LearnedGeometry")
            .field("waiting", &self.waiting.len())
            .finish_non_exhaustive()
    }
}

/// What one observation through the reconstructor gave.
#[derive(Debug, Default)]
pub struct Reconstructed {
    /// Observations with metric geometry, in stamp order, ready to fuse.
    pub ready: Vec<Arc<Observation>>,
    /// Frames the network ran on (a batch, or a loop-closure batch), for the cost model.
    pub network_frames: f64,
}

impl LearnedGeometry {
    pub fn new(config: &HaloConfig, intrinsics: Intrinsics) -> Result<Self, SimError> {
        let (model, store) = f3dr_model(config, intrinsics)?;
        Ok(Self {
            reconstructor: Reconstructor::new(&config.geometry, model)?,
            steady_frames: f64::from(
                config.geometry.new_frames_per_batch + config.geometry.overlap_frames,
            ),
            store,
            waiting: BTreeMap::new(),
        })
    }

    pub fn report(&self) -> GeometryReport {
        self.reconstructor.report()
    }

    pub fn push(&mut self, observation: Arc<Observation>) -> Result<Reconstructed, SimError> {
        let captured = &observation.captured;
        let frame = &captured.frame;
        if let Some(store) = &self.store {
            store.remember(Arc::clone(frame));
        }
        let geometry_frame = GeometryFrame {
            stamp_ns: frame.t_ns,
            width: frame.width,
            height: frame.height,
            rgb: Arc::new(frame.rgb.as_flattened().to_vec()),
            gps_in_world: captured.gps_fix.map(|f| vector(f.position_in_world)),
            descriptor: place_descriptor(&observation.features),
        };
        let hint = isometry(&captured.world_from_camera_estimate);
        self.waiting.insert(frame.t_ns, Arc::clone(&observation));
        let before = self.reconstructor.report();
        let metric = self.reconstructor.push(geometry_frame, hint)?;
        let network_frames = self
            .reconstructor
            .report()
            .network_frames_since(&before, self.steady_frames);
        let mut ready = Vec::with_capacity(metric.len());
        for m in metric {
            // Overlap frames come back once per batch they are in: fused the first time.
            let Some(waiting) = self.waiting.remove(&m.stamp_ns) else {
                continue;
            };
            let (captured, features) = match Arc::try_unwrap(waiting) {
                Ok(o) => (o.captured, o.features),
                Err(shared) => (Arc::clone(&shared.captured), shared.features.clone()),
            };
            ready.push(Arc::new(Observation {
                captured,
                features,
                geometry: Some(m),
            }));
        }
        Ok(Reconstructed {
            ready,
            network_frames,
        })
    }
}
