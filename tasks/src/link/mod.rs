//! The flight link's safety side: WGS84 <-> local ENU, QGroundControl plans, the safe
//! waypoint graph and the geofence guard that every outgoing position passes; and the
//! MAVLink 2 conversation with the autopilot (heartbeat, mission upload, hops, failsafe).

#[cfg(feature = "autopilot")]
pub mod autopilot;
#[cfg(feature = "autopilot")]
pub mod driver;
pub mod export;
pub mod fence;
#[cfg(feature = "autopilot")]
pub mod flight;
pub mod geodesy;
pub mod graph;
#[cfg(feature = "autopilot")]
pub mod health;
#[cfg(feature = "autopilot")]
mod io_thread;
pub mod plan;
#[cfg(feature = "autopilot")]
pub mod pose_history;
#[cfg(feature = "autopilot")]
pub mod upload;

#[cfg(feature = "autopilot")]
pub use autopilot::{AutopilotLink, Hop, LinkEvent, LinkSettings, LinkStats, ReportedPosition};
#[cfg(feature = "autopilot")]
pub use driver::LinkDriver;
pub use fence::{Admitted, Fence, Guard, GuardCounts, Polygon, VehicleHold, Violation};
#[cfg(feature = "autopilot")]
pub use flight::{FlightLink, FlightLinkReport, HoldCounts, signer_from_config};
pub use geodesy::{Enu, Geodetic, LocalFrame};
pub use graph::{GraphRules, Node, WaypointGraph};
#[cfg(feature = "autopilot")]
pub use halo_wire as wire;
#[cfg(feature = "autopilot")]
pub use halo_wire::SigningKey;
#[cfg(feature = "autopilot")]
pub use health::{HealthEvent, LinkHealth, LinkState};
pub use plan::{Plan, PlanWaypoint};
#[cfg(feature = "autopilot")]
pub use pose_history::{Attitude, PoseAt, PoseHistory};
#[cfg(feature = "autopilot")]
pub use upload::{MissionUpload, UploadSend, UploadStep};

#[cfg(all(test, feature = "autopilot"))]
mod autopilot_tests;
#[cfg(test)]
mod tests;
