//! Finds a model file wherever halo runs, and checks that it is the file it should be.
//!
//! A relative path in the config (`models/minilm/model.onnx`) is looked up in the working
//! directory first (a checkout, where `scripts/fetch-models.sh` puts the models), then under
//! halo's data directory, where `halo models fetch` puts them: `$HALO_DATA_DIR`, else
//! `$XDG_DATA_HOME/halo`, else `~/.local/share/halo`.

use std::io::Read;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::Error;

/// What to tell a user whose model is missing or corrupt.
pub const FETCH_HINT: &str =
    "run `halo models fetch` (or scripts/fetch-models.sh in a checkout) to fetch it";

/// Where `halo models fetch` puts models, and where a relative model path is looked for when
/// the working directory does not hold it. `None` without a home directory.
pub fn data_dir() -> Option<PathBuf> {
    let var = |name| {
        std::env::var_os(name)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    var("HALO_DATA_DIR")
        .or_else(|| var("XDG_DATA_HOME").map(|d| d.join("halo")))
        .or_else(|| var("HOME").map(|h| h.join(".local/share/halo")))
}

/// The places a config path names, in the order they are tried.
pub fn candidates(path: &Path) -> Vec<PathBuf> {
    let mut places = vec![path.to_owned()];
    if path.is_relative()
        && let Some(data) = data_dir()
    {
        places.push(data.join(path));
    }
    places
}

/// The first of [`candidates`] that is a file, or `None`.
pub fn locate(path: &Path) -> Option<PathBuf> {
    candidates(path).into_iter().find(|p| p.is_file())
}

/// Hex sha256 of a file.
pub fn sha256_file(path: &Path) -> Result<String, Error> {
    let io = |source| Error::Io {
        path: path.to_owned(),
        source,
    };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = file.read(&mut buf).map_err(io)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
    }
    Ok(hex(&hasher.finalize()))
}

/// Hex sha256 of bytes in memory (a download, before it is written).
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

fn hex(digest: &[u8]) -> String {
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// A model file found and checked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelFile {
    /// Where it was found (see [`locate`]).
    pub path: PathBuf,
    pub sha256: String,
}

/// Finds the file (see [`locate`]) and checks, when `expected` is given, its sha256.
pub fn check_model_file(path: &Path, expected: Option<&str>) -> Result<ModelFile, Error> {
    let Some(found) = locate(path) else {
        let looked: Vec<String> = candidates(path)
            .iter()
            .map(|p| p.display().to_string())
            .collect();
        return Err(Error::Model {
            path: path.to_owned(),
            reason: format!("not found (looked in {}): {FETCH_HINT}", looked.join(", ")),
        });
    };
    let path = found.as_path();
    let sha = sha256_file(path)?;
    if let Some(want) = expected
        && !sha.eq_ignore_ascii_case(want)
    {
        return Err(Error::Model {
            path: path.to_owned(),
            reason: format!(
                "sha256 is {sha}, expected {want} (corrupt or a different file): {FETCH_HINT}"
            ),
        });
    }
    Ok(ModelFile {
        path: found,
        sha256: sha,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn missing_and_corrupt_files_say_how_to_fetch() {
        let dir = std::env::temp_dir().join(format!("halo-model-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let missing = check_model_file(&dir.join("nope.onnx"), None)
            .unwrap_err()
            .to_string();
        assert!(
            missing.contains("nope.onnx") && missing.contains("halo models fetch"),
            "{missing}"
        );
        let path = dir.join("bad.onnx");
        std::fs::write(&path, b"abc").unwrap();
        let sha = check_model_file(&path, None).unwrap().sha256;
        assert_eq!(
            sha,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        let corrupt = check_model_file(&path, Some(&"0".repeat(64)))
            .unwrap_err()
            .to_string();
        assert!(
            corrupt.contains("bad.onnx") && corrupt.contains("halo models fetch"),
            "{corrupt}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
