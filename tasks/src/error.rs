use std::fmt;
use std::path::PathBuf;

/// Every failure of `halo-tasks`, one variant per concern.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A model file is missing, unreadable or not what it should be.
    #[error("model {path}: {reason}")]
    Model { path: PathBuf, reason: String },
    /// A model loaded but running it failed.
    #[error("inference in {model}: {reason}")]
    Inference { model: String, reason: String },
    /// A map kernel rejected its input or failed on every backend.
    #[error("map kernel: {0}")]
    Kernel(#[from] halo_kernels::KernelError),
    /// The planner was given something it cannot plan over.
    #[error("planner: {0}")]
    Planner(String),
    /// The flight link's plan, fence or waypoint graph cannot be used.
    #[error("flight link: {0}")]
    Link(String),
    /// Reconstruction input or solver trouble (empty clouds, NaN points, a failed solve).
    #[error("geometry: {0}")]
    Geometry(String),
    #[error(transparent)]
    Wire(#[from] halo_wire::WireError),
    #[error(transparent)]
    Runtime(#[from] halo_runtime::RuntimeError),
    /// A replayed sequence (`halo fly --replay`) is missing, malformed or unreadable.
    #[error("replay: {0}")]
    Replay(String),
    #[error("flight recorder {path}: {reason}")]
    Record { path: PathBuf, reason: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// One problem found in a config file: where, and what was expected.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigProblem {
    /// The file that set the value, or `<defaults>`.
    pub file: String,
    /// Dotted key path, e.g. `planner.region_size_m`.
    pub key: String,
    pub message: String,
}

impl fmt::Display for ConfigProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() {
            write!(f, "{}: {}", self.file, self.message)
        } else {
            write!(f, "{}: {}: {}", self.file, self.key, self.message)
        }
    }
}

/// All problems found while loading a config; nothing starts while there is one.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    pub problems: Vec<ConfigProblem>,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, problem) in self.problems.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{problem}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ConfigError {}
