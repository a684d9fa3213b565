//! halo's laptop simulator: seeded procedural worlds, a nadir camera that ray-casts depth,
//! class and colour, GPS and IMU with noise, a kinematic vehicle, and a simulated dense image
//! encoder built on the real text encoder.
//!
//! Frames: world x east, y north, z up, metres (see [`world`]); body FLU; camera x right,
//! y down, z forward (see [`camera`]). Time: u64 nanoseconds on the caller's (virtual) clock;
//! nothing here reads a clock.

pub mod camera;
pub mod config;
mod conversions;
mod error;
pub mod experiment;
pub mod export;
pub mod f3dr;
mod figure;
pub mod gps;
pub mod image_encoder;
pub mod imu;
pub mod missions;
pub mod recon;
pub mod run;
pub mod vehicle;
pub mod world;

pub use camera::{Frame, Intrinsics, NadirCamera};
pub use error::SimError;
pub use gps::{GpsFix, GpsSensor};
pub use image_encoder::SimImageEncoder;
pub use imu::{Imu, ImuSample};
pub use vehicle::{Odometry, Vehicle};
pub use world::{Bounds, ClassId, Instance, World, WorldKind};
