//! HALO's F3DR batching: the first batch waits for `first` frames; every later batch is the
//! last `overlap` frames of the previous batch followed by `new` fresh ones. The overlap
//! frames tie consecutive submaps together (relative pose and relative scale).

use crate::{Error, GeometryError};

/// One batch ready for the network.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch<T> {
    /// 0 for the first batch.
    pub index: u64,
    /// Frames in capture order; the first `overlap` were in the previous batch too.
    pub frames: Vec<T>,
    pub overlap: usize,
}

/// Collects gated frames into batches.
#[derive(Debug, Clone)]
pub struct Batcher<T> {
    first: usize,
    new: usize,
    overlap: usize,
    pending: Vec<T>,
    carried: Vec<T>,
    batches: u64,
}

impl<T: Clone> Batcher<T> {
    /// `overlap` must be at least 1 (it is what links submaps) and less than `first`.
    pub fn new(first: usize, new: usize, overlap: usize) -> Result<Self, Error> {
        if overlap == 0 || new == 0 || overlap >= first {
            return Err(GeometryError::Parameter {
                name: "batching".to_owned(),
                reason: format!(
                    "needs 1 <= overlap < first and new >= 1, got first {first}, new {new}, \
                     overlap {overlap}"
                ),
            }
            .into());
        }
        Ok(Self {
            first,
            new,
            overlap,
            pending: Vec::with_capacity(first),
            carried: Vec::with_capacity(overlap),
            batches: 0,
        })
    }

    /// Adds a frame; returns a batch when one is complete.
    pub fn push(&mut self, frame: T) -> Option<Batch<T>> {
        self.pending.push(frame);
        let needed = if self.batches == 0 {
            self.first
        } else {
            self.new
        };
        if self.pending.len() < needed {
            return None;
        }
        let carried = self.carried.len();
        let mut frames = std::mem::take(&mut self.carried);
        frames.append(&mut self.pending);
        let keep_from = frames.len() - self.overlap;
        self.carried.extend_from_slice(&frames[keep_from..]);
        let batch = Batch {
            index: self.batches,
            frames,
            overlap: carried,
        };
        self.batches += 1;
        Some(batch)
    }

    /// Frames waiting for the next batch.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    pub fn batches(&self) -> u64 {
        self.batches
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_batch_waits_then_overlaps_by_the_last_frames() {
        let mut b = Batcher::new(10, 3, 3).expect("valid");
        let mut out = Vec::new();
        for i in 0..16 {
            if let Some(batch) = b.push(i) {
                out.push(batch);
            }
        }
        assert_eq!(out.len(), 3);
        assert_eq!(out[0].frames, (0..10).collect::<Vec<_>>());
        assert_eq!(out[0].overlap, 0);
        assert_eq!(out[1].frames, vec![7, 8, 9, 10, 11, 12]);
        assert_eq!(out[1].overlap, 3);
        assert_eq!(out[2].frames, vec![10, 11, 12, 13, 14, 15]);
        assert_eq!(b.pending(), 0);
    }

    #[test]
    fn impossible_batching_is_refused_with_the_numbers() {
        let e = Batcher::<u8>::new(3, 3, 3).expect_err("overlap >= first");
        assert!(e.to_string().contains("overlap 3"), "{e}");
        assert!(Batcher::<u8>::new(10, 0, 3).is_err());
        assert!(Batcher::<u8>::new(10, 3, 0).is_err());
    }
}
