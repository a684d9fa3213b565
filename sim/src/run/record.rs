//! The mission's flight recorder: what the `record` task samples from [`MissionState`] into
//! the MCAP log, and what the run adds at its end (final maps, path, deadline report).

use std::path::Path;

use glam::Affine3A;
use halo_runtime::DeadlineReport;
use halo_tasks::link::{Enu, Fence, LocalFrame, export};
use halo_tasks::record::foxglove::{self, Level};
use halo_tasks::record::{FlightRecorder, Schema, finish_run, map_grids};

use super::geo::world_fence;
use super::state::MissionState;
use crate::SimError;

const WORLD: &str = "world";

pub use halo_tasks::record::topics;

pub struct MissionRecorder {
    log: FlightRecorder,
    frame: LocalFrame,
    fence: Fence,
    /// Unix time of simulated t = 0, so the log's times are real dates.
    epoch_ns: u64,
    grid_period_ns: u64,
    next_grid_ns: u64,
    last_fix_ns: Option<u64>,
    last_route: Vec<[f32; 2]>,
    tasks_ended: usize,
    task_started: Option<usize>,
}

impl std::fmt::Debug for MissionRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MissionRecorder")
            .field("log", &self.log)
            .finish_non_exhaustive()
    }
}

fn pose_of(world_from_body: &Affine3A) -> serde_json::Value {
    let (_, rotation, translation) = world_from_body.to_scale_rotation_translation();
    foxglove::pose(
        translation.as_dvec3().to_array(),
        rotation.as_dquat().to_array(),
    )
}

impl MissionRecorder {
    pub fn create(path: &Path, s: &MissionState) -> Result<Self, SimError> {
        let fence = world_fence(&s.config, &s.world);
        let frame = fence.frame;
        let mut recorder = Self {
            log: FlightRecorder::create(path, "halo sim")?,
            frame,
            fence,
            epoch_ns: halo_runtime::unix_time_us() * 1000,
            grid_period_ns: (s.config.recorder.grid_period_s * 1e9) as u64,
            next_grid_ns: 0,
            last_fix_ns: None,
            last_route: Vec::new(),
            tasks_ended: 0,
            task_started: None,
        };
        let fence = foxglove::geojson(&export::geojson(&recorder.fence, &[]));
        recorder.write(topics::FENCE, Schema::GeoJson, 0, &fence)?;
        Ok(recorder)
    }

    pub fn path(&self) -> &Path {
        self.log.path()
    }

    fn write(
        &mut self,
        topic: &str,
        schema: Schema,
        t_ns: u64,
        message: &serde_json::Value,
    ) -> Result<(), SimError> {
        Ok(self
            .log
            .write(topic, schema, self.epoch_ns + t_ns, message)?)
    }

    /// One `record` job: new GPS fix, poses, task events, a changed route; grids when due.
    pub fn sample(&mut self, s: &MissionState, now_ns: u64) -> Result<(), SimError> {
        let t = self.epoch_ns + now_ns;
        if let Some(fix) = s.last_gps_fix
            && self.last_fix_ns != Some(fix.t_ns)
        {
            self.last_fix_ns = Some(fix.t_ns);
            let p = fix.position_in_world;
            let at = self.frame.to_geodetic(&Enu {
                e: p.x,
                n: p.y,
                u: p.z,
            });
            let message = foxglove::location_fix(
                self.epoch_ns + fix.t_ns,
                "gps",
                &at,
                fix.horizontal_sigma_m,
                fix.vertical_sigma_m,
            );
            self.write(topics::GPS, Schema::LocationFix, fix.t_ns, &message)?;
        }
        let truth = foxglove::pose_in_frame(t, WORLD, pose_of(&s.vehicle.world_from_body()));
        self.write(topics::POSE_TRUTH, Schema::PoseInFrame, now_ns, &truth)?;
        if let Some(estimate) = &s.estimated_world_from_body {
            let estimate = foxglove::pose_in_frame(t, WORLD, pose_of(estimate));
            self.write(
                topics::POSE_ESTIMATE,
                Schema::PoseInFrame,
                now_ns,
                &estimate,
            )?;
        }
        self.events(s, now_ns)?;
        if s.route != self.last_route {
            self.last_route = s.route.clone();
            let here = s
                .estimated_vehicle_m()
                .unwrap_or_else(|| s.true_vehicle_m());
            let mut path = vec![here.map(f64::from)];
            path.extend(s.route.iter().map(|p| p.map(f64::from)));
            let route = foxglove::geojson(&export::geojson(&self.fence, &path));
            self.write(topics::ROUTE, Schema::GeoJson, now_ns, &route)?;
        }
        if now_ns >= self.next_grid_ns {
            self.next_grid_ns = now_ns + self.grid_period_ns;
            self.maps(s, now_ns)?;
        }
        Ok(())
    }

    fn events(&mut self, s: &MissionState, now_ns: u64) -> Result<(), SimError> {
        while self.tasks_ended < s.results.len() {
            let r = &s.results[self.tasks_ended];
            self.tasks_ended += 1;
            let (level, verdict) = if r.success {
                (Level::Info, "succeeded")
            } else {
                (Level::Warning, "failed")
            };
            let text = format!(
                "task {} {verdict} ({}): {:?}, CR {:.3}, {:.1} m",
                self.tasks_ended, r.reason, r.text, r.cr, r.travelled_m
            );
            let message = foxglove::log(self.epoch_ns + now_ns, level, "mission", &text);
            self.write(topics::EVENTS, Schema::Log, now_ns, &message)?;
        }
        let current = s.task.as_ref().map(|t| t.index);
        if current.is_some() && current != self.task_started {
            self.task_started = current;
            if let Some(task) = &s.task {
                let text = format!("task {} begins: {:?}", task.index + 1, task.text);
                let message = foxglove::log(self.epoch_ns + now_ns, Level::Info, "mission", &text);
                self.write(topics::EVENTS, Schema::Log, now_ns, &message)?;
            }
        }
        Ok(())
    }

    fn maps(&mut self, s: &MissionState, now_ns: u64) -> Result<(), SimError> {
        let t = self.epoch_ns + now_ns;
        let (known, relevancy) = map_grids(t, WORLD, &s.core.map, &s.core.relevancy);
        self.write(topics::KNOWN, Schema::Grid, now_ns, &known)?;
        self.write(topics::RELEVANCY, Schema::Grid, now_ns, &relevancy)?;
        let poses = s
            .trajectory
            .iter()
            .map(|p| {
                let z = s.config.vehicle.altitude_m;
                foxglove::pose([f64::from(p[0]), f64::from(p[1]), z], [0.0, 0.0, 0.0, 1.0])
            })
            .collect();
        let message = foxglove::poses_in_frame(t, WORLD, poses);
        self.write(topics::TRAJECTORY, Schema::PosesInFrame, now_ns, &message)
    }

    /// The end of the run, however it ended: last events and maps, the flown path as
    /// GeoJSON, the deadline report; then the summary.
    pub fn finish(
        &mut self,
        s: &MissionState,
        now_ns: u64,
        deadlines: &DeadlineReport,
        stop_reason: &str,
    ) -> Result<(), SimError> {
        self.events(s, now_ns)?;
        self.maps(s, now_ns)?;
        let flown: Vec<[f64; 2]> = s.trajectory.iter().map(|p| p.map(f64::from)).collect();
        let t = self.epoch_ns + now_ns;
        Ok(finish_run(
            &mut self.log,
            t,
            &self.fence,
            &flown,
            deadlines,
            stop_reason,
        )?)
    }

    pub fn counts(&self) -> &std::collections::BTreeMap<String, u64> {
        self.log.counts()
    }
}
