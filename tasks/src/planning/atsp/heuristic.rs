//! Local search for open paths too long for Held-Karp.
//!
//! The path is kept as a closed tour `0, …, 0` whose last edge (back into the start) costs
//! nothing, so the free end of the path needs no special case. The move is the one 3-opt
//! reconnection that keeps every segment's direction: exchanging two adjacent segments,
//! `a B C d → a C B d` (Or-opt is the case of a short `B` or `C`). Reversing a segment
//! would change its cost on an asymmetric matrix, so no move does.
//!
//! Scanning all `O(n^3)` exchanges after every change is too slow, so an exchange is
//! found from one of its new edges, taken cheapest first from each node's successor
//! list, and a scan stops as soon as the gain so far cannot be positive (see
//! `Search::improving_exchange`). Local optima are escaped by iterated local search:
//! double-bridge kicks, a little slack in accepting worse tours, and a restart from a
//! random order when kicks stop paying. Every random choice comes from a fixed-seed
//! generator, so the same matrix and budget always give the same tour.

use std::collections::VecDeque;

use super::{CostMatrix, Tour};

/// Move evaluations by default: one to two milliseconds on 30 to 60 nodes, and enough to
/// find the optimum of every 10 to 12 node test instance.
pub(super) const DEFAULT_BUDGET: usize = 100_000;

/// Smallest gain counted as an improvement, so rounding noise cannot make moves cycle.
const EPSILON: f64 = 1e-9;

/// Successors per node that an exchange may link to. Good tours rarely use an edge out
/// of a node that is not among its cheapest few, and the lists bound each scan.
const CANDIDATES: usize = 16;

/// Longest segment a kick moves: short segments keep the kicked tour near the good one.
const KICK_SEGMENT: usize = 8;

/// A kicked tour up to this fraction above the best is still kicked from, so the search
/// can cross a ridge instead of circling one local optimum.
const SLACK: f64 = 0.03;

/// Kicks without a new best before the search restarts from a random order.
const STALL_KICKS: usize = 100;

/// A good open path from node 0 through every node, spending at most `budget` move
/// evaluations after construction (nearest neighbour and cheapest insertion, `O(n^3)`).
pub fn solve_heuristic(m: &CostMatrix, budget: usize) -> Tour {
    let n = m.len();
    if n <= 2 {
        return Tour::along(m, (0..n).collect(), true);
    }
    let mut search = Search::new(m, budget);
    let mut best = Path::new(nearest_neighbour(m));
    search.descend(&mut best, 0..n);
    let mut best_cost = search.tour_cost(&best.tour);
    let mut candidate = Path::new(cheapest_insertion(m));
    search.descend(&mut candidate, 0..n);
    let cost = search.tour_cost(&candidate.tour);
    if cost < best_cost - EPSILON {
        (best, best_cost) = (candidate.clone(), cost);
    }
    // A kick needs three movable nodes; with two the descent is already exact.
    if n > 3 {
        let mut random = SplitMix64(0x9E37_79B9_7F4A_7C15);
        let (mut current, mut current_cost) = (best.clone(), best_cost);
        let mut stalled = 0;
        while search.evaluations_left > 0 {
            candidate.clone_from(&current);
            let restart = stalled >= STALL_KICKS;
            if restart {
                stalled = 0;
                candidate.shuffle(&mut random);
                search.descend(&mut candidate, 0..n);
            } else {
                stalled += 1;
                let tails = candidate
                    .double_bridge(&mut random)
                    .map(|cut| candidate.tour[cut - 1]);
                search.descend(&mut candidate, tails);
            }
            let cost = search.tour_cost(&candidate.tour);
            if cost < best_cost - EPSILON {
                best.clone_from(&candidate);
                best_cost = cost;
                stalled = 0;
            }
            if restart || cost < current_cost - EPSILON || cost < best_cost * (1.0 + SLACK) {
                current.clone_from(&candidate);
                current_cost = cost;
            }
        }
    }
    let mut order = best.tour;
    order.pop();
    Tour::along(m, order, false)
}

/// From each node on to the cheapest unvisited one.
fn nearest_neighbour(m: &CostMatrix) -> Vec<usize> {
    let n = m.len();
    let mut visited = vec![false; n];
    visited[0] = true;
    let mut order = Vec::with_capacity(n + 1);
    order.push(0);
    let mut at = 0;
    for _ in 1..n {
        let mut next = None;
        for to in (1..n).filter(|&to| !visited[to]) {
            if next.is_none_or(|best| m.cost(at, to) < m.cost(at, best)) {
                next = Some(to);
            }
        }
        let Some(next) = next else { break };
        visited[next] = true;
        order.push(next);
        at = next;
    }
    order
}

/// Grows the path by the (node, place) pair that adds the least cost, each round.
fn cheapest_insertion(m: &CostMatrix) -> Vec<usize> {
    let n = m.len();
    let mut inserted = vec![false; n];
    inserted[0] = true;
    let mut order = Vec::with_capacity(n + 1);
    order.push(0);
    for _ in 1..n {
        let (mut best_added, mut best_node, mut best_after) = (f64::INFINITY, 0, 0);
        for node in (1..n).filter(|&node| !inserted[node]) {
            for after in 0..order.len() {
                let from = order[after];
                let added = match order.get(after + 1) {
                    Some(&to) => m.cost(from, node) + m.cost(node, to) - m.cost(from, to),
                    None => m.cost(from, node),
                };
                if added < best_added {
                    (best_added, best_node, best_after) = (added, node, after);
                }
            }
        }
        inserted[best_node] = true;
        order.insert(best_after + 1, best_node);
    }
    order
}

/// A closed tour `0, …, 0` and where each node sits in it.
#[derive(Clone)]
struct Path {
    tour: Vec<usize>,
    /// `tour[position[v]] == v`; node 0 is placed at the end, where it follows the path.
    position: Vec<usize>,
}

impl Path {
    fn new(mut order: Vec<usize>) -> Self {
        let mut position = vec![0; order.len()];
        order.push(0);
        for (at, &node) in order.iter().enumerate() {
            position[node] = at;
        }
        Self {
            tour: order,
            position,
        }
    }

    fn end(&self) -> usize {
        self.tour.len() - 1
    }

    /// `tour[i..j]` and `tour[j..k]` trade places.
    fn exchange(&mut self, i: usize, j: usize, k: usize) {
        self.tour[i..k].rotate_left(j - i);
        self.reindex(i, k);
    }

    fn reindex(&mut self, from: usize, to: usize) {
        for at in from..to {
            self.position[self.tour[at]] = at;
        }
    }

    /// Puts the non-start nodes in a uniformly random order.
    fn shuffle(&mut self, random: &mut SplitMix64) {
        let end = self.end();
        for at in (2..end).rev() {
            let other = 1 + random.below(at);
            self.tour.swap(at, other);
        }
        self.reindex(1, end);
    }

    /// Swaps two short, non-adjacent segments, `a B C D e → a D C B e`: four new edges
    /// that no single exchange undoes, so the descent settles somewhere new. Returns the
    /// four cuts, the positions just after the new edges.
    fn double_bridge(&mut self, random: &mut SplitMix64) -> [usize; 4] {
        let movable = self.end() - 1;
        let longest = KICK_SEGMENT.min(movable / 3).max(1);
        let lengths = [(); 3].map(|()| 1 + random.below(longest));
        let total: usize = lengths.iter().sum();
        let i = 1 + random.below(movable - total + 1);
        let (j, k, l) = (i + lengths[0], i + lengths[0] + lengths[1], i + total);
        self.tour[i..l].rotate_left(k - i);
        // Now D B C; one more rotation of `B C` gives D C B.
        let d = l - k;
        self.tour[i + d..l].rotate_left(j - i);
        self.reindex(i, l);
        [i, i + d, l - (j - i), l]
    }
}

/// Costs of the closed tour, successor lists, and what is left of the budget.
struct Search {
    n: usize,
    /// Row-major costs with every edge into node 0 free.
    costs: Vec<f64>,
    /// Row `v`: the cheapest successors of `v` and their costs, cheapest first (ties:
    /// lowest index), [`CANDIDATES`] of them.
    successors: Vec<(usize, f64)>,
    width: usize,
    /// Tails of the edges an improving exchange may start from. A node leaves the queue
    /// once nothing improves from it and comes back only when an edge near it changes.
    queue: VecDeque<usize>,
    queued: Vec<bool>,
    evaluations_left: usize,
}

impl Search {
    fn new(m: &CostMatrix, budget: usize) -> Self {
        let n = m.len();
        let mut costs = m.row_major().to_vec();
        for row in costs.chunks_exact_mut(n) {
            row[0] = 0.0;
        }
        let width = CANDIDATES.min(n - 1);
        let mut successors = Vec::with_capacity(n * width);
        let mut row_nodes = Vec::with_capacity(n);
        for (from, row) in costs.chunks_exact(n).enumerate() {
            row_nodes.clear();
            row_nodes.extend((0..n).filter(|&to| to != from));
            row_nodes.sort_by(|&x, &y| row[x].total_cmp(&row[y]));
            successors.extend(row_nodes[..width].iter().map(|&to| (to, row[to])));
        }
        let queued = vec![false; n];
        Self {
            n,
            costs,
            successors,
            width,
            queue: VecDeque::with_capacity(n),
            queued,
            evaluations_left: budget,
        }
    }

    fn cost(&self, from: usize, to: usize) -> f64 {
        self.costs[from * self.n + to]
    }

    fn tour_cost(&self, tour: &[usize]) -> f64 {
        tour.windows(2)
            .map(|edge| self.cost(edge[0], edge[1]))
            .sum()
    }

    fn successors(&self, from: usize) -> &[(usize, f64)] {
        &self.successors[from * self.width..(from + 1) * self.width]
    }

    /// Applies improving exchanges, starting from the edges out of `tails`, until none is
    /// left or the budget is spent.
    fn descend(&mut self, path: &mut Path, tails: impl IntoIterator<Item = usize>) {
        for tail in tails {
            self.enqueue(tail);
        }
        while let Some(tail) = self.queue.pop_front() {
            self.queued[tail] = false;
            if self.evaluations_left == 0 {
                continue;
            }
            // Node 0 sits at both ends of the tour; its outgoing edge is the first.
            let cut = if tail == 0 {
                1
            } else {
                path.position[tail] + 1
            };
            let mut left = self.evaluations_left;
            let exchange = self.improving_exchange(path, cut, &mut left);
            self.evaluations_left = left;
            if let Some([i, j, k]) = exchange {
                let changed = [i, j, k].map(|cut| path.tour[cut - 1]);
                path.exchange(i, j, k);
                for tail in changed {
                    self.enqueue(tail);
                }
            }
        }
    }

    fn enqueue(&mut self, tail: usize) {
        if !self.queued[tail] {
            self.queued[tail] = true;
            self.queue.push_back(tail);
        }
    }

    /// An improving exchange of `tour[i..j]` and `tour[j..k]` with a cut at `x`.
    ///
    /// Write `tail(x) = tour[x - 1]`, `head(x) = tour[x]` for a cut `x`, and
    /// `term(x, y) = c(tail(x), head(x)) - c(tail(x), head(y))`: what re-linking the node
    /// before cut `x` to the node after cut `y` saves. The exchange gains
    /// `term(i, j) + term(j, k) + term(k, i)`; by the cycle lemma, some rotation of these
    /// three terms has all partial sums positive. So from `x`, candidates for `y` come
    /// from `tail(x)`'s successors while the first term is positive, then candidates for
    /// `z` from `tail(y)`'s while the first two sum to a positive gain.
    fn improving_exchange(&self, path: &Path, x: usize, left: &mut usize) -> Option<[usize; 3]> {
        let (tour, position) = (&path.tour, &path.position);
        let (tail_x, head_x) = (tour[x - 1], tour[x]);
        let linked_x = self.cost(tail_x, head_x);
        for &(head_y, relinked_x) in self.successors(tail_x) {
            let gain_1 = linked_x - relinked_x;
            if gain_1 <= 0.0 || *left == 0 {
                return None;
            }
            *left -= 1;
            let y = position[head_y];
            let tail_y = tour[y - 1];
            let gain_1_unlinked = gain_1 + self.cost(tail_y, head_y);
            for &(head_z, relinked_y) in self.successors(tail_y) {
                let gain_2 = gain_1_unlinked - relinked_y;
                if gain_2 <= 0.0 || *left == 0 {
                    break;
                }
                *left -= 1;
                let z = position[head_z];
                if !in_cyclic_order(x, y, z) {
                    continue;
                }
                let tail_z = tour[z - 1];
                let gain = gain_2 + self.cost(tail_z, head_z) - self.cost(tail_z, head_x);
                if gain > EPSILON {
                    let mut cuts = [x, y, z];
                    cuts.sort_unstable();
                    return Some(cuts);
                }
            }
        }
        None
    }
}

/// Whether three cuts are distinct and, read around the cycle `x → y → z → x`, in tour
/// order: `x < y < z` or a rotation of it.
fn in_cyclic_order(x: usize, y: usize, z: usize) -> bool {
    let descents = usize::from(x > y) + usize::from(y > z) + usize::from(z > x);
    x != y && y != z && z != x && descents == 1
}

/// Fixed-seed generator for kicks (and the tests' instances): reproducible, no dependencies.
pub(crate) struct SplitMix64(pub(crate) u64);

impl SplitMix64 {
    pub(crate) fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform enough in `0..bound` for choosing cut points (bound is small).
    fn below(&mut self, bound: usize) -> usize {
        (self.next() % bound as u64) as usize
    }

    /// Uniform in [0, 1).
    #[cfg(test)]
    pub(crate) fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}
