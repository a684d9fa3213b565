//! The safe waypoint graph (Air-router's rules): nodes are the plan's waypoints (or a grid
//! inside the fence), edges join pairs at most `max_edge_m` apart whose segment stays inside
//! the inclusion fence and at least `no_fly_margin_m` from every exclusion fence; routes are
//! all-pairs shortest paths between the waypoints nearest the start and the goal.

use super::fence::{Fence, Polygon};
use super::plan::Plan;
use crate::{Error, LinkError};

/// How much further than the fence margin a generated grid point must be from the fence.
const GRID_SLACK_M: f64 = 0.05;

/// Air-router's defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraphRules {
    pub max_edge_m: f64,
    /// Exclusion fences dilated by this much.
    pub no_fly_margin_m: f64,
}

impl Default for GraphRules {
    fn default() -> Self {
        Self {
            max_edge_m: 100.0,
            no_fly_margin_m: 5.0,
        }
    }
}

/// A graph node: where, and what it was in the plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    pub enu: [f64; 2],
    pub label: String,
}

/// The most waypoints a graph takes (see [`WaypointGraph::build`]).
pub const MAX_NODES: usize = 2_000;

#[derive(Debug, Clone)]
pub struct WaypointGraph {
    nodes: Vec<Node>,
    /// Shortest-path length `dist[i * n + j]` (infinite when not connected).
    dist: Vec<f64>,
    /// First hop after `i` on the shortest path to `j`.
    next: Vec<Option<usize>>,
}

fn crosses_boundary(polygon: &Polygon, a: [f64; 2], b: [f64; 2]) -> bool {
    polygon
        .edges()
        .any(|(c, d)| super::fence::segment_segment_distance(a, b, c, d) == 0.0)
}

impl WaypointGraph {
    /// The graph over `nodes`; a node that no edge reaches is an error naming it.
    pub fn build(nodes: Vec<Node>, fence: &Fence, rules: &GraphRules) -> Result<Self, Error> {
        let n = nodes.len();
        if n == 0 {
            return Err(unusable("the waypoint graph has no waypoints".to_owned()));
        }
        // All-pairs paths cost n^2 memory and n^3 time at start-up: 2,000 nodes is 100 MB and
        // seconds; a fence kilometres wide at the default spacing would be gigabytes, hours.
        if n > MAX_NODES {
            return Err(unusable(format!(
                "{n} waypoints, at most {MAX_NODES}: a larger link.grid_spacing_m, or fewer \
                 waypoints in the plan"
            )));
        }
        for node in &nodes {
            let xy = node.enu;
            if !fence.inclusion.contains(xy) {
                return Err(unusable(format!(
                    "{} lies outside the inclusion fence",
                    node.label
                )));
            }
            if fence
                .exclusions
                .iter()
                .any(|x| x.segment_distance(xy, xy) < rules.no_fly_margin_m)
            {
                return Err(unusable(format!(
                    "{} lies within {} m of a no-fly zone",
                    node.label, rules.no_fly_margin_m
                )));
            }
        }
        let mut dist = vec![f64::INFINITY; n * n];
        let mut next = vec![None; n * n];
        for i in 0..n {
            dist[i * n + i] = 0.0;
            next[i * n + i] = Some(i);
            for j in (i + 1)..n {
                let (a, b) = (nodes[i].enu, nodes[j].enu);
                let d = (a[0] - b[0]).hypot(a[1] - b[1]);
                let safe = d <= rules.max_edge_m
                    && !crosses_boundary(&fence.inclusion, a, b)
                    && fence
                        .exclusions
                        .iter()
                        .all(|x| x.segment_distance(a, b) >= rules.no_fly_margin_m);
                if safe {
                    dist[i * n + j] = d;
                    dist[j * n + i] = d;
                    next[i * n + j] = Some(j);
                    next[j * n + i] = Some(i);
                }
            }
        }
        if n > 1 {
            for i in 0..n {
                if (0..n).all(|j| j == i || dist[i * n + j].is_infinite()) {
                    return Err(unusable(format!(
                        "{} has no safe edge (every neighbour is over {} m away or behind a no-fly zone)",
                        nodes[i].label, rules.max_edge_m
                    )));
                }
            }
        }
        // Floyd-Warshall with next hops: waypoint graphs are hundreds of nodes at most.
        for k in 0..n {
            for i in 0..n {
                let ik = dist[i * n + k];
                if ik.is_infinite() {
                    continue;
                }
                for j in 0..n {
                    let through = ik + dist[k * n + j];
                    if through < dist[i * n + j] {
                        dist[i * n + j] = through;
                        next[i * n + j] = next[i * n + k];
                    }
                }
            }
        }
        Ok(Self { nodes, dist, next })
    }

    /// The plan's waypoints as nodes.
    pub fn from_plan(plan: &Plan, fence: &Fence, rules: &GraphRules) -> Result<Self, Error> {
        let nodes = plan
            .waypoints
            .iter()
            .enumerate()
            .map(|(k, w)| {
                // Horizontal position on the home altitude's surface, so a waypoint's flight
                // altitude cannot shift it (by ~1 mm per 40 m at 100 m from home).
                let p = plan.horizontal_enu(&w.position);
                Node {
                    enu: [p.e, p.n],
                    label: format!("waypoint {k} (mission.items[{}])", w.item),
                }
            })
            .collect();
        Self::build(nodes, fence, rules)
    }

    /// Without waypoints: a square grid at `spacing_m` over the inclusion fence, keeping the
    /// points that are safe nodes.
    pub fn grid(fence: &Fence, spacing_m: f64, rules: &GraphRules) -> Result<Self, Error> {
        if !(spacing_m.is_finite() && spacing_m > 0.0 && spacing_m <= rules.max_edge_m) {
            return Err(unusable(format!(
                "grid spacing {spacing_m} m: expected > 0 and <= the longest edge ({} m)",
                rules.max_edge_m
            )));
        }
        let v = &fence.inclusion.vertices;
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in v {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let mut nodes = Vec::new();
        let cols = ((hi[0] - lo[0]) / spacing_m).floor() as usize;
        let rows = ((hi[1] - lo[1]) / spacing_m).floor() as usize;
        // Grid points outside a concave fence are dropped, so more may be looked at than
        // MAX_NODES, but not without bound (a vertex a degree off is 100 km of grid).
        let candidates = (cols + 1).saturating_mul(rows + 1);
        if candidates > 100 * MAX_NODES {
            return Err(unusable(format!(
                "a {spacing_m} m grid over the fence's {:.0} x {:.0} m bounding box is \
                 {candidates} points, far over the {MAX_NODES} waypoints a graph takes",
                hi[0] - lo[0],
                hi[1] - lo[1]
            )));
        }
        for r in 0..=rows {
            for c in 0..=cols {
                let xy = [lo[0] + c as f64 * spacing_m, lo[1] + r as f64 * spacing_m];
                // The slack keeps a point exactly at the margin out: the guard checks the
                // position again after its rounding to 1e-7 degrees (about a centimetre).
                let inside = fence.inclusion.contains(xy)
                    && fence.inclusion.boundary_distance(xy) >= fence.margin_m + GRID_SLACK_M;
                let clear = fence
                    .exclusions
                    .iter()
                    .all(|x| x.segment_distance(xy, xy) >= rules.no_fly_margin_m);
                if inside && clear {
                    nodes.push(Node {
                        enu: xy,
                        label: format!("grid point ({c}, {r})"),
                    });
                }
            }
        }
        Self::build(nodes, fence, rules)
    }

    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// The node nearest `p` (ties: lowest index); `None` for a non-finite `p`.
    pub fn nearest(&self, p: [f64; 2]) -> Option<usize> {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return None;
        }
        self.nodes
            .iter()
            .enumerate()
            .map(|(k, n)| ((n.enu[0] - p[0]).hypot(n.enu[1] - p[1]), k))
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
            .map(|(_, k)| k)
    }

    pub fn path_length_m(&self, from: usize, to: usize) -> f64 {
        self.dist[from * self.nodes.len() + to]
    }

    /// Node indices from `from` to `to` along the shortest path, both included.
    pub fn path(&self, from: usize, to: usize) -> Option<Vec<usize>> {
        let n = self.nodes.len();
        if from >= n || to >= n || self.dist[from * n + to].is_infinite() {
            return None;
        }
        let mut path = vec![from];
        let mut at = from;
        while at != to {
            at = self.next[at * n + to]?;
            path.push(at);
        }
        Some(path)
    }

    /// Hops (ENU) from the node nearest `from` to the node nearest `to`.
    pub fn route(&self, from: [f64; 2], to: [f64; 2]) -> Option<Vec<[f64; 2]>> {
        let (a, b) = (self.nearest(from)?, self.nearest(to)?);
        Some(
            self.path(a, b)?
                .into_iter()
                .map(|k| self.nodes[k].enu)
                .collect(),
        )
    }
}

/// The waypoint graph cannot be built: why.
fn unusable(reason: String) -> Error {
    LinkError::WaypointGraph(reason).into()
}
