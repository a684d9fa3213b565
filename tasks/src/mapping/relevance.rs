//! The task-relevancy grid: each observed cell's softmax score against the task and the
//! encoder's negatives, recomputed inside update boxes and everywhere when the task changes.

use halo_kernels::{CellBox, CellSet, Kernels, RelevancyQuery, Score};

use super::map::SemanticMap;
use crate::Error;

/// One score per map cell (0 where nothing was observed).
#[derive(Debug, Clone)]
pub struct RelevancyGrid {
    width: u32,
    height: u32,
    values: Vec<f32>,
    task: Vec<f32>,
    negatives: Vec<f32>,
    temperature: f32,
    cells: Vec<u32>,
    slots: Vec<u32>,
    scores: Vec<f32>,
}

impl RelevancyGrid {
    pub fn new(map: &SemanticMap, negatives: Vec<f32>, temperature: f32) -> Self {
        let g = map.geometry();
        Self {
            width: g.width,
            height: g.height,
            values: vec![0.0; g.cell_count()],
            task: Vec::new(),
            negatives,
            temperature,
            cells: Vec::new(),
            slots: Vec::new(),
            scores: Vec::new(),
        }
    }

    pub fn values(&self) -> &[f32] {
        &self.values
    }

    pub fn at(&self, ix: u32, iy: u32) -> f32 {
        self.values[(iy * self.width + ix) as usize]
    }

    /// Sets every cell's score directly: hand-built maps for the planners' unit tests.
    #[cfg(test)]
    pub(crate) fn set_values(&mut self, values: impl Fn(u32, u32) -> f32) {
        for iy in 0..self.height {
            for ix in 0..self.width {
                self.values[(iy * self.width + ix) as usize] = values(ix, iy);
            }
        }
    }

    /// Sets the task's embedding without rescoring: hand-built maps for the planners' tests.
    #[cfg(test)]
    pub(crate) fn set_task_embedding(&mut self, task: Vec<f32>) {
        self.task = task;
    }

    /// The task's text embedding (empty before the first task).
    pub fn task(&self) -> &[f32] {
        &self.task
    }

    pub fn has_task(&self) -> bool {
        !self.task.is_empty()
    }

    /// A new task: scores every observed cell again.
    pub fn set_task(
        &mut self,
        kernels: &mut Kernels,
        map: &SemanticMap,
        task: Vec<f32>,
    ) -> Result<usize, Error> {
        self.task = task;
        self.values.iter_mut().for_each(|v| *v = 0.0);
        let all = CellBox {
            min_x: 0,
            min_y: 0,
            max_x: self.width - 1,
            max_y: self.height - 1,
        };
        self.update(kernels, map, &all)
    }

    /// Rescores the observed cells of `region`; how many it rescored.
    pub fn update(
        &mut self,
        kernels: &mut Kernels,
        map: &SemanticMap,
        region: &CellBox,
    ) -> Result<usize, Error> {
        if self.task.is_empty() || region.is_empty() {
            return Ok(0);
        }
        self.cells.clear();
        self.slots.clear();
        let features = map.features();
        for iy in region.min_y..=region.max_y.min(self.height - 1) {
            for ix in region.min_x..=region.max_x.min(self.width - 1) {
                let cell = iy * self.width + ix;
                if let Some(slot) = features.slot(cell) {
                    self.cells.push(cell);
                    self.slots.push(slot);
                }
            }
        }
        let (view, observed) = features.view();
        let query = RelevancyQuery {
            task: &self.task,
            negatives: &self.negatives,
            temperature: self.temperature,
            score: Score::Softmax,
        };
        kernels.relevancy(
            view,
            features.dim() as u32,
            observed,
            CellSet::Slots(&self.slots),
            &query,
            &mut self.scores,
        )?;
        for (cell, score) in self.cells.iter().zip(&self.scores) {
            self.values[*cell as usize] = *score;
        }
        Ok(self.cells.len())
    }
}
