//! backproject, grid_fuse and ema_update on the GPU, alone or chained by
//! `fuse_frame` (the means never leave the device there).

use half::f16;

use super::buffers::Need;
use super::{Gpu, GpuScratch};
use crate::KernelError;
use crate::layout::{BackprojectParams, EmaParams, FrameCounters, FuseParams, TouchedCell};
use crate::types::{Backprojection, CellBox, FeatureStore, FrameSummary, FusedCells};

/// Grid-stride kernels never need more workgroups than this.
const MAX_GROUPS: u32 = 65535;
/// clear_cells workgroups (grid-stride over the box).
const CLEAR_GROUPS: u32 = 64;

fn encoder(gpu: &Gpu, label: &str) -> wgpu::CommandEncoder {
    gpu.device
        .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) })
}

fn dispatch(
    encoder: &mut wgpu::CommandEncoder,
    steps: &[(&wgpu::ComputePipeline, &wgpu::BindGroup, [u32; 3])],
) {
    let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
        label: None,
        timestamp_writes: None,
    });
    for (pipeline, group, [x, y, z]) in steps {
        if x * y * z == 0 {
            continue;
        }
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, *group, &[]);
        pass.dispatch_workgroups(*x, *y, *z);
    }
}

fn counters_with_box(b: CellBox, touched: u32) -> FrameCounters {
    FrameCounters {
        min_x: b.min_x,
        min_y: b.min_y,
        max_x: b.max_x,
        max_y: b.max_y,
        touched,
        ..FrameCounters::START
    }
}

fn box_of(c: &FrameCounters) -> CellBox {
    CellBox {
        min_x: c.min_x,
        min_y: c.min_y,
        max_x: c.max_x,
        max_y: c.max_y,
    }
}

fn read_counters(bytes: &[u8]) -> FrameCounters {
    bytemuck::pod_read_unaligned(bytes)
}

/// Depth -> cell per pixel + box.
pub(crate) fn backproject(
    gpu: &Gpu,
    s: &mut GpuScratch,
    params: &BackprojectParams,
    depth: &[f32],
    out: &mut Backprojection,
) -> Result<(), KernelError> {
    gpu.scoped("backproject", || {
        let n = depth.len();
        s.ensure(
            gpu,
            &Need {
                pixels: n as u64,
                ..Need::default()
            },
        );
        gpu.queue
            .write_buffer(&s.backproject_params, 0, bytemuck::bytes_of(params));
        gpu.queue
            .write_buffer(&s.depth.buf, 0, bytemuck::cast_slice(depth));
        gpu.queue
            .write_buffer(&s.frame, 0, bytemuck::bytes_of(&FrameCounters::START));
        let mut enc = encoder(gpu, "backproject");
        let groups = [
            params.image_width.div_ceil(16),
            params.image_height.div_ceil(16),
            1,
        ];
        let bg = s.bind_groups(gpu);
        dispatch(&mut enc, &[(&gpu.p.backproject, &bg.backproject, groups)]);
        out.cell_of_pixel.resize(n, 0);
        let (cells_buf, frame_buf) = (s.cell_of_pixel.buf.clone(), s.frame.clone());
        s.submit_and_read(
            gpu,
            enc,
            &[(&cells_buf, 0, n as u64 * 4), (&frame_buf, 0, 32)],
            |i, bytes| {
                if i == 0 {
                    out.cell_of_pixel
                        .copy_from_slice(bytemuck::cast_slice(bytes));
                } else {
                    out.bbox = box_of(&read_counters(bytes));
                }
            },
        )
    })
}

/// Inputs for the grid_fuse passes that the front door has validated.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FuseJob<'a> {
    pub params: FuseParams,
    pub features: &'a [f32],
    pub known_words: usize,
    /// Upper bound on the frame's cell box area (the grid's cell count).
    pub max_box_cells: usize,
}

/// Uploads features + known mask and runs clear/count/scan; returns the counters.
/// With `backproject`, backproject runs first in the same submission.
fn fuse_phase_one(
    gpu: &Gpu,
    s: &mut GpuScratch,
    job: &FuseJob<'_>,
    known: &[u32],
    backproject: Option<&BackprojectParams>,
) -> Result<FrameCounters, KernelError> {
    let p = &job.params;
    s.ensure(
        gpu,
        &Need {
            pixels: (p.image_width * p.image_height) as u64,
            features: job.features.len() as u64,
            cells: job.max_box_cells as u64,
            known_words: job.known_words as u64,
            ..Need::default()
        },
    );
    let params = FuseParams {
        cell_capacity: s.cell_capacity,
        ..*p
    };
    gpu.queue
        .write_buffer(&s.fuse_params, 0, bytemuck::bytes_of(&params));
    gpu.queue
        .write_buffer(&s.features.buf, 0, bytemuck::cast_slice(job.features));
    gpu.queue
        .write_buffer(&s.known.buf, 0, bytemuck::cast_slice(known));
    let mut enc = encoder(gpu, "grid_fuse count");
    let bg = s.bind_groups(gpu);
    let pp = &gpu.p;
    let bp_groups = match backproject {
        Some(bp) => [bp.image_width.div_ceil(16), bp.image_height.div_ceil(16), 1],
        None => [0, 0, 0],
    };
    dispatch(
        &mut enc,
        &[
            (&pp.backproject, &bg.backproject, bp_groups),
            (&pp.clear_cells, &bg.fuse, [CLEAR_GROUPS, 1, 1]),
            (&pp.count_pairs, &bg.fuse, [p.patches_x, p.patches_y, 1]),
            (&pp.scan_cells, &bg.fuse, [1, 1, 1]),
        ],
    );
    let frame_buf = s.frame.clone();
    let mut counters = FrameCounters::START;
    s.submit_and_read(gpu, enc, &[(&frame_buf, 0, 32)], |_, bytes| {
        counters = read_counters(bytes)
    })?;
    Ok(counters)
}

/// scatter + mean; reads back the touched list, the known mask and (if asked) the means.
fn fuse_phase_two(
    gpu: &Gpu,
    s: &mut GpuScratch,
    job: &FuseJob<'_>,
    counters: &FrameCounters,
    known: &mut [u32],
    out: &mut FusedCells,
    read_means: bool,
) -> Result<(), KernelError> {
    let p = &job.params;
    let n = counters.touched as usize;
    let dim = p.dim as usize;
    s.ensure(
        gpu,
        &Need {
            touched: n as u64,
            dim: dim as u64,
            ..Need::default()
        },
    );
    let mut enc = encoder(gpu, "grid_fuse mean");
    let bg = s.bind_groups(gpu);
    dispatch(
        &mut enc,
        &[
            (
                &gpu.p.scatter_pairs,
                &bg.fuse,
                [p.patches_x, p.patches_y, 1],
            ),
            (
                &gpu.p.mean_cells,
                &bg.fuse,
                [(n as u32).min(MAX_GROUPS), 1, 1],
            ),
        ],
    );
    out.clear(p.dim);
    out.means.resize(if read_means { n * dim } else { 0 }, 0.0);
    let means_bytes = if read_means { (n * dim * 4) as u64 } else { 0 };
    let (touched_buf, known_buf, means_buf) = (
        s.touched.buf.clone(),
        s.known.buf.clone(),
        s.means.buf.clone(),
    );
    let parts = [
        (&touched_buf, 0, (n * 16) as u64),
        (&known_buf, 0, (known.len() * 4) as u64),
        (&means_buf, 0, means_bytes),
    ];
    s.submit_and_read(gpu, enc, &parts, |i, bytes| match i {
        0 => {
            for tc in bytes
                .chunks_exact(16)
                .map(bytemuck::pod_read_unaligned::<TouchedCell>)
            {
                out.cells.push(tc.cell);
                out.pixels.push(tc.pixels);
            }
        }
        1 => known.copy_from_slice(bytemuck::cast_slice(bytes)),
        _ => out.means.copy_from_slice(bytemuck::cast_slice(bytes)),
    })
}

/// grid_fuse alone: the pixel -> cell map and its box come from the host.
pub(crate) fn grid_fuse(
    gpu: &Gpu,
    s: &mut GpuScratch,
    job: &FuseJob<'_>,
    cells: &Backprojection,
    known: &mut [u32],
    out: &mut FusedCells,
) -> Result<(), KernelError> {
    gpu.scoped("grid_fuse", || {
        s.ensure(
            gpu,
            &Need {
                pixels: cells.cell_of_pixel.len() as u64,
                ..Need::default()
            },
        );
        gpu.queue.write_buffer(
            &s.cell_of_pixel.buf,
            0,
            bytemuck::cast_slice(&cells.cell_of_pixel),
        );
        gpu.queue.write_buffer(
            &s.frame,
            0,
            bytemuck::bytes_of(&counters_with_box(cells.bbox, 0)),
        );
        let counters = fuse_phase_one(gpu, s, job, known, None)?;
        fuse_phase_two(gpu, s, job, &counters, known, out, true)
    })
}

/// Row words of one slot: f32 bits, or f16 pairs packed like pack2x16float.
fn row_words(store: &FeatureStore<'_>, dim: usize) -> usize {
    match store {
        FeatureStore::F32(_) => dim,
        FeatureStore::F16(_) => dim.div_ceil(2),
    }
}

/// Copies the rows of `slots` into compact, word-aligned staging.
fn gather_rows(store: &FeatureStore<'_>, slots: &[u32], dim: usize, words: &mut Vec<u32>) {
    words.clear();
    for &slot in slots {
        let start = slot as usize * dim;
        match store {
            FeatureStore::F32(rows) => {
                words.extend(rows[start..start + dim].iter().map(|x| x.to_bits()))
            }
            FeatureStore::F16(rows) => {
                let row = &rows[start..start + dim];
                words.extend(row.chunks(2).map(|pair| {
                    let lo = pair[0].to_bits() as u32;
                    let hi = pair.get(1).map_or(0, |h| h.to_bits() as u32);
                    lo | hi << 16
                }));
            }
        }
    }
}

/// Inverse of [`gather_rows`].
fn scatter_rows(store: &mut FeatureStore<'_>, slots: &[u32], dim: usize, words: &[u32]) {
    let stride = row_words(store, dim);
    for (t, &slot) in slots.iter().enumerate() {
        let start = slot as usize * dim;
        let src = &words[t * stride..(t + 1) * stride];
        match store {
            FeatureStore::F32(rows) => {
                for (dst, w) in rows[start..start + dim].iter_mut().zip(src) {
                    *dst = f32::from_bits(*w);
                }
            }
            FeatureStore::F16(rows) => {
                for (pair, w) in rows[start..start + dim].chunks_mut(2).zip(src) {
                    pair[0] = f16::from_bits(*w as u16);
                    if let Some(hi) = pair.get_mut(1) {
                        *hi = f16::from_bits((*w >> 16) as u16);
                    }
                }
            }
        }
    }
}

/// EMA over the rows of `slots`; the means are already in the means buffer
/// (from mean_cells or uploaded) and frame[4] holds `slots.len()`.
fn ema_phase(
    gpu: &Gpu,
    s: &mut GpuScratch,
    alpha: f32,
    dim: usize,
    slots: &[u32],
    store: &mut FeatureStore<'_>,
    observed: &mut [bool],
) -> Result<(), KernelError> {
    let n = slots.len();
    let words = row_words(store, dim);
    s.ensure(
        gpu,
        &Need {
            touched: n as u64,
            dim: dim as u64,
            row_bytes: (n * words * 4) as u64,
            ..Need::default()
        },
    );
    // The store lives on the host: rows travel compact, so row t is slot t on the device.
    let mut staged = std::mem::take(&mut s.stage_words);
    gather_rows(store, slots, dim, &mut staged);
    s.stage_flags.clear();
    s.stage_flags
        .extend(slots.iter().map(|&slot| observed[slot as usize] as u32));
    s.stage_ids.clear();
    s.stage_ids.extend(0..n as u32);
    let params = EmaParams::new(dim as u32, words as u32, alpha);
    gpu.queue
        .write_buffer(&s.ema_params, 0, bytemuck::bytes_of(&params));
    gpu.queue
        .write_buffer(&s.rows.buf, 0, bytemuck::cast_slice(&staged));
    gpu.queue
        .write_buffer(&s.observed.buf, 0, bytemuck::cast_slice(&s.stage_flags));
    gpu.queue
        .write_buffer(&s.slots.buf, 0, bytemuck::cast_slice(&s.stage_ids));
    let mut enc = encoder(gpu, "ema_update");
    let bg = s.bind_groups(gpu);
    let pipeline = match store {
        FeatureStore::F32(_) => &gpu.p.ema_f32,
        FeatureStore::F16(_) => &gpu.p.ema_f16,
    };
    dispatch(
        &mut enc,
        &[(pipeline, &bg.ema, [(n as u32).min(MAX_GROUPS), 1, 1])],
    );
    let rows_buf = s.rows.buf.clone();
    let result = s.submit_and_read(
        gpu,
        enc,
        &[(&rows_buf, 0, (staged.len() * 4) as u64)],
        |_, bytes| {
            staged.copy_from_slice(bytemuck::cast_slice(bytes));
        },
    );
    if result.is_ok() {
        scatter_rows(store, slots, dim, &staged);
        for &slot in slots {
            observed[slot as usize] = true;
        }
    }
    s.stage_words = staged;
    result
}

/// ema_update alone: `means` is `slots.len() x dim` from the host.
#[allow(clippy::too_many_arguments)]
pub(crate) fn ema_update(
    gpu: &Gpu,
    s: &mut GpuScratch,
    alpha: f32,
    dim: usize,
    means: &[f32],
    slots: &[u32],
    store: &mut FeatureStore<'_>,
    observed: &mut [bool],
) -> Result<(), KernelError> {
    gpu.scoped("ema_update", || {
        let n = slots.len();
        s.ensure(
            gpu,
            &Need {
                touched: n as u64,
                dim: dim as u64,
                ..Need::default()
            },
        );
        gpu.queue
            .write_buffer(&s.means.buf, 0, bytemuck::cast_slice(means));
        let counters = FrameCounters {
            touched: n as u32,
            ..FrameCounters::START
        };
        gpu.queue
            .write_buffer(&s.frame, 0, bytemuck::bytes_of(&counters));
        ema_phase(gpu, s, alpha, dim, slots, store, observed)
    })
}

/// backproject -> grid_fuse -> ema in three submissions; only the counters,
/// the touched list, the known mask and the touched rows cross the bus.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fuse_frame(
    gpu: &Gpu,
    s: &mut GpuScratch,
    bp: &BackprojectParams,
    depth: &[f32],
    job: &FuseJob<'_>,
    known: &mut [u32],
    alpha: f32,
    store: &mut FeatureStore<'_>,
    observed: &mut [bool],
    slot_of_cell: &mut dyn FnMut(u32) -> Result<u32, KernelError>,
    check_slots: &mut dyn FnMut(&[u32]) -> Result<(), KernelError>,
    fused: &mut FusedCells,
    out: &mut FrameSummary,
) -> Result<(), KernelError> {
    gpu.scoped("fuse_frame", || {
        s.ensure(
            gpu,
            &Need {
                pixels: depth.len() as u64,
                ..Need::default()
            },
        );
        gpu.queue
            .write_buffer(&s.backproject_params, 0, bytemuck::bytes_of(bp));
        gpu.queue
            .write_buffer(&s.depth.buf, 0, bytemuck::cast_slice(depth));
        gpu.queue
            .write_buffer(&s.frame, 0, bytemuck::bytes_of(&FrameCounters::START));
        let counters = fuse_phase_one(gpu, s, job, known, Some(bp))?;
        fuse_phase_two(gpu, s, job, &counters, known, fused, false)?;
        out.bbox = box_of(&counters);
        out.cells.clone_from(&fused.cells);
        out.pixels.clone_from(&fused.pixels);
        out.slots.clear();
        for &cell in &fused.cells {
            out.slots.push(slot_of_cell(cell)?);
        }
        check_slots(&out.slots)?;
        ema_phase(
            gpu,
            s,
            alpha,
            job.params.dim as usize,
            &out.slots,
            store,
            observed,
        )
    })
}
