//! WGSL compute kernels for the metric-semantic map, each with a CPU twin.
//!
//! The map update is the hot loop (every frame, every pixel, every feature
//! channel), so it runs as four kernels:
//!
//! - `backproject`: depth -> grid cell per pixel + box of touched cells;
//! - `grid_fuse`: per touched cell, pixel count and mean feature, binned per
//!   (patch, cell) pair so feature traffic is per patch, not per pixel;
//! - `ema_update`: running mean of each touched cell's stored feature (f32 or
//!   f16 rows addressed by slot);
//! - `relevancy`: softmax(t * cos) of stored features against a task and
//!   negatives (or plain cosine).
//!
//! Everything goes through [`Kernels`]. The CPU twins in [`cpu`] are the
//! fallback and the test oracle; [`reference`] is the naive per-pixel method.
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod cpu;
mod error;
#[cfg(feature = "gpu")]
pub mod gpu;
mod kernels;
pub mod layout;
pub mod reference;
pub mod shader_source;
mod types;
mod validate;

pub use error::KernelError;
pub use kernels::{Backend, Kernels};
pub use types::*;
