//! The simulator's schema, the `[sim]` section of a halo config: which world, its seed, and
//! how the sensors and the simulated networks err. halo-tasks carries the section unparsed
//! (nothing that flies reads it); [`SimSetup`] parses and checks it beside halo's own.

mod f3dr;
mod setup;

use halo_tasks::config::{Checker, Validate};
use serde::{Deserialize, Serialize};

pub use f3dr::{SimConfidenceSource, SimF3drConfig};
pub use setup::SimSetup;

/// The simulator: which world, its seed, and how the sensors err.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// `polycity` or `forest`.
    pub world: String,
    /// The world's side, metres; `None` = the paper's (PolyCity 280, Forest 250). Its
    /// landmarks scale with the area.
    pub world_size_m: Option<f32>,
    /// How many of the paper's landmark sets the world holds (its goals among them); `None` =
    /// one per paper-sized area. Fewer in a large world spread the same goals thinner.
    pub landmark_sets: Option<u32>,
    pub seed: u64,
    /// Where the vehicle starts, in world metres (x east, y north); `None` = the world's default.
    pub start_xy_m: Option<[f64; 2]>,
    /// Where the world's origin is on the globe: [latitude deg, longitude deg, altitude m
    /// above the WGS84 ellipsoid]. The GPS log and `--mavlink` hops are placed from it.
    pub origin_wgs84: [f64; 3],
    pub gps: GpsNoiseConfig,
    pub imu: ImuNoiseConfig,
    pub image_encoder: SimImageEncoderConfig,
    pub f3dr: SimF3drConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            world: "polycity".to_owned(),
            world_size_m: None,
            landmark_sets: None,
            seed: 0,
            start_xy_m: None,
            // Penn Park, Philadelphia (beside GRASP), at ground level.
            origin_wgs84: [39.9496, -75.1862, 10.0],
            gps: GpsNoiseConfig::default(),
            imu: ImuNoiseConfig::default(),
            image_encoder: SimImageEncoderConfig::default(),
            f3dr: SimF3drConfig::default(),
        }
    }
}

pub const WORLDS: [&str; 2] = ["polycity", "forest"];

/// A 2 km PolyCity holds about 51 sets by area; more than that has no room in any world.
pub const MAX_LANDMARK_SETS: u32 = 64;

impl SimConfig {
    /// The side of the world this config flies in.
    pub fn size_m(&self, kind: crate::world::WorldKind) -> f32 {
        self.world_size_m.unwrap_or_else(|| kind.native_size_m())
    }
}

impl Validate for SimConfig {
    fn validate(&self, check: &mut Checker) {
        if !WORLDS.contains(&self.world.as_str()) {
            check.fail(
                "world",
                format!("expected one of {WORLDS:?}, got {:?}", self.world),
            );
        }
        if let Some(size) = self.world_size_m
            && !(crate::world::MIN_SIZE_M..=crate::world::MAX_SIZE_M).contains(&size)
        {
            check.fail(
                "world_size_m",
                format!(
                    "expected {}..={} m, got {size}",
                    crate::world::MIN_SIZE_M,
                    crate::world::MAX_SIZE_M
                ),
            );
        }
        if let Some(sets) = self.landmark_sets
            && !(1..=MAX_LANDMARK_SETS).contains(&sets)
        {
            check.fail(
                "landmark_sets",
                format!("expected 1..={MAX_LANDMARK_SETS}, got {sets}"),
            );
        }
        if let Some([x, y]) = self.start_xy_m
            && !(x.is_finite() && y.is_finite())
        {
            check.fail(
                "start_xy_m",
                format!("expected finite metres, got [{x}, {y}]"),
            );
        }
        let [lat, lon, alt] = self.origin_wgs84;
        if !(lat.abs() <= 89.0 && lon.abs() <= 180.0 && alt.is_finite()) {
            check.fail(
                "origin_wgs84",
                format!(
                    "expected [latitude within +-89 deg, longitude within +-180 deg, finite altitude m], got [{lat}, {lon}, {alt}]"
                ),
            );
        }
        check.section("gps", &self.gps);
        check.section("imu", &self.imu);
        check.section("image_encoder", &self.image_encoder);
        check.section("f3dr", &self.f3dr);
    }
}

/// GPS errors: white noise, a slowly wandering bias, dropouts and gross outliers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GpsNoiseConfig {
    pub rate_hz: f64,
    pub horizontal_sigma_m: f64,
    pub vertical_sigma_m: f64,
    /// Random-walk strength of the bias, metres per sqrt(second).
    pub bias_walk_m_per_sqrt_s: f64,
    /// Probability that a fix is missing.
    pub dropout_probability: f64,
    /// Probability that a fix is a gross outlier.
    pub outlier_probability: f64,
    pub outlier_sigma_m: f64,
    /// A constant offset of every fix (east, north, up), metres: a receiver's multipath
    /// or datum error, which the map and the planner inherit while the scores do not.
    pub bias_m: [f64; 3],
}

impl Default for GpsNoiseConfig {
    fn default() -> Self {
        Self {
            rate_hz: 5.0,
            horizontal_sigma_m: 1.5,
            vertical_sigma_m: 3.0,
            bias_walk_m_per_sqrt_s: 0.02,
            dropout_probability: 0.0,
            outlier_probability: 0.0,
            outlier_sigma_m: 30.0,
            bias_m: [0.0; 3],
        }
    }
}

impl Validate for GpsNoiseConfig {
    fn validate(&self, check: &mut Checker) {
        check.positive("rate_hz", self.rate_hz, "Hz");
        check.non_negative("horizontal_sigma_m", self.horizontal_sigma_m, "metres");
        check.non_negative("vertical_sigma_m", self.vertical_sigma_m, "metres");
        check.non_negative(
            "bias_walk_m_per_sqrt_s",
            self.bias_walk_m_per_sqrt_s,
            "m/sqrt(s)",
        );
        check.within(
            "dropout_probability",
            self.dropout_probability,
            0.0,
            1.0,
            "a probability",
        );
        check.within(
            "outlier_probability",
            self.outlier_probability,
            0.0,
            1.0,
            "a probability",
        );
        check.non_negative("outlier_sigma_m", self.outlier_sigma_m, "metres");
        if !self.bias_m.iter().all(|v| v.is_finite()) {
            check.fail(
                "bias_m",
                format!("expected finite metres, got {:?}", self.bias_m),
            );
        }
    }
}

/// Attitude noise of the IMU.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuNoiseConfig {
    pub attitude_sigma_deg: f64,
    /// Noise of the autopilot's velocity estimate (per axis, per sample), which the pose
    /// estimator dead-reckons with between fixes: PX4's EKF2 reports ~0.1 m/s in steady
    /// flight with GPS.
    pub velocity_sigma_mps: f64,
}

impl Default for ImuNoiseConfig {
    fn default() -> Self {
        Self {
            attitude_sigma_deg: 0.1,
            velocity_sigma_mps: 0.1,
        }
    }
}

impl Validate for ImuNoiseConfig {
    fn validate(&self, check: &mut Checker) {
        check.non_negative("attitude_sigma_deg", self.attitude_sigma_deg, "degrees");
        check.non_negative("velocity_sigma_mps", self.velocity_sigma_mps, "m/s");
    }
}

/// The simulated dense image encoder: caption embeddings pooled over patches, blurred across
/// neighbouring patches and noised, so the planner sees features as imperfect as a real model's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimImageEncoderConfig {
    /// Weight of the 8 neighbouring patches' mean mixed into each patch, in [0, 1].
    pub neighbour_mix: f64,
    /// Standard deviation of the Gaussian noise added per channel before re-normalising.
    pub noise_sigma: f64,
}

impl Default for SimImageEncoderConfig {
    fn default() -> Self {
        Self {
            neighbour_mix: 0.3,
            noise_sigma: 0.02,
        }
    }
}

impl Validate for SimImageEncoderConfig {
    fn validate(&self, check: &mut Checker) {
        check.within("neighbour_mix", self.neighbour_mix, 0.0, 1.0, "a fraction");
        check.non_negative("noise_sigma", self.noise_sigma, "a standard deviation");
    }
}

#[cfg(test)]
mod tests {
    use super::SimSetup;

    #[test]
    fn an_origin_off_the_globe_is_refused_by_key() {
        for origin in [
            "[91.0, 0.0, 0.0]",
            "[40.0, 181.0, 0.0]",
            "[40.0, -75.0, nan]",
        ] {
            let toml = format!("[sim]\norigin_wgs84 = {origin}\n");
            let Err(e) = SimSetup::from_layers(&[("o.toml", &toml)]) else {
                panic!("{origin} accepted");
            };
            assert_eq!(e.problems.len(), 1, "{origin}: {:?}", e.problems);
            let p = &e.problems[0];
            assert_eq!(
                (p.file.as_str(), p.key.as_str()),
                ("o.toml", "sim.origin_wgs84")
            );
            assert!(p.message.contains("latitude within"), "{}", p.message);
        }
        let ok =
            SimSetup::from_layers(&[("o.toml", "[sim]\norigin_wgs84 = [39.95, -75.19, 10.0]\n")]);
        assert!(ok.is_ok(), "{ok:?}");
    }

    #[test]
    fn landmark_sets_outside_their_range_are_refused_by_key() {
        for sets in [0, 65] {
            let toml = format!("[sim]\nlandmark_sets = {sets}\n");
            let Err(e) = SimSetup::from_layers(&[("s.toml", &toml)]) else {
                panic!("{sets} accepted");
            };
            assert_eq!(e.problems.len(), 1, "{sets}: {:?}", e.problems);
            assert_eq!(e.problems[0].key, "sim.landmark_sets");
            assert!(e.problems[0].message.contains("1..=64"), "{:?}", e.problems);
        }
        let ok = SimSetup::from_layers(&[("s.toml", "[sim]\nlandmark_sets = 1\n")]);
        assert_eq!(ok.map(|s| s.sim.landmark_sets).ok(), Some(Some(1)));
    }
}
