use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::check::{Checker, Validate};

/// The language and vision models, and how their similarities become relevancy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PerceptionConfig {
    pub text_encoder: TextEncoderConfig,
    /// Square encoder patch in pixels: features are constant over a patch.
    pub patch_px: u32,
    /// Dimension of the shared text/image feature space (384 for MiniLM, 1152 for SigLIP).
    pub feature_dim: u32,
    pub relevancy: RelevancyConfig,
    /// Modelled latency of the image encoder on the virtual clock.
    pub modelled_latency_ms: f64,
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        Self {
            text_encoder: TextEncoderConfig::default(),
            patch_px: 16,
            feature_dim: 384,
            relevancy: RelevancyConfig::default(),
            modelled_latency_ms: 100.0,
        }
    }
}

impl Validate for PerceptionConfig {
    fn validate(&self, check: &mut Checker) {
        check.section("text_encoder", &self.text_encoder);
        check.at_least_one("patch_px", u64::from(self.patch_px), "pixels");
        check.at_least_one("feature_dim", u64::from(self.feature_dim), "channels");
        check.section("relevancy", &self.relevancy);
        check.non_negative("modelled_latency_ms", self.modelled_latency_ms, "milliseconds");
    }
}

/// The ONNX sentence encoder and its tokenizer (all-MiniLM-L6-v2 by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TextEncoderConfig {
    pub model: PathBuf,
    pub tokenizer: PathBuf,
    /// Embeddings are cached here, keyed by model hash and text.
    pub cache_dir: PathBuf,
    /// Longer inputs are truncated, as sentence-transformers does.
    pub max_tokens: u32,
}

impl Default for TextEncoderConfig {
    fn default() -> Self {
        Self {
            model: PathBuf::from("models/minilm/model.onnx"),
            tokenizer: PathBuf::from("models/minilm/tokenizer.json"),
            cache_dir: PathBuf::from("models/cache"),
            max_tokens: 256,
        }
    }
}

impl Validate for TextEncoderConfig {
    fn validate(&self, check: &mut Checker) {
        check.at_least_one("max_tokens", u64::from(self.max_tokens), "tokens");
        if self.model.as_os_str().is_empty() {
            check.fail("model", "expected a path to an ONNX file, got an empty string");
        }
        if self.tokenizer.as_os_str().is_empty() {
            check.fail("tokenizer", "expected a path to tokenizer.json, got an empty string");
        }
    }
}

/// softmax(temperature * cos) over [task, negatives...], keeping the task's probability.
/// Calibrated per encoder: HALO's 100 suits SigLIP and saturates with MiniLM (REFERENCE.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RelevancyConfig {
    pub temperature: f64,
    pub negatives: Vec<String>,
}

impl Default for RelevancyConfig {
    fn default() -> Self {
        Self {
            temperature: 100.0,
            negatives: ["object", "things", "stuff", "texture"]
                .map(str::to_owned)
                .to_vec(),
        }
    }
}

impl Validate for RelevancyConfig {
    fn validate(&self, check: &mut Checker) {
        check.positive("temperature", self.temperature, "a temperature");
        if self.negatives.iter().any(|n| n.trim().is_empty()) {
            check.fail("negatives", "expected non-empty phrases, got an empty string");
        }
    }
}
