//! Chi-square gate for GPS fixes before they become pose-graph priors.
//!
//! The Huber loss only bounds an outlier's pull; a 50 m multipath jump still
//! drags a 3 m-sigma prior. The gate compares each fix with the current
//! estimate of the submap position (e.g. the previous optimised pose chained
//! with the F3DR relative pose) and drops fixes whose Mahalanobis distance is
//! implausible under the 3-dof chi-square distribution.

use nalgebra::{Matrix3, Vector3};
use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::{Error, GeometryError};

type Result<T> = std::result::Result<T, Error>;

/// One GPS fix in the world frame with its 1-sigma per axis, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsFix {
    /// Antenna position, world ENU metres (after GPS scaling).
    pub position_in_world: Vector3<f64>,
    /// Standard deviation of the fix per axis (east, north, up), metres.
    pub sigma_m: Vector3<f64>,
}

/// Gate tuning.
#[derive(Debug, Clone, PartialEq)]
pub struct GpsGateParams {
    /// Probability that an inlier passes; threshold = chi2_3 quantile of it.
    pub probability: f64,
    /// After this many consecutive rejections the next fix is accepted.
    pub max_consecutive_rejections: u32,
}

impl Default for GpsGateParams {
    fn default() -> Self {
        Self {
            probability: 0.999,
            max_consecutive_rejections: 5,
        }
    }
}

/// Running tallies, for logs and health checks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GpsCounts {
    /// Fixes that became priors (including forced ones).
    pub accepted: usize,
    /// Fixes dropped as outliers.
    pub rejected_outliers: usize,
    /// Submaps without a fix.
    pub dropouts: usize,
    /// Accepted fixes that the gate would have rejected but let through
    /// after `max_consecutive_rejections` (subset of `accepted`).
    pub forced_accepts: usize,
}

/// What the gate decided for one submap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GpsDecision {
    /// Use the fix; `forced` when accepted only because of the lock-out reset.
    Accepted { mahalanobis_sq: f64, forced: bool },
    /// Drop the fix.
    RejectedOutlier { mahalanobis_sq: f64 },
    /// No fix for this submap; nothing to add.
    Dropout,
}

/// Stateful chi-square gate (3 dof).
#[derive(Debug, Clone)]
pub struct GpsGate {
    params: GpsGateParams,
    threshold_sq: f64,
    consecutive_rejections: u32,
    counts: GpsCounts,
}

impl GpsGate {
    /// Fails unless `0 < probability < 1`.
    pub fn new(params: GpsGateParams) -> Result<Self> {
        let threshold_sq = chi_square_3dof_quantile(params.probability)?;
        Ok(Self {
            params,
            threshold_sq,
            consecutive_rejections: 0,
            counts: GpsCounts::default(),
        })
    }

    /// Squared-Mahalanobis threshold (16.27 for p = 0.999).
    pub fn threshold_sq(&self) -> f64 {
        self.threshold_sq
    }

    /// Tallies so far.
    pub fn counts(&self) -> GpsCounts {
        self.counts
    }

    /// Decides on `fix` given the estimated position and its 3x3 covariance
    /// (m^2, world frame). The innovation covariance is
    /// `estimate_cov + sigma^2 I`. Errors on non-finite input or a covariance
    /// that is not positive definite; errors do not change the counts.
    pub fn check(
        &mut self,
        estimated_position: &Vector3<f64>,
        estimate_cov: &Matrix3<f64>,
        fix: Option<&GpsFix>,
    ) -> Result<GpsDecision> {
        let Some(fix) = fix else {
            self.counts.dropouts += 1;
            return Ok(GpsDecision::Dropout);
        };
        let mahalanobis_sq = mahalanobis_sq(estimated_position, estimate_cov, fix)?;
        if mahalanobis_sq < self.threshold_sq {
            self.consecutive_rejections = 0;
            self.counts.accepted += 1;
            return Ok(GpsDecision::Accepted {
                mahalanobis_sq,
                forced: false,
            });
        }
        // Anti lock-out: true GPS outliers (multipath, a bad fix) are sporadic,
        // so a run of rejections means the *estimate* has moved away (a bad
        // relative pose, drift beyond the assumed covariance). Rejecting forever
        // would starve the graph of its only absolute information exactly when
        // it needs it, so after the run we let one fix through; Huber still
        // bounds its pull if it is an outlier after all.
        if self.consecutive_rejections >= self.params.max_consecutive_rejections {
            self.consecutive_rejections = 0;
            self.counts.accepted += 1;
            self.counts.forced_accepts += 1;
            return Ok(GpsDecision::Accepted {
                mahalanobis_sq,
                forced: true,
            });
        }
        self.consecutive_rejections += 1;
        self.counts.rejected_outliers += 1;
        Ok(GpsDecision::RejectedOutlier { mahalanobis_sq })
    }
}

/// `d^2 = nu^T S^-1 nu`, `nu = fix - estimate`, `S = P + diag(sigma^2)`.
pub fn mahalanobis_sq(
    estimated_position: &Vector3<f64>,
    estimate_cov: &Matrix3<f64>,
    fix: &GpsFix,
) -> Result<f64> {
    if !estimated_position.iter().all(|v| v.is_finite()) {
        return Err(non_finite(
            "GPS gate: estimated position",
            format!("{estimated_position:?}"),
        ));
    }
    if !fix.position_in_world.iter().all(|v| v.is_finite()) {
        return Err(non_finite(
            "GPS gate: fix",
            format!("{:?}", fix.position_in_world),
        ));
    }
    if !fix.sigma_m.iter().all(|s| s.is_finite() && *s > 0.0) {
        return Err(GeometryError::Parameter {
            name: "GPS gate: fix sigma".to_owned(),
            reason: format!("must be > 0 and finite, got {:?}", fix.sigma_m.as_slice()),
        }
        .into());
    }
    if !estimate_cov.iter().all(|v| v.is_finite()) {
        return Err(non_finite(
            "GPS gate: estimate covariance",
            format!("{estimate_cov:?}"),
        ));
    }
    let innovation = fix.position_in_world - estimated_position;
    let s = estimate_cov + Matrix3::from_diagonal(&fix.sigma_m.component_mul(&fix.sigma_m));
    let s = 0.5 * (s + s.transpose());
    let chol = s.cholesky().ok_or_else(|| GeometryError::Solver {
        reason: "GPS gate: innovation covariance is not positive definite".to_owned(),
    })?;
    Ok(innovation.dot(&chol.solve(&innovation)))
}

/// Quantile of the chi-square distribution with 3 degrees of freedom.
pub fn chi_square_3dof_quantile(probability: f64) -> Result<f64> {
    if !(probability > 0.0 && probability < 1.0) {
        return Err(GeometryError::Parameter {
            name: "GPS gate: probability".to_owned(),
            reason: format!("must be in (0, 1), got {probability}"),
        }
        .into());
    }
    let dist = ChiSquared::new(3.0).map_err(|e| GeometryError::Solver {
        reason: format!("GPS gate: chi-square: {e}"),
    })?;
    Ok(dist.inverse_cdf(probability))
}

fn non_finite(what: &str, value: String) -> Error {
    GeometryError::NonFinite {
        what: what.to_owned(),
        value,
    }
    .into()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn gate_threshold_and_lockout_reset() {
        let mut gate = GpsGate::new(GpsGateParams::default()).unwrap();
        assert!(
            (gate.threshold_sq() - 16.266).abs() < 0.01,
            "{}",
            gate.threshold_sq()
        );
        let p95 = chi_square_3dof_quantile(0.95).unwrap();
        assert!((p95 - 7.815).abs() < 0.01, "{p95}");

        let estimate = Vector3::zeros();
        let cov = Matrix3::from_diagonal_element(1.0);
        let far = GpsFix {
            position_in_world: Vector3::new(100.0, 0.0, 0.0),
            sigma_m: Vector3::repeat(3.0),
        };
        let near = GpsFix {
            position_in_world: Vector3::new(1.0, -1.0, 0.5),
            sigma_m: Vector3::repeat(3.0),
        };
        assert!(matches!(
            gate.check(&estimate, &cov, Some(&near)).unwrap(),
            GpsDecision::Accepted { forced: false, .. }
        ));
        for _ in 0..5 {
            assert!(matches!(
                gate.check(&estimate, &cov, Some(&far)).unwrap(),
                GpsDecision::RejectedOutlier { .. }
            ));
        }
        // Sixth far fix in a row: the estimate is presumed wrong, accept it.
        assert!(matches!(
            gate.check(&estimate, &cov, Some(&far)).unwrap(),
            GpsDecision::Accepted { forced: true, .. }
        ));
        assert!(matches!(
            gate.check(&estimate, &cov, Some(&far)).unwrap(),
            GpsDecision::RejectedOutlier { .. }
        ));
        assert_eq!(
            gate.check(&estimate, &cov, None).unwrap(),
            GpsDecision::Dropout
        );
        assert_eq!(
            gate.counts(),
            GpsCounts {
                accepted: 2,
                rejected_outliers: 6,
                dropouts: 1,
                forced_accepts: 1
            }
        );

        // Mahalanobis: innovation (1,-1,0.5), S = 10 I => d^2 = 2.25 / 10.
        let d2 = mahalanobis_sq(&estimate, &cov, &near).unwrap();
        assert!((d2 - 0.225).abs() < 1e-12, "{d2}");
    }

    #[test]
    fn gate_bad_input() {
        for p in [0.0, 1.0, f64::NAN, -0.5] {
            let err = GpsGate::new(GpsGateParams {
                probability: p,
                ..GpsGateParams::default()
            })
            .unwrap_err();
            assert!(
                matches!(&err, Error::Geometry(GeometryError::Parameter { name, .. })
                    if name == "GPS gate: probability"),
                "{err}"
            );
        }
        let mut gate = GpsGate::new(GpsGateParams::default()).unwrap();
        let fix = GpsFix {
            position_in_world: Vector3::zeros(),
            sigma_m: Vector3::new(3.0, 3.0, 0.0),
        };
        let err = gate
            .check(&Vector3::zeros(), &Matrix3::identity(), Some(&fix))
            .unwrap_err();
        assert!(
            matches!(&err, Error::Geometry(GeometryError::Parameter { name, .. })
                if name == "GPS gate: fix sigma"),
            "{err}"
        );
        let fix = GpsFix {
            sigma_m: Vector3::repeat(3.0),
            ..fix
        };
        let err = gate
            .check(
                &Vector3::zeros(),
                &Matrix3::from_diagonal_element(-100.0),
                Some(&fix),
            )
            .unwrap_err();
        assert!(
            matches!(&err, Error::Geometry(GeometryError::Solver { reason })
                if reason.contains("positive definite")),
            "{err}"
        );
        assert_eq!(gate.counts(), GpsCounts::default());
    }
}
