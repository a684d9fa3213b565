//! The front door: one [`Kernels`] holds the chosen backend, the GPU (if any)
//! and all scratch, and runs every kernel. A GPU error mid-run is logged,
//! counted ([`Kernels::fallbacks`]) and the call is redone on the CPU twin.

#[cfg(feature = "gpu")]
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::cpu;
use crate::cpu::grid_fuse::{FuseInputs, FuseScratch};
#[cfg(feature = "gpu")]
use crate::gpu::{self, Gpu, GpuScratch};
use crate::layout::{EmaParams, RelevancyParams};
use crate::types::{
    Backprojection, Capacity, CellSet, DepthFrame, FeatureMap, FeatureStore, FeatureView,
    FrameSummary, FusedCells, GridGeometry, RelevancyQuery, Score,
};
use crate::{KernelError, validate};

/// Which implementation runs the kernels (config value: "cpu", "gpu", "auto").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// CPU twins only.
    Cpu,
    /// WGSL through wgpu; construction fails without an adapter.
    Gpu,
    /// GPU if an adapter exists, else CPU.
    #[default]
    Auto,
}

/// Runs the kernels on the chosen backend. Not `Sync`: one per worker.
#[derive(Debug)]
pub struct Kernels {
    #[cfg(feature = "gpu")]
    gpu: Option<(Arc<Gpu>, GpuScratch)>,
    fallbacks: u64,
    injected_failures: u32,
    threads: usize,
    fuse_scratch: FuseScratch,
    frame_cells: Backprojection,
    frame_fused: FusedCells,
    row_f32: Vec<f32>,
    embeddings: Vec<f32>,
    embedding_panel: cpu::relevancy::EmbeddingPanel,
    slot_seen: Vec<u64>,
}

/// Logs and counts a GPU failure; the caller then runs the CPU twin.
#[cfg(feature = "gpu")]
fn note_fallback(fallbacks: &mut u64, what: &str, e: &KernelError) {
    *fallbacks += 1;
    tracing::error!("{what} failed on the GPU, redone on the CPU (fallback #{fallbacks}): {e}");
}

/// Consumes one injected failure, if any.
#[cfg(feature = "gpu")]
fn injected(count: &mut u32) -> Result<(), KernelError> {
    if *count > 0 {
        *count -= 1;
        return Err(KernelError::Gpu("injected failure".into()));
    }
    Ok(())
}

impl Kernels {
    /// Chooses the backend. `Backend::Gpu` without an adapter is an error;
    /// `Auto` takes a hardware adapter, else the CPU twins, and logs its choice once.
    pub fn new(backend: Backend, capacity: Capacity) -> Result<Self, KernelError> {
        match backend {
            Backend::Cpu => Ok(Self::cpu()),
            #[cfg(feature = "gpu")]
            Backend::Gpu => match Gpu::new()? {
                Some(g) => Ok(Self::with_gpu(Arc::new(g), capacity)),
                None => Err(KernelError::Gpu(
                    "backend = gpu but no GPU adapter was found".into(),
                )),
            },
            #[cfg(not(feature = "gpu"))]
            Backend::Gpu => Err(KernelError::Gpu(
                "backend = gpu but halo-kernels was built without `gpu`".into(),
            )),
            Backend::Auto => {
                #[cfg(feature = "gpu")]
                match Gpu::new() {
                    Ok(Some(g)) if g.is_software() => tracing::info!(
                        "halo-kernels: only a software adapter ({}), using the CPU twins",
                        g.adapter_name()
                    ),
                    Ok(Some(g)) => return Ok(Self::with_gpu(Arc::new(g), capacity)),
                    Ok(None) => tracing::info!("halo-kernels: no GPU adapter, using the CPU twins"),
                    Err(e) => {
                        tracing::warn!("halo-kernels: GPU unusable ({e}), using the CPU twins")
                    }
                }
                let _ = capacity;
                #[cfg(not(feature = "gpu"))]
                tracing::info!("halo-kernels: built without `gpu`, using the CPU twins");
                Ok(Self::cpu())
            }
        }
    }

    /// CPU twins only.
    pub fn cpu() -> Self {
        Self {
            #[cfg(feature = "gpu")]
            gpu: None,
            fallbacks: 0,
            injected_failures: 0,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            fuse_scratch: FuseScratch::default(),
            frame_cells: Backprojection::default(),
            frame_fused: FusedCells::default(),
            row_f32: Vec::new(),
            embeddings: Vec::new(),
            embedding_panel: cpu::relevancy::EmbeddingPanel::default(),
            slot_seen: Vec::new(),
        }
    }

    /// On an existing device (shared between several `Kernels`).
    #[cfg(feature = "gpu")]
    pub fn with_gpu(gpu: Arc<Gpu>, capacity: Capacity) -> Self {
        tracing::info!("halo-kernels: GPU backend on {}", gpu.adapter_name());
        let scratch = GpuScratch::new(&gpu, capacity);
        Self {
            gpu: Some((gpu, scratch)),
            ..Self::cpu()
        }
    }

    /// The adapter in use, or `None` on the CPU backend.
    pub fn adapter_name(&self) -> Option<&str> {
        #[cfg(feature = "gpu")]
        if let Some((g, _)) = &self.gpu {
            return Some(g.adapter_name());
        }
        None
    }

    /// True when calls go to the GPU first.
    pub fn is_gpu(&self) -> bool {
        self.adapter_name().is_some()
    }

    /// GPU calls that failed and were redone on the CPU.
    pub fn fallbacks(&self) -> u64 {
        self.fallbacks
    }

    /// Threads the CPU relevancy may use (default: available parallelism).
    pub fn set_cpu_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    /// Test hook: the next `n` GPU calls fail as if the device had.
    #[doc(hidden)]
    pub fn inject_gpu_failures(&mut self, n: u32) {
        self.injected_failures = n;
    }

    /// Depth -> cell per pixel (row-major `iy * width + ix`, or `INVALID_CELL`)
    /// and the box of touched cells.
    pub fn backproject(
        &mut self,
        frame: &DepthFrame<'_>,
        grid: &GridGeometry,
        out: &mut Backprojection,
    ) -> Result<(), KernelError> {
        let params = validate::backproject_params(frame, grid)?;
        out.image_width = frame.width;
        out.image_height = frame.height;
        #[cfg(feature = "gpu")]
        if let Some((g, s)) = &mut self.gpu {
            let r = injected(&mut self.injected_failures)
                .and_then(|()| gpu::backproject(g, s, &params, frame.depth, out));
            match r {
                Err(e @ KernelError::Gpu(_)) => {
                    note_fallback(&mut self.fallbacks, "backproject", &e)
                }
                // Its box indexes the map's grids at once: checked here, not trusted.
                Ok(()) => return validate::backprojection(out, grid),
                Err(e) => return Err(e),
            }
        }
        out.cell_of_pixel.resize(frame.depth.len(), 0);
        out.bbox = cpu::backproject::backproject(&params, frame.depth, &mut out.cell_of_pixel);
        Ok(())
    }

    /// Pixel -> cell map + patch features -> touched cells (ascending), their
    /// pixel counts and mean features; touched cells are ORed into `known`
    /// (one bit per grid cell, `grid.mask_words()` words).
    pub fn grid_fuse(
        &mut self,
        cells: &Backprojection,
        features: &FeatureMap<'_>,
        grid: &GridGeometry,
        known: &mut [u32],
        out: &mut FusedCells,
    ) -> Result<(), KernelError> {
        validate::backprojection(cells, grid)?;
        let params =
            validate::fuse_params(cells.image_width, cells.image_height, features, grid, known)?;
        #[cfg(feature = "gpu")]
        if let Some((g, s)) = &mut self.gpu {
            let job = gpu::FuseJob {
                params,
                features: features.data,
                known_words: known.len(),
                max_box_cells: grid.cell_count(),
            };
            let r = injected(&mut self.injected_failures)
                .and_then(|()| gpu::grid_fuse(g, s, &job, cells, known, out));
            match r {
                Err(e @ KernelError::Gpu(_)) => note_fallback(&mut self.fallbacks, "grid_fuse", &e),
                r => return r,
            }
        }
        let input = FuseInputs {
            params,
            cell_of_pixel: &cells.cell_of_pixel,
            bbox: cells.bbox,
            features: features.data,
        };
        cpu::grid_fuse::grid_fuse(&input, known, &mut self.fuse_scratch, out);
        Ok(())
    }

    /// For touched cell t (slot `slots[t]`, mean `means[t * dim ..][..dim]`):
    /// stored = (1 - alpha) * stored + alpha * mean, or mean if the slot was
    /// never observed; then the slot is marked observed. `store` holds
    /// `observed.len()` rows of `dim`.
    pub fn ema_update(
        &mut self,
        means: &[f32],
        dim: u32,
        slots: &[u32],
        mut store: FeatureStore<'_>,
        observed: &mut [bool],
        alpha: f32,
    ) -> Result<(), KernelError> {
        validate::alpha(alpha)?;
        validate::store(store.view().len(), observed.len(), dim)?;
        KernelError::check_len("means", means.len(), slots.len() * dim as usize)?;
        validate::slots(slots, observed.len(), &mut self.slot_seen)?;
        #[cfg(feature = "gpu")]
        if let Some((g, s)) = &mut self.gpu {
            let r = injected(&mut self.injected_failures).and_then(|()| {
                gpu::ema_update(
                    g,
                    s,
                    alpha,
                    dim as usize,
                    means,
                    slots,
                    &mut store,
                    observed,
                )
            });
            match r {
                Err(e @ KernelError::Gpu(_)) => {
                    note_fallback(&mut self.fallbacks, "ema_update", &e)
                }
                r => return r,
            }
        }
        cpu_ema(
            &mut store,
            means,
            dim,
            slots,
            observed,
            alpha,
            &mut self.row_f32,
        );
        Ok(())
    }

    /// backproject -> grid_fuse -> ema_update in one call. `slot_of_cell` maps
    /// each touched cell (ascending) to its storage row (the map allocates
    /// tiles here); it may be called again for the same cells if the GPU
    /// fails and the frame is redone on the CPU, so it must be idempotent.
    #[allow(clippy::too_many_arguments)]
    pub fn fuse_frame(
        &mut self,
        frame: &DepthFrame<'_>,
        features: &FeatureMap<'_>,
        grid: &GridGeometry,
        known: &mut [u32],
        mut store: FeatureStore<'_>,
        observed: &mut [bool],
        alpha: f32,
        slot_of_cell: &mut dyn FnMut(u32) -> u32,
        out: &mut FrameSummary,
    ) -> Result<(), KernelError> {
        let bp = validate::backproject_params(frame, grid)?;
        let params = validate::fuse_params(frame.width, frame.height, features, grid, known)?;
        validate::alpha(alpha)?;
        validate::store(store.view().len(), observed.len(), features.dim)?;
        let rows = observed.len();
        #[cfg(feature = "gpu")]
        if let Some((g, s)) = &mut self.gpu {
            let job = gpu::FuseJob {
                params,
                features: features.data,
                known_words: known.len(),
                max_box_cells: grid.cell_count(),
            };
            let seen = &mut self.slot_seen;
            let mut check = |slots: &[u32]| validate::slots(slots, rows, seen);
            let mut slot = |cell: u32| Ok(slot_of_cell(cell));
            let r = injected(&mut self.injected_failures).and_then(|()| {
                gpu::fuse_frame(
                    g,
                    s,
                    &bp,
                    frame.depth,
                    &job,
                    known,
                    alpha,
                    &mut store,
                    observed,
                    &mut slot,
                    &mut check,
                    &mut self.frame_fused,
                    out,
                )
            });
            match r {
                Err(e @ KernelError::Gpu(_)) => {
                    note_fallback(&mut self.fallbacks, "fuse_frame", &e)
                }
                r => return r,
            }
        }
        let cells = &mut self.frame_cells;
        cells.cell_of_pixel.resize(frame.depth.len(), 0);
        cells.bbox = cpu::backproject::backproject(&bp, frame.depth, &mut cells.cell_of_pixel);
        let input = FuseInputs {
            params,
            cell_of_pixel: &cells.cell_of_pixel,
            bbox: cells.bbox,
            features: features.data,
        };
        let fused = &mut self.frame_fused;
        cpu::grid_fuse::grid_fuse(&input, known, &mut self.fuse_scratch, fused);
        out.bbox = cells.bbox;
        out.cells.clone_from(&fused.cells);
        out.pixels.clone_from(&fused.pixels);
        out.slots.clear();
        out.slots
            .extend(fused.cells.iter().map(|&c| slot_of_cell(c)));
        validate::slots(&out.slots, rows, &mut self.slot_seen)?;
        cpu_ema(
            &mut store,
            &fused.means,
            features.dim,
            &out.slots,
            observed,
            alpha,
            &mut self.row_f32,
        );
        Ok(())
    }

    /// Scores `cells` of `store` (rows of `dim`, `observed.len()` rows) against
    /// the query into `out` (one per cell, set order). Never-observed cells
    /// score 0.
    pub fn relevancy(
        &mut self,
        store: FeatureView<'_>,
        dim: u32,
        observed: &[bool],
        cells: CellSet<'_>,
        query: &RelevancyQuery<'_>,
        out: &mut Vec<f32>,
    ) -> Result<(), KernelError> {
        validate::store(store.len(), observed.len(), dim)?;
        let embedding_count = validate::query(query, dim)?;
        let n = validate::cell_set(&cells, observed.len())?;
        cpu::relevancy::normalise_embeddings(
            query.task,
            query.negatives,
            dim as usize,
            &mut self.embeddings,
        );
        let f16_rows = matches!(store, FeatureView::F16(_));
        let params = RelevancyParams {
            dim,
            row_words: if f16_rows { dim.div_ceil(2) } else { dim },
            cell_count: n as u32,
            embedding_count: embedding_count as u32,
            temperature: query.temperature,
            f16_rows: f16_rows as u32,
            softmax: (query.score == Score::Softmax) as u32,
            _pad: 0,
        };
        let slot_at = move |c: usize| -> u32 {
            match cells {
                CellSet::Slots(s) => s[c],
                CellSet::Box { bbox, grid_width } => {
                    let w = bbox.width() as usize;
                    ((bbox.min_y as usize + c / w) * grid_width as usize
                        + bbox.min_x as usize
                        + c % w) as u32
                }
            }
        };
        out.clear();
        out.resize(n, 0.0);
        if n == 0 {
            return Ok(());
        }
        #[cfg(feature = "gpu")]
        if let Some((g, s)) = &mut self.gpu {
            let r = injected(&mut self.injected_failures).and_then(|()| {
                gpu::relevancy(
                    g,
                    s,
                    params,
                    &self.embeddings,
                    store,
                    observed,
                    &slot_at,
                    out,
                )
            });
            match r {
                Err(e @ KernelError::Gpu(_)) => note_fallback(&mut self.fallbacks, "relevancy", &e),
                r => return r,
            }
        }
        self.embedding_panel.prepare(&self.embeddings, dim as usize);
        cpu::relevancy::relevancy(
            &params,
            &self.embedding_panel,
            store,
            observed,
            &slot_at,
            out,
            self.threads,
        );
        Ok(())
    }
}

fn cpu_ema(
    store: &mut FeatureStore<'_>,
    means: &[f32],
    dim: u32,
    slots: &[u32],
    observed: &mut [bool],
    alpha: f32,
    row_f32: &mut Vec<f32>,
) {
    let params = EmaParams::new(dim, dim, alpha);
    match store {
        FeatureStore::F32(rows) => cpu::ema_update::ema_f32(&params, means, slots, rows, observed),
        FeatureStore::F16(rows) => {
            cpu::ema_update::ema_f16(&params, means, slots, rows, observed, row_f32)
        }
    }
}
