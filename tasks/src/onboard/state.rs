//! What `halo fly`'s tasks share: the map and planner core, the reconstructor, the tasks in
//! words and the route. Each task body is a method here; graph.rs says when each runs.

use std::sync::Arc;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::replay::SourceFrame;
use crate::Error;
use crate::config::{HaloConfig, TerminationKind};
use crate::geometry::MetricFrame;
use crate::link::{Enu, Geodetic, LocalFrame};
use crate::mission::{MapCore, RelevancyTermination, Termination, TerminationInput, VehicleView};
use crate::perception::{PatchFeatures, TextEncoder};
use crate::planning::LocalPlan;

/// A route waypoint counts as reached this close (GPS error, the autopilot's acceptance
/// radius).
const REACHED_M: f32 = 5.0;

/// Frames through the onboard pipeline, for the run report.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct FrameCounts {
    pub taken: u64,
    /// Dropped by the motion gate (closer than `mapping.min_motion_m` to the last one kept).
    pub gated: u64,
    pub without_fix: u64,
    pub perceived: u64,
    pub reconstructed: u64,
    pub fused: u64,
}

/// A frame the camera task kept, ready for the image encoder and the reconstructor.
#[derive(Debug, Clone)]
pub struct GatedFrame {
    pub frame: SourceFrame,
    /// The fix in the plan's frame (ENU metres); `None` in a dropout.
    pub gps_in_world: Option<Vector3<f64>>,
    pub world_from_camera_hint: Isometry3<f64>,
}

/// A task's outcome (there is no ground truth in flight: found means relevancy termination).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FlightTaskResult {
    pub text: String,
    pub found: bool,
    pub reason: String,
    pub started_s: f64,
    pub ended_s: f64,
}

pub struct FlightState {
    pub config: HaloConfig,
    /// The plan's origin: ENU metres for the map, the planner and the link.
    pub frame: LocalFrame,
    pub core: MapCore,
    text: Arc<dyn TextEncoder>,
    tasks: Vec<String>,
    /// Index of the current task; `tasks.len()` once all are done.
    pub task_index: usize,
    task_started_ns: u64,
    termination: Option<Box<dyn Termination>>,
    pub results: Vec<FlightTaskResult>,
    pub route: Vec<[f32; 2]>,
    /// Where the vehicle is: the autopilot's report when there is one, else the camera's fix.
    pub here_m: Option<[f32; 2]>,
    /// Where the vehicle has been, a point per metre moved.
    pub trajectory: Vec<[f32; 2]>,
    /// The newest fix the camera task saw and when it was taken, for the flight recorder.
    pub last_fix: Option<(u64, Geodetic)>,
    last_frame_at: Option<[f32; 2]>,
    pub counts: FrameCounts,
    pub finished: Option<String>,
}

impl std::fmt::Debug for FlightState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FlightState")
            .field("task_index", &self.task_index)
            .field("counts", &self.counts)
            .field("finished", &self.finished)
            .finish_non_exhaustive()
    }
}

/// A nadir camera at `position`: optical axis down, image right east, image down south.
pub fn nadir_world_from_camera(position: Vector3<f64>) -> Isometry3<f64> {
    let columns = Matrix3::from_columns(&[
        Vector3::new(1.0, 0.0, 0.0),
        Vector3::new(0.0, -1.0, 0.0),
        Vector3::new(0.0, 0.0, -1.0),
    ]);
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(columns));
    Isometry3::from_parts(Translation3::from(position), rotation)
}

impl FlightState {
    pub fn new(
        config: HaloConfig,
        frame: LocalFrame,
        core: MapCore,
        text: Arc<dyn TextEncoder>,
        tasks: Vec<String>,
    ) -> Self {
        Self {
            config,
            frame,
            core,
            text,
            tasks,
            task_index: 0,
            task_started_ns: 0,
            termination: None,
            results: Vec::new(),
            route: Vec::new(),
            here_m: None,
            trajectory: Vec::new(),
            last_fix: None,
            last_frame_at: None,
            counts: FrameCounts::default(),
            finished: None,
        }
    }

    pub fn task(&self) -> Option<&str> {
        self.tasks.get(self.task_index).map(String::as_str)
    }

    /// Starts task `index` (or ends the flight after the last).
    pub fn start_task(&mut self, index: usize, now_ns: u64) -> Result<(), Error> {
        self.task_index = index;
        let Some(text) = self.tasks.get(index).cloned() else {
            self.finished = Some("mission complete".to_owned());
            return Ok(());
        };
        let embedding = self.text.embed(&text)?;
        self.core.set_task(embedding)?;
        self.route.clear();
        self.task_started_ns = now_ns;
        let m = &self.config.mission;
        // In flight nothing knows where the goal is: the oracle becomes relevancy.
        self.termination = match m.termination {
            TerminationKind::Operator => None,
            TerminationKind::Oracle | TerminationKind::Relevancy => Some(Box::new(
                RelevancyTermination::new(m.relevancy_threshold as f32, m.relevancy_frames),
            )),
        };
        tracing::info!(task = %text, "task {} begins", index + 1);
        Ok(())
    }

    pub fn end_task(&mut self, found: bool, reason: &str, now_ns: u64) -> Result<(), Error> {
        let Some(text) = self.task().map(str::to_owned) else {
            return Ok(());
        };
        tracing::info!(found, reason, "task {} ends", self.task_index + 1);
        self.results.push(FlightTaskResult {
            text,
            found,
            reason: reason.to_owned(),
            started_s: self.task_started_ns as f64 * 1e-9,
            ended_s: now_ns as f64 * 1e-9,
        });
        self.start_task(self.task_index + 1, now_ns)
    }

    /// ENU metres of a fix, in the plan's frame.
    pub fn enu(&self, at: &Geodetic) -> Vector3<f64> {
        let p: Enu = self.frame.to_enu(at);
        Vector3::new(p.e, p.n, p.u)
    }

    /// Camera: keeps a frame once the vehicle moved `mapping.min_motion_m` since the last
    /// one kept (frames without a fix are kept: the reconstructor bridges dropouts), with
    /// its fix in the plan's frame and the pose hint for the reconstructor.
    pub fn gate(&mut self, frame: SourceFrame) -> Option<GatedFrame> {
        self.counts.taken += 1;
        if let Some(fix) = frame.fix {
            self.last_fix = Some((frame.t_ns, fix));
        }
        let gps_in_world = frame.fix.as_ref().map(|g| self.enu(g));
        let hint_position = match gps_in_world {
            Some(p) => {
                let here = [p.x as f32, p.y as f32];
                let min_motion = self.config.mapping.min_motion_m as f32;
                let moved = self
                    .last_frame_at
                    .is_none_or(|q| (q[0] - here[0]).hypot(q[1] - here[1]) >= min_motion);
                if !moved {
                    self.counts.gated += 1;
                    return None;
                }
                self.last_frame_at = Some(here);
                p
            }
            None => {
                self.counts.without_fix += 1;
                // Only the first submap's placement uses the hint: the last kept position
                // is the best guess.
                let [x, y] = self.last_frame_at.unwrap_or_default();
                Vector3::new(f64::from(x), f64::from(y), self.config.vehicle.altitude_m)
            }
        };
        Some(GatedFrame {
            frame,
            gps_in_world,
            world_from_camera_hint: nadir_world_from_camera(hint_position),
        })
    }

    /// Fuse: a metric frame and its features into the map.
    pub fn fuse(&mut self, m: &MetricFrame, features: &PatchFeatures) -> Result<(), Error> {
        let depth = m.depth_frame(self.config.camera.max_range_m as f32);
        self.core.fuse(&depth, features)?;
        self.counts.fused += 1;
        Ok(())
    }

    pub fn update_frontiers(&mut self) {
        if let Some(here) = self.here_m {
            self.core.update_frontiers(here);
        }
    }

    /// Relevance: rescores what changed; relevancy termination looks at it.
    pub fn update_relevance(&mut self, now_ns: u64) -> Result<(), Error> {
        let Some(max_in_view) = self.core.update_relevance()? else {
            return Ok(());
        };
        let input = TerminationInput {
            vehicle_m: self.here_m.unwrap_or_default(),
            max_relevancy_in_view: Some(max_in_view),
        };
        if self.termination.as_mut().is_some_and(|t| t.check(&input)) {
            self.end_task(true, "found", now_ns)?;
        }
        Ok(())
    }

    fn vehicle_view(&self) -> Option<VehicleView> {
        Some(VehicleView {
            position_m: self.here_m?,
            route_done: self.route.is_empty(),
        })
    }

    pub fn plan_global(&mut self) -> Result<(), Error> {
        match (self.task().is_some(), self.vehicle_view()) {
            (true, Some(vehicle)) => self.core.plan_global(vehicle),
            _ => Ok(()),
        }
    }

    pub fn plan_local(&mut self, now_ns: u64) -> Result<(), Error> {
        let (true, Some(vehicle)) = (self.task().is_some(), self.vehicle_view()) else {
            return Ok(());
        };
        match self.core.plan_local(vehicle)? {
            None | Some(LocalPlan::Keep) => {}
            Some(LocalPlan::Route(route)) => self.route = route.waypoints_m,
            Some(LocalPlan::Exhausted(reason)) => {
                self.end_task(false, &format!("exhausted: {reason}"), now_ns)?;
            }
        }
        Ok(())
    }

    /// The vehicle is at `here_m`: waypoints it reached leave the route.
    pub fn set_position(&mut self, here_m: [f32; 2]) {
        self.here_m = Some(here_m);
        let moved = |p: &[f32; 2]| (p[0] - here_m[0]).hypot(p[1] - here_m[1]) >= 1.0;
        if self.trajectory.last().is_none_or(moved) {
            self.trajectory.push(here_m);
        }
        let reached = |p: &[f32; 2]| (p[0] - here_m[0]).hypot(p[1] - here_m[1]) < REACHED_M;
        while self.route.first().is_some_and(reached) {
            self.route.remove(0);
        }
    }
}
