//! Relevancy on the GPU, in chunks of cells so a full-map query fits any
//! binding limit and the staging stays bounded.

use super::buffers::Need;
use super::{Gpu, GpuScratch};
use crate::KernelError;
use crate::layout::RelevancyParams;
use crate::types::FeatureView;

/// Largest rows upload per chunk.
const CHUNK_BYTES: u64 = 64 << 20;

/// `slot_at(c)` gives the storage slot of the c-th cell; `params` carries
/// everything but `cell_count`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn relevancy(
    gpu: &Gpu,
    s: &mut GpuScratch,
    params: RelevancyParams,
    embeddings: &[f32],
    store: FeatureView<'_>,
    observed: &[bool],
    slot_at: &dyn Fn(usize) -> u32,
    scores: &mut [f32],
) -> Result<(), KernelError> {
    gpu.scoped("relevancy", || {
        let dim = params.dim as usize;
        let words = params.row_words as usize;
        let row_bytes = (words * 4) as u64;
        let limit = CHUNK_BYTES.min(gpu.limits.max_storage_buffer_binding_size);
        let chunk = ((limit / row_bytes) as usize).clamp(1, 65535);
        let total = scores.len();
        s.ensure(
            gpu,
            &Need {
                touched: chunk.min(total) as u64,
                dim: dim as u64,
                row_bytes: chunk.min(total) as u64 * row_bytes,
                embeddings: embeddings.len() as u64,
                ..Need::default()
            },
        );
        gpu.queue
            .write_buffer(&s.embeddings.buf, 0, bytemuck::cast_slice(embeddings));
        let mut staged = std::mem::take(&mut s.stage_words);
        let mut start = 0;
        let mut result = Ok(());
        while start < total && result.is_ok() {
            let end = (start + chunk).min(total);
            let n = end - start;
            let first = slot_at(start) as usize;
            let contiguous = (start..end).all(|c| slot_at(c) as usize == first + (c - start));
            // Direct upload when the rows are already contiguous and word-aligned.
            match store {
                FeatureView::F32(rows) if contiguous => {
                    let bytes = bytemuck::cast_slice(&rows[first * dim..(first + n) * dim]);
                    gpu.queue.write_buffer(&s.rows.buf, 0, bytes);
                }
                FeatureView::F16(rows) if contiguous && dim.is_multiple_of(2) => {
                    let bytes = bytemuck::cast_slice(&rows[first * dim..(first + n) * dim]);
                    gpu.queue.write_buffer(&s.rows.buf, 0, bytes);
                }
                _ => {
                    gather(store, dim, words, (start..end).map(slot_at), &mut staged);
                    gpu.queue
                        .write_buffer(&s.rows.buf, 0, bytemuck::cast_slice(&staged));
                }
            }
            s.stage_flags.clear();
            s.stage_flags
                .extend((start..end).map(|c| observed[slot_at(c) as usize] as u32));
            gpu.queue
                .write_buffer(&s.observed.buf, 0, bytemuck::cast_slice(&s.stage_flags));
            let p = RelevancyParams {
                cell_count: n as u32,
                ..params
            };
            gpu.queue
                .write_buffer(&s.relevancy_params, 0, bytemuck::bytes_of(&p));
            let mut enc = gpu
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("relevancy"),
                });
            {
                let bg = s.bind_groups(gpu);
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: None,
                    timestamp_writes: None,
                });
                pass.set_pipeline(&gpu.p.relevancy);
                pass.set_bind_group(0, &bg.relevancy, &[]);
                pass.dispatch_workgroups(n as u32, 1, 1);
            }
            let scores_buf = s.scores.buf.clone();
            let out = &mut scores[start..end];
            result =
                s.submit_and_read(gpu, enc, &[(&scores_buf, 0, (n * 4) as u64)], |_, bytes| {
                    out.copy_from_slice(bytemuck::cast_slice(bytes));
                });
            start = end;
        }
        s.stage_words = staged;
        result
    })
}

fn gather(
    store: FeatureView<'_>,
    dim: usize,
    words: usize,
    slots: impl Iterator<Item = u32>,
    out: &mut Vec<u32>,
) {
    out.clear();
    for slot in slots {
        let start = slot as usize * dim;
        match store {
            FeatureView::F32(rows) => {
                out.extend(rows[start..start + dim].iter().map(|x| x.to_bits()))
            }
            FeatureView::F16(rows) => {
                let before = out.len();
                out.extend(rows[start..start + dim].chunks(2).map(|pair| {
                    let lo = pair[0].to_bits() as u32;
                    let hi = pair.get(1).map_or(0, |h| h.to_bits() as u32);
                    lo | hi << 16
                }));
                debug_assert_eq!(out.len() - before, words);
            }
        }
    }
}
