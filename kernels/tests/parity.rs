//! One parity suite, generic over the backend: every case runs through
//! `run_case(&mut Kernels, ..)` on the CPU twin and (when present) the GPU, and
//! the outputs are compared. Integer outputs must be identical; float
//! tolerances are stated beside each comparison.
#![allow(clippy::unwrap_used)]

mod common;

use common::*;
use half::f16;
use halo_kernels::*;
use rand::Rng;

/// Everything one case produces.
#[derive(Debug)]
struct Outputs {
    cells: Backprojection,
    fused: FusedCells,
    known: Vec<u32>,
    store_f32: Vec<f32>,
    store_f16: Vec<f16>,
    observed: Vec<bool>,
    summary: FrameSummary,
    fused_store: Vec<f32>,
    softmax: Vec<f32>,
    cosine: Vec<f32>,
    softmax_f16: Vec<f32>,
}

/// The suite body, written once for any backend.
fn run_case(k: &mut Kernels, scene: &Scene, seed: u64) -> Outputs {
    let grid = scene.grid;
    let dim = scene.dim as usize;
    let mut cells = Backprojection::default();
    k.backproject(&scene.frame(), &grid, &mut cells).unwrap();
    let mut known = vec![0u32; grid.mask_words()];
    known[0] = 0b1000_0000; // bits already set must survive
    let mut fused = FusedCells::default();
    k.grid_fuse(&cells, &scene.feature_map(), &grid, &mut known, &mut fused)
        .unwrap();

    // EMA over two frames on rows addressed by shuffled slots, half of them
    // observed before, so both branches run.
    let n = fused.cells.len();
    let rows = n + 5;
    let mut r = rng(seed ^ 0xe3a);
    let mut slots: Vec<u32> = (0..rows as u32).rev().take(n).collect();
    slots.rotate_left(n / 3);
    let mut observed: Vec<bool> = (0..rows).map(|_| r.random_bool(0.5)).collect();
    let mut store_f32: Vec<f32> = (0..rows * dim).map(|_| r.random_range(-1.0..1.0)).collect();
    let mut store_f16: Vec<f16> = store_f32.iter().map(|&x| f16::from_f32(x)).collect();
    let mut observed_f16 = observed.clone();
    for _ in 0..2 {
        k.ema_update(
            &fused.means,
            scene.dim,
            &slots,
            FeatureStore::F32(&mut store_f32),
            &mut observed,
            0.1,
        )
        .unwrap();
        k.ema_update(
            &fused.means,
            scene.dim,
            &slots,
            FeatureStore::F16(&mut store_f16),
            &mut observed_f16,
            0.1,
        )
        .unwrap();
    }
    assert_eq!(observed, observed_f16);

    // The chained path on a dense store (slot = cell index).
    let mut fused_store = vec![0.25f32; grid.cell_count() * dim];
    let mut fused_observed = vec![false; grid.cell_count()];
    let mut known2 = vec![0u32; grid.mask_words()];
    let mut summary = FrameSummary::default();
    let (frame, features) = (scene.frame(), scene.feature_map());
    k.fuse_frame(
        &frame,
        &features,
        &grid,
        &mut known2,
        FeatureStore::F32(&mut fused_store),
        &mut fused_observed,
        0.1,
        &mut |cell| cell,
        &mut summary,
    )
    .unwrap();
    assert_eq!(
        summary.cells, fused.cells,
        "fuse_frame touches what grid_fuse does"
    );
    assert_eq!(summary.bbox, cells.bbox);

    // Relevancy on the EMA'd rows: a slot list, then a box of the dense store.
    let task: Vec<f32> = (0..dim).map(|_| r.random_range(-1.0..1.0)).collect();
    let negatives: Vec<f32> = (0..10 * dim).map(|_| r.random_range(-1.0..1.0)).collect();
    let mut query = RelevancyQuery {
        task: &task,
        negatives: &negatives,
        temperature: 100.0,
        score: Score::Softmax,
    };
    let mut all_slots: Vec<u32> = (0..rows as u32).collect();
    all_slots.reverse();
    let mut softmax = Vec::new();
    k.relevancy(
        FeatureView::F32(&store_f32),
        scene.dim,
        &observed,
        CellSet::Slots(&all_slots),
        &query,
        &mut softmax,
    )
    .unwrap();
    let mut softmax_f16 = Vec::new();
    k.relevancy(
        FeatureView::F16(&store_f16),
        scene.dim,
        &observed,
        CellSet::Slots(&all_slots),
        &query,
        &mut softmax_f16,
    )
    .unwrap();
    query.score = Score::Cosine;
    let mut cosine = Vec::new();
    let bbox = if cells.bbox.is_empty() {
        CellBox {
            min_x: 0,
            min_y: 0,
            max_x: 2,
            max_y: 1,
        }
    } else {
        cells.bbox
    };
    k.relevancy(
        FeatureView::F32(&fused_store),
        scene.dim,
        &fused_observed,
        CellSet::Box {
            bbox,
            grid_width: grid.width,
        },
        &query,
        &mut cosine,
    )
    .unwrap();
    Outputs {
        cells,
        fused,
        known,
        store_f32,
        store_f16,
        observed,
        summary,
        fused_store,
        softmax,
        cosine,
        softmax_f16,
    }
}

fn compare(case: &str, cpu: &Outputs, other: &Outputs) {
    // Integer outputs: bit-identical.
    assert_eq!(cpu.cells, other.cells, "{case}: backproject");
    assert_eq!(cpu.fused.cells, other.fused.cells, "{case}: touched cells");
    assert_eq!(cpu.fused.pixels, other.fused.pixels, "{case}: pixel counts");
    assert_eq!(cpu.known, other.known, "{case}: known mask");
    assert_eq!(cpu.observed, other.observed, "{case}: observed");
    assert_eq!(cpu.summary, other.summary, "{case}: fuse_frame summary");
    // Means of features in [-1, 1]: the GPU may fuse mul+add (1 ulp per step)
    // and its 1/pixels is within 2.5 ulp; 1e-5 is ~100 ulp at 1.
    assert_close(
        &format!("{case}: means"),
        &cpu.fused.means,
        &other.fused.means,
        1e-5,
    );
    // EMA of such means: a few more roundings on the same scale.
    assert_close(
        &format!("{case}: ema f32"),
        &cpu.store_f32,
        &other.store_f32,
        1e-5,
    );
    assert_close(
        &format!("{case}: fuse_frame store"),
        &cpu.fused_store,
        &other.fused_store,
        1e-5,
    );
    // f16 rows: pack2x16float's rounding is implementation-defined, so allow
    // one f16 ulp (the inputs already differ by up to 1e-5 in f32).
    for (i, (a, b)) in cpu.store_f16.iter().zip(&other.store_f16).enumerate() {
        let ulp = f16::EPSILON.to_f32() * a.to_f32().abs().max(f16::MIN_POSITIVE.to_f32());
        assert!(
            (a.to_f32() - b.to_f32()).abs() <= ulp * 1.01,
            "{case}: ema f16[{i}]: {a} vs {b}"
        );
    }
    // Cosines: dot products in a different summation order (64-way tree vs 8
    // lanes) over D <= 1152 terms of size <= 1: 1e-5 absolute.
    assert_close(&format!("{case}: cosine"), &cpu.cosine, &other.cosine, 1e-5);
    // Softmax at t = 100 multiplies a cosine error by 100 in the exponent; a
    // probability moves by at most p(1 - p) * 100 * 1e-5 / ... -> 5e-4 absolute.
    assert_close(
        &format!("{case}: softmax"),
        &cpu.softmax,
        &other.softmax,
        5e-4,
    );
    assert_close(
        &format!("{case}: softmax f16"),
        &cpu.softmax_f16,
        &other.softmax_f16,
        5e-4,
    );
}

fn check_all_backends(case: &str, scene: &Scene, seed: u64) -> Outputs {
    let mut backends = backends(case).into_iter();
    let mut cpu_kernels = backends.next().unwrap();
    let cpu = run_case(&mut cpu_kernels, scene, seed);
    for mut k in backends {
        let out = run_case(&mut k, scene, seed);
        assert_eq!(k.fallbacks(), 0, "{case}: GPU fell back to the CPU");
        compare(case, &cpu, &out);
    }
    cpu
}

#[test]
fn random_scenes_d384() {
    for seed in 0..3 {
        let scene = Scene::random(seed, 64, 48, 16, 384);
        let out = check_all_backends(&format!("random seed {seed} D=384"), &scene, seed);
        assert!(!out.fused.cells.is_empty());
    }
}

#[test]
fn random_scene_d1152() {
    check_all_backends("random D=1152", &Scene::random(7, 48, 32, 16, 1152), 7);
}

#[test]
fn dims_not_multiple_of_workgroup() {
    // 100 and 385 are not multiples of 64 (EMA / relevancy workgroups) or 8
    // (CPU lanes); 385 is odd, so f16 rows end in a padding half.
    for (dim, patch) in [(100, 8), (385, 16), (1, 16)] {
        let scene = Scene::random(dim as u64, 50, 30, patch, dim);
        check_all_backends(&format!("D={dim} patch={patch}"), &scene, 3);
    }
}

#[test]
fn adversarial_depths() {
    let mut scene = Scene::random(11, 64, 48, 16, 64);
    let bad = [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        -1.0,
        0.0,
        -0.0,
        1e9,
        f32::MIN_POSITIVE,
    ];
    for (i, d) in scene.depth.iter_mut().enumerate() {
        if i % 3 == 0 {
            *d = bad[(i / 3) % bad.len()];
        }
    }
    let out = check_all_backends("adversarial depths", &scene, 11);
    for (i, &c) in out.cells.cell_of_pixel.iter().enumerate() {
        if i % 3 == 0 && (i / 3) % bad.len() < 7 {
            assert_eq!(c, INVALID_CELL, "pixel {i} depth {}", scene.depth[i]);
        }
    }
}

#[test]
fn all_invalid_frame() {
    let mut scene = Scene::random(12, 40, 24, 16, 32);
    scene.depth.fill(f32::NAN);
    let out = check_all_backends("all invalid", &scene, 12);
    assert!(out.cells.bbox.is_empty());
    assert!(out.fused.cells.is_empty() && out.fused.means.is_empty());
    assert!(out.cells.cell_of_pixel.iter().all(|&c| c == INVALID_CELL));
}

#[test]
fn every_pixel_in_one_cell() {
    let mut scene = Scene::random(13, 64, 48, 16, 96);
    scene.grid = GridGeometry {
        origin_x: -500.0,
        origin_y: -500.0,
        cell_size: 1000.0,
        width: 1,
        height: 1,
    };
    let out = check_all_backends("one cell", &scene, 13);
    assert_eq!(out.fused.cells, vec![0]);
    assert_eq!(out.fused.pixels, vec![64 * 48]);
}

#[test]
fn beyond_max_range_and_outside_grid() {
    let mut scene = Scene::random(14, 64, 48, 16, 48);
    scene.max_range = scene.depth.iter().copied().fold(f32::INFINITY, f32::min) * 1.02;
    scene.grid.width = 4;
    scene.grid.height = 30;
    check_all_backends("max range + narrow grid", &scene, 14);
}

/// Exactly representable geometry: fx = 64 and depth 64 make x = u - 32
/// exact, cx = 32.5 puts pixel centres exactly on cell boundaries, and the
/// grid's last column ends exactly on a pixel, so the `< width` edge is hit.
#[test]
fn map_edges_exact() {
    let (w, h) = (64u32, 48u32);
    let scene = Scene {
        depth: vec![64.0; (w * h) as usize],
        width: w,
        height: h,
        intrinsics: Intrinsics {
            fx: 64.0,
            fy: 64.0,
            cx: 32.5,
            cy: 24.5,
        },
        world_from_camera: nadir(0.0, 0.0, 64.0),
        max_range: 64.0, // depth == max_range is kept
        grid: GridGeometry {
            origin_x: -16.0,
            origin_y: -8.0,
            cell_size: 2.0,
            width: 16,
            height: 8,
        },
        features: (0..(4 * 3 * 40))
            .map(|i| (i % 17) as f32 / 17.0 - 0.5)
            .collect(),
        patch: 16,
        dim: 40,
    };
    let out = check_all_backends("map edges exact", &scene, 15);
    // x = u - 32 in [-16, 16) -> u in [16, 48); world y = -(v - 24) in [-8, 8).
    let cell_of = |u: u32, v: u32| out.cells.cell_of_pixel[(v * w + u) as usize];
    assert_eq!(cell_of(15, 20), INVALID_CELL);
    assert_eq!(cell_of(16, 20) % 16, 0);
    assert_eq!(cell_of(47, 20) % 16, 15);
    assert_eq!(cell_of(48, 20), INVALID_CELL);
    assert_eq!(
        out.cells.bbox,
        CellBox {
            min_x: 0,
            min_y: 0,
            max_x: 15,
            max_y: 7
        }
    );
}

#[test]
fn full_frame_640x480() {
    let mut scene = Scene::random(16, 640, 480, 16, 64);
    scene.grid = GridGeometry {
        origin_x: -40.0,
        origin_y: -40.0,
        cell_size: 1.0,
        width: 120,
        height: 100,
    };
    check_all_backends("full frame", &scene, 16);
}

#[test]
fn gpu_error_falls_back_to_cpu() {
    let Some(mut k) = gpu_kernels("gpu_error_falls_back_to_cpu") else {
        return;
    };
    let scene = Scene::random(17, 32, 32, 16, 16);
    let mut cpu_out = Backprojection::default();
    Kernels::cpu()
        .backproject(&scene.frame(), &scene.grid, &mut cpu_out)
        .unwrap();
    let mut out = Backprojection::default();
    k.inject_gpu_failures(1);
    k.backproject(&scene.frame(), &scene.grid, &mut out)
        .unwrap();
    assert_eq!(k.fallbacks(), 1);
    assert_eq!(out, cpu_out);
    k.backproject(&scene.frame(), &scene.grid, &mut out)
        .unwrap();
    assert_eq!(k.fallbacks(), 1, "the next call is back on the GPU");
    assert_eq!(out, cpu_out);
}
