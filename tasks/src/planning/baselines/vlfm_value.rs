//! VLFM's value map (Yokoyama et al., ICRA 2024, Sec. IV-B): per cell a value and a
//! confidence; each frame's image-level score is spread over the cells it saw, weighted by how
//! close to the optical axis each was seen.

use crate::mapping::FrameView;

/// A new look at a cell weaker than this, at a cell already seen with more confidence, is
/// ignored (VLFM's value map does the same).
pub const DECISION_THRESHOLD: f32 = 0.35;

#[derive(Debug, Clone)]
pub struct ValueMap {
    value: Vec<f32>,
    confidence: Vec<f32>,
}

impl ValueMap {
    pub fn new(cells: usize) -> Self {
        Self {
            value: vec![0.0; cells],
            confidence: vec![0.0; cells],
        }
    }

    pub fn cells(&self) -> usize {
        self.value.len()
    }

    /// Fuses one frame whose image-level score is `score`: VLFM's equations,
    /// v = (c_old v_old + c v) / (c_old + c) and c = (c_old^2 + c^2) / (c_old + c).
    pub fn fuse(&mut self, view: &FrameView, score: f32) {
        for (&cell, &c) in view.cells.iter().zip(&view.confidence) {
            let k = cell as usize;
            if k >= self.value.len() || c <= 0.0 {
                continue;
            }
            let (v_old, c_old) = (self.value[k], self.confidence[k]);
            if c < DECISION_THRESHOLD && c < c_old {
                continue;
            }
            let sum = c_old + c;
            self.value[k] = (c_old * v_old + c * score) / sum;
            self.confidence[k] = (c_old * c_old + c * c) / sum;
        }
    }

    /// The value of cell `k` (0 where no frame saw it).
    pub fn value(&self, k: usize) -> f32 {
        self.value.get(k).copied().unwrap_or(0.0)
    }

    pub fn confidence(&self, k: usize) -> f32 {
        self.confidence.get(k).copied().unwrap_or(0.0)
    }
}

/// Cosine of the task's text embedding with a frame's image embedding: the image-level score
/// our encoder gives in place of VLFM's BLIP-2 image-text matching. `None` when either is
/// missing or all zero, or their sizes differ.
pub fn image_score(task: &[f32], embedding: &[f32]) -> Option<f32> {
    let zero = |v: &[f32]| v.iter().all(|x| *x == 0.0);
    if task.is_empty() || task.len() != embedding.len() || zero(task) || zero(embedding) {
        return None;
    }
    Some(crate::perception::cosine(task, embedding)).filter(|score| score.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view(cells: &[u32], confidence: &[f32]) -> FrameView {
        FrameView {
            embedding: vec![1.0],
            cells: cells.to_vec(),
            confidence: confidence.to_vec(),
        }
    }

    #[test]
    fn fusion_follows_vlfms_equations() {
        let mut map = ValueMap::new(4);
        map.fuse(&view(&[1], &[1.0]), 0.2);
        assert_eq!((map.value(1), map.confidence(1)), (0.2, 1.0));
        map.fuse(&view(&[1], &[0.5]), 0.8);
        // v = (1 * 0.2 + 0.5 * 0.8) / 1.5, c = (1 + 0.25) / 1.5.
        assert!((map.value(1) - 0.4).abs() < 1e-6, "{}", map.value(1));
        assert!((map.confidence(1) - 1.25 / 1.5).abs() < 1e-6);
        assert_eq!(map.value(0), 0.0);
    }

    #[test]
    fn a_weak_look_does_not_override_a_confident_one() {
        let mut map = ValueMap::new(2);
        map.fuse(&view(&[0], &[0.9]), 0.1);
        map.fuse(&view(&[0], &[0.3]), 0.9);
        assert_eq!(map.value(0), 0.1);
        // ... but it does fill a cell never seen, and cells beyond the map are skipped.
        map.fuse(&view(&[1, 7], &[0.3, 1.0]), 0.9);
        assert_eq!(map.value(1), 0.9);
    }

    #[test]
    fn the_image_score_is_a_cosine() {
        assert_eq!(image_score(&[2.0, 0.0], &[0.5, 0.0]), Some(1.0));
        assert!(image_score(&[1.0, 0.0], &[0.0, 1.0]).unwrap_or(1.0).abs() < 1e-6);
        assert_eq!(image_score(&[], &[1.0]), None);
        assert_eq!(image_score(&[1.0], &[1.0, 0.0]), None);
        assert_eq!(image_score(&[1.0, 0.0], &[0.0, 0.0]), None);
    }
}
