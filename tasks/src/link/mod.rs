//! The flight link's safety side: WGS84 <-> local ENU, QGroundControl plans, the safe
//! waypoint graph and the geofence guard that every outgoing position passes.

pub mod export;
pub mod fence;
pub mod geodesy;
pub mod graph;
pub mod health;
pub mod plan;
pub mod signing_key;
pub mod upload;

pub use fence::{Admitted, Fence, Guard, GuardCounts, Polygon, Violation};
pub use geodesy::{Enu, Geodetic, LocalFrame};
pub use graph::{GraphRules, Node, WaypointGraph};
pub use health::{HealthEvent, LinkHealth, LinkState};
pub use plan::{Plan, PlanWaypoint};
pub use signing_key::SigningKey;
pub use upload::{MissionUpload, UploadSend, UploadStep};

#[cfg(test)]
mod tests;
