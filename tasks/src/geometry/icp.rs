//! Colored ICP (Park, Zhou, Koltun 2017), following Open3D's
//! `registration_colored_icp`: a point-to-plane term plus a photometric term
//! on the target's tangent-plane colour gradient, solved by Gauss-Newton with
//! the update left-multiplied onto `target_from_source`.
//!
//! Unlike Open3D, registration runs coarse to fine over [`IcpStage`]s, and
//! the result carries the information matrix so callers can refuse
//! alignments that the scene cannot constrain (flat, textureless fields).

use nalgebra::{Isometry3, Matrix6, Point3, SymmetricEigen, Vector3, Vector6};

use super::cloud::{CloudIndex, PointCloud};
use crate::{Error, GeometryError};

#[path = "icp_gate.rs"]
mod gate;
#[cfg(test)]
#[path = "icp_tests.rs"]
mod tests;

pub use gate::{IcpGate, Verdict, accept};

/// One resolution level of the coarse-to-fine schedule.
#[derive(Debug, Clone, PartialEq)]
pub struct IcpStage {
    /// Voxel side for downsampling both clouds, metres.
    pub voxel_m: f64,
    /// Correspondences farther apart than this are ignored, metres.
    pub max_correspondence_m: f64,
    /// Gauss-Newton iterations at most.
    pub max_iterations: usize,
}

/// Registration parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct ColoredIcpParams {
    /// Weight of the geometric term in [0, 1]; 1 gives pure point-to-plane.
    pub lambda_geometric: f64,
    /// Coarse to fine. The default (0.8 / 0.4 / 0.2 m) is ours: HALO's single
    /// 0.2 m stage only converges from errors below about 0.8 m.
    pub stages: Vec<IcpStage>,
    /// Normal and colour-gradient search radius as a multiple of the stage's
    /// max correspondence distance (Open3D and HALO both use 2).
    pub normal_radius_factor: f64,
    /// Neighbours at most per normal / gradient fit.
    pub max_nn: usize,
    /// Direction normals are flipped towards (+z: up, towards a nadir camera).
    pub normal_towards: Vector3<f64>,
    /// Stop a stage when fitness changes less than this between iterations.
    pub relative_fitness: f64,
    /// ... and inlier RMSE changes less than this (metres).
    pub relative_rmse: f64,
    /// Fewer points than this after downsampling is an error.
    pub min_points: usize,
}

impl Default for ColoredIcpParams {
    fn default() -> Self {
        let stage = |m: f64| IcpStage {
            voxel_m: m,
            max_correspondence_m: m,
            max_iterations: 30,
        };
        Self {
            lambda_geometric: 0.968,
            stages: vec![stage(0.8), stage(0.4), stage(0.2)],
            normal_radius_factor: 2.0,
            max_nn: 30,
            normal_towards: Vector3::z(),
            relative_fitness: 1e-6,
            relative_rmse: 1e-6,
            min_points: 20,
        }
    }
}

/// How well two clouds overlap under a given transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluation {
    /// Inlier correspondences / source points.
    pub fitness: f64,
    /// RMS point-to-point distance over inliers, metres (0 without inliers).
    pub inlier_rmse: f64,
    /// Number of inlier correspondences.
    pub correspondences: usize,
}

/// Outcome of a registration.
#[derive(Debug, Clone, PartialEq)]
pub struct IcpResult {
    /// Maps source points into the target frame.
    pub target_from_source: Isometry3<f64>,
    /// Fitness at the final pose on the finest stage's clouds.
    pub fitness: f64,
    /// Inlier RMSE at the final pose on the finest stage's clouds, metres.
    pub inlier_rmse: f64,
    /// Gauss-Newton iterations over all stages.
    pub iterations: usize,
    /// Whether the finest stage met the fitness/RMSE criteria.
    pub converged: bool,
    /// The initial guess evaluated like the final pose: the gate's "before".
    pub initial: Evaluation,
    /// Final JᵀJ of the full (weighted) objective, in a frame centred on the
    /// source with rotations scaled by its RMS radius, so entries are all
    /// m-comparable; order (rx, ry, rz, tx, ty, tz).
    pub information: Matrix6<f64>,
    /// Same for the geometric (point-to-plane) term alone, unweighted.
    pub geometric_information: Matrix6<f64>,
}

impl IcpResult {
    /// Smallest / largest eigenvalue of [`IcpResult::information`].
    pub fn information_ratio(&self) -> f64 {
        information_ratio(&self.information)
    }

    /// Smallest / largest eigenvalue of [`IcpResult::geometric_information`].
    pub fn geometric_information_ratio(&self) -> f64 {
        information_ratio(&self.geometric_information)
    }
}

/// Smallest / largest eigenvalue: near 0 means some motion is unobserved.
pub fn information_ratio(information: &Matrix6<f64>) -> f64 {
    let eigenvalues = SymmetricEigen::new(*information).eigenvalues;
    let largest = eigenvalues.max();
    if largest > 0.0 && largest.is_finite() {
        eigenvalues.min().max(0.0) / largest
    } else {
        0.0
    }
}

/// Colored ICP from `target_from_source_init`, coarse to fine.
pub fn colored_icp(
    source: &PointCloud,
    target: &PointCloud,
    target_from_source_init: &Isometry3<f64>,
    params: &ColoredIcpParams,
) -> Result<IcpResult, Error> {
    check_params(params)?;
    check_input(source, "source")?;
    check_input(target, "target")?;
    let mut target_from_source = *target_from_source_init;
    let mut iterations = 0;
    let mut last = None;
    for (stage_no, stage) in params.stages.iter().enumerate() {
        let level = Level::prepare(source, target, stage, params)?;
        let outcome = level.run(&target_from_source, stage, params, stage_no)?;
        target_from_source = outcome.target_from_source;
        iterations += outcome.iterations;
        last = Some((level, outcome.converged, outcome.evaluation));
    }
    // Invariant: check_params refused an empty stage list.
    let Some((level, converged, evaluation)) = last else {
        return Err(parameter("no ICP stages given".into()));
    };
    let initial = level.evaluate(target_from_source_init);
    let (information, geometric_information) =
        level.information(&target_from_source, params.lambda_geometric);
    Ok(IcpResult {
        target_from_source,
        fitness: evaluation.fitness,
        inlier_rmse: evaluation.inlier_rmse,
        iterations,
        converged,
        initial,
        information,
        geometric_information,
    })
}

/// Point-to-plane ICP: [`colored_icp`] with `lambda_geometric = 1`.
pub fn point_to_plane_icp(
    source: &PointCloud,
    target: &PointCloud,
    target_from_source_init: &Isometry3<f64>,
    params: &ColoredIcpParams,
) -> Result<IcpResult, Error> {
    let params = ColoredIcpParams {
        lambda_geometric: 1.0,
        ..params.clone()
    };
    colored_icp(source, target, target_from_source_init, &params)
}

/// Fitness and inlier RMSE of `source` against `target` as given (no
/// downsampling), for gating a registration against its initial guess.
pub fn evaluate(
    source: &PointCloud,
    target: &PointCloud,
    target_from_source: &Isometry3<f64>,
    max_correspondence_m: f64,
) -> Result<Evaluation, Error> {
    check_input(source, "source")?;
    check_input(target, "target")?;
    check_distance(max_correspondence_m)?;
    let index = CloudIndex::build(&target.points)?;
    let moved: Vec<_> = source
        .points
        .iter()
        .map(|p| target_from_source * p)
        .collect();
    let matches = correspondences(&moved, &index, max_correspondence_m);
    Ok(evaluation(&matches, moved.len()))
}

/// Both clouds at one stage's resolution, with the target's features.
struct Level {
    source: PointCloud,
    source_intensity: Vec<f64>,
    target: PointCloud,
    target_index: CloudIndex,
    target_intensity: Vec<f64>,
    target_gradients: Vec<Vector3<f64>>,
    max_correspondence_m: f64,
}

struct StageOutcome {
    target_from_source: Isometry3<f64>,
    iterations: usize,
    converged: bool,
    evaluation: Evaluation,
}

impl Level {
    fn prepare(
        source: &PointCloud,
        target: &PointCloud,
        stage: &IcpStage,
        params: &ColoredIcpParams,
    ) -> Result<Self, Error> {
        let source = downsample(source, stage.voxel_m, params.min_points, "source")?;
        let mut target = downsample(target, stage.voxel_m, params.min_points, "target")?;
        let target_index = CloudIndex::build(&target.points)?;
        let radius_m = params.normal_radius_factor * stage.max_correspondence_m;
        target.estimate_normals(
            &target_index,
            radius_m,
            params.max_nn,
            &params.normal_towards,
        )?;
        let target_gradients = if params.lambda_geometric < 1.0 {
            target.estimate_color_gradients(&target_index, radius_m, params.max_nn)?
        } else {
            vec![Vector3::zeros(); target.len()]
        };
        Ok(Self {
            source_intensity: (0..source.len()).map(|i| source.intensity(i)).collect(),
            target_intensity: (0..target.len()).map(|i| target.intensity(i)).collect(),
            source,
            target,
            target_index,
            target_gradients,
            max_correspondence_m: stage.max_correspondence_m,
        })
    }

    fn run(
        &self,
        start: &Isometry3<f64>,
        stage: &IcpStage,
        params: &ColoredIcpParams,
        stage_no: usize,
    ) -> Result<StageOutcome, Error> {
        let mut target_from_source = *start;
        let mut moved = self.moved(&target_from_source);
        let mut matches = correspondences(&moved, &self.target_index, self.max_correspondence_m);
        let mut current = evaluation(&matches, moved.len());
        let mut converged = false;
        let mut iterations = 0;
        while iterations < stage.max_iterations {
            if matches.len() < 6 {
                return Err(too_little(format!(
                    "only {} correspondences within {} m at stage {stage_no} iteration {iterations}, \
                     at least 6 are needed",
                    matches.len(),
                    self.max_correspondence_m
                )));
            }
            let (hessian, gradient, _) =
                self.normal_equations(&moved, &matches, params.lambda_geometric);
            let centre = centroid(&moved);
            // Tiny Tikhonov damping keeps unobserved directions (exactly zero
            // rows on a flat plane) at a zero step instead of a failed solve.
            let damped = hessian + Matrix6::identity() * (1e-9 * hessian.trace() / 6.0);
            let Some(step) = damped.cholesky().map(|c| -c.solve(&gradient)) else {
                break; // singular even with damping: keep the current pose
            };
            if !step.iter().all(|v| v.is_finite()) {
                break;
            }
            let update = twist_about(&step, &centre);
            target_from_source = update * target_from_source;
            moved.iter_mut().for_each(|p| *p = update * *p);
            matches = correspondences(&moved, &self.target_index, self.max_correspondence_m);
            let next = evaluation(&matches, moved.len());
            iterations += 1;
            let settled = (next.fitness - current.fitness).abs() < params.relative_fitness
                && (next.inlier_rmse - current.inlier_rmse).abs() < params.relative_rmse;
            current = next;
            if settled {
                converged = true;
                break;
            }
        }
        Ok(StageOutcome {
            target_from_source,
            iterations,
            converged,
            evaluation: current,
        })
    }

    fn moved(&self, target_from_source: &Isometry3<f64>) -> Vec<Point3<f64>> {
        self.source
            .points
            .iter()
            .map(|p| target_from_source * p)
            .collect()
    }

    fn evaluate(&self, target_from_source: &Isometry3<f64>) -> Evaluation {
        let moved = self.moved(target_from_source);
        let matches = correspondences(&moved, &self.target_index, self.max_correspondence_m);
        evaluation(&matches, moved.len())
    }

    /// JᵀJ and Jᵀr about the moved source's centroid, plus the geometric-only
    /// JᵀJ. Jacobian rows are [u × g, g] with g = ∂r/∂p' and u = p' - centre.
    fn normal_equations(
        &self,
        moved: &[Point3<f64>],
        matches: &[(usize, usize, f64)],
        lambda_geometric: f64,
    ) -> (Matrix6<f64>, Vector6<f64>, Matrix6<f64>) {
        let centre = centroid(moved);
        let sqrt_geo = lambda_geometric.sqrt();
        let sqrt_photo = (1.0 - lambda_geometric).max(0.0).sqrt();
        let mut hessian = Matrix6::zeros();
        let mut gradient = Vector6::zeros();
        let mut geometric = Matrix6::zeros();
        let row = |u: &Vector3<f64>, g: &Vector3<f64>| {
            let r = u.cross(g);
            Vector6::new(r.x, r.y, r.z, g.x, g.y, g.z)
        };
        for &(s, t, _) in matches {
            let p = moved[s];
            let q = self.target.points[t];
            let n = self.target.normals[t];
            let u = p - centre;
            let j_geo = row(&u, &n);
            let r_geo = (p - q).dot(&n);
            geometric += j_geo * j_geo.transpose();
            hessian += j_geo * j_geo.transpose() * (sqrt_geo * sqrt_geo);
            gradient += j_geo * (r_geo * sqrt_geo * sqrt_geo);
            if sqrt_photo > 0.0 {
                // C_p(f(p')) with f the projection onto the target's tangent plane.
                let d = self.target_gradients[t];
                let offset = p - q;
                let in_plane = offset - n * offset.dot(&n);
                let predicted = self.target_intensity[t] + d.dot(&in_plane);
                let r_photo = predicted - self.source_intensity[s];
                let g_photo = d - n * d.dot(&n);
                let j_photo = row(&u, &g_photo) * sqrt_photo;
                hessian += j_photo * j_photo.transpose();
                gradient += j_photo * (r_photo * sqrt_photo);
            }
        }
        (hessian, gradient, geometric)
    }

    /// Final JᵀJ (weighted, geometric) with rotation columns scaled by the
    /// source's RMS radius so eigenvalues compare motions in metres.
    fn information(
        &self,
        target_from_source: &Isometry3<f64>,
        lambda_geometric: f64,
    ) -> (Matrix6<f64>, Matrix6<f64>) {
        let moved = self.moved(target_from_source);
        let matches = correspondences(&moved, &self.target_index, self.max_correspondence_m);
        let (hessian, _, geometric) = self.normal_equations(&moved, &matches, lambda_geometric);
        let centre = centroid(&moved);
        let mean_sq = moved
            .iter()
            .map(|p| (p - centre).norm_squared())
            .sum::<f64>()
            / moved.len().max(1) as f64;
        let radius = mean_sq.sqrt().max(1e-9);
        let scale = Matrix6::from_diagonal(&Vector6::new(
            1.0 / radius,
            1.0 / radius,
            1.0 / radius,
            1.0,
            1.0,
            1.0,
        ));
        (scale * hessian * scale, scale * geometric * scale)
    }
}

/// Rotation by `step[0..3]` about `centre`, then translation by `step[3..6]`.
fn twist_about(step: &Vector6<f64>, centre: &Point3<f64>) -> Isometry3<f64> {
    let rotation = Vector3::new(step[0], step[1], step[2]);
    let translation = Vector3::new(step[3], step[4], step[5]);
    let rotate = Isometry3::new(Vector3::zeros(), rotation);
    let about = rotate.rotation * centre.coords;
    Isometry3::new(centre.coords - about + translation, rotation)
}

fn centroid(points: &[Point3<f64>]) -> Point3<f64> {
    let sum = points
        .iter()
        .fold(Vector3::zeros(), |acc, p| acc + p.coords);
    Point3::from(sum / points.len().max(1) as f64)
}

/// (source index, target index, squared distance) for every moved source
/// point whose nearest target point is within `max_m`.
fn correspondences(
    moved: &[Point3<f64>],
    index: &CloudIndex,
    max_m: f64,
) -> Vec<(usize, usize, f64)> {
    let max_sq = max_m * max_m;
    moved
        .iter()
        .enumerate()
        .filter_map(|(s, p)| {
            let (t, d_sq) = index.nearest(p);
            (d_sq <= max_sq).then_some((s, t, d_sq))
        })
        .collect()
}

fn evaluation(matches: &[(usize, usize, f64)], source_len: usize) -> Evaluation {
    let count = matches.len();
    let sum_sq: f64 = matches.iter().map(|m| m.2).sum();
    Evaluation {
        fitness: if source_len == 0 {
            0.0
        } else {
            count as f64 / source_len as f64
        },
        inlier_rmse: if count == 0 {
            0.0
        } else {
            (sum_sq / count as f64).sqrt()
        },
        correspondences: count,
    }
}

fn downsample(
    cloud: &PointCloud,
    voxel_m: f64,
    min_points: usize,
    role: &str,
) -> Result<PointCloud, Error> {
    let reduced = cloud.voxel_downsample(voxel_m)?;
    if reduced.len() < min_points {
        return Err(too_little(format!(
            "{role} cloud has {} points after {voxel_m} m voxel downsampling, at least {min_points} are needed",
            reduced.len()
        )));
    }
    Ok(reduced)
}

fn check_input(cloud: &PointCloud, role: &str) -> Result<(), Error> {
    if cloud.is_empty() {
        return Err(too_little(format!("{role} cloud is empty")));
    }
    cloud.validate(role)
}

fn check_distance(max_correspondence_m: f64) -> Result<(), Error> {
    if max_correspondence_m.is_finite() && max_correspondence_m > 0.0 {
        Ok(())
    } else {
        Err(parameter(format!(
            "max correspondence distance must be positive and finite, got {max_correspondence_m} m"
        )))
    }
}

fn check_params(params: &ColoredIcpParams) -> Result<(), Error> {
    if !(0.0..=1.0).contains(&params.lambda_geometric) {
        return Err(parameter(format!(
            "lambda_geometric must be in [0, 1], got {}",
            params.lambda_geometric
        )));
    }
    if params.stages.is_empty() {
        return Err(parameter("no ICP stages given".into()));
    }
    for (i, stage) in params.stages.iter().enumerate() {
        let m = stage.max_correspondence_m;
        if !(m.is_finite() && m > 0.0) {
            return Err(parameter(format!(
                "stage {i}: max correspondence distance must be positive and finite, got {m} m"
            )));
        }
    }
    if !(params.normal_radius_factor.is_finite() && params.normal_radius_factor > 0.0) {
        return Err(parameter(format!(
            "normal_radius_factor must be positive and finite, got {}",
            params.normal_radius_factor
        )));
    }
    Ok(())
}

fn parameter(reason: String) -> Error {
    GeometryError::Parameter {
        name: "colored ICP".to_owned(),
        reason,
    }
    .into()
}

fn too_little(reason: String) -> Error {
    GeometryError::TooLittleData {
        what: "colored ICP".to_owned(),
        reason,
    }
    .into()
}
