//! Checks that a model file is where the config says and is the file it should be.

use std::io::Read;
use std::path::Path;

use sha2::{Digest, Sha256};

use crate::Error;

/// What to tell a user whose model is missing or corrupt.
pub const FETCH_HINT: &str = "run scripts/fetch-models.sh to fetch it";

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
    Ok(hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect())
}

/// The file's sha256 after checking it exists and, when `expected` is given, matches.
pub fn check_model_file(path: &Path, expected: Option<&str>) -> Result<String, Error> {
    if !path.is_file() {
        return Err(Error::Model {
            path: path.to_owned(),
            reason: format!("not found: {FETCH_HINT}"),
        });
    }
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
    Ok(sha)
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
            missing.contains("nope.onnx") && missing.contains("scripts/fetch-models.sh"),
            "{missing}"
        );
        let path = dir.join("bad.onnx");
        std::fs::write(&path, b"abc").unwrap();
        let sha = check_model_file(&path, None).unwrap();
        assert_eq!(
            sha,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        let corrupt = check_model_file(&path, Some(&"0".repeat(64)))
            .unwrap_err()
            .to_string();
        assert!(
            corrupt.contains("bad.onnx") && corrupt.contains("scripts/fetch-models.sh"),
            "{corrupt}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
