/// Every failure of `halo-runtime`.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error("task {task}: {field}: {message}")]
    BadSpec {
        task: String,
        field: &'static str,
        message: String,
    },
    #[error("task graph: {0}")]
    Graph(String),
    #[error("spawning worker for task {task}: {source}")]
    Spawn {
        task: String,
        #[source]
        source: std::io::Error,
    },
}
