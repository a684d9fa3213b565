//! Bad input is an error naming the parameter, on every backend, never a fallback.
#![allow(clippy::unwrap_used)]

mod common;

use common::*;
use halo_kernels::*;

fn name_of(e: KernelError) -> &'static str {
    match e {
        KernelError::Length { name, .. } | KernelError::Invalid { name, .. } => name,
        KernelError::Gpu(m) => panic!("unexpected GPU error {m}"),
    }
}

#[test]
fn bad_inputs_name_the_parameter() {
    for mut k in backends("bad_inputs_name_the_parameter") {
        let scene = Scene::random(1, 32, 16, 16, 8);
        let mut cells = Backprojection::default();
        let mut frame = scene.frame();
        let short = &scene.depth[1..];
        frame.depth = short;
        assert_eq!(
            name_of(k.backproject(&frame, &scene.grid, &mut cells).unwrap_err()),
            "frame.depth"
        );
        let mut grid = scene.grid;
        grid.cell_size = 0.0;
        assert_eq!(
            name_of(
                k.backproject(&scene.frame(), &grid, &mut cells)
                    .unwrap_err()
            ),
            "grid.cell_size"
        );
        k.backproject(&scene.frame(), &scene.grid, &mut cells)
            .unwrap();

        let mut known = vec![0; scene.grid.mask_words()];
        let mut out = FusedCells::default();
        let mut fm = scene.feature_map();
        fm.dim = 0;
        assert_eq!(
            name_of(
                k.grid_fuse(&cells, &fm, &scene.grid, &mut known, &mut out)
                    .unwrap_err()
            ),
            "features.dim"
        );
        let mut fm = scene.feature_map();
        fm.patch_w = 0;
        let e = k
            .grid_fuse(&cells, &fm, &scene.grid, &mut known, &mut out)
            .unwrap_err();
        assert_eq!(name_of(e), "features.patch_w/patch_h");
        let mut fm = scene.feature_map();
        fm.data = &scene.features[1..];
        assert_eq!(
            name_of(
                k.grid_fuse(&cells, &fm, &scene.grid, &mut known, &mut out)
                    .unwrap_err()
            ),
            "features.data"
        );
        let e = k
            .grid_fuse(
                &cells,
                &scene.feature_map(),
                &scene.grid,
                &mut known[1..],
                &mut out,
            )
            .unwrap_err();
        assert_eq!(name_of(e), "known");

        let mut store = vec![0f32; 4 * 8];
        let mut observed = vec![false; 4];
        let means = vec![0f32; 2 * 8];
        let e = k
            .ema_update(
                &means,
                8,
                &[1, 1],
                FeatureStore::F32(&mut store),
                &mut observed,
                0.1,
            )
            .unwrap_err();
        assert_eq!(name_of(e), "slots");
        let e = k
            .ema_update(
                &means,
                8,
                &[1, 9],
                FeatureStore::F32(&mut store),
                &mut observed,
                0.1,
            )
            .unwrap_err();
        assert_eq!(name_of(e), "slots");
        let e = k
            .ema_update(
                &means,
                8,
                &[0, 1],
                FeatureStore::F32(&mut store),
                &mut observed,
                1.5,
            )
            .unwrap_err();
        assert_eq!(name_of(e), "alpha");
        let e = k
            .ema_update(
                &means,
                0,
                &[0, 1],
                FeatureStore::F32(&mut store),
                &mut observed,
                0.1,
            )
            .unwrap_err();
        assert_eq!(name_of(e), "dim");

        let task = vec![1f32; 8];
        let negatives = vec![1f32; 16 * 8];
        let q = RelevancyQuery {
            task: &task,
            negatives: &negatives,
            temperature: 100.0,
            score: Score::Softmax,
        };
        let mut scores = Vec::new();
        let e = k.relevancy(
            FeatureView::F32(&store),
            8,
            &observed,
            CellSet::Slots(&[0]),
            &q,
            &mut scores,
        );
        assert_eq!(name_of(e.unwrap_err()), "query.negatives");
        let q = RelevancyQuery {
            negatives: &[],
            ..q
        };
        let e = k.relevancy(
            FeatureView::F32(&store),
            8,
            &observed,
            CellSet::Slots(&[4]),
            &q,
            &mut scores,
        );
        assert_eq!(name_of(e.unwrap_err()), "cells");
        assert_eq!(k.fallbacks(), 0);
    }
}

#[test]
fn never_observed_scores_zero_and_zero_feature_is_uniform() {
    for mut k in backends("never_observed_scores_zero") {
        let dim = 8;
        let mut store = vec![0f32; 3 * dim];
        store[2 * dim] = 1.0; // row 2 = e0
        let observed = vec![false, true, true];
        let task: Vec<f32> = (0..dim).map(|i| if i == 0 { 3.0 } else { 0.0 }).collect();
        let negatives: Vec<f32> = (0..dim).map(|i| if i == 1 { 1.0 } else { 0.0 }).collect();
        let mut q = RelevancyQuery {
            task: &task,
            negatives: &negatives,
            temperature: 100.0,
            score: Score::Softmax,
        };
        let mut scores = Vec::new();
        let cells = CellSet::Slots(&[0, 1, 2]);
        k.relevancy(
            FeatureView::F32(&store),
            dim as u32,
            &observed,
            cells,
            &q,
            &mut scores,
        )
        .unwrap();
        assert_eq!(scores[0], 0.0);
        assert!(
            (scores[1] - 0.5).abs() < 1e-6,
            "zero feature: uniform over 2"
        );
        assert!((scores[2] - 1.0).abs() < 1e-6);
        q.score = Score::Cosine;
        k.relevancy(
            FeatureView::F32(&store),
            dim as u32,
            &observed,
            cells,
            &q,
            &mut scores,
        )
        .unwrap();
        assert_eq!(scores, vec![0.0, 0.0, 1.0]);
    }
}
