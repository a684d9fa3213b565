//! Everything the mission's runtime tasks share: the simulated vehicle and sensors, the map,
//! the planner and the mission's progress. Each task body is a method here, so the task graph
//! (graph.rs) only says when each runs.

use std::sync::Arc;

use glam::{Affine3A, DVec3, Mat4, Vec2};
use halo_kernels::{DepthFrame, Intrinsics as KernelIntrinsics};
use halo_tasks::config::{GeometrySource, HaloConfig};
use halo_tasks::mission::{MapCore, Termination, TerminationInput, VehicleView, termination_for};
use halo_tasks::perception::TextEncoder;
use halo_tasks::planning::LocalPlan;

use super::learned::{LearnedGeometry, Reconstructed};
pub use super::observation::{CapturedFrame, Observation};
use super::result::{TaskResult, competitive_ratio};
use super::track::PoseEstimator;
use crate::camera::{Frame, NadirCamera};
use crate::world::World;
use crate::{GpsFix, GpsSensor, Imu, SimError, Vehicle};

/// The task being worked on.
#[derive(Debug)]
pub struct ActiveTask {
    pub index: usize,
    pub text: String,
    pub goals: Vec<String>,
    pub started_ns: u64,
    pub start_m: [f64; 2],
    pub start_distance_m: f64,
    pub optimal_m: f64,
    /// The nearest goal was within the goal radius when the task began.
    pub started_at_goal: bool,
    termination: Option<Box<dyn Termination>>,
}

/// Called with the state and the task index when a task ends (the run writes snapshots).
pub type TaskEndHook = Box<dyn FnMut(&MissionState, usize) + Send>;

pub struct MissionState {
    pub config: HaloConfig,
    pub world: World,
    pub camera: NadirCamera,
    pub vehicle: Vehicle,
    gps: GpsSensor,
    imu: Imu,
    pose: PoseEstimator,
    /// The map, relevancy, frontiers and planner, shared with `halo fly`.
    pub core: MapCore,
    text: std::sync::Arc<dyn TextEncoder>,
    pub task: Option<ActiveTask>,
    pub results: Vec<TaskResult>,
    last_frame_at: Option<Vec2>,
    pub route: Vec<[f32; 2]>,
    pub trajectory: Vec<[f32; 2]>,
    pub finished: Option<String>,
    /// The last GPS fix the estimator saw and its estimate, for the flight recorder.
    pub last_gps_fix: Option<GpsFix>,
    /// Where the estimator puts the vehicle (GPS and the autopilot's velocity): all the map
    /// and the planner know of it. `None` before the first fix.
    pub estimate: Option<DVec3>,
    /// Estimate minus truth, summed over the vehicle steps that had an estimate.
    estimate_error: EstimateError,
    pub estimated_world_from_body: Option<Affine3A>,
    /// Called with (task index, state) when a task ends, to write snapshots.
    pub on_task_end: Option<TaskEndHook>,
    /// The learned-geometry pipeline, when the map is built from it.
    pub learned: Option<LearnedGeometry>,
}

impl std::fmt::Debug for MissionState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MissionState")
            .field("task", &self.task)
            .field("frames_fused", &self.core.frames_fused)
            .field("finished", &self.finished)
            .finish_non_exhaustive()
    }
}

impl MissionState {
    pub fn new(
        config: HaloConfig,
        world: World,
        camera: NadirCamera,
        vehicle: Vehicle,
        core: MapCore,
        text: std::sync::Arc<dyn TextEncoder>,
    ) -> Result<Self, SimError> {
        let seed = config.sim.seed;
        let odometry = vehicle.odometry();
        let learned = match config.mapping.geometry {
            GeometrySource::Truth => None,
            GeometrySource::F3dr => Some(LearnedGeometry::new(&config, camera.intrinsics)?),
        };
        Ok(Self {
            gps: GpsSensor::new(&config.sim.gps, seed ^ 0x6770_7300)?,
            imu: Imu::new(&config.sim.imu, seed ^ 0x696d_7500),
            pose: PoseEstimator::new(5.0 * config.sim.gps.horizontal_sigma_m.max(1.0)),
            config,
            world,
            camera,
            vehicle,
            core,
            text,
            task: None,
            results: Vec::new(),
            last_frame_at: None,
            route: Vec::new(),
            trajectory: vec![odometry.position_in_world.truncate().as_vec2().to_array()],
            finished: None,
            last_gps_fix: None,
            estimate: None,
            estimate_error: EstimateError::default(),
            estimated_world_from_body: None,
            on_task_end: None,
            learned,
        })
    }

    /// Where the vehicle truly is: for the oracle, the scores and the simulated sensors only.
    pub fn true_vehicle_m(&self) -> [f32; 2] {
        self.vehicle
            .odometry()
            .position_in_world
            .truncate()
            .as_vec2()
            .to_array()
    }

    /// Where the estimator puts the vehicle: what the map, the planner and the link see.
    pub fn estimated_vehicle_m(&self) -> Option<[f32; 2]> {
        self.estimate.map(|p| p.truncate().as_vec2().to_array())
    }

    /// How far the estimate was from the truth over the mission.
    pub fn estimate_error(&self) -> EstimateErrorReport {
        self.estimate_error.report()
    }

    /// The estimator takes a fix (or dead-reckons without one) with the autopilot's velocity.
    fn estimate_at(&mut self, now_ns: u64, fix: Option<&GpsFix>) {
        let odometry = self.vehicle.odometry();
        let velocity = self.imu.velocity(odometry.velocity_in_world);
        if let Some(fix) = fix {
            self.last_gps_fix = Some(*fix);
        }
        self.estimate = self
            .pose
            .update(now_ns, fix.map(|f| f.position_in_world), velocity);
    }

    pub fn gps_rejected(&self) -> u64 {
        self.pose.rejected()
    }

    /// Starts task `index` of the mission (or finishes the mission after the last).
    pub fn start_task(&mut self, index: usize, now_ns: u64) -> Result<(), SimError> {
        let Some(task) = self.config.mission.tasks.get(index).cloned() else {
            self.finished = Some("mission complete".to_owned());
            return Ok(());
        };
        let here = self.vehicle.odometry();
        let start = here.position_in_world.truncate();
        let mut goals_m = Vec::new();
        for goal in &task.goals {
            // A misspelt class would make the oracle wait for the time limit: refuse it.
            self.world.class_id(goal)?;
            goals_m.extend(self.world.instances_of(goal).map(|i| i.centroid.to_array()));
        }
        if goals_m.is_empty() && !task.goals.is_empty() {
            tracing::warn!(goals = ?task.goals, "no instance of the goal classes in this world");
        }
        let nearest = goals_m
            .iter()
            .map(|g| start.distance(Vec2::from_array(*g).as_dvec2()))
            .fold(f64::INFINITY, f64::min);
        let radius = self.config.mission.goal_radius_m;
        let optimal_m = if nearest.is_finite() {
            (nearest - radius).max(0.0)
        } else {
            0.0
        };
        let started_at_goal = nearest <= radius;
        let embedding = self.text.embed(&task.text)?;
        self.core.set_task(embedding)?;
        self.route.clear();
        self.vehicle.set_waypoints(&[]);
        self.task = Some(ActiveTask {
            index,
            text: task.text.clone(),
            goals: task.goals.clone(),
            started_ns: now_ns,
            start_m: start.to_array(),
            start_distance_m: here.distance_travelled_m,
            optimal_m,
            started_at_goal,
            termination: termination_for(&self.config.mission, goals_m),
        });
        tracing::info!(task = %task.text, optimal_m, "task {} begins", index + 1);
        Ok(())
    }

    /// Ends the current task and starts the next one.
    pub fn end_task(&mut self, success: bool, reason: &str, now_ns: u64) -> Result<(), SimError> {
        let Some(task) = self.task.take() else {
            return Ok(());
        };
        let here = self.vehicle.odometry();
        let travelled_m = here.distance_travelled_m - task.start_distance_m;
        let result = TaskResult {
            text: task.text,
            goals: task.goals,
            success,
            reason: reason.to_owned(),
            cr: competitive_ratio(success, task.started_at_goal, task.optimal_m, travelled_m),
            optimal_m: task.optimal_m,
            started_at_goal: task.started_at_goal,
            travelled_m,
            sim_time_s: (now_ns - task.started_ns) as f64 * 1e-9,
            start_m: task.start_m,
            end_m: here.position_in_world.truncate().to_array(),
            explored_m2: self.core.map.known_area_m2(),
        };
        tracing::info!(
            success,
            reason,
            cr = result.cr,
            "task {} ends",
            task.index + 1
        );
        self.results.push(result);
        if let Some(mut hook) = self.on_task_end.take() {
            hook(self, task.index);
            self.on_task_end = Some(hook);
        }
        self.start_task(task.index + 1, now_ns)
    }

    /// Camera: a frame every release once the estimate moved far enough since the last one.
    pub fn capture(&mut self, now_ns: u64, frame: &mut Frame) -> Result<bool, SimError> {
        let Some(here) = self.estimated_vehicle_m().map(Vec2::from_array) else {
            return Ok(false);
        };
        let min_motion = self.config.mapping.min_motion_m as f32;
        if self
            .last_frame_at
            .is_some_and(|p| p.distance(here) < min_motion)
        {
            return Ok(false);
        }
        self.last_frame_at = Some(here);
        let truth = self.vehicle.world_from_body();
        self.camera.render(
            &self.world,
            &self.camera.world_from_camera(&truth),
            now_ns,
            frame,
        )?;
        Ok(true)
    }

    /// Where the estimator thinks the camera is (GPS position, IMU attitude), and the fix
    /// taken with the frame (its geotag, and the learned geometry's GPS prior).
    pub fn estimated_world_from_camera(&mut self, now_ns: u64) -> (Affine3A, Option<GpsFix>) {
        let odometry = self.vehicle.odometry();
        let fix = self.gps.measure(now_ns, odometry.position_in_world);
        self.estimate_at(now_ns, fix.as_ref());
        // `capture` kept the frame only with an estimate, and an update never loses one.
        let position = self.estimate.unwrap_or(odometry.position_in_world);
        let truth = self.vehicle.world_from_body();
        let (_, rotation, _) = truth.to_scale_rotation_translation();
        let attitude = self.imu.measure(now_ns, rotation).world_from_body;
        let world_from_body = Affine3A::from_rotation_translation(attitude, position.as_vec3());
        self.estimated_world_from_body = Some(world_from_body);
        (self.camera.world_from_camera(&world_from_body), fix)
    }

    /// Reconstruct: one perceived frame into the learned-geometry pipeline; what it made
    /// metric comes back. Without the pipeline the observation passes through.
    pub fn reconstruct(
        &mut self,
        observation: Arc<Observation>,
    ) -> Result<Reconstructed, SimError> {
        match &mut self.learned {
            Some(learned) => learned.push(observation),
            None => Ok(Reconstructed {
                ready: vec![observation],
                network_frames: 0.0,
            }),
        }
    }

    /// Fuse: one observation into the map.
    pub fn fuse(&mut self, observation: &Observation) -> Result<(), SimError> {
        let frame = &observation.captured.frame;
        let i = self.camera.intrinsics;
        // The simulator's pixel (u, v) has its centre at (u, v); the kernels' at
        // (u + 0.5, v + 0.5).
        let depth = match &observation.geometry {
            None => DepthFrame {
                depth: &frame.depth_m,
                width: frame.width,
                height: frame.height,
                intrinsics: KernelIntrinsics {
                    fx: i.fx,
                    fy: i.fy,
                    cx: i.cx + 0.5,
                    cy: i.cy + 0.5,
                },
                world_from_camera: Mat4::from(observation.captured.world_from_camera_estimate),
                max_range: self.camera.max_range_m,
            },
            Some(m) => m.depth_frame(self.camera.max_range_m),
        };
        Ok(self.core.fuse(&depth, &observation.features)?)
    }

    /// Frontiers: re-detect inside what changed, then drop those under the vehicle.
    pub fn update_frontiers(&mut self) {
        if let Some(here) = self.estimated_vehicle_m() {
            self.core.update_frontiers(here);
        }
    }

    /// Relevance: rescore what changed; relevancy termination looks at it.
    pub fn update_relevance(&mut self, now_ns: u64) -> Result<(), SimError> {
        match self.core.update_relevance()? {
            Some(max_in_view) => self.check_termination(Some(max_in_view), now_ns),
            None => Ok(()),
        }
    }

    fn check_termination(&mut self, in_view: Option<f32>, now_ns: u64) -> Result<(), SimError> {
        // The oracle judges where the vehicle truly is.
        let input = TerminationInput {
            vehicle_m: self.true_vehicle_m(),
            max_relevancy_in_view: in_view,
        };
        let done = self
            .task
            .as_mut()
            .and_then(|t| t.termination.as_mut())
            .is_some_and(|t| t.check(&input));
        if done {
            self.end_task(true, "found", now_ns)?;
        }
        Ok(())
    }

    fn vehicle_view(&self) -> Option<VehicleView> {
        Some(VehicleView {
            position_m: self.estimated_vehicle_m()?,
            route_done: self.vehicle.route_done(),
        })
    }

    pub fn plan_global(&mut self) -> Result<(), SimError> {
        let (Some(_), Some(vehicle)) = (&self.task, self.vehicle_view()) else {
            return Ok(());
        };
        Ok(self.core.plan_global(vehicle)?)
    }

    pub fn plan_local(&mut self, now_ns: u64) -> Result<(), SimError> {
        if self.task.is_some() && self.core.map.known_cells() == 0 && self.learned.is_some() {
            self.bootstrap_leg();
        }
        let (Some(_), Some(vehicle)) = (&self.task, self.vehicle_view()) else {
            return Ok(());
        };
        match self.core.plan_local(vehicle)? {
            None | Some(LocalPlan::Keep) => {}
            Some(LocalPlan::Route(route)) => {
                let waypoints: Vec<Vec2> = route
                    .waypoints_m
                    .iter()
                    .map(|p| Vec2::from_array(*p))
                    .collect();
                self.vehicle.set_waypoints(&waypoints);
                self.route = route.waypoints_m;
            }
            Some(LocalPlan::Exhausted(reason)) => {
                self.end_task(false, &format!("exhausted: {reason}"), now_ns)?
            }
        }
        Ok(())
    }

    /// With learned geometry nothing is mapped until the first batch (10 frames, each 2 m
    /// on) is reconstructed, and a hovering vehicle takes no frames: it flies a straight leg
    /// towards the world's centre, half again as long as the batch needs, then the planner
    /// takes over.
    fn bootstrap_leg(&mut self) {
        let Some(here) = self.estimated_vehicle_m().map(Vec2::from_array) else {
            return;
        };
        if !self.route.is_empty() {
            return;
        }
        let bounds = self.world.bounds();
        let towards = ((bounds.min + bounds.max) * 0.5 - here).normalize_or(Vec2::X);
        let length = 1.5
            * self.config.geometry.first_batch_frames as f32
            * self.config.mapping.min_motion_m as f32;
        let end = bounds.clamp(here + towards * length);
        self.vehicle.set_waypoints(&[end]);
        self.route = vec![end.to_array()];
    }

    /// Vehicle tracking: the autopilot flies the route by its estimate; the GPS fixes that
    /// came meanwhile reach the estimator; the oracle checks the true position; the time
    /// limit holds.
    pub fn step_vehicle(&mut self, dt_ns: u64, now_ns: u64) -> Result<(), SimError> {
        let truth = self.vehicle.odometry().position_in_world;
        if let Some(estimate) = self.estimate {
            self.vehicle
                .set_estimate_error((truth - estimate).truncate());
        }
        self.vehicle.step(dt_ns);
        let truth = self.vehicle.odometry().position_in_world;
        let fix = self.gps.poll(now_ns, truth);
        self.estimate_at(now_ns, fix.as_ref());
        if let Some(estimate) = self.estimate {
            self.estimate_error.add(estimate - truth);
        }
        let here = self.true_vehicle_m();
        if self
            .trajectory
            .last()
            .is_none_or(|p| Vec2::from_array(*p).distance(Vec2::from_array(here)) >= 1.0)
        {
            self.trajectory.push(here);
        }
        self.check_termination(None, now_ns)?;
        let limit_ns = (self.config.mission.time_limit_s * 1e9) as u64;
        while self.task.is_some() && now_ns >= limit_ns {
            self.end_task(false, "time limit", now_ns)?;
        }
        if self.finished.is_none() && now_ns >= limit_ns {
            self.finished = Some("time limit".to_owned());
        }
        Ok(())
    }
}

/// Estimate minus truth over a mission, horizontally.
#[derive(Debug, Clone, Default)]
struct EstimateError {
    sum: DVec3,
    sum_sq: f64,
    max: f64,
    samples: u64,
}

impl EstimateError {
    fn add(&mut self, error: DVec3) {
        let e = error.truncate();
        self.sum += e.extend(0.0);
        self.sum_sq += e.length_squared();
        self.max = self.max.max(e.length());
        self.samples += 1;
    }

    fn report(&self) -> EstimateErrorReport {
        let n = self.samples.max(1) as f64;
        EstimateErrorReport {
            mean_m: [self.sum.x / n, self.sum.y / n],
            rms_m: (self.sum_sq / n).sqrt(),
            max_m: self.max,
        }
    }
}

/// How far the estimate the planner used was from the truth (east, north), metres.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EstimateErrorReport {
    pub mean_m: [f64; 2],
    pub rms_m: f64,
    pub max_m: f64,
}
