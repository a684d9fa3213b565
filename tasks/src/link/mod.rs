//! The flight link's safety side: WGS84 <-> local ENU, QGroundControl plans, the safe
//! waypoint graph and the geofence guard that every outgoing position passes; and the
//! MAVLink 2 conversation with the autopilot (heartbeat, mission upload, hops, failsafe).

pub mod autopilot;
pub mod driver;
pub mod export;
pub mod fence;
pub mod flight;
pub mod geodesy;
pub mod graph;
pub mod health;
pub mod plan;
pub mod upload;

pub use autopilot::{AutopilotLink, Hop, LinkEvent, LinkSettings, LinkStats, ReportedPosition};
pub use driver::LinkDriver;
pub use fence::{Admitted, Fence, Guard, GuardCounts, Polygon, Violation};
pub use flight::{FlightLink, FlightLinkReport, signer_from_config};
pub use geodesy::{Enu, Geodetic, LocalFrame};
pub use graph::{GraphRules, Node, WaypointGraph};
pub use halo_wire as wire;
pub use halo_wire::SigningKey;
pub use health::{HealthEvent, LinkHealth, LinkState};
pub use plan::{Plan, PlanWaypoint};
pub use upload::{MissionUpload, UploadSend, UploadStep};

#[cfg(test)]
mod autopilot_tests;
#[cfg(test)]
mod tests;
