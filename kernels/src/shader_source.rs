//! WGSL sources and the textual include used to share pieces between them.
//!
//! WGSL has no `#include`, so a line of the form
//! `//!include shared/<name>.wgsl` is replaced by that file's text (shared
//! files may not include others). The same code runs in `build.rs`, which
//! validates every resolved shader with naga, so what is validated at build
//! time is byte for byte what the device compiles.

/// Shared pieces, by the path used in include lines.
pub const SHARED: &[(&str, &str)] = &[
    (
        "shared/camera.wgsl",
        include_str!("../shaders/shared/camera.wgsl"),
    ),
    (
        "shared/grid.wgsl",
        include_str!("../shaders/shared/grid.wgsl"),
    ),
    (
        "shared/half.wgsl",
        include_str!("../shaders/shared/half.wgsl"),
    ),
];

/// Kernel shaders by stem (the CPU twin lives in `src/cpu/<stem>.rs`).
pub const SHADERS: &[(&str, &str)] = &[
    ("backproject", include_str!("../shaders/backproject.wgsl")),
    ("grid_fuse", include_str!("../shaders/grid_fuse.wgsl")),
    ("ema_update", include_str!("../shaders/ema_update.wgsl")),
    ("relevancy", include_str!("../shaders/relevancy.wgsl")),
];

const INCLUDE_PREFIX: &str = "//!include ";

/// Resolves the include lines of `source`. Errors name the missing or nested include.
pub fn resolve(source: &str) -> Result<String, String> {
    let mut out = String::with_capacity(source.len() * 2);
    for line in source.lines() {
        match line.trim().strip_prefix(INCLUDE_PREFIX) {
            Some(path) => {
                let path = path.trim();
                let text = SHARED
                    .iter()
                    .find(|(name, _)| *name == path)
                    .map(|(_, text)| *text)
                    .ok_or_else(|| format!("unknown include `{path}`"))?;
                if text.lines().any(|l| l.trim().starts_with(INCLUDE_PREFIX)) {
                    return Err(format!(
                        "`{path}` includes another file: nesting is not supported"
                    ));
                }
                out.push_str("// ---- begin ");
                out.push_str(path);
                out.push('\n');
                out.push_str(text);
                out.push_str("// ---- end ");
                out.push_str(path);
                out.push('\n');
            }
            None => {
                out.push_str(line);
                out.push('\n');
            }
        }
    }
    Ok(out)
}

/// The resolved source of the shader with this stem.
pub fn shader(stem: &str) -> Result<String, String> {
    let (_, text) = SHADERS
        .iter()
        .find(|(name, _)| *name == stem)
        .ok_or_else(|| format!("no shader `{stem}`"))?;
    resolve(text)
}
