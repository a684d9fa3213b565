//! Visiting order of frontier clusters: an asymmetric travelling-salesman problem on an
//! open path (HALO/FUEL global tour).
//!
//! Node 0 is the robot and every other node a cluster centroid. The robot never returns,
//! so the path ends wherever it is cheapest; equivalently, a closed tour in which every
//! edge into node 0 is free. Costs are asymmetric (climbing costs more than descending,
//! the robot's heading favours some directions), so no move here ever reverses a segment.
//!
//! Small problems (the common case) are solved exactly by Held-Karp; larger ones by a
//! deterministic local search with a fixed budget, so a replanning cycle has a bounded,
//! reproducible cost.

mod heuristic;
#[cfg(test)]
mod tests;

#[cfg(test)]
pub(crate) use heuristic::SplitMix64;
pub use heuristic::solve_heuristic;

/// The most non-start nodes [`solve_exact`] accepts: its table grows as `2^N · N`, and at
/// 20 it already takes about 170 MB.
pub const MAX_EXACT_NODES: usize = 20;

/// Why a cost matrix was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InvalidCosts {
    #[error("a cost matrix needs at least one node (the start)")]
    NoNodes,
    #[error("a {n}x{n} cost matrix needs {} entries, got {len}", n * n)]
    WrongLength { n: usize, len: usize },
    #[error("cost[{from}][{to}] is {value}: costs must be finite")]
    NotFinite { from: usize, to: usize, value: f64 },
    #[error("cost[{from}][{to}] is {value}: costs must be >= 0")]
    Negative { from: usize, to: usize, value: f64 },
}

/// Square travel costs between nodes; `cost(i, j)` is the cost of going from `i` to `j`.
/// Node 0 is the start.
#[derive(Debug, Clone, PartialEq)]
pub struct CostMatrix {
    n: usize,
    costs: Vec<f64>,
}

impl CostMatrix {
    /// Takes `n x n` costs in row-major order. The diagonal is ignored (stored as 0):
    /// a tour never goes from a node to itself, and callers often mark it with infinity.
    pub fn new(n: usize, mut costs: Vec<f64>) -> Result<Self, InvalidCosts> {
        if n == 0 {
            return Err(InvalidCosts::NoNodes);
        }
        if n.checked_mul(n) != Some(costs.len()) {
            return Err(InvalidCosts::WrongLength {
                n,
                len: costs.len(),
            });
        }
        for (index, value) in costs.iter_mut().enumerate() {
            let (from, to) = (index / n, index % n);
            if from == to {
                *value = 0.0;
            } else if !value.is_finite() {
                return Err(InvalidCosts::NotFinite {
                    from,
                    to,
                    value: *value,
                });
            } else if *value < 0.0 {
                return Err(InvalidCosts::Negative {
                    from,
                    to,
                    value: *value,
                });
            }
        }
        Ok(Self { n, costs })
    }

    /// Builds the matrix from `cost(from, to)`, called once per ordered pair, row by row.
    pub fn from_fn(
        n: usize,
        mut cost: impl FnMut(usize, usize) -> f64,
    ) -> Result<Self, InvalidCosts> {
        let costs = (0..n * n).map(|index| cost(index / n, index % n)).collect();
        Self::new(n, costs)
    }

    /// Cost of going from `from` to `to`.
    ///
    /// # Panics
    /// If `from` or `to` is not below [`len`](Self::len).
    pub fn cost(&self, from: usize, to: usize) -> f64 {
        assert!(
            from < self.n && to < self.n,
            "node out of range: {from} -> {to} with {} nodes",
            self.n
        );
        self.costs[from * self.n + to]
    }

    /// Number of nodes, the start included; never 0.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false (a matrix holds at least the start); here because `len` is.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Cost of following `order` from its first node to its last, without returning.
    ///
    /// # Panics
    /// If `order` names a node not below [`len`](Self::len).
    pub fn path_cost(&self, order: &[usize]) -> f64 {
        order
            .windows(2)
            .map(|edge| self.cost(edge[0], edge[1]))
            .sum()
    }

    fn row_major(&self) -> &[f64] {
        &self.costs
    }
}

/// A visiting order: starts at node 0 and holds every node exactly once.
#[derive(Debug, Clone, PartialEq)]
pub struct Tour {
    /// Nodes in visiting order, `order[0] == 0`.
    pub order: Vec<usize>,
    /// `path_cost(order)` of the matrix it was solved for.
    pub cost: f64,
    /// Whether `order` is proven optimal (Held-Karp) rather than a local optimum.
    pub exact: bool,
}

impl Tour {
    fn along(m: &CostMatrix, order: Vec<usize>, exact: bool) -> Self {
        let cost = m.path_cost(&order);
        Self { order, cost, exact }
    }
}

/// How [`solve_open_path`] trades optimality for time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    /// Up to this many non-start nodes the tour is exact; capped at [`MAX_EXACT_NODES`].
    /// Held-Karp at 12 takes well under a millisecond, at 16 tens of milliseconds.
    pub exact_max_nodes: usize,
    /// Move evaluations the heuristic may spend; counts work, not time, so the result
    /// does not depend on how loaded the machine is.
    pub iteration_budget: usize,
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            exact_max_nodes: 12,
            iteration_budget: heuristic::DEFAULT_BUDGET,
        }
    }
}

/// The cheapest open path from node 0 through every node: exact for up to
/// `opts.exact_max_nodes` non-start nodes, heuristic above.
pub fn solve_open_path(m: &CostMatrix, opts: &SolverOptions) -> Tour {
    if m.len() - 1 <= opts.exact_max_nodes.min(MAX_EXACT_NODES) {
        solve_exact(m)
    } else {
        solve_heuristic(m, opts.iteration_budget)
    }
}

/// The optimal open path, by Held-Karp dynamic programming over subsets of the non-start
/// nodes: `O(2^N · N^2)` time, `O(2^N · N)` memory. Among equally cheap paths the
/// lexicographically smallest order wins, so the result is reproducible.
///
/// # Panics
/// With more than [`MAX_EXACT_NODES`] non-start nodes.
pub fn solve_exact(m: &CostMatrix) -> Tour {
    let k = m.len() - 1;
    assert!(
        k <= MAX_EXACT_NODES,
        "Held-Karp with {k} nodes (at most {MAX_EXACT_NODES})"
    );
    if k <= 1 {
        return Tour::along(m, (0..m.len()).collect(), true);
    }
    // Bit b of a set stands for node b + 1. `cheapest[set * k + first]` is the cheapest
    // path that starts at `first` and visits the rest of `set`; it stays infinite where
    // `first` is not in `set`, so the inner loop runs over every node without testing
    // membership. Solving for path suffixes lets the order be rebuilt from the start,
    // taking the lowest node at every tie.
    let full = (1usize << k) - 1;
    let mut cheapest = vec![f64::INFINITY; (full + 1) * k];
    for first in 0..k {
        cheapest[(1 << first) * k + first] = 0.0;
    }
    let mut between = vec![0.0; k * k];
    for (index, cost) in between.iter_mut().enumerate() {
        *cost = m.cost(index / k + 1, index % k + 1);
    }
    let via = |out_of_first: &[f64], onward: &[f64]| {
        out_of_first
            .iter()
            .zip(onward)
            .fold(f64::INFINITY, |best, (out, on)| best.min(out + on))
    };
    for set in 1..=full {
        if set.is_power_of_two() {
            continue;
        }
        let (smaller, row) = cheapest.split_at_mut(set * k);
        let mut firsts = set;
        while firsts != 0 {
            let first = firsts.trailing_zeros() as usize;
            firsts &= firsts - 1;
            let rest = set & !(1 << first);
            row[first] = via(&between[first * k..][..k], &smaller[rest * k..][..k]);
        }
    }
    // Walk forward, each time to the lowest node through which the optimum is reached.
    let mut node =
        lowest_cheapest((0..k).map(|first| m.cost(0, first + 1) + cheapest[full * k + first]));
    let mut order = Vec::with_capacity(k + 1);
    order.push(0);
    let mut set = full;
    loop {
        order.push(node + 1);
        if set.is_power_of_two() {
            break;
        }
        set &= !(1 << node);
        let onward = &cheapest[set * k..][..k];
        let out_of_node = &between[node * k..][..k];
        node = lowest_cheapest(out_of_node.iter().zip(onward).map(|(out, on)| out + on));
    }
    Tour::along(m, order, true)
}

/// Index of the first minimum.
fn lowest_cheapest(costs: impl Iterator<Item = f64>) -> usize {
    let mut lowest = (0, f64::INFINITY);
    for (index, cost) in costs.enumerate() {
        if cost < lowest.1 {
            lowest = (index, cost);
        }
    }
    lowest.0
}
