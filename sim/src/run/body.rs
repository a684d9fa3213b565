//! The simulated platform's body: the world, the camera, the vehicle, GPS and IMU, and the
//! estimator that turns their readings into what the mission sees. The truth lives here and
//! reaches the mission only as sensor readings, and the scores.

use glam::{Affine3A, DVec3, Vec2};
use halo_tasks::config::MissionConfig;

use crate::config::SimSetup;
use halo_tasks::link::{Enu, LocalFrame};
use halo_tasks::mapping::{RelevancyGrid, SemanticMap};
use halo_tasks::mission::{MapCore, Termination, termination_for};
use nalgebra::Isometry3;

use super::estimate::EstimateError;
pub use super::estimate::EstimateErrorReport;
use super::result::{TaskResult, competitive_ratio};
use super::signal::SignalTrace;
use super::track::PoseEstimator;
use crate::camera::{Frame, NadirCamera};
use crate::conversions::isometry;
use crate::world::World;
use crate::{GpsFix, GpsSensor, Imu, SimError, Vehicle};
use halo_onboard::{FixRecord, MissionState, Platform};

/// The task being scored.
#[derive(Debug)]
struct ScoredTask {
    text: String,
    goals: Vec<String>,
    started_ns: u64,
    start_m: [f64; 2],
    start_distance_m: f64,
    optimal_m: f64,
    /// The nearest goal was within the goal radius when the task began.
    started_at_goal: bool,
    signal: SignalTrace,
}

pub struct SimBody {
    mission: MissionConfig,
    pub world: World,
    pub camera: NadirCamera,
    pub vehicle: Vehicle,
    gps: GpsSensor,
    imu: Imu,
    pose: PoseEstimator,
    /// The world's origin on the globe, for the fixes the recorder writes.
    geo: LocalFrame,
    /// Where the estimator puts the vehicle (GPS and the autopilot's velocity). `None`
    /// before the first fix.
    estimate: Option<DVec3>,
    estimate_error: EstimateError,
    /// Where the vehicle truly flew, a point per metre: for the scores and snapshots.
    pub trajectory: Vec<[f32; 2]>,
    pub results: Vec<TaskResult>,
    scored: Option<ScoredTask>,
}

impl std::fmt::Debug for SimBody {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimBody")
            .field("results", &self.results)
            .finish_non_exhaustive()
    }
}

impl SimBody {
    pub fn new(
        setup: &SimSetup,
        world: World,
        camera: NadirCamera,
        vehicle: Vehicle,
        geo: LocalFrame,
    ) -> Result<Self, SimError> {
        let sim = &setup.sim;
        let seed = sim.seed;
        let odometry = vehicle.odometry();
        Ok(Self {
            mission: setup.halo.mission.clone(),
            gps: GpsSensor::new(&sim.gps, seed ^ 0x6770_7300)?,
            imu: Imu::new(&sim.imu, seed ^ 0x696d_7500),
            pose: PoseEstimator::new(5.0 * sim.gps.horizontal_sigma_m.max(1.0)),
            world,
            camera,
            vehicle,
            geo,
            estimate: None,
            estimate_error: EstimateError::default(),
            trajectory: vec![odometry.position_in_world.truncate().as_vec2().to_array()],
            results: Vec::new(),
            scored: None,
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

    /// How far the estimate was from the truth over the mission.
    pub fn estimate_error(&self) -> EstimateErrorReport {
        self.estimate_error.report()
    }

    /// The planner made a new plan on this map: the oracle samples the language signal.
    pub fn sample_signal(&mut self, map: &SemanticMap, relevancy: &RelevancyGrid) {
        let travelled = self.vehicle.odometry().distance_travelled_m;
        if let Some(task) = self.scored.as_mut() {
            let into_task_m = travelled - task.start_distance_m;
            task.signal.sample(map, relevancy, into_task_m);
        }
    }

    pub fn gps_rejected(&self) -> u64 {
        self.pose.rejected()
    }

    /// The estimator takes a fix (or dead-reckons without one) with the autopilot's
    /// velocity.
    fn estimate_at(&mut self, now_ns: u64, fix: Option<&GpsFix>) {
        let odometry = self.vehicle.odometry();
        let velocity = self.imu.velocity(odometry.velocity_in_world);
        self.estimate = self
            .pose
            .update(now_ns, fix.map(|f| f.position_in_world), velocity);
    }

    fn fix_record(&self, fix: &GpsFix) -> FixRecord {
        let p = fix.position_in_world;
        FixRecord {
            t_ns: fix.t_ns,
            at: self.geo.to_geodetic(&Enu {
                e: p.x,
                n: p.y,
                u: p.z,
            }),
            horizontal_sigma_m: fix.horizontal_sigma_m,
            vertical_sigma_m: fix.vertical_sigma_m,
        }
    }

    /// Renders the camera's frame at the true pose.
    pub fn render(&self, now_ns: u64, frame: &mut Frame) -> Result<(), SimError> {
        let truth = self.vehicle.world_from_body();
        self.camera.render(
            &self.world,
            &self.camera.world_from_camera(&truth),
            now_ns,
            frame,
        )?;
        Ok(())
    }

    /// Where the estimator thinks the camera is (GPS position, IMU attitude) when a frame is
    /// taken, and the fix taken with it (its geotag, and the learned geometry's GPS prior).
    pub fn estimated_world_from_camera(
        &mut self,
        now_ns: u64,
    ) -> (Affine3A, Affine3A, Option<GpsFix>) {
        let odometry = self.vehicle.odometry();
        let fix = self.gps.measure(now_ns, odometry.position_in_world);
        self.estimate_at(now_ns, fix.as_ref());
        // The camera kept the frame only with an estimate, and an update never loses one.
        let position = self.estimate.unwrap_or(odometry.position_in_world);
        let truth = self.vehicle.world_from_body();
        let (_, rotation, _) = truth.to_scale_rotation_translation();
        let attitude = self.imu.measure(now_ns, rotation).world_from_body;
        let world_from_body = Affine3A::from_rotation_translation(attitude, position.as_vec3());
        (
            self.camera.world_from_camera(&world_from_body),
            world_from_body,
            fix,
        )
    }

    /// One vehicle period: the autopilot flies the route by its estimate; the GPS fixes that
    /// came meanwhile reach the estimator.
    pub fn step(&mut self, dt_ns: u64, now_ns: u64) -> Option<GpsFix> {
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
        fix
    }
}

/// What the estimator now says goes to the mission: the position, and the newest fix.
pub(super) fn publish_estimate(
    s: &mut MissionState<SimBody>,
    fix: Option<&GpsFix>,
    world_from_body: Option<Affine3A>,
) {
    if let Some(fix) = fix {
        s.last_fix = Some(s.platform.fix_record(fix));
    }
    if let Some(p) = s.platform.estimate {
        s.set_position(p.truncate().as_vec2().to_array());
    }
    if let Some(world_from_body) = world_from_body {
        s.estimated_world_from_body = Some(isometry(&world_from_body));
    }
}

impl Platform for SimBody {
    type Frame = std::sync::Arc<Frame>;
    type Error = SimError;

    fn begin_task(
        &mut self,
        index: usize,
        text: &str,
        now_ns: u64,
    ) -> Result<Option<Box<dyn Termination>>, SimError> {
        let goals = match self.mission.tasks.get(index) {
            Some(task) => task.goals.clone(),
            // A task given while flying (ROS 2): the classes its words name are its goals,
            // so the oracle judges it as it would the mission file's.
            None => goals_named_in(text, &self.world),
        };
        let here = self.vehicle.odometry();
        let start = here.position_in_world.truncate();
        let mut goals_m = Vec::new();
        for goal in &goals {
            // A misspelt class would make the oracle wait for the time limit: refuse it.
            self.world.class_id(goal)?;
            goals_m.extend(self.world.instances_of(goal).map(|i| i.centroid.to_array()));
        }
        if goals_m.is_empty() && !goals.is_empty() {
            tracing::warn!(?goals, "no instance of the goal classes in this world");
        }
        let nearest = goals_m
            .iter()
            .map(|g| start.distance(Vec2::from_array(*g).as_dvec2()))
            .fold(f64::INFINITY, f64::min);
        let radius = self.mission.goal_radius_m;
        let optimal_m = if nearest.is_finite() {
            (nearest - radius).max(0.0)
        } else {
            0.0
        };
        tracing::info!(optimal_m, "task {} is scored", index + 1);
        self.scored = Some(ScoredTask {
            text: text.to_owned(),
            goals,
            started_ns: now_ns,
            start_m: start.to_array(),
            start_distance_m: here.distance_travelled_m,
            optimal_m,
            started_at_goal: nearest <= radius,
            signal: SignalTrace::new(goals_m.clone()),
        });
        Ok(termination_for(&self.mission, goals_m))
    }

    fn end_task(&mut self, _index: usize, found: bool, reason: &str, now_ns: u64, core: &MapCore) {
        let map = &core.map;
        let Some(task) = self.scored.take() else {
            return;
        };
        let here = self.vehicle.odometry();
        let travelled_m = here.distance_travelled_m - task.start_distance_m;
        let signal = task.signal.finish(map, &core.relevancy, travelled_m);
        self.results.push(TaskResult {
            text: task.text,
            goals: task.goals,
            success: found,
            reason: reason.to_owned(),
            cr: competitive_ratio(found, task.started_at_goal, task.optimal_m, travelled_m),
            optimal_m: task.optimal_m,
            started_at_goal: task.started_at_goal,
            travelled_m,
            sim_time_s: (now_ns - task.started_ns) as f64 * 1e-9,
            start_m: task.start_m,
            end_m: here.position_in_world.truncate().to_array(),
            explored_m2: map.known_area_m2(),
            signal,
        });
    }

    fn judged_position_m(&self) -> Option<[f32; 2]> {
        Some(self.true_vehicle_m())
    }

    fn truth_pose(&self) -> Option<Isometry3<f64>> {
        Some(isometry(&self.vehicle.world_from_body()))
    }

    fn score_line(&self, index: usize) -> Option<String> {
        self.results
            .get(index)
            .map(|r| format!("CR {:.3}, {:.1} m", r.cr, r.travelled_m))
    }
}

/// The world's classes every word of whose name (`blue_car`: blue, car) is a word of `text`.
fn goals_named_in(text: &str, world: &World) -> Vec<String> {
    let words: Vec<String> = text
        .split(|c: char| !c.is_ascii_alphanumeric())
        .filter(|w| !w.is_empty())
        .map(str::to_ascii_lowercase)
        .collect();
    world
        .classes_present()
        .into_iter()
        .map(|c| c.name())
        .filter(|name| name.split('_').all(|part| words.iter().any(|w| w == part)))
        .map(str::to_owned)
        .collect()
}
