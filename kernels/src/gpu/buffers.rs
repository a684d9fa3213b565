//! Buffers sized at construction that only grow, bind groups rebuilt only
//! after a growth, and a persisted readback staging buffer.

use std::sync::Arc;
use std::sync::atomic::{AtomicU8, Ordering};

use super::Gpu;
use crate::KernelError;
use crate::layout::{BackprojectParams, EmaParams, FrameCounters, FuseParams, RelevancyParams};
use crate::types::Capacity;

/// A storage buffer that is replaced by a bigger one when a call needs more.
#[derive(Debug)]
pub(crate) struct GrowBuf {
    pub buf: wgpu::Buffer,
    label: &'static str,
    usage: wgpu::BufferUsages,
}

impl GrowBuf {
    fn new(gpu: &Gpu, label: &'static str, bytes: u64, usage: wgpu::BufferUsages) -> Self {
        let buf = create(gpu, label, bytes, usage);
        Self { buf, label, usage }
    }

    fn storage(gpu: &Gpu, label: &'static str, bytes: u64) -> Self {
        Self::new(
            gpu,
            label,
            bytes,
            wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_DST
                | wgpu::BufferUsages::COPY_SRC,
        )
    }

    /// True if the buffer was replaced (its bind groups are stale).
    fn ensure(&mut self, gpu: &Gpu, bytes: u64) -> bool {
        if bytes <= self.buf.size() {
            return false;
        }
        // Grow by half again so a slowly rising size does not reallocate every frame.
        let bytes = bytes.max(self.buf.size() + self.buf.size() / 2);
        self.buf = create(gpu, self.label, bytes, self.usage);
        true
    }
}

fn create(gpu: &Gpu, label: &'static str, bytes: u64, usage: wgpu::BufferUsages) -> wgpu::Buffer {
    // Bindings must not be empty; copies want 4-byte multiples.
    let size = bytes.max(16).next_multiple_of(16);
    gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size,
        usage,
        mapped_at_creation: false,
    })
}

/// Per-[`crate::Kernels`] GPU state: every buffer the kernels touch.
#[derive(Debug)]
pub struct GpuScratch {
    pub(crate) backproject_params: wgpu::Buffer,
    pub(crate) fuse_params: wgpu::Buffer,
    pub(crate) ema_params: wgpu::Buffer,
    pub(crate) relevancy_params: wgpu::Buffer,
    pub(crate) frame: wgpu::Buffer,
    pub(crate) depth: GrowBuf,
    pub(crate) cell_of_pixel: GrowBuf,
    pub(crate) features: GrowBuf,
    pub(crate) cells: GrowBuf,
    pub(crate) touched: GrowBuf,
    pub(crate) pairs: GrowBuf,
    pub(crate) means: GrowBuf,
    pub(crate) known: GrowBuf,
    pub(crate) slots: GrowBuf,
    pub(crate) rows: GrowBuf,
    pub(crate) observed: GrowBuf,
    pub(crate) embeddings: GrowBuf,
    pub(crate) scores: GrowBuf,
    readback: GrowBuf,
    map_state: Arc<AtomicU8>,
    /// Host staging reused across calls: gathered rows, per-row flags, identity slots.
    pub(crate) stage_words: Vec<u32>,
    pub(crate) stage_flags: Vec<u32>,
    pub(crate) stage_ids: Vec<u32>,
    /// `cells` is three sections of this many u32.
    pub(crate) cell_capacity: u32,
    bind_groups: Option<BindGroups>,
}

#[derive(Debug)]
pub(crate) struct BindGroups {
    pub backproject: wgpu::BindGroup,
    pub fuse: wgpu::BindGroup,
    pub ema: wgpu::BindGroup,
    pub relevancy: wgpu::BindGroup,
}

const MAP_PENDING: u8 = 0;
const MAP_OK: u8 = 1;
const MAP_FAILED: u8 = 2;

fn uniform(gpu: &Gpu, label: &'static str, bytes: usize) -> wgpu::Buffer {
    create(
        gpu,
        label,
        bytes as u64,
        wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
    )
}

impl GpuScratch {
    /// All buffers, sized for `cap`.
    pub fn new(gpu: &Gpu, cap: Capacity) -> Self {
        let u32s = |n: usize| (n * 4) as u64;
        Self {
            backproject_params: uniform(gpu, "backproject params", size_of::<BackprojectParams>()),
            fuse_params: uniform(gpu, "fuse params", size_of::<FuseParams>()),
            ema_params: uniform(gpu, "ema params", size_of::<EmaParams>()),
            relevancy_params: uniform(gpu, "relevancy params", size_of::<RelevancyParams>()),
            frame: GrowBuf::storage(gpu, "frame counters", size_of::<FrameCounters>() as u64).buf,
            depth: GrowBuf::storage(gpu, "depth", u32s(cap.pixels)),
            cell_of_pixel: GrowBuf::storage(gpu, "cell_of_pixel", u32s(cap.pixels)),
            features: GrowBuf::storage(gpu, "features", u32s(cap.patches * cap.dim)),
            cells: GrowBuf::storage(gpu, "cells", u32s(3 * cap.grid_cells)),
            touched: GrowBuf::storage(gpu, "touched", u32s(4 * cap.touched)),
            pairs: GrowBuf::storage(gpu, "pairs", u32s(2 * cap.pixels)),
            means: GrowBuf::storage(gpu, "means", u32s(cap.touched * cap.dim)),
            known: GrowBuf::storage(gpu, "known", u32s(cap.grid_cells.div_ceil(32))),
            slots: GrowBuf::storage(gpu, "slots", u32s(cap.touched)),
            rows: GrowBuf::storage(gpu, "rows", u32s(cap.touched * cap.dim)),
            observed: GrowBuf::storage(gpu, "observed", u32s(cap.touched)),
            embeddings: GrowBuf::storage(gpu, "embeddings", u32s(crate::MAX_EMBEDDINGS * cap.dim)),
            scores: GrowBuf::storage(gpu, "scores", u32s(cap.touched)),
            readback: GrowBuf::new(
                gpu,
                "readback",
                u32s(cap.touched * cap.dim),
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
            map_state: Arc::new(AtomicU8::new(MAP_PENDING)),
            stage_words: Vec::new(),
            stage_flags: Vec::new(),
            stage_ids: Vec::new(),
            cell_capacity: cap.grid_cells as u32,
            bind_groups: None,
        }
    }

    /// Grows the buffers a call needs; stale bind groups are dropped.
    pub(crate) fn ensure(&mut self, gpu: &Gpu, need: &Need) {
        let mut grew = false;
        grew |= self.depth.ensure(gpu, need.pixels * 4);
        grew |= self.cell_of_pixel.ensure(gpu, need.pixels * 4);
        grew |= self.pairs.ensure(gpu, need.pixels * 8);
        grew |= self.features.ensure(gpu, need.features * 4);
        if need.cells > self.cell_capacity as u64 {
            self.cell_capacity = need.cells.max(self.cell_capacity as u64 * 3 / 2) as u32;
            grew |= self.cells.ensure(gpu, 3 * self.cell_capacity as u64 * 4);
        }
        grew |= self.touched.ensure(gpu, need.cells * 16);
        grew |= self.means.ensure(gpu, need.touched * need.dim * 4);
        grew |= self.known.ensure(gpu, need.known_words * 4);
        grew |= self.slots.ensure(gpu, need.touched * 4);
        grew |= self.observed.ensure(gpu, need.touched * 4);
        grew |= self.rows.ensure(gpu, need.row_bytes);
        grew |= self.embeddings.ensure(gpu, need.embeddings * 4);
        grew |= self.scores.ensure(gpu, need.touched * 4);
        if grew {
            self.bind_groups = None;
        }
    }

    pub(crate) fn bind_groups(&mut self, gpu: &Gpu) -> &BindGroups {
        if self.bind_groups.is_none() {
            self.bind_groups = Some(self.make_bind_groups(gpu));
        }
        // Invariant: filled just above.
        #[allow(clippy::unwrap_used)]
        self.bind_groups.as_ref().unwrap()
    }

    fn make_bind_groups(&self, gpu: &Gpu) -> BindGroups {
        let group = |layout: &wgpu::BindGroupLayout, label: &str, buffers: &[&wgpu::Buffer]| {
            let entries: Vec<wgpu::BindGroupEntry> = buffers
                .iter()
                .enumerate()
                .map(|(i, b)| wgpu::BindGroupEntry {
                    binding: i as u32,
                    resource: b.as_entire_binding(),
                })
                .collect();
            gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout,
                entries: &entries,
            })
        };
        let p = &gpu.p;
        BindGroups {
            backproject: group(
                &p.backproject_layout,
                "backproject",
                &[
                    &self.backproject_params,
                    &self.depth.buf,
                    &self.cell_of_pixel.buf,
                    &self.frame,
                ],
            ),
            fuse: group(
                &p.fuse_layout,
                "grid_fuse",
                &[
                    &self.fuse_params,
                    &self.cell_of_pixel.buf,
                    &self.frame,
                    &self.features.buf,
                    &self.cells.buf,
                    &self.touched.buf,
                    &self.pairs.buf,
                    &self.means.buf,
                    &self.known.buf,
                ],
            ),
            ema: group(
                &p.ema_layout,
                "ema_update",
                &[
                    &self.ema_params,
                    &self.frame,
                    &self.means.buf,
                    &self.slots.buf,
                    &self.rows.buf,
                    &self.observed.buf,
                ],
            ),
            relevancy: group(
                &p.relevancy_layout,
                "relevancy",
                &[
                    &self.relevancy_params,
                    &self.embeddings.buf,
                    &self.rows.buf,
                    &self.observed.buf,
                    &self.scores.buf,
                ],
            ),
        }
    }

    /// Appends copies of `parts` (buffer, byte offset, bytes) into the readback
    /// buffer, submits `encoder`, waits, and hands the mapped bytes of each part
    /// to `sink` in order.
    pub(crate) fn submit_and_read(
        &mut self,
        gpu: &Gpu,
        mut encoder: wgpu::CommandEncoder,
        parts: &[(&wgpu::Buffer, u64, u64)],
        mut sink: impl FnMut(usize, &[u8]),
    ) -> Result<(), KernelError> {
        let total: u64 = parts.iter().map(|p| p.2.next_multiple_of(8)).sum();
        // The readback buffer is in no bind group, so growing it is free.
        self.readback.ensure(gpu, total);
        let mut at = 0;
        for &(buf, offset, bytes) in parts {
            if bytes > 0 {
                encoder.copy_buffer_to_buffer(buf, offset, &self.readback.buf, at, bytes);
            }
            at += bytes.next_multiple_of(8);
        }
        gpu.queue.submit(Some(encoder.finish()));
        if total == 0 {
            return poll(gpu);
        }
        self.map_state.store(MAP_PENDING, Ordering::Release);
        let state = Arc::clone(&self.map_state);
        let slice = self.readback.buf.slice(..total);
        slice.map_async(wgpu::MapMode::Read, move |r| {
            state.store(
                if r.is_ok() { MAP_OK } else { MAP_FAILED },
                Ordering::Release,
            );
        });
        poll(gpu)?;
        // With several threads on one device, another thread's poll may be the
        // one running our callback, and it may not have run it yet.
        let mut spins = 0u32;
        while self.map_state.load(Ordering::Acquire) == MAP_PENDING && spins < 1_000_000 {
            std::thread::yield_now();
            gpu.device
                .poll(wgpu::PollType::Poll)
                .map_err(|e| KernelError::Gpu(format!("device poll: {e}")))?;
            spins += 1;
        }
        if self.map_state.load(Ordering::Acquire) != MAP_OK {
            self.readback.buf.unmap();
            return Err(KernelError::Gpu(
                "mapping the readback buffer failed".into(),
            ));
        }
        {
            let view = slice
                .get_mapped_range()
                .map_err(|e| KernelError::Gpu(format!("readback view: {e}")))?;
            let mut at = 0usize;
            for (i, &(_, _, bytes)) in parts.iter().enumerate() {
                sink(i, &view[at..at + bytes as usize]);
                at += (bytes as usize).next_multiple_of(8);
            }
        }
        self.readback.buf.unmap();
        Ok(())
    }
}

fn poll(gpu: &Gpu) -> Result<(), KernelError> {
    gpu.device
        .poll(wgpu::PollType::wait_indefinitely())
        .map(|_| ())
        .map_err(|e| KernelError::Gpu(format!("device poll: {e}")))
}

/// What one call needs, in elements (bytes for `row_bytes`).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Need {
    pub pixels: u64,
    pub features: u64,
    pub cells: u64,
    pub touched: u64,
    pub dim: u64,
    pub known_words: u64,
    pub row_bytes: u64,
    pub embeddings: u64,
}
