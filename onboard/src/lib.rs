//! The mission, declared once: the task graph of ARCHITECTURE.md (camera, perceive,
//! reconstruct, fuse, frontiers, relevance, the two planners, vehicle, link, record,
//! monitor), one builder that wires it, and the state its tasks share. A platform supplies
//! only the endpoints (image source, perception, geometry source, vehicle, link, recorder)
//! and the clock:
//!
//! - [`flight`]: `halo fly`, a camera or a recorded sequence and the MAVLink autopilot, on
//!   the real clock (or the virtual one, to replay deterministically);
//! - `halo_sim::run`: `halo sim`, the simulated world, sensors and vehicle, on the virtual
//!   clock.
//!
//! The algorithms themselves live in `halo-tasks`, which does not know where it runs.

mod error;
pub mod flight;
mod frames;
pub mod graph;
mod platform;
mod reconstruction;
mod record;
#[cfg(feature = "ros2")]
pub mod ros2;
mod state;

pub use error::OnboardError;
pub use frames::{Captured, FixRecord, Observation};
pub use graph::{Built, ErrorSlot, MISSION_GRAPH, Release, TaskDecl, WiredTask, build};
pub use platform::{
    Bridge, Camera, Endpoints, GeometrySource, Perception, Platform, ProgressHook, Reconstructed,
    Vehicle,
};
pub use reconstruction::{ImageFrame, Reconstruction};
pub use record::{LogSummary, MissionLog};
pub use state::{
    FrameCounts, Hold, MissionState, TaskEndHook, TaskOutcome, TaskQueued, nadir_world_from_camera,
};
