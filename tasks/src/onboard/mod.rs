//! `halo fly`: the onboard task graph on the real clock, fed by an [`ImageSource`], mapping
//! with the learned geometry and flying through the MAVLink link.

mod graph;
mod reconstruct;
mod record;
mod replay;
mod run;
mod state;

pub use record::LogSummary;
pub use replay::{GPS_CSV, IMAGES_CSV, ImageSource, ReplaySource, ReplayWriter, SourceFrame};
pub use run::{FlightOptions, FlightReport, run_flight};
pub use state::{FlightTaskResult, FrameCounts, nadir_world_from_camera};
