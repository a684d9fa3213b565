#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use super::*;
use crate::perception::RgbImage;
use crate::perception::tiny_vggt::{FOV_H, FOV_W, tiny_vggt_onnx};

const W: u32 = 42;
const H: u32 = 28;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("halo-tract-f3dr-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn config_for(path: PathBuf) -> TractF3drConfig {
    TractF3drConfig {
        model: path,
        width: W,
        height: H,
        ..TractF3drConfig::default()
    }
}

fn write_model(name: &str, batch_axis: bool) -> TractF3drConfig {
    let path = scratch(name).join("tiny_vggt.onnx");
    std::fs::write(&path, tiny_vggt_onnx(W, H, batch_axis)).unwrap();
    config_for(path)
}

/// An image whose pixel (x, y) has channels `(a, b, c)` from `f(x, y)`.
fn image(width: u32, height: u32, f: impl Fn(u32, u32) -> [u8; 3]) -> Vec<u8> {
    (0..height)
        .flat_map(|y| (0..width).map(move |x| (x, y)))
        .flat_map(|(x, y)| f(x, y))
        .collect()
}

fn run(model: &mut TractF3dr, frames: &[(u32, u32, Vec<u8>)]) -> Vec<FrameReconstruction> {
    let batch: Vec<BatchImage<'_>> = frames
        .iter()
        .enumerate()
        .map(|(k, (w, h, data))| BatchImage {
            image: RgbImage {
                width: *w,
                height: *h,
                data,
            },
            stamp_ns: k as u64,
        })
        .collect();
    let mut out = Vec::new();
    model.reconstruct(&batch, &mut out).unwrap();
    out
}

fn frame_mean(data: &[u8]) -> f32 {
    data.iter().map(|v| f32::from(*v) / 255.0).sum::<f32>() / data.len() as f32
}

/// The camera centre in the first camera's frame that the tiny model encodes for mean `m`.
fn expected_centre(m: f32) -> [f32; 3] {
    let theta = 2.0 * m.atan();
    let (s, c) = theta.sin_cos();
    // centre = -R^T t with t = (2m, 0, 5) and R = Rz(theta).
    let t = [2.0 * m, 0.0, 5.0];
    [-(c * t[0] + s * t[1]), -(-s * t[0] + c * t[1]), -t[2]]
}

#[test]
fn decodes_depth_confidence_pose_and_intrinsics_of_a_real_model() {
    for batch_axis in [false, true] {
        let mut model =
            TractF3dr::load(&write_model(&format!("decode{batch_axis}"), batch_axis)).unwrap();
        let frames: Vec<(u32, u32, Vec<u8>)> = (0..3u8)
            .map(|k| {
                let data = image(W, H, |x, y| [(x * 6) as u8, (y * 9) as u8, 40 * k]);
                (W, H, data)
            })
            .collect();
        let out = run(&mut model, &frames);
        assert_eq!(out.len(), 3);
        for ((_, _, data), rec) in frames.iter().zip(&out) {
            assert_eq!((rec.width, rec.height), (W, H));
            for (i, px) in data.chunks_exact(3).enumerate() {
                let g = px.iter().map(|v| f32::from(*v) / 255.0).sum::<f32>() / 3.0;
                assert!((rec.depth[i] - (1.0 + g)).abs() < 1e-5, "pixel {i}");
                assert!(
                    (rec.confidence[i] - 3.0 * (1.0 + g)).abs() < 1e-4,
                    "pixel {i}"
                );
            }
            let want = expected_centre(frame_mean(data));
            let got = [0, 1, 2].map(|r| rec.first_from_camera[r][3]);
            for (g, w) in got.iter().zip(want) {
                assert!((g - w).abs() < 1e-4, "centre {got:?}, want {want:?}");
            }
            let k = rec.intrinsics;
            assert!(
                (k.fx - W as f32 / 2.0 / (FOV_W / 2.0).tan()).abs() < 1e-3,
                "{k:?}"
            );
            assert!(
                (k.fy - H as f32 / 2.0 / (FOV_H / 2.0).tan()).abs() < 1e-3,
                "{k:?}"
            );
        }
    }
}

#[test]
fn frames_of_another_size_are_resized_in_and_out() {
    let mut model = TractF3dr::load(&write_model("resize", false)).unwrap();
    // 2x the network's size, constant over 2x2 blocks: halving is exact, so is doubling back.
    let block = |x: u32, y: u32| [((x / 2) * 5) as u8, ((y / 2) * 7) as u8, 11];
    let frames = vec![(2 * W, 2 * H, image(2 * W, 2 * H, block)); 2];
    let out = run(&mut model, &frames);
    let rec = &out[1];
    assert_eq!((rec.width, rec.height), (2 * W, 2 * H));
    assert_eq!(rec.depth.len(), (4 * W * H) as usize);
    for (i, px) in frames[1].2.chunks_exact(3).enumerate() {
        let g = px.iter().map(|v| f32::from(*v) / 255.0).sum::<f32>() / 3.0;
        assert!((rec.depth[i] - (1.0 + g)).abs() < 1e-5, "pixel {i}");
    }
    // The field of view does not change with size: focal lengths double.
    assert!((rec.intrinsics.fx - W as f32 / (FOV_W / 2.0).tan()).abs() < 1e-3);
    assert_eq!(rec.intrinsics.cx, W as f32 - 0.5);
}

#[test]
fn each_batch_size_gets_its_plan() {
    let mut model = TractF3dr::load(&write_model("sizes", false)).unwrap();
    let frame = (W, H, image(W, H, |x, _| [x as u8, 0, 0]));
    assert_eq!(run(&mut model, &vec![frame.clone(); 10]).len(), 10);
    assert_eq!(run(&mut model, &vec![frame.clone(); 6]).len(), 6);
    assert_eq!(run(&mut model, &vec![frame; 10]).len(), 10);
    assert_eq!(model.plans.len(), 2);
}

#[test]
fn broken_files_and_mismatched_configs_are_errors_naming_what_is_wrong() {
    let dir = scratch("broken");
    let garbage = dir.join("garbage.onnx");
    std::fs::write(&garbage, b"\x08\x07not a model at all\xff\xff\xff").unwrap();
    let err = TractF3dr::load(&config_for(garbage))
        .unwrap_err()
        .to_string();
    assert!(err.contains("garbage.onnx"), "{err}");

    let missing = TractF3dr::load(&config_for(dir.join("absent.onnx")))
        .unwrap_err()
        .to_string();
    assert!(
        missing.contains("absent.onnx") && missing.contains("fetch"),
        "{missing}"
    );

    let good = write_model("broken-good", false);
    let wrong_name = TractF3drConfig {
        confidence_output: "conf".to_owned(),
        ..good.clone()
    };
    let err = TractF3dr::load(&wrong_name).unwrap_err().to_string();
    assert!(
        err.contains("`conf`") && err.contains("tiny_vggt.onnx"),
        "{err}"
    );

    let wrong_size = TractF3drConfig {
        width: 56,
        ..good.clone()
    };
    let err = TractF3dr::load(&wrong_size).unwrap_err().to_string();
    assert!(
        err.contains("[S, 3, 28, 56]") && err.contains("width"),
        "{err}"
    );

    let mut model = TractF3dr::load(&good).unwrap();
    let short = vec![0u8; 10];
    let batch = [BatchImage {
        image: RgbImage {
            width: W,
            height: H,
            data: &short,
        },
        stamp_ns: 77,
    }];
    let err = model
        .reconstruct(&batch, &mut Vec::new())
        .unwrap_err()
        .to_string();
    assert!(err.contains("77 ns") && err.contains("10 bytes"), "{err}");
    assert!(model.reconstruct(&[], &mut Vec::new()).is_err());
}
