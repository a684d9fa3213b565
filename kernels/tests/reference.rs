//! The patch-binned grid_fuse against the naive per-pixel method (upsample
//! every pixel, average per cell) on the same inputs: this is what proves the
//! (patch, cell) binning exact. Also the f16-vs-f32 storage error.
#![allow(clippy::unwrap_used)]

mod common;

use common::*;
use half::f16;
use halo_kernels::reference::{ReferenceScratch, ema_per_cell, fuse_per_pixel};
use halo_kernels::*;
use rand::Rng;

fn check_against_reference(case: &str, scene: &Scene, tol: f32) {
    for mut k in backends(case) {
        let mut cells = Backprojection::default();
        k.backproject(&scene.frame(), &scene.grid, &mut cells)
            .unwrap();
        let mut known = vec![0; scene.grid.mask_words()];
        let mut fused = FusedCells::default();
        k.grid_fuse(
            &cells,
            &scene.feature_map(),
            &scene.grid,
            &mut known,
            &mut fused,
        )
        .unwrap();
        let mut naive = FusedCells::default();
        fuse_per_pixel(
            &cells,
            &scene.feature_map(),
            scene.grid.width,
            &mut ReferenceScratch::default(),
            &mut naive,
        );
        assert_eq!(fused.cells, naive.cells, "{case}: touched cells");
        assert_eq!(fused.pixels, naive.pixels, "{case}: pixel counts");
        assert_close(case, &fused.means, &naive.means, tol);
        for &c in &fused.cells {
            assert!(
                known[(c / 32) as usize] & (1 << (c % 32)) != 0,
                "{case}: cell {c} known"
            );
        }
        assert_eq!(
            known.iter().map(|w| w.count_ones() as usize).sum::<usize>(),
            fused.cells.len()
        );
    }
}

// Tolerance: the per-pixel method adds each cell's pixels one by one in f32
// (hundreds of terms of magnitude <= 1), the binned one adds count * feature
// per patch; the two sums round differently by ~n * eps / n = a few 1e-6 on a
// mean; 2e-5 leaves headroom.
#[test]
fn binned_fuse_equals_per_pixel_mean() {
    for (seed, dim, patch) in [
        (1u64, 384u32, 16u32),
        (2, 1152, 16),
        (3, 100, 8),
        (4, 385, 16),
        (5, 64, 7),
    ] {
        let scene = Scene::random(seed, 64, 48, patch, dim);
        check_against_reference(&format!("D={dim} patch={patch}"), &scene, 2e-5);
    }
}

// One cell holding all 3072 pixels: the per-pixel f32 sum of 3072 terms
// carries ~3072 * 6e-8 relative error, so 5e-4 absolute on the mean.
#[test]
fn binned_fuse_equals_per_pixel_mean_one_cell() {
    let mut scene = Scene::random(6, 64, 48, 16, 384);
    scene.grid = GridGeometry {
        origin_x: -500.0,
        origin_y: -500.0,
        cell_size: 1000.0,
        width: 1,
        height: 1,
    };
    check_against_reference("one cell", &scene, 5e-4);
}

#[test]
fn ema_twin_equals_reference_bit_for_bit() {
    let mut r = rng(9);
    let (rows, dim) = (20usize, 37usize);
    let slots: Vec<u32> = vec![3, 19, 0, 7, 11];
    let means: Vec<f32> = (0..slots.len() * dim)
        .map(|_| r.random_range(-1.0..1.0))
        .collect();
    let mut a: Vec<f32> = (0..rows * dim).map(|_| r.random_range(-1.0..1.0)).collect();
    let mut b = a.clone();
    let mut seen_a: Vec<bool> = (0..rows).map(|i| i % 2 == 0).collect();
    let mut seen_b = seen_a.clone();
    Kernels::cpu()
        .ema_update(
            &means,
            dim as u32,
            &slots,
            FeatureStore::F32(&mut a),
            &mut seen_a,
            0.1,
        )
        .unwrap();
    ema_per_cell(&means, dim, &slots, &mut b, &mut seen_b, 0.1);
    assert_eq!(a, b);
    assert_eq!(seen_a, seen_b);
}

/// f16 storage error vs f32 after many EMA frames (features in [-1, 1]).
/// Each frame rounds to f16 (<= half an ulp, 2^-11 near 1); with alpha = 0.1
/// the error decays by 0.9 a frame, so it settles below 0.5 ulp / 0.1 = 5 ulp
/// worst case (4.9e-3 near 1) and far less on average.
#[test]
fn f16_storage_error_vs_f32() {
    for mut k in backends("f16_storage_error_vs_f32") {
        let mut r = rng(21);
        let (rows, dim, frames) = (64usize, 384usize, 60);
        let slots: Vec<u32> = (0..rows as u32).collect();
        let base: Vec<f32> = (0..rows * dim).map(|_| r.random_range(-1.0..1.0)).collect();
        let mut s32 = vec![0f32; rows * dim];
        let mut s16 = vec![f16::ZERO; rows * dim];
        let (mut o32, mut o16) = (vec![false; rows], vec![false; rows]);
        for _ in 0..frames {
            let means: Vec<f32> = base
                .iter()
                .map(|b| (b + r.random_range(-0.3..0.3)).clamp(-1.0, 1.0))
                .collect();
            k.ema_update(
                &means,
                dim as u32,
                &slots,
                FeatureStore::F32(&mut s32),
                &mut o32,
                0.1,
            )
            .unwrap();
            k.ema_update(
                &means,
                dim as u32,
                &slots,
                FeatureStore::F16(&mut s16),
                &mut o16,
                0.1,
            )
            .unwrap();
        }
        let errs: Vec<f32> = s32
            .iter()
            .zip(&s16)
            .map(|(a, b)| (a - b.to_f32()).abs())
            .collect();
        let max = errs.iter().copied().fold(0.0, f32::max);
        let rms = (errs.iter().map(|e| e * e).sum::<f32>() / errs.len() as f32).sqrt();
        // Relevancy only sees direction: cosine between the f32 and f16 rows.
        let mut worst_cos = 1.0f32;
        for (a, b) in s32.chunks(dim).zip(s16.chunks(dim)) {
            let b: Vec<f32> = b.iter().map(|x| x.to_f32()).collect();
            let dot: f32 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            let na: f32 = a.iter().map(|x| x * x).sum::<f32>().sqrt();
            let nb: f32 = b.iter().map(|x| x * x).sum::<f32>().sqrt();
            worst_cos = worst_cos.min(dot / (na * nb));
        }
        println!(
            "f16 vs f32 after {frames} EMA frames ({}): max abs {max:.2e}, rms {rms:.2e}, worst row cosine {worst_cos:.7}",
            k.adapter_name().unwrap_or("cpu")
        );
        assert!(max <= 4.9e-3, "max abs error {max}");
        assert!(rms <= 1e-3, "rms error {rms}");
        assert!(worst_cos >= 0.99999, "cosine {worst_cos}");
    }
}
