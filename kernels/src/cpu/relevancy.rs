//! CPU twin of `shaders/relevancy.wgsl`: per cell, cosine against unit
//! embeddings [task, negatives...] and either the task's softmax probability
//! or the plain task cosine; never-observed cells score 0.
//!
//! The shader gives each invocation a stride of d, and each invocation updates
//! all `ACC_LEN` accumulators (`accumulate`) before a 64-way tree reduction.
//! The twin keeps that shape: its "invocations" are [`LANES`] SIMD lanes, and
//! one pass over a chunk of d updates up to [`MAX_GROUP`] embeddings at once
//! (|f|^2 takes a slot in the last group). It is arranged this way for speed. The
//! kernel does 12 multiply-adds per loaded feature, so compute bounds it, not
//! memory. A separate `dot` pass per embedding was bound by the add latency of
//! one 8-lane chain, and it reloaded the row 12 times. Only the summation order
//! differs from the shader (see the parity tolerances).

use half::f16;
use half::slice::HalfFloatSliceExt;

use crate::layout::RelevancyParams;
use crate::types::{FeatureView, MAX_EMBEDDINGS};

/// Accumulator lanes per dot product (the twin's "invocations").
pub const LANES: usize = 8;
/// Most accumulators (dots, or |f|^2) one pass over a row updates together:
/// `MAX_GROUP x LANES` accumulators, plus the feature chunk and a product,
/// fit in the 16 xmm registers of baseline x86-64 (and easily in NEON's 32).
pub const MAX_GROUP: usize = 6;
/// `ACC_LEN`: |f|^2 then one dot per embedding.
pub const ACC_LEN: usize = MAX_EMBEDDINGS + 1;

/// The query laid out for the twin, built once per relevancy call. The
/// embeddings are split into groups of at most [`MAX_GROUP`], and each group
/// is stored chunk-major (`[chunk][g][lane]`, the last chunk zero-padded), so
/// one pass over a row reads one contiguous stream per group.
#[derive(Debug, Default)]
pub struct EmbeddingPanel {
    /// All groups back to back; group `i` is `chunks x sizes[i]` lane arrays.
    lanes: Vec<[f32; LANES]>,
    /// Embeddings per group, in order (task first); the last also does |f|^2.
    sizes: Vec<usize>,
    /// `dim.div_ceil(LANES)`.
    chunks: usize,
}

impl EmbeddingPanel {
    /// Rebuilds the panel from `n x dim` row-major embeddings.
    pub fn prepare(&mut self, embeddings: &[f32], dim: usize) {
        let n = embeddings.len().checked_div(dim).unwrap_or(0);
        // |f|^2 takes one accumulator slot of the last group. The groups are as
        // even as possible (11 + 1 -> 6 + 5 + norm), so no pass is mostly padding.
        let slots = n + 1;
        let groups = slots.div_ceil(MAX_GROUP);
        self.chunks = dim.div_ceil(LANES);
        self.sizes.clear();
        self.sizes
            .extend((0..groups).map(|i| slots / groups + usize::from(i < slots % groups)));
        if let Some(last) = self.sizes.last_mut() {
            *last -= 1;
        }
        self.lanes.clear();
        self.lanes.resize(n * self.chunks, [0.0; LANES]);
        let mut first = 0;
        for &size in &self.sizes {
            let group = &mut self.lanes[first * self.chunks..(first + size) * self.chunks];
            for g in 0..size {
                let e = &embeddings[(first + g) * dim..(first + g + 1) * dim];
                for (c, values) in e.chunks(LANES).enumerate() {
                    group[c * size + g][..values.len()].copy_from_slice(values);
                }
            }
            first += size;
        }
    }
}

/// `score`: `acc[0] = |f|^2`, `acc[1 + k] = f . e_k`.
pub fn score(params: &RelevancyParams, acc: &[f32; ACC_LEN]) -> f32 {
    let n = params.embedding_count as usize;
    let softmax = params.softmax != 0;
    let norm = acc[0].sqrt();
    if norm == 0.0 {
        return if softmax { 1.0 / n as f32 } else { 0.0 };
    }
    let cos_task = acc[1] / norm;
    if !softmax {
        return cos_task;
    }
    let t = params.temperature;
    let mut top = t * cos_task;
    for &dot in &acc[2..1 + n] {
        top = top.max(t * (dot / norm));
    }
    let mut sum = 0.0;
    for &dot in &acc[1..1 + n] {
        sum += (t * (dot / norm) - top).exp();
    }
    (t * cos_task - top).exp() / sum
}

/// `accumulate` over a whole row for one group of `G` embeddings: per chunk
/// of d, every lane updates |f|^2 (if `NORM`) and the `G` dots.
///
/// Not inlined on purpose: returning the accumulators through memory keeps
/// LLVM's SLP vectoriser from regrouping the loop-carried lanes to suit the
/// final lane sums, which put shuffles and spills into the hot loop.
#[inline(never)]
fn group_pass<const G: usize, const NORM: bool>(
    row: &[[f32; LANES]],
    group: &[[f32; LANES]],
) -> ([f32; LANES], [[f32; LANES]; G]) {
    let (blocks, _) = group.as_chunks::<G>();
    let mut norm = [0.0f32; LANES];
    let mut dots = [[0.0f32; LANES]; G];
    for (f, e) in row.iter().zip(blocks) {
        if NORM {
            for l in 0..LANES {
                norm[l] += f[l] * f[l];
            }
        }
        for g in 0..G {
            for l in 0..LANES {
                dots[g][l] += f[l] * e[g][l];
            }
        }
    }
    (norm, dots)
}

/// Lane reduction (the shader's tree, here in lane order).
#[inline]
fn lane_sum(lanes: &[f32; LANES]) -> f32 {
    let mut sum = 0.0;
    for &lane in lanes {
        sum += lane;
    }
    sum
}

/// Runs [`group_pass`] for a group of `G` and writes `acc[0]` (if `norm`) and
/// the group's dots into `dots`.
fn group_dots<const G: usize>(
    row: &[[f32; LANES]],
    group: &[[f32; LANES]],
    norm: bool,
    acc0: &mut f32,
    dots: &mut [f32],
) {
    let (n, d) = if norm {
        group_pass::<G, true>(row, group)
    } else {
        group_pass::<G, false>(row, group)
    };
    if norm {
        *acc0 = lane_sum(&n);
    }
    for (out, lanes) in dots.iter_mut().zip(&d) {
        *out = lane_sum(lanes);
    }
}

/// Dots of one feature row (`dim.div_ceil(LANES)` chunks, zero-padded) against
/// every embedding, plus |f|^2: one pass over the row per embedding group.
#[inline]
pub fn accumulate_row(panel: &EmbeddingPanel, row: &[[f32; LANES]]) -> [f32; ACC_LEN] {
    let mut acc = [0.0f32; ACC_LEN];
    let (acc0, dots) = acc.split_at_mut(1);
    let mut first = 0;
    for (i, &size) in panel.sizes.iter().enumerate() {
        let group = &panel.lanes[first * panel.chunks..(first + size) * panel.chunks];
        let out = &mut dots[first..first + size];
        let norm = i + 1 == panel.sizes.len();
        match size {
            // Only with no embeddings at all (validation rules it out).
            0 => acc0[0] = dot(row.as_flattened(), row.as_flattened()),
            1 => group_dots::<1>(row, group, norm, &mut acc0[0], out),
            2 => group_dots::<2>(row, group, norm, &mut acc0[0], out),
            3 => group_dots::<3>(row, group, norm, &mut acc0[0], out),
            4 => group_dots::<4>(row, group, norm, &mut acc0[0], out),
            5 => group_dots::<5>(row, group, norm, &mut acc0[0], out),
            _ => group_dots::<MAX_GROUP>(row, group, norm, &mut acc0[0], out),
        }
        first += size;
    }
    acc
}

/// The row as whole lane chunks: borrowed when `LANES` divides `dim`, else
/// copied into `padded` with a zero tail (which adds 0 to every sum).
#[inline]
fn row_chunks<'a>(row: &'a [f32], padded: &'a mut Vec<[f32; LANES]>) -> &'a [[f32; LANES]] {
    let (body, tail) = row.as_chunks::<LANES>();
    if tail.is_empty() {
        return body;
    }
    padded.clear();
    padded.extend_from_slice(body);
    let mut last = [0.0f32; LANES];
    last[..tail.len()].copy_from_slice(tail);
    padded.push(last);
    padded
}

/// Lane-split dot product: independent lane sums let LLVM vectorise without
/// reassociating floats.
#[inline]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut lanes = [0.0f32; LANES];
    let chunks_a = a.chunks_exact(LANES);
    let chunks_b = b.chunks_exact(LANES);
    let (tail_a, tail_b) = (chunks_a.remainder(), chunks_b.remainder());
    for (ca, cb) in chunks_a.zip(chunks_b) {
        for l in 0..LANES {
            lanes[l] += ca[l] * cb[l];
        }
    }
    for (l, (x, y)) in tail_a.iter().zip(tail_b).enumerate() {
        lanes[l] += x * y;
    }
    let mut sum = 0.0;
    for lane in lanes {
        sum += lane;
    }
    sum
}

/// One cell of the f16 path: the row is widened into `row_f32` first
/// (`dim.div_ceil(LANES)` chunks; a tail past `dim` stays zero).
#[inline]
pub fn relevancy_cell_f16(
    params: &RelevancyParams,
    panel: &EmbeddingPanel,
    row: &[f16],
    row_f32: &mut [[f32; LANES]],
) -> f32 {
    row.convert_to_f32_slice(&mut row_f32.as_flattened_mut()[..row.len()]);
    score(params, &accumulate_row(panel, row_f32))
}

/// Entry point `relevancy`: cell `c` reads storage slot `slot_at(c)`; one
/// score per cell. Cells are split over up to `threads` scoped threads (the
/// shader's workgroups), each owning a contiguous run of `scores`. `panel`
/// holds the embeddings (see [`EmbeddingPanel::prepare`]).
pub fn relevancy(
    params: &RelevancyParams,
    panel: &EmbeddingPanel,
    store: FeatureView<'_>,
    observed: &[bool],
    slot_at: &(dyn Fn(usize) -> u32 + Sync),
    scores: &mut [f32],
    threads: usize,
) {
    // Below this a thread costs more than it saves.
    const CELLS_PER_THREAD: usize = 2048;
    let threads = threads.clamp(1, scores.len().div_ceil(CELLS_PER_THREAD).max(1));
    if threads == 1 {
        relevancy_range(params, panel, store, observed, slot_at, 0, scores);
        return;
    }
    let per = scores.len().div_ceil(threads);
    // `scope.spawn` panics when the OS refuses a thread (memory pressure, a process limit):
    // a part whose thread did not start is scored on this thread once the others are done.
    let refused: Vec<usize> = std::thread::scope(|scope| {
        let mut refused = Vec::new();
        for (i, part) in scores.chunks_mut(per).enumerate() {
            let offset = i * per;
            let spawned = std::thread::Builder::new().spawn_scoped(scope, move || {
                relevancy_range(params, panel, store, observed, slot_at, offset, part)
            });
            if spawned.is_err() {
                refused.push(offset);
            }
        }
        refused
    });
    for offset in refused {
        let end = (offset + per).min(scores.len());
        relevancy_range(
            params,
            panel,
            store,
            observed,
            slot_at,
            offset,
            &mut scores[offset..end],
        );
    }
}

fn relevancy_range(
    params: &RelevancyParams,
    panel: &EmbeddingPanel,
    store: FeatureView<'_>,
    observed: &[bool],
    slot_at: &(dyn Fn(usize) -> u32 + Sync),
    first: usize,
    scores: &mut [f32],
) {
    let dim = params.dim as usize;
    let mut row_f32 = match store {
        FeatureView::F16(_) => vec![[0.0f32; LANES]; dim.div_ceil(LANES)],
        FeatureView::F32(_) => Vec::new(),
    };
    for (i, out) in scores.iter_mut().enumerate() {
        let slot = slot_at(first + i) as usize;
        if !observed[slot] {
            *out = 0.0;
            continue;
        }
        let row = slot * dim..(slot + 1) * dim;
        *out = match store {
            FeatureView::F32(rows) => score(
                params,
                &accumulate_row(panel, row_chunks(&rows[row], &mut row_f32)),
            ),
            FeatureView::F16(rows) => relevancy_cell_f16(params, panel, &rows[row], &mut row_f32),
        };
    }
}

/// Unit-length copies of [task, negatives...] into `out` (`n x dim`). Shared
/// by both backends so they score against the same bits. A zero embedding
/// stays zero.
pub fn normalise_embeddings(task: &[f32], negatives: &[f32], dim: usize, out: &mut Vec<f32>) {
    out.clear();
    out.extend_from_slice(task);
    out.extend_from_slice(negatives);
    for e in out.chunks_exact_mut(dim) {
        let norm = dot(e, e).sqrt();
        if norm > 0.0 {
            let inv = 1.0 / norm;
            for x in e.iter_mut() {
                *x *= inv;
            }
        }
    }
}
