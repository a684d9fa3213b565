//! halo's algorithms, independent of where they run (onboard or in simulation), and the
//! typed configuration every part of halo reads.
//!
//! - [`config`]: one serde schema for the whole system, layered TOML profiles, validation.
//! - [`perception`]: the model traits (text, image, depth/pose) and their tract backends.

pub mod config;
mod error;
pub mod perception;

pub use error::{ConfigError, ConfigProblem, Error};
