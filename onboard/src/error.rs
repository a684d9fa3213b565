/// Every failure of `halo-onboard`: the algorithms' own, and the task graph's.
#[derive(Debug, thiserror::Error)]
pub enum OnboardError {
    /// A part of `halo-tasks` (a model, the geometry pipeline, the link, a replay) failed.
    #[error(transparent)]
    Tasks(#[from] halo_tasks::Error),
    /// The task graph could not be built or run.
    #[error(transparent)]
    Runtime(#[from] halo_runtime::RuntimeError),
    /// The ROS 2 node could not join the graph (`ros2.KEY` names the setting involved).
    #[error("ROS 2: {0}")]
    Ros2(String),
}
