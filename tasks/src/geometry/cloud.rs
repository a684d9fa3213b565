//! Coloured point clouds and the per-point features colored ICP needs:
//! voxel downsampling, PCA normals and tangent-plane colour gradients.

use std::collections::BTreeMap;
use std::num::NonZero;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Isometry3, Matrix3, Point3, SymmetricEigen, Vector3};

use crate::{Error, GeometryError};

/// Coloured points in one frame, with normals once estimated.
#[derive(Debug, Clone, Default)]
pub struct PointCloud {
    /// Point positions in metres.
    pub points: Vec<Point3<f64>>,
    /// Linear RGB in 0..1, one per point.
    pub colors: Vec<[f32; 3]>,
    /// Unit normals, one per point; empty until [`PointCloud::estimate_normals`].
    pub normals: Vec<Vector3<f64>>,
}

impl PointCloud {
    /// Builds a cloud, rejecting mismatched lengths and non-finite values up
    /// front so later stages never see NaN.
    pub fn new(points: Vec<Point3<f64>>, colors: Vec<[f32; 3]>) -> Result<Self, Error> {
        let cloud = Self {
            points,
            colors,
            normals: Vec::new(),
        };
        cloud.validate("cloud")?;
        Ok(cloud)
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Checks the invariants [`PointCloud::new`] establishes; the fields are
    /// public, so registration re-checks them and names the cloud by `role`.
    pub fn validate(&self, role: &str) -> Result<(), Error> {
        if self.colors.len() != self.points.len() {
            return Err(parameter(format!(
                "{role} cloud has {} points but {} colours",
                self.points.len(),
                self.colors.len()
            )));
        }
        if !self.normals.is_empty() && self.normals.len() != self.points.len() {
            return Err(parameter(format!(
                "{role} cloud has {} points but {} normals",
                self.points.len(),
                self.normals.len()
            )));
        }
        if let Some(i) = self
            .points
            .iter()
            .position(|p| !p.coords.iter().all(|v| v.is_finite()))
        {
            return Err(non_finite(format!("{role} point {i}")));
        }
        if let Some(i) = self
            .colors
            .iter()
            .position(|c| !c.iter().all(|v| v.is_finite()))
        {
            return Err(non_finite(format!("{role} colour {i}")));
        }
        if let Some(i) = self
            .normals
            .iter()
            .position(|n| !n.iter().all(|v| v.is_finite()))
        {
            return Err(non_finite(format!("{role} normal {i}")));
        }
        Ok(())
    }

    /// Grey level of point `i`; colored ICP matches intensity, not RGB,
    /// exactly as Park et al. and Open3D do. Indexes like a slice: `i < len()`.
    pub fn intensity(&self, i: usize) -> f64 {
        let [r, g, b] = self.colors[i];
        (f64::from(r) + f64::from(g) + f64::from(b)) / 3.0
    }

    /// The same cloud expressed in another frame (`new_from_old * p`).
    pub fn transformed(&self, new_from_old: &Isometry3<f64>) -> PointCloud {
        PointCloud {
            points: self.points.iter().map(|p| new_from_old * p).collect(),
            colors: self.colors.clone(),
            normals: self.normals.iter().map(|n| new_from_old * n).collect(),
        }
    }

    /// Averages points and colours per cubic voxel of side `voxel_m`, which
    /// evens out density so every area weighs the same in the alignment.
    /// Output is ordered by voxel index (deterministic); normals are dropped
    /// because averaged normals are not PCA normals and must be re-estimated.
    pub fn voxel_downsample(&self, voxel_m: f64) -> Result<PointCloud, Error> {
        if !(voxel_m.is_finite() && voxel_m > 0.0) {
            return Err(parameter(format!(
                "voxel size must be positive and finite, got {voxel_m} m"
            )));
        }
        self.validate("downsampled")?;
        let mut voxels: BTreeMap<[i64; 3], (Vector3<f64>, [f64; 3], usize)> = BTreeMap::new();
        for (p, c) in self.points.iter().zip(&self.colors) {
            // `as` saturates for absurd coordinates, which merely merges voxels.
            let key = [
                (p.x / voxel_m).floor() as i64,
                (p.y / voxel_m).floor() as i64,
                (p.z / voxel_m).floor() as i64,
            ];
            let entry = voxels.entry(key).or_insert((Vector3::zeros(), [0.0; 3], 0));
            entry.0 += p.coords;
            for (sum, v) in entry.1.iter_mut().zip(c) {
                *sum += f64::from(*v);
            }
            entry.2 += 1;
        }
        let mut points = Vec::with_capacity(voxels.len());
        let mut colors = Vec::with_capacity(voxels.len());
        for (sum_p, sum_c, count) in voxels.into_values() {
            let n = count as f64;
            points.push(Point3::from(sum_p / n));
            colors.push(sum_c.map(|s| (s / n) as f32));
        }
        Ok(PointCloud {
            points,
            colors,
            normals: Vec::new(),
        })
    }

    /// Estimates unit normals by PCA over up to `max_nn` neighbours within
    /// `radius_m`, flipped to point along `towards` (for aerial nadir clouds
    /// +z, i.e. up towards the camera). Points with fewer than 3 neighbours
    /// (themselves included) cannot define a plane and get `towards` itself
    /// as a fallback normal. Returns how many points fell back.
    pub fn estimate_normals(
        &mut self,
        index: &CloudIndex,
        radius_m: f64,
        max_nn: usize,
        towards: &Vector3<f64>,
    ) -> Result<usize, Error> {
        check_search(index, self.len(), radius_m, max_nn)?;
        let towards = towards
            .try_normalize(1e-12)
            .ok_or_else(|| too_little("normal orientation vector is zero or not finite".into()))?;
        let mut fallbacks = 0;
        let mut normals = Vec::with_capacity(self.len());
        for p in &self.points {
            let neighbours = index.neighbours(p, radius_m, max_nn);
            let normal = if neighbours.len() < 3 {
                None
            } else {
                plane_normal(&self.points, &neighbours)
            };
            let normal = match normal {
                Some(n) if n.dot(&towards) < 0.0 => -n,
                Some(n) => n,
                None => {
                    fallbacks += 1;
                    towards
                }
            };
            normals.push(normal);
        }
        self.normals = normals;
        Ok(fallbacks)
    }

    /// Fits, per point, the intensity gradient `d` in its tangent plane
    /// (Park et al. eq. 10, Open3D's `InitializePointCloudForColoredICP`):
    /// least squares over neighbours' offsets projected onto the plane, plus
    /// one heavily weighted row forcing `d · n = 0`. Points with fewer than 4
    /// neighbours, or an ill-posed fit, get a zero gradient, so they still
    /// contribute geometry but no photometric pull.
    pub fn estimate_color_gradients(
        &self,
        index: &CloudIndex,
        radius_m: f64,
        max_nn: usize,
    ) -> Result<Vec<Vector3<f64>>, Error> {
        check_search(index, self.len(), radius_m, max_nn)?;
        if self.normals.len() != self.len() {
            return Err(parameter(format!(
                "colour gradients need normals: cloud has {} points but {} normals",
                self.len(),
                self.normals.len()
            )));
        }
        let mut gradients = Vec::with_capacity(self.len());
        for (k, p) in self.points.iter().enumerate() {
            let neighbours = index.neighbours(p, radius_m, max_nn);
            if neighbours.len() < 4 {
                gradients.push(Vector3::zeros());
                continue;
            }
            let n = self.normals[k];
            let intensity = self.intensity(k);
            let mut ata = Matrix3::zeros();
            let mut atb = Vector3::zeros();
            for &(j, _) in neighbours.iter().filter(|&&(j, _)| j != k) {
                let offset = self.points[j] - p;
                let in_plane = offset - n * offset.dot(&n);
                ata += in_plane * in_plane.transpose();
                atb += in_plane * (self.intensity(j) - intensity);
            }
            // Open3D's constraint row: (nn - 1) * n with target 0.
            let weight = (neighbours.len() - 1) as f64;
            ata += (n * weight) * (n * weight).transpose();
            let gradient = ata
                .cholesky()
                .map(|c| c.solve(&atb))
                .filter(|d| d.iter().all(|v| v.is_finite()))
                .unwrap_or_else(Vector3::zeros);
            gradients.push(gradient);
        }
        Ok(gradients)
    }
}

/// A kd-tree over a cloud's points, answering nearest and radius queries
/// with indices into that cloud.
pub struct CloudIndex {
    tree: ImmutableKdTree<f64, 3>,
    len: usize,
}

impl std::fmt::Debug for CloudIndex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CloudIndex")
            .field("len", &self.len)
            .finish()
    }
}

impl CloudIndex {
    /// Builds the tree; an empty cloud is an error because every query on it
    /// would be meaningless.
    pub fn build(points: &[Point3<f64>]) -> Result<Self, Error> {
        if points.is_empty() {
            return Err(too_little("cannot index an empty cloud".into()));
        }
        let coords: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
        Ok(Self {
            tree: ImmutableKdTree::new_from_slice(&coords),
            len: points.len(),
        })
    }

    /// Number of indexed points.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always false: empty indices are refused at build time.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Index of the nearest point and its squared distance.
    pub fn nearest(&self, p: &Point3<f64>) -> (usize, f64) {
        let hit = self.tree.nearest_one::<SquaredEuclidean>(&[p.x, p.y, p.z]);
        (hit.item as usize, hit.distance)
    }

    /// Up to `max_nn` nearest points within `radius_m` (the query point
    /// itself included when indexed), nearest first, as (index, squared
    /// distance). `max_nn == 0` yields nothing.
    pub fn neighbours(&self, p: &Point3<f64>, radius_m: f64, max_nn: usize) -> Vec<(usize, f64)> {
        let Some(max_nn) = NonZero::new(max_nn) else {
            return Vec::new();
        };
        // kiddo's SquaredEuclidean takes the squared radius.
        self.tree
            .nearest_n_within::<SquaredEuclidean>(
                &[p.x, p.y, p.z],
                radius_m * radius_m,
                max_nn,
                true,
            )
            .into_iter()
            .map(|hit| (hit.item as usize, hit.distance))
            .collect()
    }
}

fn check_search(index: &CloudIndex, len: usize, radius_m: f64, max_nn: usize) -> Result<(), Error> {
    if index.len() != len {
        return Err(parameter(format!(
            "kd-tree indexes {} points but the cloud has {len}",
            index.len()
        )));
    }
    if !(radius_m.is_finite() && radius_m > 0.0) {
        return Err(parameter(format!(
            "search radius must be positive and finite, got {radius_m} m"
        )));
    }
    if max_nn < 3 {
        return Err(parameter(format!(
            "at least 3 neighbours are needed to fit a plane, max_nn is {max_nn}"
        )));
    }
    Ok(())
}

/// Smallest-variance direction of the neighbourhood, or `None` when the
/// covariance is degenerate (all neighbours coincide).
fn plane_normal(points: &[Point3<f64>], neighbours: &[(usize, f64)]) -> Option<Vector3<f64>> {
    let n = neighbours.len() as f64;
    let mean = neighbours
        .iter()
        .fold(Vector3::zeros(), |acc, &(j, _)| acc + points[j].coords)
        / n;
    let covariance = neighbours.iter().fold(Matrix3::zeros(), |acc, &(j, _)| {
        let d = points[j].coords - mean;
        acc + d * d.transpose()
    }) / n;
    if covariance.trace() <= 0.0 {
        return None;
    }
    let eigen = SymmetricEigen::new(covariance);
    let smallest = eigen.eigenvalues.imin();
    eigen.eigenvectors.column(smallest).try_normalize(1e-12)
}

fn parameter(reason: String) -> Error {
    GeometryError::Parameter {
        name: "point cloud".to_owned(),
        reason,
    }
    .into()
}

fn too_little(reason: String) -> Error {
    GeometryError::TooLittleData {
        what: "point cloud".to_owned(),
        reason,
    }
    .into()
}

fn non_finite(what: String) -> Error {
    GeometryError::NonFinite {
        what,
        value: "NaN or infinite".to_owned(),
    }
    .into()
}
