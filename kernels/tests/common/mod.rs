//! Shared by the integration tests: one GPU per test binary, scene builders.
#![allow(dead_code, clippy::unwrap_used)]

use glam::{Mat4, Vec3, Vec4};
use halo_kernels::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The backends a parity case runs on: always the CPU, plus the GPU when an
/// adapter exists. No adapter prints a loud SKIPPED, or fails when `CI` is set.
pub fn backends(test: &str) -> Vec<Kernels> {
    let mut out = vec![Kernels::cpu()];
    if let Some(k) = gpu_kernels(test) {
        out.push(k);
    }
    out
}

#[cfg(feature = "gpu")]
pub fn gpu_kernels(test: &str) -> Option<Kernels> {
    use std::sync::{Arc, OnceLock};
    // Device creation on lavapipe is slow: one per test binary.
    static GPU: OnceLock<Option<Arc<halo_kernels::gpu::Gpu>>> = OnceLock::new();
    let gpu = GPU.get_or_init(|| {
        halo_kernels::gpu::Gpu::new()
            .expect("GPU init failed")
            .map(Arc::new)
    });
    match gpu {
        Some(g) => {
            println!("{test}: GPU adapter: {}", g.adapter_name());
            Some(Kernels::with_gpu(
                Arc::clone(g),
                Capacity {
                    pixels: 64 * 48,
                    patches: 16,
                    dim: 128,
                    grid_cells: 1024,
                    touched: 64,
                },
            ))
        }
        None => no_adapter(test),
    }
}

#[cfg(not(feature = "gpu"))]
pub fn gpu_kernels(test: &str) -> Option<Kernels> {
    // No adapter was looked for, so CI has nothing to fail on here.
    println!("!!!!!!!! {test}: SKIPPED: built without the `gpu` feature (CPU half only) !!!!!!!!");
    None
}

fn no_adapter(test: &str) -> Option<Kernels> {
    if std::env::var_os("CI").is_some() {
        panic!("{test}: no GPU adapter and CI is set: GPU tests must run in CI");
    }
    println!(
        "!!!!!!!! {test}: SKIPPED: no GPU adapter (GPU half of the test did not run) !!!!!!!!"
    );
    None
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Nadir camera at `altitude` over world (x, y): camera x = world x,
/// camera y = world -y, camera z (optical axis) = world -z.
pub fn nadir(x: f32, y: f32, altitude: f32) -> Mat4 {
    Mat4::from_cols(
        Vec4::new(1.0, 0.0, 0.0, 0.0),
        Vec4::new(0.0, -1.0, 0.0, 0.0),
        Vec4::new(0.0, 0.0, -1.0, 0.0),
        Vec4::new(x, y, altitude, 1.0),
    )
}

/// A nadir pose tilted a little about a random axis.
pub fn tilted(r: &mut ChaCha8Rng, x: f32, y: f32, altitude: f32) -> Mat4 {
    let axis = Vec3::new(
        r.random_range(-1.0..1.0),
        r.random_range(-1.0..1.0),
        r.random_range(-1.0..1.0),
    )
    .normalize();
    let tilt = Mat4::from_axis_angle(axis, r.random_range(-0.3..0.3));
    Mat4::from_translation(Vec3::new(x, y, altitude)) * tilt * nadir(0.0, 0.0, 0.0)
}

/// Owned inputs of one frame.
#[derive(Clone, Debug)]
pub struct Scene {
    pub depth: Vec<f32>,
    pub width: u32,
    pub height: u32,
    pub intrinsics: Intrinsics,
    pub world_from_camera: Mat4,
    pub max_range: f32,
    pub grid: GridGeometry,
    pub features: Vec<f32>,
    pub patch: u32,
    pub dim: u32,
}

impl Scene {
    pub fn frame(&self) -> DepthFrame<'_> {
        DepthFrame {
            depth: &self.depth,
            width: self.width,
            height: self.height,
            intrinsics: self.intrinsics,
            world_from_camera: self.world_from_camera,
            max_range: self.max_range,
        }
    }

    pub fn feature_map(&self) -> FeatureMap<'_> {
        FeatureMap {
            data: &self.features,
            patches_x: self.width.div_ceil(self.patch),
            patches_y: self.height.div_ceil(self.patch),
            dim: self.dim,
            patch_w: self.patch,
            patch_h: self.patch,
        }
    }

    /// A random scene: noisy ground at ~altitude seen by a tilted camera, over
    /// a grid that covers only part of the footprint.
    pub fn random(seed: u64, width: u32, height: u32, patch: u32, dim: u32) -> Self {
        let mut r = rng(seed);
        let altitude = r.random_range(8.0..40.0);
        let f = width as f32 * 0.65;
        let depth = (0..width * height)
            .map(|_| altitude * r.random_range(0.9..1.1))
            .collect();
        let (px, py) = (r.random_range(5.0..15.0), r.random_range(5.0..15.0));
        let world_from_camera = tilted(&mut r, px, py, altitude);
        let patches = (width.div_ceil(patch) * height.div_ceil(patch) * dim) as usize;
        Self {
            depth,
            width,
            height,
            intrinsics: Intrinsics {
                fx: f,
                fy: f * r.random_range(0.95..1.05),
                cx: width as f32 / 2.0 + r.random_range(-2.0..2.0),
                cy: height as f32 / 2.0,
            },
            world_from_camera,
            max_range: altitude * 1.5,
            grid: GridGeometry {
                origin_x: r.random_range(-5.0..5.0),
                origin_y: r.random_range(-5.0..5.0),
                cell_size: r.random_range(0.7..3.0),
                width: r.random_range(8..24),
                height: r.random_range(8..24),
            },
            features: (0..patches).map(|_| r.random_range(-1.0..1.0)).collect(),
            patch,
            dim,
        }
    }
}

/// f32 values within `tol` (absolute), with the first mismatch named.
pub fn assert_close(what: &str, a: &[f32], b: &[f32], tol: f32) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol, "{what}[{i}]: {x} vs {y} (tol {tol})");
    }
}
