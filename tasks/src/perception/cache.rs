//! Embeddings cached in memory and on disk, keyed by model and text.
//!
//! On disk: `<cache_dir>/<model id>/<sha256(text)>.f32`, `dim` little-endian f32. Files are
//! written to a temporary name and renamed, so a crash never leaves a torn entry; an entry of
//! the wrong length is ignored. The cache only saves time: failing to write it is logged, not
//! an error.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use sha2::{Digest, Sha256};

/// A cache for one model.
#[derive(Debug)]
pub struct EmbeddingCache {
    dir: PathBuf,
    dim: usize,
    memory: Mutex<HashMap<String, Vec<f32>>>,
}

impl EmbeddingCache {
    /// Entries for `model_id` under `cache_dir` (created lazily on the first write).
    pub fn new(cache_dir: &Path, model_id: &str, dim: usize) -> Self {
        Self {
            dir: cache_dir.join(model_id),
            dim,
            memory: Mutex::new(HashMap::new()),
        }
    }

    fn file_of(&self, text: &str) -> PathBuf {
        let key: String = Sha256::digest(text.as_bytes())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        self.dir.join(format!("{key}.f32"))
    }

    pub fn get(&self, text: &str) -> Option<Vec<f32>> {
        if let Some(v) = self.memory.lock().ok()?.get(text) {
            return Some(v.clone());
        }
        let bytes = std::fs::read(self.file_of(text)).ok()?;
        if bytes.len() != self.dim * 4 {
            return None;
        }
        let v: Vec<f32> = bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        if let Ok(mut memory) = self.memory.lock() {
            memory.insert(text.to_owned(), v.clone());
        }
        Some(v)
    }

    pub fn put(&self, text: &str, embedding: &[f32]) {
        if let Ok(mut memory) = self.memory.lock() {
            memory.insert(text.to_owned(), embedding.to_vec());
        }
        let path = self.file_of(text);
        let tmp = path.with_extension(format!("tmp{}", std::process::id()));
        let bytes: Vec<u8> = embedding.iter().flat_map(|x| x.to_le_bytes()).collect();
        let written = std::fs::create_dir_all(&self.dir)
            .and_then(|()| std::fs::write(&tmp, &bytes))
            .and_then(|()| std::fs::rename(&tmp, &path));
        if let Err(e) = written {
            tracing::warn!("embedding cache {}: {e}", path.display());
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn round_trips_through_disk_and_keys_by_model() {
        let dir = std::env::temp_dir().join(format!("halo-cache-test-{}", std::process::id()));
        let a = EmbeddingCache::new(&dir, "model-a", 3);
        assert!(a.get("hello").is_none());
        a.put("hello", &[1.0, -2.0, 0.5]);
        let fresh = EmbeddingCache::new(&dir, "model-a", 3);
        assert_eq!(fresh.get("hello"), Some(vec![1.0, -2.0, 0.5]));
        assert!(
            EmbeddingCache::new(&dir, "model-b", 3)
                .get("hello")
                .is_none()
        );
        assert!(
            EmbeddingCache::new(&dir, "model-a", 4)
                .get("hello")
                .is_none()
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
