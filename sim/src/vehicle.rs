//! A kinematic point at constant altitude that flies a waypoint list under speed and
//! acceleration limits and stays inside the world. Stepped with an explicit dt.

use std::collections::VecDeque;

use glam::{Affine3A, DVec2, DVec3, Vec2};
use halo_tasks::config::VehicleConfig;

use crate::SimError;
use crate::camera::{level_attitude, world_from_body};
use crate::world::Bounds;

/// What the vehicle reports about itself (ground truth; the estimator sees GPS and IMU).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Odometry {
    pub t_ns: u64,
    /// x east, y north, z up (altitude above the take-off ground), metres.
    pub position_in_world: DVec3,
    pub velocity_in_world: DVec3,
    /// Heading of body x, counter-clockwise from east.
    pub yaw_rad: f64,
    pub distance_travelled_m: f64,
    pub waypoints_left: usize,
}

#[derive(Debug, Clone)]
pub struct Vehicle {
    config: VehicleConfig,
    bounds: Bounds,
    position: DVec2,
    velocity: DVec2,
    yaw_rad: f64,
    t_ns: u64,
    distance_m: f64,
    /// In the frame the autopilot navigates by (its own estimate), like the waypoints.
    waypoints: VecDeque<DVec2>,
    /// True position minus the autopilot's estimate: waypoints are flown, and reached, where
    /// the estimate says, as an autopilot flies by its EKF.
    estimate_error: DVec2,
}

impl Vehicle {
    /// A vehicle hovering at `start_xy` (clamped into `bounds`) at the configured altitude,
    /// heading north so that the top of nadir images is north.
    pub fn new(
        config: &VehicleConfig,
        bounds: Bounds,
        start_xy: Vec2,
        t_ns: u64,
    ) -> Result<Self, SimError> {
        for (name, v) in [
            ("altitude_m", config.altitude_m),
            ("max_speed_mps", config.max_speed_mps),
            ("max_accel_mps2", config.max_accel_mps2),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SimError::Config(format!(
                    "vehicle.{name} must be > 0, got {v}"
                )));
            }
        }
        Ok(Self {
            config: config.clone(),
            bounds,
            position: bounds.clamp(start_xy).as_dvec2(),
            velocity: DVec2::ZERO,
            yaw_rad: std::f64::consts::FRAC_PI_2,
            t_ns,
            distance_m: 0.0,
            waypoints: VecDeque::new(),
            estimate_error: DVec2::ZERO,
        })
    }

    /// Replaces the route; waypoints outside the world are moved to its edge.
    pub fn set_waypoints(&mut self, waypoints_xy: &[Vec2]) {
        self.waypoints = waypoints_xy
            .iter()
            .map(|w| self.bounds.clamp(*w).as_dvec2())
            .collect();
    }

    pub fn push_waypoint(&mut self, waypoint_xy: Vec2) {
        self.waypoints
            .push_back(self.bounds.clamp(waypoint_xy).as_dvec2());
    }

    /// The autopilot's estimate is `true position - error` from now on.
    pub fn set_estimate_error(&mut self, error_xy: DVec2) {
        self.estimate_error = error_xy;
    }

    /// True once every waypoint has been reached.
    pub fn route_done(&self) -> bool {
        self.waypoints.is_empty()
    }

    pub fn set_yaw(&mut self, yaw_rad: f64) {
        self.yaw_rad = yaw_rad;
    }

    /// Advances by `dt_ns`: waypoints inside the arrival radius are dropped; the velocity turns
    /// toward the next one, limited by the acceleration, and brakes to stop at the last one.
    pub fn step(&mut self, dt_ns: u64) {
        let dt = dt_ns as f64 * 1e-9;
        self.t_ns += dt_ns;
        let believed = self.position - self.estimate_error;
        while let Some(w) = self.waypoints.front() {
            if w.distance(believed) <= self.config.arrival_radius_m {
                self.waypoints.pop_front();
            } else {
                break;
            }
        }
        let (vmax, amax) = (self.config.max_speed_mps, self.config.max_accel_mps2);
        let wanted = match self.waypoints.front() {
            Some(w) => {
                let to = *w - believed;
                let dist = to.length();
                let speed = if self.waypoints.len() == 1 {
                    vmax.min((2.0 * amax * dist).sqrt())
                } else {
                    vmax
                };
                to / dist * speed
            }
            None => DVec2::ZERO,
        };
        let change = wanted - self.velocity;
        let limit = amax * dt;
        self.velocity += if change.length() > limit {
            change.normalize() * limit
        } else {
            change
        };
        self.velocity = self.velocity.clamp_length_max(vmax);
        let next = self.position + self.velocity * dt;
        let lo = self.bounds.min.as_dvec2();
        let hi = self.bounds.max.as_dvec2();
        let clamped = next.clamp(lo, hi);
        if clamped.x != next.x {
            self.velocity.x = 0.0;
        }
        if clamped.y != next.y {
            self.velocity.y = 0.0;
        }
        self.distance_m += clamped.distance(self.position);
        self.position = clamped;
    }

    pub fn odometry(&self) -> Odometry {
        Odometry {
            t_ns: self.t_ns,
            position_in_world: self.position.extend(self.config.altitude_m),
            velocity_in_world: self.velocity.extend(0.0),
            yaw_rad: self.yaw_rad,
            distance_travelled_m: self.distance_m,
            waypoints_left: self.waypoints.len(),
        }
    }

    /// True pose of the body (level flight).
    pub fn world_from_body(&self) -> Affine3A {
        world_from_body(
            self.position.extend(self.config.altitude_m).as_vec3(),
            level_attitude(self.yaw_rad as f32),
        )
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn bounds() -> Bounds {
        Bounds {
            min: Vec2::ZERO,
            max: Vec2::splat(100.0),
        }
    }

    #[test]
    fn flies_the_route_within_the_speed_limit() {
        let mut v = Vehicle::new(
            &VehicleConfig::default(),
            bounds(),
            Vec2::new(10.0, 10.0),
            0,
        )
        .unwrap();
        v.set_waypoints(&[Vec2::new(30.0, 10.0), Vec2::new(30.0, 40.0)]);
        let mut fastest = 0.0f64;
        for _ in 0..10_000 {
            v.step(20_000_000);
            fastest = fastest.max(v.odometry().velocity_in_world.length());
            if v.route_done() {
                break;
            }
        }
        let odo = v.odometry();
        assert!(v.route_done());
        assert!(fastest <= 2.0 + 1e-9, "{fastest}");
        assert!(
            odo.position_in_world
                .truncate()
                .distance(DVec2::new(30.0, 40.0))
                <= 1.0
        );
        assert!(
            (odo.distance_travelled_m - 49.0).abs() < 3.0,
            "{}",
            odo.distance_travelled_m
        );
        assert_eq!(odo.position_in_world.z, 40.0);
        // 50 m at 2 m/s is at least 25 s.
        assert!(odo.t_ns >= 25_000_000_000);
    }

    #[test]
    fn stays_inside_the_world() {
        let mut v = Vehicle::new(
            &VehicleConfig::default(),
            bounds(),
            Vec2::new(-50.0, 50.0),
            0,
        )
        .unwrap();
        assert_eq!(v.odometry().position_in_world.x, 0.0);
        v.set_waypoints(&[Vec2::new(500.0, 50.0)]);
        for _ in 0..5000 {
            v.step(50_000_000);
            let p = v.odometry().position_in_world;
            assert!(p.x >= 0.0 && p.x <= 100.0);
        }
        assert!(v.odometry().position_in_world.x > 98.0);
    }

    #[test]
    fn deterministic_under_the_same_steps() {
        let run = || {
            let mut v =
                Vehicle::new(&VehicleConfig::default(), bounds(), Vec2::new(5.0, 5.0), 0).unwrap();
            v.set_waypoints(&[Vec2::new(50.0, 70.0)]);
            for _ in 0..1000 {
                v.step(33_333_333);
            }
            v.odometry()
        };
        assert_eq!(run(), run());
    }
}
