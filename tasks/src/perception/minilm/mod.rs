//! all-MiniLM-L6-v2 through tract-onnx and `tokenizers`: masked mean pooling, then L2
//! normalisation, as sentence-transformers does.
//!
//! Tract quirks (REFERENCE.md): the int8 `model.onnx` is loaded with its own declared input
//! dims and the batch symbol is bound to 1 after typing; the sequence length stays symbolic.
//! The shipped `tokenizer.json` pads to 128 tokens: padding is turned off and truncation kept
//! at `max_tokens` (256). Int8 runs ~5x slower than fp32 in tract, hence the cache.

use std::collections::HashMap;

use tokenizers::{Tokenizer, TruncationParams};
use tract_onnx::prelude::*;

use super::cache::EmbeddingCache;
use super::model_file::check_model_file;
use super::runtime::prepare;
use super::text::{TextEncoder, l2_normalize};
use crate::Error;
use crate::config::TextEncoderConfig;

/// The sentence encoder. Cheap to share (`&self` everywhere).
pub struct MiniLmEncoder {
    plan: Box<dyn Runnable>,
    runtime: &'static str,
    /// Index into the run inputs of input_ids, attention_mask, token_type_ids (if present).
    input_slots: [Option<usize>; 3],
    input_count: usize,
    output_slot: usize,
    tokenizer: Tokenizer,
    dim: usize,
    model_id: String,
    model_name: String,
    cache: EmbeddingCache,
}

impl std::fmt::Debug for MiniLmEncoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MiniLmEncoder")
            .field("model", &self.model_name)
            .field("model_id", &self.model_id)
            .field("dim", &self.dim)
            .field("runtime", &self.runtime)
            .finish()
    }
}

const INPUT_NAMES: [&str; 3] = ["input_ids", "attention_mask", "token_type_ids"];

impl MiniLmEncoder {
    /// Loads the model and tokenizer named in `config`, checking both files (and their sha256
    /// when the config gives one). A missing or corrupt file is an [`Error::Model`] that names
    /// the path and says to run `scripts/fetch-models.sh`.
    pub fn load(config: &TextEncoderConfig) -> Result<Self, Error> {
        let model = check_model_file(&config.model, config.model_sha256.as_deref())?;
        let tokenizer = check_model_file(&config.tokenizer, config.tokenizer_sha256.as_deref())?;
        let model_path = model.path.as_path();
        let model_sha = model.sha256.as_str();
        let model_err = |e: TractError| Error::Model {
            path: model_path.to_owned(),
            reason: format!("{e:#}"),
        };

        let typed = tract_onnx::onnx()
            .model_for_path(model_path)
            .and_then(|m| m.into_typed())
            .map_err(model_err)?;
        let mut input_slots = [None; 3];
        let mut batch = HashMap::new();
        let inputs = typed.input_outlets().map_err(model_err)?.to_vec();
        for (slot, outlet) in inputs.iter().enumerate() {
            let name = typed.node(outlet.node).name.as_str();
            match INPUT_NAMES.iter().position(|n| *n == name) {
                Some(k) => input_slots[k] = Some(slot),
                None => {
                    return Err(Error::Model {
                        path: model_path.to_owned(),
                        reason: format!("unexpected input {name:?}, expected {INPUT_NAMES:?}"),
                    });
                }
            }
            let fact = typed.outlet_fact(*outlet).map_err(model_err)?;
            if let Some(first) = fact.shape.iter().next() {
                for symbol in first.symbols() {
                    batch.insert(symbol, TDim::Val(1));
                }
            }
        }
        if input_slots[0].is_none() || input_slots[1].is_none() {
            return Err(Error::Model {
                path: model_path.to_owned(),
                reason: "needs inputs input_ids and attention_mask".to_owned(),
            });
        }
        let outputs = typed.output_outlets().map_err(model_err)?.to_vec();
        let output_slot = outputs
            .iter()
            .position(|o| typed.node(o.node).name == "last_hidden_state")
            .unwrap_or(0);
        let dim = outputs
            .get(output_slot)
            .and_then(|o| typed.outlet_fact(*o).ok())
            .and_then(|f| f.shape.iter().last().and_then(|d| d.to_i64().ok()))
            .and_then(|d| usize::try_from(d).ok())
            .ok_or_else(|| Error::Model {
                path: model_path.to_owned(),
                reason: "output has no fixed feature dimension".to_owned(),
            })?;
        let typed = typed.set_symbols(&batch).map_err(model_err)?;
        let prepared = prepare(typed, config.accelerator, &model_path.display().to_string())
            .map_err(model_err)?;

        let tokenizer_path = tokenizer.path;
        let mut tokenizer = Tokenizer::from_file(&tokenizer_path).map_err(|e| Error::Model {
            path: tokenizer_path.clone(),
            reason: e.to_string(),
        })?;
        tokenizer.with_padding(None);
        tokenizer
            .with_truncation(Some(TruncationParams {
                max_length: config.max_tokens as usize,
                ..TruncationParams::default()
            }))
            .map_err(|e| Error::Model {
                path: tokenizer_path.clone(),
                reason: e.to_string(),
            })?;

        let model_id = format!("minilm-{}", &model_sha[..16]);
        // A model found under the data directory (halo run away from a checkout) keeps its
        // relative cache there too, not in whatever folder halo was started from.
        let cache_dir = match super::model_file::data_dir() {
            Some(data) if config.cache_dir.is_relative() && model.path != config.model => {
                data.join(&config.cache_dir)
            }
            _ => config.cache_dir.clone(),
        };
        let cache = EmbeddingCache::new(&cache_dir, &model_id, dim);
        Ok(Self {
            plan: prepared.plan,
            runtime: prepared.runtime,
            input_slots,
            input_count: inputs.len(),
            output_slot,
            tokenizer,
            dim,
            model_id,
            model_name: model_path.display().to_string(),
            cache,
        })
    }

    /// Runs the model, bypassing the cache (the golden test and benchmarks use this).
    pub fn embed_uncached(&self, text: &str) -> Result<Vec<f32>, Error> {
        let fail = |reason: String| Error::Inference {
            model: self.model_name.clone(),
            reason,
        };
        let encoding = self
            .tokenizer
            .encode(text, true)
            .map_err(|e| fail(format!("tokenizing {text:?}: {e}")))?;
        let seq = encoding.get_ids().len();
        let as_tensor = |values: &[u32]| -> Result<Tensor, Error> {
            let data: Vec<i64> = values.iter().map(|v| i64::from(*v)).collect();
            Tensor::from_shape(&[1, seq], &data).map_err(|e| fail(format!("{e:#}")))
        };
        let by_name = [
            as_tensor(encoding.get_ids())?,
            as_tensor(encoding.get_attention_mask())?,
            as_tensor(encoding.get_type_ids())?,
        ];
        let mut inputs: TVec<TValue> = tvec![];
        for slot in 0..self.input_count {
            let k = self
                .input_slots
                .iter()
                .position(|s| *s == Some(slot))
                .ok_or_else(|| fail(format!("no tensor for input {slot}")))?;
            inputs.push(by_name[k].clone().into());
        }
        let outputs = self.plan.run(inputs).map_err(|e| fail(format!("{e:#}")))?;
        let hidden = outputs
            .get(self.output_slot)
            .ok_or_else(|| fail("no output".to_owned()))?;
        let hidden = hidden
            .to_plain_array_view::<f32>()
            .map_err(|e| fail(format!("{e:#}")))?;
        if hidden.shape() != [1, seq, self.dim] {
            return Err(fail(format!(
                "output shape {:?}, expected [1, {seq}, {}]",
                hidden.shape(),
                self.dim
            )));
        }
        let hidden = hidden
            .as_slice()
            .ok_or_else(|| fail("output is not contiguous".to_owned()))?;
        // Mean over the tokens the attention mask keeps (all of them without padding, but the
        // mask is the definition).
        let mask = encoding.get_attention_mask();
        let mut pooled = vec![0.0f32; self.dim];
        let mut kept = 0.0f32;
        for (t, m) in mask.iter().enumerate() {
            if *m == 0 {
                continue;
            }
            kept += 1.0;
            for (p, h) in pooled
                .iter_mut()
                .zip(&hidden[t * self.dim..(t + 1) * self.dim])
            {
                *p += h;
            }
        }
        if kept > 0.0 {
            pooled.iter_mut().for_each(|p| *p /= kept);
        }
        l2_normalize(&mut pooled);
        Ok(pooled)
    }
}

impl TextEncoder for MiniLmEncoder {
    fn dim(&self) -> usize {
        self.dim
    }

    fn model_id(&self) -> &str {
        &self.model_id
    }

    fn knows_word(&self, word: &str) -> bool {
        self.tokenizer.token_to_id(word).is_some()
    }

    fn embed(&self, text: &str) -> Result<Vec<f32>, Error> {
        if let Some(v) = self.cache.get(text) {
            return Ok(v);
        }
        let v = self.embed_uncached(text)?;
        self.cache.put(text, &v);
        Ok(v)
    }
}

/// Loads the encoder from the repository's `models/` for tests: `Ok(None)` (skip, loudly) when
/// the files are absent and `CI` is unset; with `CI` set a missing model fails the test.
#[cfg(test)]
pub(crate) fn load_for_tests() -> Option<MiniLmEncoder> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let defaults = TextEncoderConfig::default();
    let config = TextEncoderConfig {
        model: root.join(&defaults.model),
        tokenizer: root.join(&defaults.tokenizer),
        cache_dir: std::env::temp_dir()
            .join(format!("halo-test-embedding-cache-{}", std::process::id())),
        ..defaults
    };
    match MiniLmEncoder::load(&config) {
        Ok(encoder) => Some(encoder),
        Err(e) if std::env::var_os("CI").is_none() && !config.model.is_file() => {
            eprintln!("SKIPPED: MiniLM model absent ({e}); set CI to make this a failure");
            None
        }
        Err(e) => panic!("{e}"),
    }
}

#[cfg(test)]
mod tests;
