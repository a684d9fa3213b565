//! How well the relevancy map points at the goal before the goal is seen: the oracle's
//! measure of the language signal, independent of the planner that flies on it.
//!
//! At each new plan, until a goal's cell is first known, the known cells are split at the
//! median of their distance to the nearest goal, and the map's relevancy is scored as a
//! classifier of the nearer half (the ROC AUC, by the Mann-Whitney rank sum). 0.5 is no
//! signal, 1.0 a relevancy that rises all the way to the goal. The same run also records
//! how far the vehicle flew before the goal was first known and after, which splits a short
//! competitive ratio into a long search and a long approach.

use halo_tasks::mapping::{RelevancyGrid, SemanticMap};
use serde::{Deserialize, Serialize};

/// Fewer known cells than this carry no ranking worth a sample.
const MIN_CELLS: usize = 64;
/// At most this many known cells per sample (evenly strided): the AUC of a 1 km map is as
/// well estimated from 1/16 of its cells, at 1/16 of the sort.
const MAX_CELLS: usize = 65_536;

/// One task's signal, for its score record.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TaskSignal {
    /// Plans sampled before the goal was first known.
    pub plans_before_seen: u32,
    /// Mean AUC over those plans (`None` without a sample).
    pub auc_before_seen: Option<f64>,
    /// The AUC at the last plan before the goal was seen.
    pub auc_last: Option<f64>,
    /// Flown from the task's start until a goal's cell was first mapped, or the task ended
    /// (the oracle's goal radius can be reached before the goal is in view).
    pub search_m: f64,
    /// Flown after that until the task ended.
    pub approach_m: f64,
    /// A goal's cell was mapped before the task ended.
    pub goal_mapped: bool,
    /// When the task ended: the highest relevancy of a known cell within `GOAL_NEAR_M` of a
    /// goal (`None`: none known), and the 99th percentile of the known cells farther than
    /// `ELSEWHERE_M` from every goal. Their gap is how clearly the map singles the goal out.
    #[serde(default)]
    pub goal_peak: Option<f32>,
    #[serde(default)]
    pub elsewhere_q99: Option<f32>,
}

/// Cells this close to a goal's centroid are the goal's.
const GOAL_NEAR_M: f32 = 5.0;
/// Cells this far from every goal are elsewhere.
const ELSEWHERE_M: f32 = 30.0;

/// The signal of a task under way.
#[derive(Debug, Clone)]
pub(super) struct SignalTrace {
    goals_m: Vec<[f32; 2]>,
    auc_sum: f64,
    samples: u32,
    last: Option<f64>,
    /// Odometry (task-relative) when a goal's cell was first known.
    seen_at_m: Option<f64>,
}

impl SignalTrace {
    pub fn new(goals_m: Vec<[f32; 2]>) -> Self {
        Self {
            goals_m,
            auc_sum: 0.0,
            samples: 0,
            last: None,
            seen_at_m: None,
        }
    }

    /// A new plan was made with this map, `travelled_m` into the task.
    pub fn sample(&mut self, map: &SemanticMap, relevancy: &RelevancyGrid, travelled_m: f64) {
        if self.seen_at_m.is_some() || self.goals_m.is_empty() {
            return;
        }
        if self.goal_known(map) {
            self.seen_at_m = Some(travelled_m);
            return;
        }
        if let Some(auc) = goal_direction_auc(map, relevancy, &self.goals_m) {
            self.auc_sum += auc;
            self.samples += 1;
            self.last = Some(auc);
        }
    }

    /// The task ended after `travelled_m`; a goal first known at the end counts as seen there.
    pub fn finish(
        mut self,
        map: &SemanticMap,
        relevancy: &RelevancyGrid,
        travelled_m: f64,
    ) -> TaskSignal {
        if self.seen_at_m.is_none() && !self.goals_m.is_empty() && self.goal_known(map) {
            self.seen_at_m = Some(travelled_m);
        }
        let search_m = self.seen_at_m.unwrap_or(travelled_m).min(travelled_m);
        let (goal_peak, elsewhere_q99) = separation(map, relevancy, &self.goals_m);
        TaskSignal {
            plans_before_seen: self.samples,
            auc_before_seen: (self.samples > 0).then(|| self.auc_sum / f64::from(self.samples)),
            auc_last: self.last,
            search_m,
            approach_m: travelled_m - search_m,
            goal_mapped: self.seen_at_m.is_some(),
            goal_peak,
            elsewhere_q99,
        }
    }

    fn goal_known(&self, map: &SemanticMap) -> bool {
        self.goals_m.iter().any(|g| {
            map.cell_of(g[0], g[1])
                .is_some_and(|(ix, iy)| map.is_known(ix, iy))
        })
    }
}

/// (the goal's highest known relevancy, the 99th percentile elsewhere).
fn separation(
    map: &SemanticMap,
    relevancy: &RelevancyGrid,
    goals_m: &[[f32; 2]],
) -> (Option<f32>, Option<f32>) {
    if goals_m.is_empty() {
        return (None, None);
    }
    let values = relevancy.values();
    let mut peak: Option<f32> = None;
    let mut elsewhere = Vec::new();
    for (cell, d) in known_cells_by_goal_distance(map, goals_m) {
        if d <= GOAL_NEAR_M {
            peak = Some(peak.map_or(values[cell], |p| p.max(values[cell])));
        } else if d > ELSEWHERE_M {
            elsewhere.push(values[cell]);
        }
    }
    let q99 = (!elsewhere.is_empty()).then(|| {
        let k = ((elsewhere.len() - 1) as f64 * 0.99).round() as usize;
        *elsewhere.select_nth_unstable_by(k, f32::total_cmp).1
    });
    (peak, q99)
}

/// The ROC AUC of relevancy as a classifier of "nearer to a goal than the median known
/// cell", over the known cells; `None` with too few cells or no spread in distance.
pub fn goal_direction_auc(
    map: &SemanticMap,
    relevancy: &RelevancyGrid,
    goals_m: &[[f32; 2]],
) -> Option<f64> {
    let values = relevancy.values();
    let known = map.known_cells();
    if known < MIN_CELLS || goals_m.is_empty() {
        return None;
    }
    let stride = known.div_ceil(MAX_CELLS);
    let mut cells: Vec<(f32, f32)> = Vec::with_capacity(known / stride + 1);
    for (k, (cell, distance)) in known_cells_by_goal_distance(map, goals_m).enumerate() {
        if (k + 1).is_multiple_of(stride) {
            cells.push((distance, values[cell]));
        }
    }
    auc_of_nearer_half(&mut cells)
}

/// Every known cell's index, with its distance to the nearest of `goals_m`.
fn known_cells_by_goal_distance<'a>(
    map: &'a SemanticMap,
    goals_m: &'a [[f32; 2]],
) -> impl Iterator<Item = (usize, f32)> + 'a {
    let width = map.geometry().width as usize;
    map.known_mask()
        .iter()
        .enumerate()
        .flat_map(|(word_index, &word)| {
            (0..32)
                .filter(move |bit| word >> bit & 1 == 1)
                .map(move |bit| word_index * 32 + bit)
        })
        .map(move |cell| {
            let [x, y] = map.cell_centre((cell % width) as u32, (cell / width) as u32);
            let d = goals_m
                .iter()
                .map(|q| (q[0] - x).hypot(q[1] - y))
                .fold(f32::INFINITY, f32::min);
            (cell, d)
        })
}

/// `cells`: (distance to the goal, relevancy). The nearer half (below the median distance)
/// is the positive class; ties in relevancy count a half (Mann-Whitney).
fn auc_of_nearer_half(cells: &mut [(f32, f32)]) -> Option<f64> {
    if cells.len() < MIN_CELLS {
        return None;
    }
    let mid = cells.len() / 2;
    cells.select_nth_unstable_by(mid, |a, b| a.0.total_cmp(&b.0));
    let median = cells[mid].0;
    let mut scored: Vec<(f32, bool)> = cells.iter().map(|&(d, r)| (r, d < median)).collect();
    let positives = scored.iter().filter(|c| c.1).count();
    let negatives = scored.len() - positives;
    if positives == 0 || negatives == 0 {
        return None;
    }
    scored.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    // Rank sum of the positives, with tied relevancies sharing their mean rank.
    let mut rank_sum = 0.0f64;
    let mut i = 0;
    while i < scored.len() {
        let mut j = i;
        while j < scored.len() && scored[j].0 == scored[i].0 {
            j += 1;
        }
        let mean_rank = (i + j + 1) as f64 / 2.0;
        rank_sum += mean_rank * scored[i..j].iter().filter(|c| c.1).count() as f64;
        i = j;
    }
    let p = positives as f64;
    Some((rank_sum - p * (p + 1.0) / 2.0) / (p * negatives as f64))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn cells(relevancy: impl Fn(f32) -> f32) -> Vec<(f32, f32)> {
        (0..200).map(|i| (i as f32, relevancy(i as f32))).collect()
    }

    #[test]
    fn relevancy_rising_towards_the_goal_scores_one() {
        let auc = auc_of_nearer_half(&mut cells(|d| 1.0 / (1.0 + d))).unwrap();
        assert!((auc - 1.0).abs() < 1e-12, "{auc}");
    }

    #[test]
    fn relevancy_rising_away_from_the_goal_scores_zero() {
        let auc = auc_of_nearer_half(&mut cells(|d| d)).unwrap();
        assert!(auc.abs() < 1e-12, "{auc}");
    }

    #[test]
    fn flat_relevancy_scores_one_half() {
        let auc = auc_of_nearer_half(&mut cells(|_| 0.3)).unwrap();
        assert!((auc - 0.5).abs() < 1e-12, "{auc}");
    }

    #[test]
    fn a_partial_signal_scores_between() {
        // Relevancy high on every third cell regardless of distance, plus a gentle slope.
        let auc = auc_of_nearer_half(&mut cells(
            |d| if (d as u32).is_multiple_of(3) { 1.0 } else { 0.0 } - d * 1e-4,
        ))
        .unwrap();
        assert!(auc > 0.5 && auc < 0.9, "{auc}");
    }

    #[test]
    fn too_few_cells_give_no_sample() {
        let mut few: Vec<(f32, f32)> = (0..10).map(|i| (i as f32, 0.0)).collect();
        assert_eq!(auc_of_nearer_half(&mut few), None);
    }
}
