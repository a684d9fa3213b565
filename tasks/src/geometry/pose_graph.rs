//! SE(3) pose graph over VGGT submaps, solved with Levenberg-Marquardt (factrs).
//!
//! Node pose = `world_from_submap`: the submap frame is the first camera of its
//! batch (x right, y down, z forward), the world frame is ENU in metres after
//! GPS scaling. Factors follow HALO's defaults:
//! - anchor prior on the first node, which fixes the gauge without GPS (sigma 1e-6); with
//!   GPS priors in the graph GPS fixes the position gauge, and the anchor keeps only an
//!   attitude-grade rotation prior (translation-only GPS barely sees roll about a leg),
//! - F3DR and colored-ICP relative poses between consecutive submaps (two
//!   parallel between factors, so the two front-ends vote independently),
//! - loop-closure between factors,
//! - GPS position priors on translation only (GPS says nothing about the
//!   camera's orientation), with a Huber loss so surviving outliers pull
//!   linearly instead of quadratically.
//!
//! factrs types stay private to this file: the public API speaks nalgebra so
//! the rest of HALO does not depend on the solver crate.

use std::cell::{Cell, RefCell};
use std::rc::Rc;

use factrs::containers::Values;
use factrs::optimizers::{
    BaseOptParams, LevenMarquardt, LevenParams, OptError, OptObserver, Optimizer,
};
use nalgebra::{Isometry3, Matrix3, Vector3};

use super::factrs_glue::{FactorSpec, X, build_graph, build_values, isometry_from_se3};
use super::gps_gate::{GpsDecision, GpsFix, GpsGate};
use super::guarded_solver::GuardedCholesky;
use super::pose_graph_params::check_sigmas;
pub use super::pose_graph_params::{PoseGraphParams, Sigmas6};
use crate::{Error, GeometryError};

type Result<T> = std::result::Result<T, Error>;

/// Index of a submap node, in insertion order (node 0 is the anchored one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct NodeId(pub u32);

impl std::fmt::Display for NodeId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// Which front-end produced a relative pose; selects the default sigma.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BetweenKind {
    /// Relative pose from the learned reconstruction (VGGT / F3DR) overlap.
    F3dr,
    /// Relative pose from colored ICP between consecutive submaps.
    Icp,
    /// Loop closure between non-consecutive submaps.
    LoopClosure,
}

/// Why LM stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Termination {
    /// Nothing to optimise (empty graph or zero cost).
    NothingToDo,
    /// The cost decrease fell below a tolerance.
    Converged,
    /// The iteration cap was hit; estimates hold the last iterate.
    MaxIterations,
    /// LM could not find a cost-decreasing step even with maximum damping;
    /// usually means it already sits in a minimum. Estimates hold the last
    /// accepted iterate.
    Stalled,
}

/// Outcome of one `optimize` call.
#[derive(Debug, Clone, PartialEq)]
pub struct SolveReport {
    /// Accepted LM steps.
    pub iterations: usize,
    /// Total (robust) cost before the solve, factrs convention `sum rho(|r|^2)`.
    pub initial_cost: f64,
    /// Total cost after the solve.
    pub final_cost: f64,
    /// Nodes in the graph.
    pub nodes: usize,
    /// Factors in the graph (anchor + betweens + GPS).
    pub factors: usize,
    /// Why the solver stopped.
    pub termination: Termination,
}

/// The pose graph: owns the factors and the current estimates.
#[derive(Clone)]
pub struct PoseGraph {
    params: PoseGraphParams,
    factors: Vec<FactorSpec>,
    /// Current estimate per node, indexed by `NodeId`.
    world_from_submap: Vec<Isometry3<f64>>,
    nodes: u32,
    /// Between-factor endpoints, kept to check connectivity before solving.
    edges: Vec<(u32, u32)>,
    gps_priors: usize,
}

impl std::fmt::Debug for PoseGraph {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PoseGraph")
            .field("params", &self.params)
            .field("nodes", &self.nodes)
            .field("factors", &self.factors.len())
            .field("between_factors", &self.edges.len())
            .field("gps_priors", &self.gps_priors)
            .finish()
    }
}

impl PoseGraph {
    /// Empty graph; fails if a sigma or tolerance is invalid.
    pub fn new(params: PoseGraphParams) -> Result<Self> {
        params.validate()?;
        Ok(Self {
            params,
            factors: Vec::new(),
            world_from_submap: Vec::new(),
            nodes: 0,
            edges: Vec::new(),
            gps_priors: 0,
        })
    }

    /// The parameters the graph was built with.
    pub fn params(&self) -> &PoseGraphParams {
        &self.params
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes as usize
    }

    /// True when no node was added yet.
    pub fn is_empty(&self) -> bool {
        self.nodes == 0
    }

    /// Number of factors (anchor, betweens, GPS priors).
    pub fn factor_count(&self) -> usize {
        self.factors.len()
    }

    /// Number of GPS priors added.
    pub fn gps_prior_count(&self) -> usize {
        self.gps_priors
    }

    /// Adds a submap node with its initial `world_from_submap` guess (e.g. the
    /// previous optimised pose chained with the F3DR relative pose). The first
    /// node also gets the anchor prior at this pose, which fixes the gauge until a GPS prior
    /// is added.
    pub fn add_node(&mut self, world_from_submap_initial: Isometry3<f64>) -> Result<NodeId> {
        check_isometry(&world_from_submap_initial)
            .map_err(|value| non_finite(format!("initial pose for node {}", self.nodes), value))?;
        if self.nodes == u32::MAX {
            return Err(GeometryError::GraphFull.into());
        }
        let id = self.nodes;
        if id == 0 {
            self.factors.push(FactorSpec::Anchor {
                world_from_submap: world_from_submap_initial,
            });
        }
        self.world_from_submap.push(world_from_submap_initial);
        self.nodes += 1;
        Ok(NodeId(id))
    }

    /// Adds a relative-pose factor `a_from_b` (pose of `b` in `a`'s frame) with
    /// the default sigmas of `kind`.
    pub fn add_between(
        &mut self,
        a: NodeId,
        b: NodeId,
        a_from_b: Isometry3<f64>,
        kind: BetweenKind,
    ) -> Result<()> {
        let sigmas = match kind {
            BetweenKind::F3dr => self.params.f3dr_sigma,
            BetweenKind::Icp => self.params.icp_sigma,
            BetweenKind::LoopClosure => self.params.loop_sigma,
        };
        self.add_between_with_sigmas(a, b, a_from_b, sigmas)
    }

    /// Like [`add_between`](Self::add_between) with explicit sigmas, e.g. a
    /// loop closure weighted by its ICP fitness.
    pub fn add_between_with_sigmas(
        &mut self,
        a: NodeId,
        b: NodeId,
        a_from_b: Isometry3<f64>,
        sigmas: Sigmas6,
    ) -> Result<()> {
        self.check_node(a)?;
        self.check_node(b)?;
        if a == b {
            return Err(GeometryError::SelfLoop { node: a.0 }.into());
        }
        check_isometry(&a_from_b)
            .map_err(|value| non_finite(format!("measurement between {a} and {b}"), value))?;
        check_sigmas(&format!("sigma of factor between {a} and {b}"), &sigmas)?;
        self.factors.push(FactorSpec::Between {
            a: a.0,
            b: b.0,
            a_from_b,
            sigmas,
        });
        self.edges.push((a.0, b.0));
        Ok(())
    }

    /// Adds a GPS position prior with the default sigma (translation only).
    pub fn add_gps_prior(&mut self, node: NodeId, position_in_world: Vector3<f64>) -> Result<()> {
        self.add_gps_prior_with_sigmas(node, position_in_world, self.params.gps_sigma_m)
    }

    /// Adds a GPS position prior with its own isotropic sigma in metres.
    pub fn add_gps_prior_with_sigma(
        &mut self,
        node: NodeId,
        position_in_world: Vector3<f64>,
        sigma_m: f64,
    ) -> Result<()> {
        self.add_gps_prior_with_sigmas(node, position_in_world, Vector3::repeat(sigma_m))
    }

    /// Adds a GPS position prior with a sigma per axis (east, north, up) in metres (e.g.
    /// from the receiver's HDOP and VDOP).
    pub fn add_gps_prior_with_sigmas(
        &mut self,
        node: NodeId,
        position_in_world: Vector3<f64>,
        sigma_m: Vector3<f64>,
    ) -> Result<()> {
        self.check_node(node)?;
        if !position_in_world.iter().all(|v| v.is_finite()) {
            return Err(non_finite(
                format!("GPS position on node {node}"),
                format!("{position_in_world:?}"),
            ));
        }
        check_sigmas(&format!("GPS sigma on node {node}"), sigma_m.as_slice())?;
        self.factors.push(FactorSpec::Gps {
            node: node.0,
            position_in_world,
            sigma_m,
        });
        self.gps_priors += 1;
        Ok(())
    }

    /// Gates a GPS fix against the node's current estimate and adds the prior
    /// only when the gate accepts it. `estimate_position_cov` is the 3x3
    /// covariance of the current position estimate (world frame, m^2). A
    /// dropout (`None`) or a rejected fix adds nothing.
    pub fn add_gps_prior_gated(
        &mut self,
        gate: &mut GpsGate,
        node: NodeId,
        fix: Option<GpsFix>,
        estimate_position_cov: &Matrix3<f64>,
    ) -> Result<GpsDecision> {
        let predicted = self.world_from_submap(node)?.translation.vector;
        let decision = gate.check(&predicted, estimate_position_cov, fix.as_ref())?;
        if let (GpsDecision::Accepted { .. }, Some(fix)) = (&decision, fix) {
            self.add_gps_prior_with_sigmas(node, fix.position_in_world, fix.sigma_m)?;
        }
        Ok(decision)
    }

    /// Current estimate of `world_from_submap` for `node`.
    pub fn world_from_submap(&self, node: NodeId) -> Result<Isometry3<f64>> {
        self.check_node(node)?;
        self.world_from_submap
            .get(node.0 as usize)
            .copied()
            .ok_or_else(|| {
                GeometryError::UnknownNode {
                    node: node.0,
                    nodes: self.nodes,
                }
                .into()
            })
    }

    /// Runs LM over the whole graph starting from the current estimates and
    /// stores the result. An empty graph is a no-op (`Termination::NothingToDo`).
    /// On `Err` the estimates are left unchanged.
    pub fn optimize(&mut self) -> Result<SolveReport> {
        let mut report = SolveReport {
            iterations: 0,
            initial_cost: 0.0,
            final_cost: 0.0,
            nodes: self.len(),
            factors: self.factors.len(),
            termination: Termination::NothingToDo,
        };
        if self.nodes == 0 {
            return Ok(report);
        }
        // A component without a path to the anchor has free rotation (GPS
        // is translation-only), i.e. a singular system: refuse it up front
        // instead of letting the Cholesky factorisation fail.
        self.check_connected()?;
        let graph = build_graph(&self.factors, &self.params);
        let start = build_values(&self.world_from_submap);
        report.initial_cost = graph.error(&start);
        if !report.initial_cost.is_finite() {
            return Err(solver(format!("initial cost is {}", report.initial_cost)));
        }

        let lm_params = LevenParams {
            base: BaseOptParams {
                max_iterations: self.params.max_iterations,
                error_tol_relative: self.params.relative_tolerance,
                error_tol_absolute: self.params.absolute_tolerance,
                error_tol: 0.0,
            },
            ..LevenParams::default()
        };
        let mut lm = LevenMarquardt::new(lm_params, graph);
        // factrs reports neither the iteration count nor the last iterate on
        // `FailedToStep`, so an observer records both.
        let tracker = StepTracker::default();
        lm.add_observer(tracker.clone());
        // factrs's own Cholesky panics on a failed factorisation, and the release build
        // aborts on panic: this one hands LM a zero step instead and says why, so bad
        // geometry becomes an error here rather than the end of the flight process.
        let cholesky = GuardedCholesky::default();
        let failure = std::rc::Rc::clone(&cholesky.failure);
        lm.set_solver(cholesky);
        let outcome = lm.optimize(start.clone());
        if let Some(why) = failure.borrow_mut().take() {
            return Err(solver(why));
        }

        let (values, termination) = match outcome {
            Ok(values) => (values, Termination::Converged),
            Err(OptError::MaxIterations(values)) => (values, Termination::MaxIterations),
            Err(OptError::FailedToStep) => match tracker.last.take() {
                Some(values) => (values, Termination::Stalled),
                None => (start, Termination::Stalled),
            },
            Err(OptError::InvalidSystem) => {
                return Err(solver("invalid linear system".into()));
            }
        };
        let final_cost = lm.graph().error(&values);
        if !final_cost.is_finite() {
            return Err(solver(format!("final cost is {final_cost}")));
        }
        let estimates = (0..self.nodes)
            .map(|i| {
                values
                    .get(X(i))
                    .map(isometry_from_se3)
                    .filter(|pose| check_isometry(pose).is_ok())
                    .ok_or_else(|| solver(format!("no finite estimate for node {i}")))
            })
            .collect::<Result<Vec<_>>>()?;
        self.world_from_submap = estimates;
        report.iterations = tracker.steps.get();
        report.final_cost = final_cost;
        report.termination = if report.initial_cost == 0.0 {
            Termination::NothingToDo
        } else {
            termination
        };
        Ok(report)
    }

    fn check_node(&self, node: NodeId) -> Result<()> {
        if node.0 < self.nodes {
            Ok(())
        } else {
            Err(GeometryError::UnknownNode {
                node: node.0,
                nodes: self.nodes,
            }
            .into())
        }
    }

    fn check_connected(&self) -> Result<()> {
        let mut parent: Vec<u32> = (0..self.nodes).collect();
        fn root(parent: &mut [u32], mut i: u32) -> u32 {
            while parent[i as usize] != i {
                let grand = parent[parent[i as usize] as usize];
                parent[i as usize] = grand;
                i = grand;
            }
            i
        }
        for &(a, b) in &self.edges {
            let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
            parent[ra.max(rb) as usize] = ra.min(rb);
        }
        match (1..self.nodes).find(|&i| root(&mut parent, i) != root(&mut parent, 0)) {
            Some(node) => Err(GeometryError::NotConnected { node }.into()),
            None => Ok(()),
        }
    }
}

/// Counts accepted LM steps and keeps the latest iterate.
#[derive(Clone, Default)]
struct StepTracker {
    steps: Rc<Cell<usize>>,
    last: Rc<RefCell<Option<Values>>>,
}

impl OptObserver for StepTracker {
    fn on_step(&self, values: &Values, _time: i64) {
        self.steps.set(self.steps.get() + 1);
        *self.last.borrow_mut() = Some(values.clone());
    }
}

fn check_isometry(iso: &Isometry3<f64>) -> std::result::Result<(), String> {
    let q = iso.rotation.quaternion();
    if !iso.translation.vector.iter().all(|v| v.is_finite()) {
        return Err(format!("translation {:?}", iso.translation.vector));
    }
    if !q.coords.iter().all(|v| v.is_finite()) {
        return Err(format!("rotation {:?}", q.coords));
    }
    Ok(())
}

fn non_finite(what: String, value: String) -> Error {
    GeometryError::NonFinite { what, value }.into()
}

fn solver(reason: String) -> Error {
    GeometryError::Solver { reason }.into()
}
