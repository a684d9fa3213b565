use std::path::PathBuf;

/// What the wire layer refuses: a bad link URL, a transport that cannot open or fails, an
/// unusable signing key file.
#[derive(Debug, thiserror::Error)]
pub enum WireError {
    #[error("flight link: {0}")]
    Link(String),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}
