use serde::{Deserialize, Serialize};

use super::check::{Checker, Validate};

/// How a task is judged complete.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TerminationKind {
    /// Simulation: within the goal radius of a true instance of a goal class.
    Oracle,
    /// A cell in view above a relevancy threshold for N consecutive frames.
    Relevancy,
    /// An operator's command.
    Operator,
}

/// One task of a mission: the words the drone is given, and (in simulation) what counts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskConfig {
    pub text: String,
    /// Goal classes of the world that satisfy the task (oracle termination, scoring).
    #[serde(default)]
    pub goals: Vec<String>,
}

/// The mission: tasks revealed one at a time, and when each ends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MissionConfig {
    pub tasks: Vec<TaskConfig>,
    pub termination: TerminationKind,
    /// Horizontal distance to a goal instance that completes a task (HALO's simulator: 30 m).
    pub goal_radius_m: f64,
    pub relevancy_threshold: f64,
    pub relevancy_frames: u32,
    /// A mission still running after this much (simulated) time ends unsuccessfully.
    pub time_limit_s: f64,
}

impl Default for MissionConfig {
    fn default() -> Self {
        Self {
            tasks: vec![TaskConfig {
                text: "find a blue car".to_owned(),
                goals: vec!["blue_car".to_owned()],
            }],
            termination: TerminationKind::Oracle,
            goal_radius_m: 30.0,
            relevancy_threshold: 0.8,
            relevancy_frames: 3,
            time_limit_s: 1800.0,
        }
    }
}

impl Validate for MissionConfig {
    fn validate(&self, check: &mut Checker) {
        if self.tasks.is_empty() {
            check.fail("tasks", "expected at least one task, got none");
        }
        for (i, task) in self.tasks.iter().enumerate() {
            if task.text.trim().is_empty() {
                check.fail(
                    &format!("tasks[{i}].text"),
                    "expected words, got an empty string",
                );
            }
            if self.termination == TerminationKind::Oracle && task.goals.is_empty() {
                check.fail(
                    &format!("tasks[{i}].goals"),
                    "expected at least one goal class for oracle termination, got none",
                );
            }
        }
        check.positive("goal_radius_m", self.goal_radius_m, "metres");
        check.within(
            "relevancy_threshold",
            self.relevancy_threshold,
            0.0,
            1.0,
            "a relevancy",
        );
        check.at_least_one(
            "relevancy_frames",
            u64::from(self.relevancy_frames),
            "frames",
        );
        check.positive("time_limit_s", self.time_limit_s, "seconds");
    }
}
