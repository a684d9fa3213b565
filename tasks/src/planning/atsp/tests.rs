#![allow(clippy::unwrap_used)]

use super::*;

/// Seeded, so every failing instance can be rebuilt from its seed.
use super::heuristic::SplitMix64;

/// Every entry independent in [0, 100): no triangle inequality, strongly asymmetric.
fn uniform(n: usize, seed: u64) -> CostMatrix {
    let mut random = SplitMix64(seed);
    CostMatrix::from_fn(n, |_, _| 100.0 * random.unit()).unwrap()
}

/// What the planner sees: distance between points in a 100 m x 100 m x 20 m box, plus a
/// penalty for climbing.
fn terrain(n: usize, seed: u64) -> CostMatrix {
    let mut random = SplitMix64(seed);
    let points: Vec<[f64; 3]> = (0..n)
        .map(|_| {
            [
                100.0 * random.unit(),
                100.0 * random.unit(),
                20.0 * random.unit(),
            ]
        })
        .collect();
    CostMatrix::from_fn(n, |i, j| {
        let [a, b] = [points[i], points[j]];
        let distance =
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        distance + 0.5 * (b[2] - a[2]).max(0.0)
    })
    .unwrap()
}

/// Cheapest open path over all orders of the non-start nodes.
fn brute_force(m: &CostMatrix) -> f64 {
    fn extend(
        m: &CostMatrix,
        order: &mut Vec<usize>,
        left: &mut Vec<usize>,
        so_far: f64,
        best: &mut f64,
    ) {
        if left.is_empty() {
            *best = best.min(so_far);
            return;
        }
        for index in 0..left.len() {
            let node = left.swap_remove(index);
            let step = m.cost(*order.last().unwrap(), node);
            order.push(node);
            extend(m, order, left, so_far + step, best);
            order.pop();
            left.push(node);
            let last = left.len() - 1;
            left.swap(index, last);
        }
    }
    let mut best = f64::INFINITY;
    extend(m, &mut vec![0], &mut (1..m.len()).collect(), 0.0, &mut best);
    best
}

fn assert_valid(m: &CostMatrix, tour: &Tour) {
    assert_eq!(tour.order.len(), m.len(), "{:?}", tour.order);
    assert_eq!(tour.order[0], 0, "{:?}", tour.order);
    let mut seen = vec![false; m.len()];
    for &node in &tour.order {
        assert!(
            node < m.len() && !seen[node],
            "not a permutation: {:?}",
            tour.order
        );
        seen[node] = true;
    }
    assert_eq!(tour.cost, m.path_cost(&tour.order));
}

#[test]
fn exact_matches_brute_force() {
    for n in 1..=9 {
        for seed in 0..30 {
            for m in [uniform(n, seed), terrain(n, seed)] {
                let tour = solve_exact(&m);
                assert_valid(&m, &tour);
                assert!(tour.exact);
                let optimum = brute_force(&m);
                assert!(
                    (tour.cost - optimum).abs() < 1e-9,
                    "n {n} seed {seed}: {} vs {optimum}",
                    tour.cost
                );
            }
        }
    }
}

#[test]
fn exact_ignores_the_cost_of_returning() {
    // A closed tour would go 0 -> 2 -> 1 -> 0 (cost 3); the open path stops at 1 or 2.
    let m = CostMatrix::new(3, vec![0.0, 1.0, 1.0, 1.0, 0.0, 5.0, 50.0, 1.0, 0.0]).unwrap();
    let tour = solve_exact(&m);
    assert_eq!(tour.order, [0, 2, 1]);
    assert_eq!(tour.cost, 2.0);
}

#[test]
fn exact_breaks_ties_towards_low_indices() {
    let m = CostMatrix::from_fn(6, |_, _| 1.0).unwrap();
    assert_eq!(solve_exact(&m).order, [0, 1, 2, 3, 4, 5]);
}

#[test]
fn trivial_sizes() {
    let alone = CostMatrix::new(1, vec![0.0]).unwrap();
    let pair = CostMatrix::new(2, vec![0.0, 3.0, 7.0, 0.0]).unwrap();
    for solve in [solve_exact, |m: &CostMatrix| solve_heuristic(m, 100)] {
        assert_eq!(
            solve(&alone),
            Tour {
                order: vec![0],
                cost: 0.0,
                exact: true
            }
        );
        assert_eq!(
            solve(&pair),
            Tour {
                order: vec![0, 1],
                cost: 3.0,
                exact: true
            }
        );
    }
}

/// Worst heuristic/optimum ratio over `instances` matrices of `n` nodes.
fn worst_ratio(n: usize, instances: u64, make: fn(usize, u64) -> CostMatrix) -> f64 {
    let mut worst: f64 = 1.0;
    for seed in 0..instances {
        let m = make(n, 1000 + seed);
        let optimum = solve_exact(&m).cost;
        let found = solve_heuristic(&m, SolverOptions::default().iteration_budget);
        assert_valid(&m, &found);
        assert!(!found.exact);
        assert!(
            found.cost >= optimum - 1e-9,
            "seed {seed}: heuristic beats the optimum"
        );
        worst = worst.max(found.cost / optimum);
    }
    worst
}

#[test]
fn heuristic_is_near_optimal_on_planner_instances() {
    for n in [11, 12, 13] {
        let worst = worst_ratio(n, 50, terrain);
        println!(
            "terrain, {} non-start nodes: worst heuristic/exact {worst:.4}",
            n - 1
        );
        assert!(worst <= 1.02, "{} nodes: {worst}", n - 1);
    }
}

#[test]
fn heuristic_is_near_optimal_on_uniform_random_costs() {
    for n in [11, 12, 13] {
        let worst = worst_ratio(n, 50, uniform);
        println!(
            "uniform, {} non-start nodes: worst heuristic/exact {worst:.4}",
            n - 1
        );
        assert!(worst <= 1.02, "{} nodes: {worst}", n - 1);
    }
}

#[test]
fn heuristic_solves_tiny_instances() {
    for n in 3..=8 {
        for seed in 0..20 {
            for m in [uniform(n, seed), terrain(n, seed)] {
                let found = solve_heuristic(&m, 5_000);
                assert_valid(&m, &found);
                let optimum = solve_exact(&m).cost;
                assert!(
                    (found.cost - optimum).abs() < 1e-9,
                    "n {n} seed {seed}: {} vs {optimum}",
                    found.cost
                );
            }
        }
    }
}

#[test]
fn heuristic_without_budget_still_gives_a_tour() {
    for n in [3, 4, 20, 45] {
        let m = uniform(n, 7);
        assert_valid(&m, &solve_heuristic(&m, 0));
    }
}

#[test]
fn heuristic_improves_on_its_constructions() {
    for seed in 0..20 {
        let m = uniform(40, seed);
        let searched = solve_heuristic(&m, 100_000).cost;
        let constructed = solve_heuristic(&m, 0).cost;
        assert!(
            searched < constructed,
            "seed {seed}: {searched} vs {constructed}"
        );
    }
}

#[test]
fn same_input_same_tour() {
    for seed in 0..5 {
        let m = terrain(40, seed);
        let opts = SolverOptions::default();
        assert_eq!(
            solve_open_path(&m, &opts),
            solve_open_path(&m.clone(), &opts)
        );
        let m = terrain(10, seed);
        assert_eq!(
            solve_open_path(&m, &opts),
            solve_open_path(&m.clone(), &opts)
        );
    }
}

#[test]
fn open_path_switches_to_the_heuristic_above_the_exact_limit() {
    let opts = SolverOptions::default();
    assert!(solve_open_path(&terrain(13, 1), &opts).exact);
    assert!(!solve_open_path(&terrain(14, 1), &opts).exact);
    let all_heuristic = SolverOptions {
        exact_max_nodes: 0,
        ..opts
    };
    assert!(!solve_open_path(&terrain(5, 1), &all_heuristic).exact);
    let beyond_held_karp = SolverOptions {
        exact_max_nodes: usize::MAX,
        iteration_budget: 1000,
    };
    assert!(!solve_open_path(&terrain(MAX_EXACT_NODES + 2, 1), &beyond_held_karp).exact);
    for n in [31, 61] {
        for seed in 0..5 {
            for m in [terrain(n, seed), uniform(n, seed)] {
                let tour = solve_open_path(&m, &opts);
                assert!(!tour.exact);
                assert_valid(&m, &tour);
            }
        }
    }
}

#[test]
fn invalid_matrices_are_rejected_with_what_is_wrong() {
    let error = |n, costs| CostMatrix::new(n, costs).unwrap_err().to_string();
    assert_eq!(
        error(0, vec![]),
        "a cost matrix needs at least one node (the start)"
    );
    assert_eq!(
        error(2, vec![0.0; 3]),
        "a 2x2 cost matrix needs 4 entries, got 3"
    );
    let mut costs = vec![1.0; 9];
    costs[2 * 3 + 1] = f64::NAN;
    assert_eq!(
        error(3, costs.clone()),
        "cost[2][1] is NaN: costs must be finite"
    );
    costs[2 * 3 + 1] = f64::INFINITY;
    assert_eq!(
        error(3, costs.clone()),
        "cost[2][1] is inf: costs must be finite"
    );
    costs[2 * 3 + 1] = -0.5;
    assert_eq!(error(3, costs), "cost[2][1] is -0.5: costs must be >= 0");
}

#[test]
fn the_diagonal_is_ignored() {
    let m = CostMatrix::from_fn(3, |i, j| if i == j { f64::INFINITY } else { 1.0 }).unwrap();
    assert_eq!(m.cost(1, 1), 0.0);
    assert_eq!(solve_exact(&m).cost, 2.0);
}
