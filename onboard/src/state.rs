//! What the mission's tasks share on every platform: the map and planner core, the tasks in
//! words and how far they are, the route, and where the estimator puts the vehicle. Each
//! task body is a method here; graph/ says when each runs. The platform's own part
//! ([`Platform`]) is `platform`: nothing here reads it but through the trait.

use std::sync::Arc;

use halo_tasks::config::HaloConfig;
use halo_tasks::mission::{MapCore, Termination, TerminationInput, VehicleView};
use halo_tasks::perception::{TextEncoder, split_compounds};
use halo_tasks::planning::LocalPlan;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::frames::{FixRecord, Observation};
use crate::platform::Platform;

/// A reason to hold the vehicle where it is.
#[derive(Debug, Clone, PartialEq)]
pub struct Hold {
    pub reason: String,
    pub since_ns: u64,
    /// The failsafe went out for it (once).
    pub failsafe_sent: bool,
}

/// Frames through the pipeline, for the run report.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FrameCounts {
    /// Frames the camera gave (rendered, in simulation).
    pub taken: u64,
    /// Frames the source had that a newer one replaced before the camera task came for them:
    /// a late task drops frames rather than falling behind.
    #[serde(default)]
    pub skipped: u64,
    /// Withheld by the motion gate (closer than `mapping.min_motion_m` to the last one kept).
    pub gated: u64,
    pub without_fix: u64,
    pub perceived: u64,
    pub reconstructed: u64,
    pub fused: u64,
    /// Frames dropped because the encoder, the geometry or the fuse failed on them: bad
    /// data costs the frame, not the flight.
    pub failed: u64,
    /// Why the latest of them failed.
    pub last_failure: Option<String>,
}

impl FrameCounts {
    /// Counts a frame `task` failed on; logged at the 1st, 2nd, 4th, 8th... so a fault that
    /// lasts is seen without a line per frame.
    pub fn fail(&mut self, task: &str, why: &dyn std::fmt::Display) {
        self.failed += 1;
        let why = format!("{task}: {why}");
        if self.failed.is_power_of_two() {
            tracing::warn!("frame dropped ({} so far): {why}", self.failed);
        }
        self.last_failure = Some(why);
    }
}

/// A task's outcome as the vehicle knows it (found means its termination said so; the
/// simulator scores it on the truth besides).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TaskOutcome {
    pub text: String,
    pub found: bool,
    pub reason: String,
    pub started_s: f64,
    pub ended_s: f64,
}

/// What became of a task given while the mission runs (from a ROS 2 task topic).
#[derive(Debug, Clone, PartialEq)]
pub enum TaskQueued {
    /// Queued as task `number` (1-based), after those still open.
    After { number: usize },
    /// The mission was waiting for a task: task `number` began at once.
    Started { number: usize },
    /// Not taken, and why.
    Refused(String),
}

/// Called with the state and the task index when a task ends (the simulator writes its
/// snapshots).
pub type TaskEndHook<P> = Box<dyn FnMut(&MissionState<P>, usize) + Send>;

pub struct MissionState<P: Platform> {
    pub config: HaloConfig,
    pub core: MapCore,
    text: Arc<dyn TextEncoder>,
    tasks: Vec<String>,
    /// Index of the current task; `tasks.len()` once all are done.
    pub task_index: usize,
    task_started_ns: u64,
    termination: Option<Box<dyn Termination>>,
    pub results: Vec<TaskOutcome>,
    /// The planned route, waypoints in the map's frame.
    pub route: Vec<[f32; 2]>,
    route_version: u64,
    /// The vehicle has flown the route (the planner replans when it has).
    pub route_done: bool,
    /// Where the estimator puts the vehicle: all the map and the planner know of it.
    pub here_m: Option<[f32; 2]>,
    pub estimated_world_from_body: Option<Isometry3<f64>>,
    /// Where the estimate has been, a point per metre moved.
    pub trajectory: Vec<[f32; 2]>,
    pub last_fix: Option<FixRecord>,
    last_frame_at: Option<[f32; 2]>,
    pub counts: FrameCounts,
    pub finished: Option<String>,
    /// Why no hop may go out now, and since when (a lost camera): the planner holds.
    pub hold: Option<Hold>,
    /// The mission's time limit: every task still open then fails.
    time_limit_ns: Option<u64>,
    /// Nothing is mapped until the vehicle has moved (learned geometry's first batch).
    needs_motion_to_start: bool,
    /// With its tasks done the mission hovers and waits for another, until the time limit.
    await_tasks: bool,
    pub on_task_end: Option<TaskEndHook<P>>,
    pub platform: P,
}

impl<P: Platform> std::fmt::Debug for MissionState<P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MissionState")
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

fn distance(a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

impl<P: Platform> MissionState<P> {
    pub fn new(
        config: HaloConfig,
        core: MapCore,
        text: Arc<dyn TextEncoder>,
        tasks: Vec<String>,
        platform: P,
    ) -> Self {
        Self {
            config,
            core,
            text,
            tasks,
            task_index: 0,
            task_started_ns: 0,
            termination: None,
            results: Vec::new(),
            route: Vec::new(),
            route_version: 0,
            route_done: true,
            here_m: None,
            estimated_world_from_body: None,
            trajectory: Vec::new(),
            last_fix: None,
            last_frame_at: None,
            counts: FrameCounts::default(),
            finished: None,
            hold: None,
            time_limit_ns: None,
            needs_motion_to_start: false,
            await_tasks: false,
            on_task_end: None,
            platform,
        }
    }

    /// Every task still open at `limit_ns` fails, and the mission ends.
    pub fn with_time_limit(mut self, limit_ns: u64) -> Self {
        self.time_limit_ns = Some(limit_ns);
        self
    }

    /// Nothing is mapped until the geometry's first batch: the planner starts with a leg.
    pub fn with_motion_to_start(mut self, needed: bool) -> Self {
        self.needs_motion_to_start = needed;
        self
    }

    /// With its tasks done the mission waits for one from `queue_task` instead of ending.
    pub fn with_await_tasks(mut self, awaits: bool) -> Self {
        self.await_tasks = awaits;
        self
    }

    /// Every task in words, the mission's own and those queued since.
    pub fn tasks(&self) -> &[String] {
        &self.tasks
    }

    /// `text` after the open tasks, as the mission file's next task would be; begun at once
    /// when the mission is waiting for one. Text the encoder cannot embed is refused here,
    /// before it can stop a task from beginning.
    pub fn queue_task(&mut self, text: &str, now_ns: u64) -> Result<TaskQueued, P::Error> {
        let text = text.trim();
        if text.is_empty() {
            return Ok(TaskQueued::Refused("an empty task".to_owned()));
        }
        if let Some(reason) = &self.finished {
            return Ok(TaskQueued::Refused(format!(
                "the mission has ended ({reason})"
            )));
        }
        let form = self.config.perception.relevancy.task_form;
        if let Err(e) = form.embed(self.text.as_ref(), &self.asked(text)) {
            return Ok(TaskQueued::Refused(format!(
                "the text encoder refused it: {e}"
            )));
        }
        let waiting = self.task_index == self.tasks.len();
        self.tasks.push(text.to_owned());
        let number = self.tasks.len();
        tracing::info!(task = %text, "task {number} queued");
        if waiting {
            self.start_task(number - 1, now_ns)?;
            return Ok(TaskQueued::Started { number });
        }
        Ok(TaskQueued::After { number })
    }

    /// The words the encoder is asked for `text`: the user's, with the compounds its
    /// vocabulary lacks split when the config says so.
    fn asked(&self, text: &str) -> String {
        if self.config.perception.relevancy.split_compounds {
            split_compounds(text, |word| self.text.knows_word(word))
        } else {
            text.to_owned()
        }
    }

    pub fn task(&self) -> Option<&str> {
        self.tasks.get(self.task_index).map(String::as_str)
    }

    /// Bumped whenever the route is replaced: a vehicle endpoint takes the new one.
    pub fn route_version(&self) -> u64 {
        self.route_version
    }

    fn set_route(&mut self, route: Vec<[f32; 2]>) {
        self.route_done = route.is_empty();
        self.route = route;
        self.route_version += 1;
    }

    /// Starts task `index` (or ends the mission after the last).
    pub fn start_task(&mut self, index: usize, now_ns: u64) -> Result<(), P::Error> {
        self.task_index = index;
        let Some(text) = self.tasks.get(index).cloned() else {
            self.termination = None;
            if self.await_tasks {
                self.set_route(Vec::new());
                tracing::info!("all tasks done: waiting for another on the task topic");
            } else {
                self.finished = Some("mission complete".to_owned());
            }
            return Ok(());
        };
        self.termination = self.platform.begin_task(index, &text, now_ns)?;
        let form = self.config.perception.relevancy.task_form;
        let asked = self.asked(&text);
        let embedding = form.embed(self.text.as_ref(), &asked)?;
        self.core.set_task(embedding)?;
        self.set_route(Vec::new());
        self.task_started_ns = now_ns;
        let queries = form.queries(&asked).join(" | ");
        tracing::info!(task = %text, %queries, "task {} begins", index + 1);
        Ok(())
    }

    /// Ends the current task and starts the next one.
    pub fn end_task(&mut self, found: bool, reason: &str, now_ns: u64) -> Result<(), P::Error> {
        let Some(text) = self.task().map(str::to_owned) else {
            return Ok(());
        };
        let index = self.task_index;
        // Periodic tasks pass the time their job was released: a job released before the
        // previous task ended can see this one's goal, and it was then found at once.
        let now_ns = now_ns.max(self.task_started_ns);
        tracing::info!(found, reason, "task {} ends", index + 1);
        self.results.push(TaskOutcome {
            text,
            found,
            reason: reason.to_owned(),
            started_s: self.task_started_ns as f64 * 1e-9,
            ended_s: now_ns as f64 * 1e-9,
        });
        self.platform
            .end_task(index, found, reason, now_ns, &self.core);
        if let Some(mut hook) = self.on_task_end.take() {
            hook(self, index);
            self.on_task_end = Some(hook);
        }
        self.start_task(index + 1, now_ns)
    }

    /// The motion gate: a frame at `here` is kept once the estimate moved
    /// `mapping.min_motion_m` since the last one kept.
    pub fn gate(&mut self, here: [f32; 2]) -> bool {
        let min_motion = self.config.mapping.min_motion_m as f32;
        if self
            .last_frame_at
            .is_some_and(|p| distance(p, here) < min_motion)
        {
            self.counts.gated += 1;
            return false;
        }
        self.last_frame_at = Some(here);
        true
    }

    /// Where the last kept frame was taken (the best guess in a GPS dropout).
    pub fn last_frame_at(&self) -> Option<[f32; 2]> {
        self.last_frame_at
    }

    /// The estimator puts the vehicle at `here_m`.
    pub fn set_position(&mut self, here_m: [f32; 2]) {
        self.here_m = Some(here_m);
        if self
            .trajectory
            .last()
            .is_none_or(|p| distance(*p, here_m) >= 1.0)
        {
            self.trajectory.push(here_m);
        }
    }

    /// Waypoints closer than `radius_m` to the estimate leave the route (an autopilot that
    /// flies hop by hop); the route is done when none is left.
    pub fn drop_reached(&mut self, radius_m: f32) {
        let Some(here) = self.here_m else {
            return;
        };
        while self
            .route
            .first()
            .is_some_and(|p| distance(*p, here) < radius_m)
        {
            self.route.remove(0);
        }
        self.route_done = self.route.is_empty();
    }

    /// Fuse: a metric frame and its features into the map.
    pub fn fuse(&mut self, observation: &Observation) -> Result<(), P::Error> {
        let depth = observation
            .metric
            .depth_frame(self.config.camera.max_range_m as f32);
        self.core.fuse(&depth, &observation.features)?;
        self.counts.fused += 1;
        Ok(())
    }

    /// Frontiers: re-detect inside what changed, then drop those under the vehicle.
    pub fn update_frontiers(&mut self) {
        if let Some(here) = self.here_m {
            self.core.update_frontiers(here);
        }
    }

    /// Relevance: rescore what changed; relevancy termination looks at it.
    pub fn update_relevance(&mut self, now_ns: u64) -> Result<(), P::Error> {
        match self.core.update_relevance()? {
            Some(max_in_view) => self.check_termination(Some(max_in_view), now_ns),
            None => Ok(()),
        }
    }

    /// The task's termination at the vehicle's position (as the platform's referee sees it).
    pub fn check_termination(&mut self, in_view: Option<f32>, now_ns: u64) -> Result<(), P::Error> {
        let input = TerminationInput {
            vehicle_m: self
                .platform
                .judged_position_m()
                .or(self.here_m)
                .unwrap_or_default(),
            max_relevancy_in_view: in_view,
        };
        if self.termination.as_mut().is_some_and(|t| t.check(&input)) {
            self.end_task(true, "found", now_ns)?;
        }
        Ok(())
    }

    /// The time limit holds: every open task fails, then the mission ends.
    pub fn check_time_limit(&mut self, now_ns: u64) -> Result<(), P::Error> {
        let Some(limit_ns) = self.time_limit_ns else {
            return Ok(());
        };
        while self.task().is_some() && now_ns >= limit_ns {
            self.end_task(false, "time limit", now_ns)?;
        }
        if self.finished.is_none() && now_ns >= limit_ns {
            self.finished = Some("time limit".to_owned());
        }
        Ok(())
    }

    fn vehicle_view(&self) -> Option<VehicleView> {
        Some(VehicleView {
            position_m: self.here_m?,
            route_done: self.route_done,
        })
    }

    pub fn plan_global(&mut self) -> Result<(), P::Error> {
        if let (Some(_), Some(vehicle)) = (self.task(), self.vehicle_view()) {
            self.core.plan_global(vehicle)?;
        }
        Ok(())
    }

    pub fn plan_local(&mut self, now_ns: u64) -> Result<(), P::Error> {
        if self.task().is_some() && self.needs_motion_to_start && self.core.map.known_cells() == 0 {
            self.bootstrap_leg();
        }
        let (Some(_), Some(vehicle)) = (self.task(), self.vehicle_view()) else {
            return Ok(());
        };
        match self.core.plan_local(vehicle)? {
            None | Some(LocalPlan::Keep) => {}
            Some(LocalPlan::Route(route)) => self.set_route(route.waypoints_m),
            Some(LocalPlan::Exhausted(reason)) => {
                self.end_task(false, &format!("exhausted: {reason}"), now_ns)?;
            }
        }
        Ok(())
    }

    /// With learned geometry nothing is mapped until the first batch (10 frames, each 2 m
    /// on) is reconstructed, and a hovering vehicle takes no frames: it flies a straight leg
    /// towards the map's centre, half again as long as the batch needs, then the planner
    /// takes over.
    fn bootstrap_leg(&mut self) {
        let Some(here) = self.here_m else {
            return;
        };
        if !self.route.is_empty() {
            return;
        }
        let g = self.core.map.geometry();
        let (lo, hi) = (
            [g.origin_x, g.origin_y],
            [
                g.origin_x + g.cell_size * g.width as f32,
                g.origin_y + g.cell_size * g.height as f32,
            ],
        );
        let centre = [(lo[0] + hi[0]) * 0.5, (lo[1] + hi[1]) * 0.5];
        let (dx, dy) = (centre[0] - here[0], centre[1] - here[1]);
        let norm = dx.hypot(dy);
        let towards = if norm > 1e-6 {
            [dx / norm, dy / norm]
        } else {
            [1.0, 0.0]
        };
        let length = 1.5
            * self.config.geometry.first_batch_frames as f32
            * self.config.mapping.min_motion_m as f32;
        let end = [
            (here[0] + towards[0] * length).clamp(lo[0], hi[0]),
            (here[1] + towards[1] * length).clamp(lo[1], hi[1]),
        ];
        self.set_route(vec![end]);
    }
}
