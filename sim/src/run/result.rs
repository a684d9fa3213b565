//! What a mission run reports: per task success, competitive ratio, lengths and times.

use serde::Serialize;

/// One task of the mission, as scored.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskResult {
    pub text: String,
    pub goals: Vec<String>,
    pub success: bool,
    /// Why the task ended: "found", "time limit", "exhausted: ...".
    pub reason: String,
    /// Competitive ratio = optimal / travelled length (0 when the task failed).
    pub cr: f64,
    /// max(0, straight-line distance from the task's start to the nearest goal - goal radius).
    pub optimal_m: f64,
    /// The task began within the goal radius of a goal (a later task of a mission can start
    /// where the last one ended): found without leaving, it scores CR 1.
    pub started_at_goal: bool,
    pub travelled_m: f64,
    pub sim_time_s: f64,
    pub start_m: [f64; 2],
    pub end_m: [f64; 2],
    /// Map state when the task ended.
    pub explored_m2: f64,
    /// How well the relevancy pointed at the goal before it was seen, and where the path
    /// went: searching, then approaching.
    pub signal: super::signal::TaskSignal,
}

/// The whole run.
#[derive(Debug, Clone, Serialize)]
pub struct MissionResult {
    pub mission: String,
    pub world: String,
    pub seed: u64,
    pub planner: String,
    pub success: bool,
    pub tasks: Vec<TaskResult>,
    /// Mean CR over tasks (failed tasks count 0).
    pub mean_cr: f64,
    pub travelled_m: f64,
    pub explored_m2: f64,
    /// Feature storage per explored square metre.
    pub feature_bytes_per_m2: f64,
    pub frames_fused: u64,
    /// Frames dropped because perception, geometry or the fuse failed on them, and why the
    /// latest did (the mission goes on without them).
    pub frames_failed: u64,
    pub last_frame_failure: Option<String>,
    pub gps_fixes_rejected: u64,
    /// How far the position the map and the planner used was from the truth.
    pub estimate_error: super::estimate::EstimateErrorReport,
    pub sim_time_s: f64,
    /// Wall-clock seconds the run took (the only machine-dependent number besides the
    /// measured `compute` statistics and budget overruns of the deadline report).
    pub wall_time_s: f64,
    pub realtime_factor: f64,
    pub kernel_backend: String,
    /// The cost model that charged each job's time on the virtual clock (`dev`, `orin`).
    pub cost_profile: String,
    /// Where the vehicle flew, a point per metre (world x, y).
    pub trajectory_m: Vec<[f32; 2]>,
    /// The length of the path the estimate flew (what the map, the planner and a ROS 2
    /// subscriber see; longer than `travelled_m` by the GPS noise).
    pub estimated_path_m: f64,
    /// The route left to fly at the end: the estimate's position, then the waypoints.
    pub route_left_m: f64,
    pub deadlines: halo_runtime::DeadlineReport,
    /// Why the run ended: "mission complete", the time limit, an interrupt, an error.
    pub stop_reason: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flight_log: Option<FlightLog>,
    /// What the MAVLink link did (with `--mavlink`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub link: Option<halo_tasks::link::FlightLinkReport>,
    /// What the learned-geometry pipeline did (`mapping.geometry = "f3dr"`): batches, scale
    /// sources, ICP kept and rejected, GPS priors accepted, rejected and missing.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub geometry: Option<halo_tasks::geometry::GeometryReport>,
    /// The map's grid: what a ROS 2 subscriber's OccupancyGrid must agree with.
    pub map: MapGrid,
    /// What the ROS 2 node did (with `--ros2`): messages, publish cost, tasks taken.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ros2: Option<serde_json::Value>,
}

/// The map's cells: origin (south-west corner) and size.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MapGrid {
    pub origin_m: [f32; 2],
    pub cell_size_m: f32,
    pub width: u32,
    pub height: u32,
}

/// CR as HALO scores it: optimal over travelled, a failed task 0. A task that began within
/// the goal radius (optimal 0) and was found scores 1, however far the vehicle drifted before
/// the oracle looked: a success never scores 0.
pub fn competitive_ratio(
    success: bool,
    started_at_goal: bool,
    optimal_m: f64,
    travelled_m: f64,
) -> f64 {
    if !success {
        0.0
    } else if started_at_goal || travelled_m <= 1e-9 {
        1.0
    } else {
        (optimal_m / travelled_m).min(1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cr_is_optimal_over_travelled() {
        assert_eq!(competitive_ratio(true, false, 50.0, 200.0), 0.25);
        assert_eq!(competitive_ratio(false, false, 50.0, 200.0), 0.0);
        assert_eq!(competitive_ratio(true, false, 0.0, 0.0), 1.0);
    }

    #[test]
    fn a_task_found_where_it_began_scores_one_however_far_the_vehicle_drifted() {
        assert_eq!(competitive_ratio(true, true, 0.0, 0.0), 1.0);
        assert_eq!(competitive_ratio(true, true, 0.0, 3.7), 1.0);
        assert_eq!(competitive_ratio(false, true, 0.0, 3.7), 0.0);
    }
}

/// The flight recorder's MCAP file and what went into it, by topic.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlightLog {
    pub path: String,
    pub messages: std::collections::BTreeMap<String, u64>,
}
