use std::path::PathBuf;

/// Every failure of `halo-sim`.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A world name that no generator knows.
    #[error("unknown world {name:?}: expected one of {expected:?}")]
    UnknownWorld {
        name: String,
        expected: &'static [&'static str],
    },
    /// A class name that the class table does not hold.
    #[error("unknown surface class {0:?}")]
    UnknownClass(String),
    /// A generator could not place something it must place (a bug or an impossible seed).
    #[error("world generation ({world}, seed {seed}): {reason}")]
    Generation {
        world: &'static str,
        seed: u64,
        reason: String,
    },
    /// A configuration value the simulator cannot work with.
    #[error("sim config: {0}")]
    Config(String),
    /// The reconstruction experiment cannot go on (nothing reconstructed, alignment failed).
    #[error("recon: {0}")]
    Recon(String),
    /// Buffers or images whose sizes do not match.
    #[error("size mismatch: {0}")]
    Size(String),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("figure {path}: {reason}")]
    Figure { path: PathBuf, reason: String },
    #[error("{path}: {source}")]
    Image {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    #[error("{path}: {source}")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    /// A map kernel failed.
    #[error(transparent)]
    Kernel(#[from] halo_kernels::KernelError),
    /// The task graph could not be built.
    #[error(transparent)]
    Runtime(#[from] halo_runtime::RuntimeError),
    /// A part of `halo-tasks` (a model, the geometry pipeline) failed.
    #[error(transparent)]
    Tasks(#[from] halo_tasks::Error),
}
