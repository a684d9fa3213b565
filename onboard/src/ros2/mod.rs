//! halo as a node of a ROS 2 graph, through ros2-client over RustDDS (pure Rust: no ROS
//! installation, no C library). The node publishes the mission (maps, pose and TF, route,
//! trajectory, markers, events) and takes tasks from a `std_msgs/String` topic; the `ros2`
//! task of the mission graph drives it (ARCHITECTURE.md lists topics, types and QoS).

mod camera;
mod convert;
mod events;
mod msgs;
mod node;

pub use camera::{CameraCounts, RosCamera, raw_to_rgb};
pub use events::Event;
pub use msgs::{
    Clock, CompressedImage, Header, Image, NavSatFix, NavSatStatus, OccupancyGrid, RosMessage,
    StringMsg, Time,
};
pub use node::{BridgeCounts, RosNode, TimeBase};
