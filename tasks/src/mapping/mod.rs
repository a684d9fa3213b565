//! The metric-semantic map: known/unknown grid, tiled feature grid, relevancy grid and
//! incrementally maintained frontier clusters.

mod features;
pub mod frontiers;
mod map;
mod relevance;
mod view;

pub use features::FeatureTiles;
pub use frontiers::{FrontierCluster, FrontierMap, FrontierParams, KnownCells};
pub use map::{MapUpdate, SemanticMap};
pub use relevance::RelevancyGrid;
pub use view::{FrameView, MIN_CONFIDENCE, fov_confidence};
