//! `--ros2`: the ROS 2 node, when this binary has the `ros2` feature.

use halo_onboard::{Bridge, Platform};
use halo_tasks::config::Ros2Config;

/// Which clock stamps the node's messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stamps {
    /// The virtual clock, published on /clock.
    Simulated,
    /// Unix time: the runtime clock from now.
    Wall,
}

#[cfg(feature = "ros2")]
pub fn open<P: Platform>(
    config: &Ros2Config,
    stamps: Stamps,
) -> anyhow::Result<Box<dyn Bridge<P>>> {
    use halo_onboard::ros2::{RosNode, TimeBase};
    let time = match stamps {
        Stamps::Simulated => TimeBase::Simulated,
        Stamps::Wall => TimeBase::Unix {
            epoch_ns: halo_runtime::unix_time_us() * 1000,
        },
    };
    Ok(Box::new(RosNode::open(config, time)?))
}

/// The camera and fixes from the graph (`halo fly --ros2-camera`).
#[cfg(feature = "ros2")]
pub fn camera(config: &Ros2Config) -> anyhow::Result<Box<dyn halo_onboard::flight::ImageSource>> {
    let camera = halo_onboard::ros2::RosCamera::open(config)?;
    eprintln!(
        "camera: ROS 2 topic {} ({}), fixes from {}",
        config.camera.image,
        if config.camera.compressed {
            "sensor_msgs/CompressedImage"
        } else {
            "sensor_msgs/Image"
        },
        if config.camera.fix.is_empty() {
            "nowhere"
        } else {
            &config.camera.fix
        }
    );
    Ok(Box::new(camera))
}

#[cfg(not(feature = "ros2"))]
pub fn camera(_config: &Ros2Config) -> anyhow::Result<Box<dyn halo_onboard::flight::ImageSource>> {
    anyhow::bail!(NOT_BUILT)
}

#[cfg(not(feature = "ros2"))]
const NOT_BUILT: &str = "--ros2: this halo was built without ROS 2; build it with `cargo build --release --features ros2`";

#[cfg(not(feature = "ros2"))]
pub fn open<P: Platform>(
    _config: &Ros2Config,
    _stamps: Stamps,
) -> anyhow::Result<Box<dyn Bridge<P>>> {
    anyhow::bail!(NOT_BUILT)
}
