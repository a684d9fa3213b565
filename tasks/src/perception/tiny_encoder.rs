//! A tiny dense image encoder with the onboard encoder's I/O (`[1, 3, H, W]` in, patch
//! features `[1, D, H/p, W/p]` out), written by the tests: one patch-sized convolution with
//! fixed pseudo-random weights, so different image content gives different features.

use tract_onnx::pb::GraphProto;

use super::tiny_vggt::{floats, ints_attribute, model_bytes, node, value_info};

/// The model's bytes for `width` x `height` inputs, `patch` pixel patches and `dim` channels.
pub fn tiny_image_encoder_onnx(width: u32, height: u32, patch: u32, dim: u32) -> Vec<u8> {
    let (w, h, p, d) = (
        i64::from(width),
        i64::from(height),
        i64::from(patch),
        i64::from(dim),
    );
    // A 32-bit LCG: deterministic weights in [-0.5, 0.5) without an RNG dependency.
    let mut state = 0x1234_5678_u32;
    let count = (d * 3 * p * p) as usize;
    let weights: Vec<f32> = (0..count)
        .map(|_| {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (state >> 8) as f32 / (1u32 << 24) as f32 - 0.5
        })
        .collect();
    let graph = GraphProto {
        name: "tiny_image_encoder".to_owned(),
        node: vec![node(
            "Conv",
            &["image", "weights"],
            "features",
            vec![
                ints_attribute("kernel_shape", &[p, p]),
                ints_attribute("strides", &[p, p]),
            ],
        )],
        initializer: vec![floats("weights", &[d, 3, p, p], &weights)],
        input: vec![value_info("image", &[Some(1), Some(3), Some(h), Some(w)])],
        output: vec![value_info(
            "features",
            &[Some(1), Some(d), Some(h / p), Some(w / p)],
        )],
        ..GraphProto::default()
    };
    model_bytes(graph)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::config::Accelerator;
    use crate::perception::{
        ImageEncoder, PatchFeatures, RgbImage, TractImageEncoder, TractImageEncoderOptions,
    };

    fn options(model: std::path::PathBuf) -> TractImageEncoderOptions {
        TractImageEncoderOptions {
            model,
            model_sha256: None,
            width: 64,
            height: 32,
            patch_px: 16,
            mean: [0.5; 3],
            std: [0.25; 3],
            skip_tokens: 0,
            accelerator: Accelerator::Cpu,
        }
    }

    #[test]
    fn the_tract_encoder_runs_the_tiny_model_and_normalises_each_patch() {
        let dir = std::env::temp_dir().join(format!("halo-tiny-encoder-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let model = dir.join("encoder.onnx");
        std::fs::write(&model, tiny_image_encoder_onnx(64, 32, 16, 8)).unwrap();
        let mut encoder = TractImageEncoder::load(&options(model)).unwrap();
        assert_eq!(encoder.dim(), 8);
        // Left half dark, right half bright: the patches differ across the halves.
        let data: Vec<u8> = (0..64 * 32)
            .flat_map(|i| if i % 64 < 32 { [20u8; 3] } else { [230u8; 3] })
            .collect();
        let mut out = PatchFeatures::default();
        let image = RgbImage {
            width: 64,
            height: 32,
            data: &data,
        };
        encoder.encode(&image, &mut out).unwrap();
        assert_eq!((out.rows, out.cols, out.dim), (2, 4, 8));
        for (r, c) in [(0, 0), (1, 3)] {
            let norm: f32 = out.feature(r, c).iter().map(|v| v * v).sum();
            assert!((norm - 1.0).abs() < 1e-4, "{norm}");
        }
        assert_eq!(out.feature(0, 0), out.feature(1, 1));
        assert_ne!(out.feature(0, 0), out.feature(0, 3));
        let small = RgbImage {
            width: 32,
            height: 32,
            data: &data[..32 * 32 * 3],
        };
        let e = encoder.encode(&small, &mut out).unwrap_err().to_string();
        assert!(e.contains("32x32") && e.contains("64x32"), "{e}");
    }

    #[test]
    fn a_broken_encoder_file_is_an_error_naming_it() {
        let dir = std::env::temp_dir().join(format!("halo-tiny-encoder-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let model = dir.join("broken.onnx");
        std::fs::write(&model, b"\x08\x07 not a model").unwrap();
        let e = TractImageEncoder::load(&options(model))
            .unwrap_err()
            .to_string();
        assert!(e.contains("broken.onnx"), "{e}");
    }
}
