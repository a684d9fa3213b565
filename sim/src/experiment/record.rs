//! What one run of the experiment leaves behind: enough to rebuild every table and plot.

use serde::{Deserialize, Serialize};

use super::RunSpec;
use crate::run::{MissionResult, TaskSignal};

/// One task of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskRecord {
    pub text: String,
    pub success: bool,
    pub reason: String,
    pub cr: f64,
    pub optimal_m: f64,
    /// Began within the goal radius (CR 1 if found); absent in records made before the flag.
    #[serde(default)]
    pub started_at_goal: bool,
    pub travelled_m: f64,
    pub sim_time_s: f64,
    /// The language signal before the goal was seen; empty in records made before it.
    #[serde(default)]
    pub signal: TaskSignal,
}

/// One run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub key: String,
    pub mission: String,
    pub world: String,
    pub seed: u64,
    pub start: usize,
    pub start_xy_m: [f64; 2],
    pub planner: String,
    /// The world's side when not the paper's (absent in older records: the paper's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_size_m: Option<f32>,
    /// The world's landmark sets when not one per paper-sized area (absent: by area).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub landmark_sets: Option<u32>,
    pub success: bool,
    /// Mean CR over the mission's tasks (a failed task counts 0), as the paper scores it.
    pub mean_cr: f64,
    /// Simulated seconds until the mission ended (found everything, gave up, or time limit).
    pub time_s: f64,
    pub travelled_m: f64,
    pub explored_m2: f64,
    pub tasks: Vec<TaskRecord>,
    /// Deadline misses plus skipped releases over the run.
    pub deadline_misses: u64,
    /// The only machine-dependent field.
    pub wall_time_s: f64,
    /// Where the vehicle flew, a point per metre; left out of runs.jsonl.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trajectory_m: Vec<[f32; 2]>,
}

impl RunRecord {
    pub fn new(spec: &RunSpec, result: &MissionResult) -> Self {
        Self {
            key: spec.key.clone(),
            mission: spec.mission.clone(),
            world: spec.world.clone(),
            seed: spec.seed,
            start: spec.start,
            start_xy_m: spec.start_xy_m,
            planner: spec.planner.clone(),
            world_size_m: spec.world_size_m,
            landmark_sets: spec.landmark_sets,
            success: result.success,
            mean_cr: result.mean_cr,
            time_s: result.tasks.iter().map(|t| t.sim_time_s).sum(),
            travelled_m: result.travelled_m,
            explored_m2: result.explored_m2,
            tasks: result
                .tasks
                .iter()
                .map(|t| TaskRecord {
                    text: t.text.clone(),
                    success: t.success,
                    reason: t.reason.clone(),
                    cr: t.cr,
                    optimal_m: t.optimal_m,
                    started_at_goal: t.started_at_goal,
                    travelled_m: t.travelled_m,
                    sim_time_s: t.sim_time_s,
                    signal: t.signal.clone(),
                })
                .collect(),
            deadline_misses: result.deadlines.total_misses(),
            wall_time_s: result.wall_time_s,
            trajectory_m: result.trajectory_m.clone(),
        }
    }

    /// The record without what makes runs.jsonl heavy or machine-dependent to compare.
    pub fn summary(&self) -> Self {
        Self {
            trajectory_m: Vec::new(),
            ..self.clone()
        }
    }
}
