//! Simulated GPS: white noise, a slowly wandering bias, dropouts and gross outliers.
//!
//! Positions are in the world frame (x east, y north, z up, metres): the simulator's GPS
//! reports local ENU coordinates rather than latitude and longitude. Time comes from the
//! caller's timestamps (u64 ns); the bias walk uses the time between consecutive calls.

use crate::config::GpsNoiseConfig;
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::SimError;

/// One position fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsFix {
    pub t_ns: u64,
    pub position_in_world: DVec3,
    /// The noise the receiver claims (the configured sigmas), for the estimator's weights.
    pub horizontal_sigma_m: f64,
    pub vertical_sigma_m: f64,
    /// Ground truth for evaluation only: this fix is a gross outlier. An estimator must not
    /// read it.
    pub is_outlier: bool,
}

/// Deterministic GPS for one seed.
#[derive(Debug, Clone)]
pub struct GpsSensor {
    config: GpsNoiseConfig,
    rng: ChaCha8Rng,
    bias: DVec3,
    last_t_ns: Option<u64>,
    next_due_ns: Option<u64>,
    period_ns: u64,
    dropouts: u64,
    outliers: u64,
}

impl GpsSensor {
    pub fn new(config: &GpsNoiseConfig, seed: u64) -> Result<Self, SimError> {
        if !(config.rate_hz.is_finite() && config.rate_hz > 0.0) {
            return Err(SimError::Config(format!(
                "gps.rate_hz must be > 0, got {}",
                config.rate_hz
            )));
        }
        Ok(Self {
            config: config.clone(),
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x6e55_0001),
            bias: DVec3::ZERO,
            last_t_ns: None,
            next_due_ns: None,
            period_ns: (1e9 / config.rate_hz).round() as u64,
            dropouts: 0,
            outliers: 0,
        })
    }

    /// Time between fixes at the configured rate.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// How many fixes were dropped and how many were outliers so far.
    pub fn counts(&self) -> (u64, u64) {
        (self.dropouts, self.outliers)
    }

    /// A fix when one is due at the configured rate (the first call is always due), else `None`.
    /// A due fix may still be a dropout (`None`).
    pub fn poll(&mut self, t_ns: u64, truth_in_world: DVec3) -> Option<GpsFix> {
        if self.next_due_ns.is_some_and(|due| t_ns < due) {
            return None;
        }
        // Releases stay on the rate grid even when polled late.
        let due = self.next_due_ns.unwrap_or(t_ns);
        let late_periods = (t_ns - due) / self.period_ns;
        self.next_due_ns = Some(due + (late_periods + 1) * self.period_ns);
        self.measure(t_ns, truth_in_world)
    }

    /// A fix of `truth_in_world` at `t_ns` regardless of rate; `None` when it drops out.
    pub fn measure(&mut self, t_ns: u64, truth_in_world: DVec3) -> Option<GpsFix> {
        let dt_s = self
            .last_t_ns
            .map_or(0.0, |last| t_ns.saturating_sub(last) as f64 * 1e-9);
        self.last_t_ns = Some(t_ns);
        let c = self.config.clone();
        let walk = c.bias_walk_m_per_sqrt_s * dt_s.sqrt();
        let step = self.normal3() * walk;
        self.bias += step;
        if self.rng.random_bool(c.dropout_probability) {
            self.dropouts += 1;
            return None;
        }
        let is_outlier = self.rng.random_bool(c.outlier_probability);
        let sigma = if is_outlier {
            self.outliers += 1;
            DVec3::splat(c.outlier_sigma_m)
        } else {
            DVec3::new(
                c.horizontal_sigma_m,
                c.horizontal_sigma_m,
                c.vertical_sigma_m,
            )
        };
        let noise = self.normal3() * sigma;
        Some(GpsFix {
            t_ns,
            position_in_world: truth_in_world + DVec3::from_array(c.bias_m) + self.bias + noise,
            horizontal_sigma_m: c.horizontal_sigma_m,
            vertical_sigma_m: c.vertical_sigma_m,
            is_outlier,
        })
    }

    fn normal3(&mut self) -> DVec3 {
        let mut n = || -> f64 { StandardNormal.sample(&mut self.rng) };
        DVec3::new(n(), n(), n())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn fixes(config: &GpsNoiseConfig, seed: u64, n: u64) -> Vec<Option<GpsFix>> {
        let mut gps = GpsSensor::new(config, seed).unwrap();
        (0..n)
            .map(|k| gps.measure(k * 200_000_000, DVec3::new(10.0, 20.0, 40.0)))
            .collect()
    }

    #[test]
    fn noise_matches_the_configured_sigmas() {
        let config = GpsNoiseConfig {
            bias_walk_m_per_sqrt_s: 0.0,
            ..GpsNoiseConfig::default()
        };
        let all: Vec<GpsFix> = fixes(&config, 1, 4000).into_iter().flatten().collect();
        assert_eq!(all.len(), 4000);
        let var = |f: fn(&GpsFix) -> f64| {
            all.iter().map(|x| f(x).powi(2)).sum::<f64>() / all.len() as f64
        };
        let sx = var(|f| f.position_in_world.x - 10.0).sqrt();
        let sz = var(|f| f.position_in_world.z - 40.0).sqrt();
        assert!((sx - 1.5).abs() < 0.1, "{sx}");
        assert!((sz - 3.0).abs() < 0.2, "{sz}");
    }

    #[test]
    fn seeded_dropouts_and_outliers() {
        let config = GpsNoiseConfig {
            dropout_probability: 0.1,
            outlier_probability: 0.05,
            ..GpsNoiseConfig::default()
        };
        let a = fixes(&config, 9, 2000);
        assert_eq!(a, fixes(&config, 9, 2000));
        assert_ne!(a, fixes(&config, 10, 2000));
        let dropped = a.iter().filter(|f| f.is_none()).count();
        let outliers = a.iter().flatten().filter(|f| f.is_outlier).count();
        assert!((150..250).contains(&dropped), "{dropped}");
        assert!((50..130).contains(&outliers), "{outliers}");
    }

    #[test]
    fn bias_walks_with_time_from_the_timestamps() {
        let config = GpsNoiseConfig {
            horizontal_sigma_m: 0.0,
            vertical_sigma_m: 0.0,
            bias_walk_m_per_sqrt_s: 1.0,
            ..GpsNoiseConfig::default()
        };
        let mut gps = GpsSensor::new(&config, 3).unwrap();
        let truth = DVec3::ZERO;
        let first = gps.measure(0, truth).unwrap();
        assert_eq!(first.position_in_world, DVec3::ZERO); // no time has passed yet
        let same_time = gps.measure(0, truth).unwrap();
        assert_eq!(same_time.position_in_world, DVec3::ZERO);
        let later = gps.measure(100_000_000_000, truth).unwrap();
        assert!(
            later.position_in_world.length() > 0.5,
            "{}",
            later.position_in_world
        );
    }

    #[test]
    fn poll_keeps_the_rate() {
        let mut gps = GpsSensor::new(&GpsNoiseConfig::default(), 0).unwrap();
        let got = (0..100u64)
            .filter(|k| gps.poll(k * 10_000_000, DVec3::ZERO).is_some())
            .count();
        assert_eq!(got, 5); // 1 s at 5 Hz
        assert_eq!(gps.period_ns(), 200_000_000);
    }
}
