//! The pose graph's tuning: sigmas, the robust loss, the solver's limits, and their checks.
//! Apart from the graph so that the factrs glue and the graph both read it.

use nalgebra::Vector3;

use crate::{Error, GeometryError};

type Result<T> = std::result::Result<T, Error>;

/// Sigmas of a 6-dof relative pose, in factrs's tangent order:
/// `[rx, ry, rz]` in radians (rotation vector) then `[tx, ty, tz]` in metres.
pub type Sigmas6 = [f64; 6];

/// Tuning of the graph; `Default` is HALO's configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseGraphParams {
    /// Prior sigma (all 6 dims) pinning the first node at its initial pose, in a graph
    /// without GPS priors.
    pub anchor_sigma: f64,
    /// The anchor's sigmas once the graph has a GPS prior: loose in translation.
    pub anchor_with_gps: Sigmas6,
    /// Sigmas of F3DR between factors.
    pub f3dr_sigma: Sigmas6,
    /// Sigmas of colored-ICP between factors.
    pub icp_sigma: Sigmas6,
    /// Sigmas of loop-closure between factors.
    pub loop_sigma: Sigmas6,
    /// Default GPS position sigma per axis (east, north, up), metres.
    pub gps_sigma_m: Vector3<f64>,
    /// Huber threshold on the whitened GPS residual norm, in sigmas.
    pub gps_huber_k: f64,
    /// LM iteration cap per `optimize` call.
    pub max_iterations: usize,
    /// Stop when the cost decreases by less than this fraction.
    pub relative_tolerance: f64,
    /// Stop when the cost decreases by less than this amount.
    pub absolute_tolerance: f64,
}

impl Default for PoseGraphParams {
    fn default() -> Self {
        Self {
            anchor_sigma: 1e-6,
            anchor_with_gps: [0.005, 0.005, 0.005, 1e3, 1e3, 1e3],
            f3dr_sigma: [0.1; 6],
            icp_sigma: [0.1; 6],
            loop_sigma: [0.1; 6],
            gps_sigma_m: Vector3::repeat(3.0),
            gps_huber_k: 1.345,
            max_iterations: 100,
            relative_tolerance: 1e-6,
            absolute_tolerance: 1e-6,
        }
    }
}

impl PoseGraphParams {
    pub(super) fn validate(&self) -> Result<()> {
        check_sigma("anchor_sigma", self.anchor_sigma)?;
        check_sigmas("anchor_with_gps", &self.anchor_with_gps)?;
        check_sigmas("f3dr_sigma", &self.f3dr_sigma)?;
        check_sigmas("icp_sigma", &self.icp_sigma)?;
        check_sigmas("loop_sigma", &self.loop_sigma)?;
        check_sigmas("gps_sigma_m", self.gps_sigma_m.as_slice())?;
        // Infinite k is allowed: it turns Huber into plain least squares.
        if self.gps_huber_k.is_nan() || self.gps_huber_k <= 0.0 {
            return Err(parameter(
                "gps_huber_k",
                format!("must be > 0, got {}", self.gps_huber_k),
            ));
        }
        if self.max_iterations == 0 {
            return Err(parameter("max_iterations", "must be > 0".into()));
        }
        for (name, v) in [
            ("relative_tolerance", self.relative_tolerance),
            ("absolute_tolerance", self.absolute_tolerance),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(parameter(name, format!("must be finite and >= 0, got {v}")));
            }
        }
        Ok(())
    }
}

pub(super) fn check_sigma(what: &str, sigma: f64) -> Result<()> {
    if sigma.is_finite() && sigma > 0.0 {
        Ok(())
    } else {
        Err(parameter(
            what,
            format!("sigma must be > 0 and finite, got {sigma}"),
        ))
    }
}

pub(super) fn check_sigmas(what: &str, sigmas: &[f64]) -> Result<()> {
    sigmas.iter().try_for_each(|&s| check_sigma(what, s))
}

fn parameter(name: &str, reason: String) -> Error {
    GeometryError::Parameter {
        name: name.to_owned(),
        reason,
    }
    .into()
}
