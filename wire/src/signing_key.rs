//! The MAVLink 2 signing secret: 32 bytes, from a file holding them raw or as 64 hex digits.
//! A key file every user can read is refused: whoever reads it can command the vehicle.

use std::path::Path;

use crate::WireError as Error;

/// A 32-byte MAVLink signing secret (redacted in `Debug`).
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey([u8; 32]);

impl std::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SigningKey(<redacted>)")
    }
}

impl SigningKey {
    pub fn from_bytes(key: [u8; 32]) -> Self {
        Self(key)
    }

    pub fn bytes(&self) -> &[u8; 32] {
        &self.0
    }

    pub fn load(path: &Path) -> Result<Self, Error> {
        let bad = |why: String| Error::Link(format!("signing key {}: {why}", path.display()));
        check_private(path).map_err(bad)?;
        let raw = std::fs::read(path).map_err(|source| Error::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::parse(&raw).map_err(bad)
    }

    fn parse(raw: &[u8]) -> Result<Self, String> {
        if let Ok(key) = <[u8; 32]>::try_from(raw) {
            return Ok(Self(key));
        }
        let text = std::str::from_utf8(raw)
            .map_err(|_| {
                format!(
                    "{} bytes: expected 32 raw bytes or 64 hex digits",
                    raw.len()
                )
            })?
            .trim();
        if text.len() != 64 || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(format!(
                "expected 32 raw bytes or 64 hex digits, got {} characters",
                text.len()
            ));
        }
        let mut key = [0u8; 32];
        for (k, byte) in key.iter_mut().enumerate() {
            *byte = u8::from_str_radix(&text[2 * k..2 * k + 2], 16)
                .map_err(|e| format!("hex digit pair {k}: {e}"))?;
        }
        Ok(Self(key))
    }
}

#[cfg(unix)]
fn check_private(path: &Path) -> Result<(), String> {
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(path)
        .map_err(|e| e.to_string())?
        .permissions()
        .mode();
    if mode & 0o004 != 0 {
        return Err(format!(
            "readable by every user (mode {:o}); run chmod 600 on it",
            mode & 0o777
        ));
    }
    Ok(())
}

#[cfg(not(unix))]
fn check_private(_path: &Path) -> Result<(), String> {
    Ok(())
}

#[cfg(all(test, unix))]
mod tests {
    #![allow(clippy::unwrap_used)]
    use std::os::unix::fs::PermissionsExt;

    use super::*;

    fn key_file(name: &str, bytes: &[u8], mode: u32) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("halo-key-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).unwrap();
        path
    }

    #[test]
    fn keys_load_raw_or_hex_and_world_readable_files_are_refused() {
        let raw: Vec<u8> = (0..32).collect();
        assert_eq!(
            SigningKey::load(&key_file("raw", &raw, 0o600))
                .unwrap()
                .bytes()[31],
            31
        );
        let hex: String = raw.iter().map(|b| format!("{b:02x}")).collect();
        let from_hex = SigningKey::load(&key_file("hex", format!("{hex}\n").as_bytes(), 0o640));
        assert_eq!(from_hex.unwrap().bytes().as_slice(), raw.as_slice());
        let open = SigningKey::load(&key_file("open", &raw, 0o644))
            .unwrap_err()
            .to_string();
        assert!(
            open.contains("open") && open.contains("chmod 600"),
            "{open}"
        );
        let short = SigningKey::load(&key_file("short", b"abc", 0o600))
            .unwrap_err()
            .to_string();
        assert!(short.contains("64 hex digits"), "{short}");
        assert_eq!(
            format!("{:?}", SigningKey([7; 32])),
            "SigningKey(<redacted>)"
        );
    }
}
