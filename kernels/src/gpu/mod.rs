//! The WGSL kernels through wgpu. Getting a device ([`Gpu::new`]) is separate
//! from doing work: run calls take `&Gpu` plus a [`GpuScratch`] of buffers that
//! are created once and only grow.

mod buffers;
mod context;
mod fuse;
mod relevancy;

pub use buffers::GpuScratch;
pub use context::Gpu;
pub(crate) use fuse::{FuseJob, backproject, ema_update, fuse_frame, grid_fuse};
pub(crate) use relevancy::relevancy;
