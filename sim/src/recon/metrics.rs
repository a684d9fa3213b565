//! Reconstruction scores, as in the paper's Table I: the reconstruction is aligned to the
//! truth (Umeyama Sim(3) on camera centres, then ICP on the clouds), then
//! accuracy = RMSE of reconstruction -> truth nearest distances, completion = RMSE of
//! truth -> reconstruction, Chamfer = their mean, ATE = RMSE of the aligned camera centres.

use halo_tasks::geometry::cloud::{CloudIndex, PointCloud};
use halo_tasks::geometry::icp::{ColoredIcpParams, IcpStage, evaluate, point_to_plane_icp};
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Vector3};
use serde::Serialize;

use crate::SimError;

/// A similarity transform `y = scale * rotation * x + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sim3 {
    pub scale: f64,
    pub rotation: Rotation3<f64>,
    pub translation: Vector3<f64>,
}

impl Sim3 {
    pub fn apply(&self, p: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.scale * (self.rotation * p.coords) + self.translation)
    }
}

/// Least-squares Sim(3) taking `from[i]` onto `to[i]` (Umeyama 1991); `None` for fewer than
/// 3 points or a degenerate (collinear) set.
pub fn umeyama(from: &[Vector3<f64>], to: &[Vector3<f64>]) -> Option<Sim3> {
    let n = from.len();
    if n < 3 || to.len() != n {
        return None;
    }
    let mean = |v: &[Vector3<f64>]| v.iter().sum::<Vector3<f64>>() / n as f64;
    let (mf, mt) = (mean(from), mean(to));
    let mut cov = Matrix3::zeros();
    let mut var_from = 0.0;
    for (f, t) in from.iter().zip(to) {
        let (df, dt) = (f - mf, t - mt);
        cov += dt * df.transpose();
        var_from += df.norm_squared();
    }
    cov /= n as f64;
    var_from /= n as f64;
    let svd = cov.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut d = Matrix3::identity();
    if (u.determinant() * v_t.determinant()) < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let rotation = u * d * v_t;
    let trace: f64 = (0..3).map(|i| svd.singular_values[i] * d[(i, i)]).sum();
    if var_from <= 0.0 || svd.singular_values[1] <= 1e-12 * svd.singular_values[0] {
        return None;
    }
    let scale = trace / var_from;
    let rotation = Rotation3::from_matrix_unchecked(rotation);
    Some(Sim3 {
        scale,
        rotation,
        translation: mt - scale * (rotation * mf),
    })
}

/// The scores of one reconstruction, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReconScores {
    pub accuracy_m: f64,
    pub completion_m: f64,
    pub chamfer_m: f64,
    pub ate_m: f64,
    /// RMSE of the camera centres as estimated, before any alignment: the metric error the
    /// map itself carries.
    pub ate_unaligned_m: f64,
    /// Scale the alignment applied (1 = the reconstruction was metric).
    pub alignment_scale: f64,
    /// Whether ICP refinement improved on the Sim(3) alignment (and was applied).
    pub icp_refined: bool,
    pub points: usize,
    pub truth_points: usize,
}

/// RMSE of the nearest distances from each of `from` to `index`'s cloud.
pub fn nearest_rmse(from: &[Point3<f64>], index: &CloudIndex) -> f64 {
    if from.is_empty() {
        return f64::NAN;
    }
    let sum: f64 = from.iter().map(|p| index.nearest(p).1).sum();
    (sum / from.len() as f64).sqrt()
}

fn rmse(squares: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = squares.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}

/// Aligns `estimate` (cloud and camera centres) to `truth` and scores it.
pub fn score(
    estimate: &[Point3<f64>],
    estimate_centres: &[Vector3<f64>],
    truth: &[Point3<f64>],
    truth_centres: &[Vector3<f64>],
) -> Result<(ReconScores, Vec<Point3<f64>>), SimError> {
    let fail = |reason: String| SimError::Recon(reason);
    if estimate.is_empty() || truth.is_empty() {
        return Err(fail(format!(
            "nothing to score: {} reconstructed and {} true points",
            estimate.len(),
            truth.len()
        )));
    }
    let ate_unaligned_m = rmse(
        estimate_centres
            .iter()
            .zip(truth_centres)
            .map(|(e, t)| (e - t).norm_squared()),
    );
    let sim3 = umeyama(estimate_centres, truth_centres)
        .ok_or_else(|| fail("camera centres too few or collinear to align".to_owned()))?;
    let mut aligned: Vec<Point3<f64>> = estimate.iter().map(|p| sim3.apply(p)).collect();
    let mut centres: Vec<Point3<f64>> = estimate_centres
        .iter()
        .map(|c| sim3.apply(&Point3::from(*c)))
        .collect();
    // ATE is the trajectory's own alignment (Sim(3) on centres), before the clouds' ICP.
    let ate_m = rmse(
        centres
            .iter()
            .zip(truth_centres)
            .map(|(e, t)| (e.coords - t).norm_squared()),
    );
    let truth_index = CloudIndex::build(truth).map_err(|e| fail(e.to_string()))?;
    let icp_refined = refine(&mut aligned, &mut centres, truth)?;
    let accuracy_m = nearest_rmse(&aligned, &truth_index);
    let estimate_index = CloudIndex::build(&aligned).map_err(|e| fail(e.to_string()))?;
    let completion_m = nearest_rmse(truth, &estimate_index);
    Ok((
        ReconScores {
            accuracy_m,
            completion_m,
            chamfer_m: (accuracy_m + completion_m) / 2.0,
            ate_m,
            ate_unaligned_m,
            alignment_scale: sim3.scale,
            icp_refined,
            points: aligned.len(),
            truth_points: truth.len(),
        },
        aligned,
    ))
}

/// Point-to-plane ICP of the aligned cloud onto the truth (coarse to fine); applied only if
/// it brings the clouds closer.
fn refine(
    aligned: &mut [Point3<f64>],
    centres: &mut [Point3<f64>],
    truth: &[Point3<f64>],
) -> Result<bool, SimError> {
    let cloud = |points: &[Point3<f64>]| PointCloud {
        points: points.to_vec(),
        colors: vec![[0.5; 3]; points.len()],
        normals: Vec::new(),
    };
    let (source, target) = (cloud(aligned), cloud(truth));
    let params = ColoredIcpParams {
        stages: [4.0, 2.0, 1.0]
            .iter()
            .map(|&m| IcpStage {
                voxel_m: m,
                max_correspondence_m: m,
                max_iterations: 20,
            })
            .collect(),
        ..ColoredIcpParams::default()
    };
    let Ok(result) = point_to_plane_icp(&source, &target, &Isometry3::identity(), &params) else {
        return Ok(false);
    };
    let before = evaluate(&source, &target, &Isometry3::identity(), 1.0);
    let after = evaluate(&source, &target, &result.target_from_source, 1.0);
    let better = match (before, after) {
        (Ok(b), Ok(a)) => a.inlier_rmse <= b.inlier_rmse && a.fitness >= b.fitness,
        _ => false,
    };
    if better {
        let t = result.target_from_source;
        aligned.iter_mut().for_each(|p| *p = t * *p);
        centres.iter_mut().for_each(|p| *p = t * *p);
    }
    Ok(better)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn umeyama_recovers_a_similarity() {
        let from: Vec<Vector3<f64>> = (0..20)
            .map(|i| {
                let t = f64::from(i);
                Vector3::new(t, (t * 0.7).sin() * 5.0, (t * 0.3).cos())
            })
            .collect();
        let rotation = Rotation3::from_euler_angles(0.1, -0.2, 1.0);
        let truth = Sim3 {
            scale: 3.5,
            rotation,
            translation: Vector3::new(10.0, -4.0, 2.0),
        };
        let to: Vec<_> = from
            .iter()
            .map(|p| truth.apply(&Point3::from(*p)).coords)
            .collect();
        let got = umeyama(&from, &to).expect("aligned");
        assert!((got.scale - 3.5).abs() < 1e-9);
        assert!((got.translation - truth.translation).norm() < 1e-9);
        assert!((got.rotation.matrix() - rotation.matrix()).norm() < 1e-9);
        assert!(umeyama(&from[..2], &to[..2]).is_none());
        let line: Vec<_> = (0..5)
            .map(|i| Vector3::new(f64::from(i), 0.0, 0.0))
            .collect();
        assert!(umeyama(&line, &line).is_none(), "collinear");
    }

    #[test]
    fn a_perfect_scaled_reconstruction_scores_zero_and_an_offset_one_does_not() {
        let truth: Vec<Point3<f64>> = (0..40)
            .flat_map(|i| {
                (0..40).map(move |j| {
                    Point3::new(
                        f64::from(i),
                        f64::from(j),
                        ((f64::from(i) * 0.3).sin() + (f64::from(j) * 0.2).cos()) * 2.0,
                    )
                })
            })
            .collect();
        let centres: Vec<Vector3<f64>> = (0..10)
            .map(|i| Vector3::new(f64::from(i) * 4.0, f64::from(i % 3) * 5.0, 40.0))
            .collect();
        let half = |p: &Point3<f64>| Point3::from(p.coords * 0.5);
        let estimate: Vec<_> = truth.iter().map(half).collect();
        let est_centres: Vec<_> = centres.iter().map(|c| c * 0.5).collect();
        let (s, _) = score(&estimate, &est_centres, &truth, &centres).expect("scored");
        assert!(s.chamfer_m < 1e-6 && s.ate_m < 1e-9, "{s:?}");
        assert!((s.alignment_scale - 2.0).abs() < 1e-9);
        // Noise on the reconstruction shows in accuracy.
        let noisy: Vec<_> = estimate
            .iter()
            .enumerate()
            .map(|(i, p)| Point3::new(p.x, p.y, p.z + if i % 2 == 0 { 0.5 } else { -0.5 }))
            .collect();
        let (n, _) = score(&noisy, &est_centres, &truth, &centres).expect("scored");
        assert!(n.accuracy_m > 0.5, "{n:?}");
        assert!(score(&[], &est_centres, &truth, &centres).is_err());
    }
}
