//! The text encoder trait and vector helpers.

use crate::Error;

/// Text to a unit vector of [`TextEncoder::dim`] components (the shared text/image space).
///
/// `&self` so one encoder can be shared between tasks; implementations cache internally.
pub trait TextEncoder: Send + Sync {
    fn dim(&self) -> usize;

    /// Identifies the model (e.g. its file hash), so caches of different models never mix.
    fn model_id(&self) -> &str;

    /// The L2-normalised embedding of `text`.
    fn embed(&self, text: &str) -> Result<Vec<f32>, Error>;

    /// Whether `word` (lower case) is a whole token of the encoder's vocabulary, for
    /// [`split_compounds`](super::split_compounds). An encoder without a vocabulary knows
    /// every word, so nothing is split for it.
    fn knows_word(&self, word: &str) -> bool {
        let _ = word;
        true
    }

    /// Embeddings of several texts, in order.
    fn embed_all(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>, Error> {
        texts.iter().map(|t| self.embed(t)).collect()
    }
}

/// Scales `v` to unit length; a zero vector stays zero.
pub fn l2_normalize(v: &mut [f32]) {
    let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    if norm > 0.0 {
        v.iter_mut().for_each(|x| *x /= norm);
    }
}

/// Cosine similarity (0 when either vector is zero).
pub fn cosine(a: &[f32], b: &[f32]) -> f32 {
    let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na = a.iter().map(|x| x * x).sum::<f32>().sqrt();
    let nb = b.iter().map(|x| x * x).sum::<f32>().sqrt();
    if na > 0.0 && nb > 0.0 {
        dot / (na * nb)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalize_and_cosine() {
        let mut v = vec![3.0, 4.0];
        l2_normalize(&mut v);
        assert_eq!(v, vec![0.6, 0.8]);
        assert!((cosine(&v, &[6.0, 8.0]) - 1.0).abs() < 1e-6);
        assert_eq!(cosine(&v, &[0.0, 0.0]), 0.0);
        let mut zero = vec![0.0; 3];
        l2_normalize(&mut zero);
        assert_eq!(zero, vec![0.0; 3]);
    }
}
