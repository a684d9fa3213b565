use serde::{Deserialize, Serialize};

use super::check::{Checker, Validate};

/// The pinhole camera, by default HALO's simulated nadir camera (REFERENCE.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    pub width_px: u32,
    pub height_px: u32,
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
    /// Angle of the optical axis below the horizon; 90 is straight down (nadir).
    pub pitch_down_deg: f64,
    /// Depth beyond this is not trusted for mapping.
    pub max_range_m: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            width_px: 640,
            height_px: 480,
            fx_px: 415.69,
            fy_px: 415.69,
            cx_px: 320.0,
            cy_px: 240.0,
            pitch_down_deg: 90.0,
            max_range_m: 200.0,
        }
    }
}

impl CameraConfig {
    /// Horizontal field of view in degrees, derived from the intrinsics.
    pub fn horizontal_fov_deg(&self) -> f64 {
        2.0 * (f64::from(self.width_px) / (2.0 * self.fx_px))
            .atan()
            .to_degrees()
    }

    /// Ground footprint (width, height) in metres of a nadir image at `altitude_m`.
    pub fn footprint_m(&self, altitude_m: f64) -> (f64, f64) {
        (
            altitude_m * f64::from(self.width_px) / self.fx_px,
            altitude_m * f64::from(self.height_px) / self.fy_px,
        )
    }
}

impl Validate for CameraConfig {
    fn validate(&self, check: &mut Checker) {
        check.at_least_one("width_px", u64::from(self.width_px), "pixels");
        check.at_least_one("height_px", u64::from(self.height_px), "pixels");
        check.positive("fx_px", self.fx_px, "pixels");
        check.positive("fy_px", self.fy_px, "pixels");
        check.within("cx_px", self.cx_px, 0.0, f64::from(self.width_px), "pixels");
        check.within(
            "cy_px",
            self.cy_px,
            0.0,
            f64::from(self.height_px),
            "pixels",
        );
        check.within("pitch_down_deg", self.pitch_down_deg, 0.0, 90.0, "degrees");
        check.positive("max_range_m", self.max_range_m, "metres");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_footprint_matches_reference_at_40_m() {
        let (w, h) = CameraConfig::default().footprint_m(40.0);
        assert!((w - 61.58).abs() < 0.05, "{w}");
        assert!((h - 46.19).abs() < 0.05, "{h}");
        assert!((CameraConfig::default().horizontal_fov_deg() - 75.0).abs() < 0.5);
    }
}
