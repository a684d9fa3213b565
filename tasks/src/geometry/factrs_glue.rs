//! Everything that touches factrs types: the factor specs -> factrs graph
//! translation, nalgebra <-> factrs conversions and the translation-only GPS
//! residual. `pose_graph.rs` only drives the optimiser.

use factrs::containers::{FactorBuilder, Graph, Values};
use factrs::linalg::{ForwardProp, Numeric, VectorX};
use factrs::noise::GaussianNoise;
use factrs::residuals::{BetweenResidual, PriorResidual, Residual1};
use factrs::robust::Huber;
use factrs::variables::{SE3, SO3};
use nalgebra::{Const, Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

use super::pose_graph_params::{PoseGraphParams, Sigmas6};

/// `X(i)` is the factrs key of node `i`; typed so factrs rejects non-SE3 use.
/// In a private module because the macro declares a `pub struct`.
mod keys {
    use factrs::{assign_symbols, variables::SE3};
    assign_symbols!(X: SE3);
}
pub(super) use keys::X;

/// A factor as plain data. The factrs graph is rebuilt from these in
/// `optimize` because factrs's `Graph` holds `Box<dyn Residual>` without a
/// `Send` bound; keeping only nalgebra data makes `PoseGraph: Send + Clone`.
#[derive(Debug, Clone)]
pub(super) enum FactorSpec {
    Anchor {
        world_from_submap: Isometry3<f64>,
    },
    Between {
        a: u32,
        b: u32,
        a_from_b: Isometry3<f64>,
        sigmas: Sigmas6,
    },
    Gps {
        node: u32,
        position_in_world: Vector3<f64>,
        /// Per axis (east, north, up).
        sigma_m: Vector3<f64>,
    },
}

pub(super) fn build_values(world_from_submap: &[Isometry3<f64>]) -> Values {
    let mut values = Values::new();
    for (i, pose) in (0u32..).zip(world_from_submap) {
        values.insert(X(i), se3_from_isometry(pose));
    }
    values
}

pub(super) fn build_graph(factors: &[FactorSpec], params: &PoseGraphParams) -> Graph {
    let mut graph = Graph::with_capacity(factors.len());
    let has_gps = factors.iter().any(|f| matches!(f, FactorSpec::Gps { .. }));
    let [r0, r1, r2, t0, t1, t2] = if has_gps {
        params.anchor_with_gps
    } else {
        [params.anchor_sigma; 6]
    };
    for spec in factors {
        let factor = match spec {
            FactorSpec::Anchor { world_from_submap } => {
                let prior = PriorResidual::new(se3_from_isometry(world_from_submap));
                FactorBuilder::new1(prior, X(0))
                    .noise(GaussianNoise::<6>::from_diag_sigmas(r0, r1, r2, t0, t1, t2))
                    .build()
            }
            FactorSpec::Between {
                a,
                b,
                a_from_b,
                sigmas,
            } => {
                let [s0, s1, s2, s3, s4, s5] = *sigmas;
                let residual = BetweenResidual::new(se3_from_isometry(a_from_b));
                FactorBuilder::new2(residual, X(*a), X(*b))
                    .noise(GaussianNoise::<6>::from_diag_sigmas(s0, s1, s2, s3, s4, s5))
                    .build()
            }
            FactorSpec::Gps {
                node,
                position_in_world,
                sigma_m,
            } => FactorBuilder::new1(GpsPositionResidual::new(*position_in_world), X(*node))
                .noise(GaussianNoise::<3>::from_diag_sigmas(
                    sigma_m.x, sigma_m.y, sigma_m.z,
                ))
                .robust(Huber::new(params.gps_huber_k))
                .build(),
        };
        graph.add_factor(factor);
    }
    graph
}

/// GPS prior on the translation of `world_from_submap` only:
/// `r = t_world - p_gps` (3-D). The rotation columns of the Jacobian are zero,
/// which factrs's `PriorResidual<SE3>` cannot express (it is 6-D).
#[derive(Clone, Debug)]
pub(super) struct GpsPositionResidual {
    position_in_world: Vector3<f64>,
}

impl GpsPositionResidual {
    pub(super) fn new(position_in_world: Vector3<f64>) -> Self {
        Self { position_in_world }
    }
}

#[factrs::mark]
impl Residual1 for GpsPositionResidual {
    type Differ = ForwardProp<Const<6>>;
    type V1 = SE3;
    type DimIn = Const<6>;
    type DimOut = Const<3>;

    fn residual1<T: Numeric>(&self, world_from_submap: SE3<T>) -> VectorX<T> {
        let p = &self.position_in_world;
        let t = world_from_submap.xyz();
        VectorX::from_vec(vec![
            t[0] - T::from(p.x),
            t[1] - T::from(p.y),
            t[2] - T::from(p.z),
        ])
    }
}

pub(super) fn se3_from_isometry(iso: &Isometry3<f64>) -> SE3 {
    let q = iso.rotation.quaternion();
    let rot = SO3::from_xyzw(q.i, q.j, q.k, q.w);
    SE3::from_rot_trans(rot, iso.translation.vector)
}

pub(super) fn isometry_from_se3(pose: &SE3) -> Isometry3<f64> {
    let r = pose.rot();
    // Renormalise: LM updates keep the quaternion unit only up to rounding.
    let rotation = UnitQuaternion::from_quaternion(Quaternion::new(r.w(), r.x(), r.y(), r.z()));
    let t = pose.xyz();
    Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), rotation)
}
