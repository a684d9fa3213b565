//! The experiments' baselines (paper Table II), each behind the same [`Planner`] trait as
//! HALO's planner so they share the map, runtime and termination.
//!
//! [`Planner`]: super::Planner

mod coverage;
mod frontier;
mod fuel;
mod fuel_simple;
mod vlfm;
mod vlfm_simple;
mod vlfm_value;

pub use coverage::{CoveragePlanner, sweep};
pub use frontier::{FrontierPlanner, nearest};
pub use fuel::{FuelParams, FuelPlanner};
pub use fuel_simple::FuelSimplePlanner;
pub use vlfm::{VlfmParams, VlfmPlanner};
pub use vlfm_simple::{VlfmSimplePlanner, frontier_score};
pub use vlfm_value::{ValueMap, image_score};

#[cfg(test)]
mod tests;
