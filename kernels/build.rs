//! Parses and validates every WGSL kernel (includes resolved) with naga, so a
//! broken shader fails `cargo build` rather than a flight.

#[path = "src/shader_source.rs"]
#[allow(dead_code)]
mod shader_source;

use std::fs;
use std::path::Path;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=src/shader_source.rs");
    watch(Path::new("shaders"));

    let mut failures = Vec::new();
    for (stem, _) in shader_source::SHADERS {
        if let Err(e) = validate(stem) {
            failures.push(format!("shaders/{stem}.wgsl: {e}"));
        }
    }
    if !failures.is_empty() {
        for f in &failures {
            println!("cargo:warning={}", f.lines().next().unwrap_or_default());
        }
        panic!("WGSL validation failed:\n{}", failures.join("\n\n"));
    }
}

fn validate(stem: &str) -> Result<(), String> {
    let source = shader_source::shader(stem)?;
    let module = naga::front::wgsl::parse_str(&source).map_err(|e| e.emit_to_string(&source))?;
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        // unpack2x16float / pack2x16float: wgpu grants this on every native backend
        // (WebGL lacks it, and we never target it).
        naga::valid::Capabilities::SHADER_FLOAT16_IN_FLOAT32,
    )
    .validate(&module)
    .map_err(|e| e.emit_to_string(&source))?;
    Ok(())
}

/// rerun-if-changed for every file under the shader folder (new files included,
/// since the folder itself is watched too).
fn watch(dir: &Path) {
    println!("cargo:rerun-if-changed={}", dir.display());
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            watch(&path);
        } else {
            println!("cargo:rerun-if-changed={}", path.display());
        }
    }
}
