//! What a platform supplies to the mission graph: its body (how tasks begin and end, what
//! the referee sees) and the endpoints the graph's tasks drive.

use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

use halo_tasks::geometry::GeometryReport;
use halo_tasks::link::FlightLink;
use halo_tasks::mission::{MapCore, Termination};
use halo_tasks::perception::PatchFeatures;
use nalgebra::Isometry3;

use crate::frames::{Captured, Observation};
use crate::record::MissionLog;
use crate::state::MissionState;

/// The platform's own part of the shared state: the flight's plan, or the simulator's world,
/// sensors and vehicle. The mission's tasks reach it only through these calls.
pub trait Platform: Send + Sized + 'static {
    /// What the camera gives: a decoded image in flight, a rendered one in simulation.
    type Frame: Send + Sync + 'static;
    type Error: From<halo_tasks::Error>
        + From<halo_runtime::RuntimeError>
        + std::fmt::Display
        + Send
        + 'static;

    /// Task `index` (`text`) begins: how it ends (`None`: when the operator says so).
    fn begin_task(
        &mut self,
        index: usize,
        text: &str,
        now_ns: u64,
    ) -> Result<Option<Box<dyn Termination>>, Self::Error>;

    /// Task `index` ended, with the map as it is now.
    /// `core`: the map, its relevancy and the planner as the task ends (for the scores).
    fn end_task(&mut self, index: usize, found: bool, reason: &str, now_ns: u64, core: &MapCore);

    /// Where a termination judges the vehicle, when the platform knows better than the
    /// estimate: the simulator's oracle scores the truth.
    fn judged_position_m(&self) -> Option<[f32; 2]> {
        None
    }

    /// The true pose, recorded beside the estimate (the simulator's; no task reads it).
    fn truth_pose(&self) -> Option<Isometry3<f64>> {
        None
    }

    /// A line for the log when task `index` ends (the simulator's score).
    fn score_line(&self, _index: usize) -> Option<String> {
        None
    }
}

/// The camera task's endpoint: a frame for this release, if the motion gate keeps one.
pub trait Camera<P: Platform>: Send {
    fn capture(
        &mut self,
        state: &Mutex<MissionState<P>>,
        now_ns: u64,
    ) -> Result<Option<Captured<P::Frame>>, P::Error>;

    /// No frame will come again (a replay's end).
    fn exhausted(&self) -> bool {
        false
    }
}

/// The perceive task's endpoint: the dense image encoder.
pub trait Perception<P: Platform>: Send {
    /// Pixels the encoder takes for this frame (the cost model's unit).
    fn input_pixels(&self, frame: &Captured<P::Frame>) -> f64;

    fn encode(
        &mut self,
        frame: &Captured<P::Frame>,
        out: &mut PatchFeatures,
    ) -> Result<(), P::Error>;
}

/// What one frame through the geometry source gave.
#[derive(Debug, Default)]
pub struct Reconstructed {
    /// Frames with metric geometry, in stamp order, ready to fuse.
    pub ready: Vec<Observation>,
    /// Frames the network ran on (a batch, a loop-closure pair), for the cost model.
    pub network_frames: f64,
}

/// The reconstruct task's endpoint: metric depth and pose for perceived frames (a depth
/// sensor's own, or the F3DR pipeline's).
pub trait GeometrySource<P: Platform>: Send {
    fn push(
        &mut self,
        frame: Captured<P::Frame>,
        features: PatchFeatures,
    ) -> Result<Reconstructed, P::Error>;

    /// The learned pipeline's report; `None` for a depth sensor.
    fn report(&self) -> Option<GeometryReport>;

    /// Nothing is mapped until a first batch is reconstructed (the vehicle must move first).
    fn needs_motion_to_start(&self) -> bool;
}

/// The vehicle task's endpoint: one period of the vehicle, ending with where the estimator
/// puts it in the state (`MissionState::set_position`) and whether the route is flown.
pub trait Vehicle<P: Platform>: Send {
    fn step(
        &mut self,
        state: &mut MissionState<P>,
        period_ns: u64,
        now_ns: u64,
    ) -> Result<(), P::Error>;
}

/// The `ros2` task's endpoint: a graph outside the vehicle that watches the mission and may
/// give it tasks (a ROS 2 node). Its own failures (a publish that did not go out) are its to
/// count and log: they never stop the flight.
pub trait Bridge<P: Platform>: Send {
    /// One job: what changed goes out, tasks that came in are queued.
    fn step(&mut self, state: &mut MissionState<P>, now_ns: u64) -> Result<(), P::Error>;

    /// The run ended (`stop_reason`): the last maps and events go out.
    fn finish(&mut self, state: &MissionState<P>, now_ns: u64, stop_reason: &str);

    /// What it did, for the run's report.
    fn report(&self) -> serde_json::Value;
}

impl<P: Platform> std::fmt::Debug for dyn Bridge<P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Bridge")
    }
}

/// Called by the monitor task with the state and the time, for people.
pub type ProgressHook<P> = Box<dyn FnMut(&MissionState<P>, u64) + Send>;

/// The endpoints one platform gives the graph.
pub struct Endpoints<P: Platform> {
    pub camera: Box<dyn Camera<P>>,
    pub perception: Box<dyn Perception<P>>,
    pub geometry: Box<dyn GeometrySource<P>>,
    pub vehicle: Box<dyn Vehicle<P>>,
    /// The autopilot over MAVLink: hops out (on the wall clock its timeouts need).
    pub link: Option<Arc<Mutex<FlightLink>>>,
    /// The flight recorder.
    pub recorder: Option<MissionLog>,
    /// A ROS 2 node (`--ros2`).
    pub bridge: Option<Box<dyn Bridge<P>>>,
    /// Called by the monitor task with the state, for people.
    pub progress: Option<ProgressHook<P>>,
    /// Set (by a SIGINT / SIGTERM handler) to end the run early.
    pub interrupt: Option<Arc<AtomicBool>>,
}

impl<P: Platform> std::fmt::Debug for Endpoints<P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Endpoints")
            .field("link", &self.link.is_some())
            .field("recorder", &self.recorder.is_some())
            .field("bridge", &self.bridge.is_some())
            .finish_non_exhaustive()
    }
}
