//! A dense-feature ONNX image encoder run by tract (onboard: e.g. RADIO + SigLIP adaptor).
//!
//! Input `[1, 3, H, W]` f32, RGB normalised per channel by `(x / 255 - mean) / std`, at the
//! model's fixed size (the caller resizes); output either `[1, D, H/p, W/p]` (channels first)
//! or `[1, (H/p)*(W/p), D]` (tokens, optionally after `skip_tokens` class/register tokens).
//! Each patch feature is L2-normalised.

use std::path::{Path, PathBuf};

use tract_onnx::prelude::*;

use super::image::{ImageEncoder, PatchFeatures, RgbImage};
use super::model_file::check_model_file;
use super::runtime::prepare;
use super::text::l2_normalize;
use crate::Error;
use crate::config::Accelerator;

/// How to feed and read the model.
#[derive(Debug, Clone, PartialEq)]
pub struct TractImageEncoderOptions {
    pub model: PathBuf,
    pub model_sha256: Option<String>,
    pub width: u32,
    pub height: u32,
    pub patch_px: u32,
    pub mean: [f32; 3],
    pub std: [f32; 3],
    /// Leading non-patch tokens in a token-layout output.
    pub skip_tokens: usize,
    pub accelerator: Accelerator,
}

pub struct TractImageEncoder {
    plan: Box<dyn Runnable>,
    options: TractImageEncoderOptions,
    dim: usize,
    channels_first: bool,
    input: Vec<f32>,
}

impl std::fmt::Debug for TractImageEncoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TractImageEncoder")
            .field("options", &self.options)
            .field("dim", &self.dim)
            .finish()
    }
}

impl TractImageEncoder {
    pub fn load(options: &TractImageEncoderOptions) -> Result<Self, Error> {
        let found = check_model_file(&options.model, options.model_sha256.as_deref())?;
        let path: &Path = &found.path;
        let model_err = |e: TractError| Error::Model {
            path: path.to_owned(),
            reason: format!("{e:#}"),
        };
        let (w, h) = (options.width as usize, options.height as usize);
        let typed = tract_onnx::onnx()
            .model_for_path(path)
            .and_then(|m| m.with_input_fact(0, f32::fact([1, 3, h, w]).into()))
            .and_then(|m| m.into_typed())
            .map_err(model_err)?;
        let out_shape: Vec<usize> = typed
            .output_fact(0)
            .map_err(model_err)?
            .shape
            .iter()
            .map(|d| d.to_i64().ok().and_then(|v| usize::try_from(v).ok()))
            .collect::<Option<_>>()
            .ok_or_else(|| Error::Model {
                path: path.to_owned(),
                reason: "output shape is not fixed".to_owned(),
            })?;
        let (rows, cols) = (h / options.patch_px as usize, w / options.patch_px as usize);
        let (dim, channels_first) = match out_shape.as_slice() {
            [1, d, r, c] if *r == rows && *c == cols => (*d, true),
            [1, n, d] if *n == rows * cols + options.skip_tokens => (*d, false),
            other => {
                return Err(Error::Model {
                    path: path.to_owned(),
                    reason: format!(
                        "output shape {other:?} is neither [1, D, {rows}, {cols}] nor [1, {}, D]",
                        rows * cols + options.skip_tokens
                    ),
                });
            }
        };
        let plan = prepare(typed, options.accelerator, &path.display().to_string())
            .map_err(model_err)?
            .plan;
        Ok(Self {
            plan,
            options: options.clone(),
            dim,
            channels_first,
            input: vec![0.0; 3 * w * h],
        })
    }
}

impl ImageEncoder for TractImageEncoder {
    fn patch_px(&self) -> u32 {
        self.options.patch_px
    }

    fn dim(&self) -> usize {
        self.dim
    }

    fn encode(&mut self, image: &RgbImage<'_>, out: &mut PatchFeatures) -> Result<(), Error> {
        let o = &self.options;
        let fail = |reason: String| Error::Inference {
            model: o.model.display().to_string(),
            reason,
        };
        let (w, h) = (o.width as usize, o.height as usize);
        if image.width != o.width || image.height != o.height || image.data.len() != 3 * w * h {
            return Err(fail(format!(
                "image is {}x{}, the model takes {}x{}",
                image.width, image.height, o.width, o.height
            )));
        }
        for (k, px) in image.data.chunks_exact(3).enumerate() {
            for (c, value) in px.iter().enumerate() {
                self.input[c * w * h + k] = (f32::from(*value) / 255.0 - o.mean[c]) / o.std[c];
            }
        }
        let input =
            Tensor::from_shape(&[1, 3, h, w], &self.input).map_err(|e| fail(format!("{e:#}")))?;
        let outputs = self
            .plan
            .run(tvec![input.into()])
            .map_err(|e| fail(format!("{e:#}")))?;
        let view = outputs[0]
            .to_plain_array_view::<f32>()
            .map_err(|e| fail(format!("{e:#}")))?;
        let flat = view
            .as_slice()
            .ok_or_else(|| fail("output is not contiguous".to_owned()))?;
        let (rows, cols, dim) = (h / o.patch_px as usize, w / o.patch_px as usize, self.dim);
        // The shape was inferred once at load; a model whose output disagrees at run time is
        // an error here, not an index out of bounds below.
        let tokens = if self.channels_first {
            rows * cols
        } else {
            o.skip_tokens + rows * cols
        };
        if flat.len() != tokens * dim {
            return Err(fail(format!(
                "output has {} values, expected {tokens} tokens x {dim}",
                flat.len()
            )));
        }
        out.resize(rows, cols, dim, o.patch_px);
        for r in 0..rows {
            for c in 0..cols {
                let patch = r * cols + c;
                let feature = out.feature_mut(r, c);
                if self.channels_first {
                    for (d, f) in feature.iter_mut().enumerate() {
                        *f = flat[d * rows * cols + patch];
                    }
                } else {
                    let start = (o.skip_tokens + patch) * dim;
                    feature.copy_from_slice(&flat[start..start + dim]);
                }
                l2_normalize(feature);
            }
        }
        Ok(())
    }
}
