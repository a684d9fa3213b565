//! Simulated IMU attitude: the true attitude rotated by a small random rotation.

use crate::config::ImuNoiseConfig;
use glam::{Quat, Vec3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// One attitude measurement: `world_from_body` rotation (FLU body, ENU world).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    pub t_ns: u64,
    pub world_from_body: Quat,
}

/// Deterministic attitude sensor for one seed.
#[derive(Debug, Clone)]
pub struct Imu {
    sigma_rad: f32,
    velocity_sigma_mps: f64,
    rng: ChaCha8Rng,
}

impl Imu {
    pub fn new(config: &ImuNoiseConfig, seed: u64) -> Self {
        Self {
            sigma_rad: config.attitude_sigma_deg.to_radians() as f32,
            velocity_sigma_mps: config.velocity_sigma_mps,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x1a0_0002),
        }
    }

    /// The autopilot's velocity estimate: the true velocity with `velocity_sigma_mps` of
    /// noise per axis.
    pub fn velocity(&mut self, true_velocity: glam::DVec3) -> glam::DVec3 {
        let mut n = || -> f64 { StandardNormal.sample(&mut self.rng) };
        true_velocity + glam::DVec3::new(n(), n(), n()) * self.velocity_sigma_mps
    }

    /// The true attitude seen through noise: an extra rotation in the body frame whose
    /// rotation vector has `attitude_sigma_deg` per axis.
    pub fn measure(&mut self, t_ns: u64, true_world_from_body: Quat) -> ImuSample {
        let mut n = || -> f32 { StandardNormal.sample(&mut self.rng) };
        let error = Vec3::new(n(), n(), n()) * self.sigma_rad;
        ImuSample {
            t_ns,
            world_from_body: (true_world_from_body * Quat::from_scaled_axis(error)).normalize(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attitude_error_is_small_and_seeded() {
        let truth = Quat::from_rotation_z(0.7);
        let mut imu = Imu::new(&ImuNoiseConfig::default(), 5);
        let mut again = Imu::new(&ImuNoiseConfig::default(), 5);
        let mut worst = 0.0f32;
        for k in 0..500 {
            let s = imu.measure(k, truth);
            assert_eq!(s, again.measure(k, truth));
            worst = worst.max(s.world_from_body.angle_between(truth).to_degrees());
        }
        assert!(worst > 0.05 && worst < 1.0, "{worst}");
    }
}
