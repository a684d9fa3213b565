//! CPU twins: one per shader, same stem, shaped like the shader (workgroup and
//! invocation loops) so they read side by side. They are the fallback when no
//! GPU is present and the oracle the GPU is tested against.

pub mod backproject;
pub mod ema_update;
pub mod grid_fuse;
pub mod relevancy;
