//! Metric 3-D geometry from one camera and GPS: F3DR batches become submaps in an SE(3) pose
//! graph with GPS priors, F3DR and colored-ICP between-factors and loop closures.
//!
//! - [`Batcher`]: HALO's batching (10 frames, then 3 new + 3 overlapping).
//! - [`ScaleEstimator`]: metric scale per batch from GPS baselines and overlap depth.
//! - [`cloud`], [`icp`]: coloured clouds, normals, colour gradients, colored ICP and its gate.
//! - [`PoseGraph`], [`GpsGate`]: the submap graph (factrs, Levenberg-Marquardt) and the
//!   chi-square gate on GPS priors.
//! - [`Reconstructor`]: the incremental pipeline from gated frames to metric frames.

mod batcher;
pub mod cloud;
mod factrs_glue;
mod frames;
mod gps_gate;
mod guarded_solver;
pub mod icp;
mod loop_closure;
mod pose_graph;
mod pose_graph_params;
#[cfg(test)]
mod pose_graph_tests;
mod reconstructor;
mod report;
mod scale;

pub use batcher::{Batch, Batcher};
pub use frames::{GeometryFrame, MetricFrame, point_in_camera};
pub use gps_gate::{GpsCounts, GpsDecision, GpsFix, GpsGate, GpsGateParams};
pub use loop_closure::{Keyframe, LoopCloser};
pub use pose_graph::{
    BetweenKind, NodeId, PoseGraph, PoseGraphParams, Sigmas6, SolveReport, Termination,
};
pub use reconstructor::Reconstructor;
pub use report::GeometryReport;
pub use scale::{ScaleEstimator, ScaleSource, gps_scale, median_depth_ratio};
