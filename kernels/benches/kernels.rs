//! Per-frame fuse + EMA and full-map relevancy, CPU twin vs GPU vs the naive
//! per-pixel reference, each beside a memcpy of the same bytes (the roofline).
//!
//! Frame: 640 x 480 depth at 40 m, nadir, fx = fy = 415.69 (~62 m x 46 m
//! footprint) over a 300 x 300 grid of 1 m cells, features on 40 x 30 patches.
//! Run: `cargo bench -p halo-kernels -- --warm-up-time 1 --measurement-time 3`.
// Benchmarks are test code: a failed setup should stop the run loudly.
#![allow(clippy::unwrap_used, missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::{Mat4, Vec4};
use halo_kernels::reference::{ReferenceScratch, ema_per_cell, fuse_per_pixel};
use halo_kernels::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const W: u32 = 640;
const H: u32 = 480;
const GRID: GridGeometry = GridGeometry {
    origin_x: 0.0,
    origin_y: 0.0,
    cell_size: 1.0,
    width: 300,
    height: 300,
};

struct Setup {
    depth: Vec<f32>,
    features: Vec<f32>,
    dim: u32,
}

impl Setup {
    fn new(dim: u32) -> Self {
        let mut r = ChaCha8Rng::seed_from_u64(dim as u64);
        Self {
            // Flat ground at 40 m with a little relief.
            depth: (0..W * H)
                .map(|_| 40.0 + r.random_range(-0.5..0.5))
                .collect(),
            features: (0..40 * 30 * dim)
                .map(|_| r.random_range(-1.0..1.0))
                .collect(),
            dim,
        }
    }

    fn frame(&self) -> DepthFrame<'_> {
        DepthFrame {
            depth: &self.depth,
            width: W,
            height: H,
            intrinsics: Intrinsics {
                fx: 415.69,
                fy: 415.69,
                cx: 320.0,
                cy: 240.0,
            },
            // Nadir over the middle of the map: camera x = world x, y = -y, z = -z.
            world_from_camera: Mat4::from_cols(
                Vec4::X,
                -Vec4::Y,
                -Vec4::Z,
                Vec4::new(150.3, 150.7, 40.0, 1.0),
            ),
            max_range: 100.0,
        }
    }

    fn features(&self) -> FeatureMap<'_> {
        FeatureMap {
            data: &self.features,
            patches_x: 40,
            patches_y: 30,
            dim: self.dim,
            patch_w: 16,
            patch_h: 16,
        }
    }
}

fn gpu_kernels() -> Option<Kernels> {
    let k = Kernels::new(Backend::Gpu, Capacity::default()).ok();
    match &k {
        Some(k) => println!("GPU adapter: {}", k.adapter_name().unwrap_or("?")),
        None => println!("SKIPPED GPU benches: no GPU adapter"),
    }
    k
}

fn fuse_ema(c: &mut Criterion) {
    let mut gpu = gpu_kernels();
    for dim in [384u32, 1152] {
        let s = Setup::new(dim);
        let d = dim as usize;
        let mut store = vec![0f32; GRID.cell_count() * d];
        let mut observed = vec![false; GRID.cell_count()];
        let mut known = vec![0u32; GRID.mask_words()];
        let mut summary = FrameSummary::default();
        let mut cpu = Kernels::cpu();
        let run = |k: &mut Kernels,
                   store: &mut [f32],
                   observed: &mut [bool],
                   known: &mut [u32],
                   sum: &mut FrameSummary| {
            k.fuse_frame(
                &s.frame(),
                &s.features(),
                &GRID,
                known,
                FeatureStore::F32(store),
                observed,
                0.1,
                &mut |c| c,
                sum,
            )
            .unwrap();
        };
        // Steady state: every touched cell already observed.
        run(
            &mut cpu,
            &mut store,
            &mut observed,
            &mut known,
            &mut summary,
        );
        let touched = summary.cells.len();
        // Bytes a fuse + EMA must move: depth and patch features in, the
        // touched rows read and written.
        let bytes = (s.depth.len() * 4 + s.features.len() * 4 + 2 * touched * d * 4) as u64;
        println!(
            "fuse_ema D={dim}: {touched} touched cells, {} pairs-worth bytes {:.1} MB",
            summary.pixels.iter().sum::<u32>(),
            bytes as f64 / 1e6
        );
        let mut g = c.benchmark_group(format!("fuse_ema/D{dim}"));
        g.sample_size(10);
        g.throughput(Throughput::Bytes(bytes));
        g.bench_function("cpu", |b| {
            b.iter(|| {
                run(
                    &mut cpu,
                    &mut store,
                    &mut observed,
                    &mut known,
                    &mut summary,
                )
            });
        });
        if let Some(k) = gpu.as_mut() {
            g.bench_function("gpu", |b| {
                b.iter(|| run(k, &mut store, &mut observed, &mut known, &mut summary));
            });
            assert_eq!(k.fallbacks(), 0);
        }
        let mut cells = Backprojection::default();
        let mut fused = FusedCells::default();
        let mut scratch = ReferenceScratch::default();
        g.bench_function("reference_per_pixel", |b| {
            b.iter(|| {
                cpu.backproject(&s.frame(), &GRID, &mut cells).unwrap();
                fuse_per_pixel(&cells, &s.features(), GRID.width, &mut scratch, &mut fused);
                ema_per_cell(
                    &fused.means,
                    d,
                    &fused.cells,
                    &mut store,
                    &mut observed,
                    0.1,
                );
            });
        });
        let src = vec![1u8; bytes as usize];
        let mut dst = vec![0u8; bytes as usize];
        g.bench_function("memcpy", |b| {
            b.iter(|| dst.copy_from_slice(black_box(&src)))
        });
        g.finish();
    }
}

fn relevancy(c: &mut Criterion) {
    let mut gpu = gpu_kernels();
    for dim in [384u32, 1152] {
        let d = dim as usize;
        let cells = GRID.cell_count();
        let mut r = ChaCha8Rng::seed_from_u64(7);
        let store: Vec<f32> = (0..cells * d).map(|_| r.random_range(-1.0..1.0)).collect();
        let store16: Vec<half::f16> = store.iter().map(|&x| half::f16::from_f32(x)).collect();
        let observed = vec![true; cells];
        let task: Vec<f32> = (0..d).map(|_| r.random_range(-1.0..1.0)).collect();
        let negatives: Vec<f32> = (0..10 * d).map(|_| r.random_range(-1.0..1.0)).collect();
        let q = RelevancyQuery {
            task: &task,
            negatives: &negatives,
            temperature: 100.0,
            score: Score::Softmax,
        };
        let set = CellSet::Box {
            bbox: CellBox {
                min_x: 0,
                min_y: 0,
                max_x: 299,
                max_y: 299,
            },
            grid_width: 300,
        };
        let mut out = Vec::with_capacity(cells);
        let bytes = (cells * d * 4 + cells * 4) as u64;
        let mut g = c.benchmark_group(format!("relevancy_full_map/D{dim}"));
        g.sample_size(10);
        g.throughput(Throughput::Bytes(bytes));
        let mut cpu = Kernels::cpu();
        g.bench_function("cpu", |b| {
            b.iter(|| {
                cpu.relevancy(FeatureView::F32(&store), dim, &observed, set, &q, &mut out)
                    .unwrap()
            });
        });
        g.bench_function("cpu_f16_rows", |b| {
            b.iter(|| {
                cpu.relevancy(
                    FeatureView::F16(&store16),
                    dim,
                    &observed,
                    set,
                    &q,
                    &mut out,
                )
                .unwrap()
            });
        });
        if let Some(k) = gpu.as_mut() {
            g.bench_function("gpu", |b| {
                b.iter(|| {
                    k.relevancy(FeatureView::F32(&store), dim, &observed, set, &q, &mut out)
                        .unwrap()
                });
            });
        }
        let src = vec![1u8; bytes as usize];
        let mut dst = vec![0u8; bytes as usize];
        g.bench_function("memcpy", |b| {
            b.iter(|| dst.copy_from_slice(black_box(&src)))
        });
        g.finish();
    }
}

criterion_group!(benches, fuse_ema, relevancy);
criterion_main!(benches);
