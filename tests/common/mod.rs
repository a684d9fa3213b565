//! What the scenario tests that drive the `halo` binary share.
#![allow(clippy::unwrap_used, dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary, through `HALO_TEST_RUNNER` when set (e.g. `qemu-aarch64 -L /` for the
/// cross tests: cargo's target runner wraps test executables, not what they spawn).
pub fn halo(args: &[&str]) -> Output {
    halo_command(args).output().unwrap()
}

/// The binary as a command to spawn (for tests that signal it or read it as it runs).
pub fn halo_command(args: &[&str]) -> Command {
    let runner = std::env::var("HALO_TEST_RUNNER").unwrap_or_default();
    let mut words = runner.split_whitespace();
    let mut command = match words.next() {
        Some(program) => {
            let mut c = Command::new(program);
            c.args(words).arg(env!("CARGO_BIN_EXE_halo"));
            c
        }
        None => Command::new(env!("CARGO_BIN_EXE_halo")),
    };
    command.args(args).current_dir(env!("CARGO_MANIFEST_DIR"));
    command
}

/// Runs a helper script of tests/peers with the Python packages scripts/setup.sh installs
/// into .py-peers, and returns its JSON report.
pub fn python_peer(script: &str, args: &[&str]) -> serde_json::Value {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let site = root.join(".py-peers");
    let output = Command::new("python3")
        .arg(root.join("tests/peers").join(script))
        .args(args)
        .env("PYTHONPATH", &site)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{script} failed ({}): {stdout}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_str(&stdout).unwrap()
}

pub fn scratch(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("halo-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// The MiniLM files are there, or (outside CI) the test says it is skipped.
pub fn models_present() -> bool {
    let present = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models/minilm/model.onnx")
        .is_file();
    if !present && std::env::var_os("CI").is_none() {
        eprintln!("SKIPPED: models/ absent (set CI to make this a failure)");
        return false;
    }
    true
}

/// Writes the tiny ONNX image encoder and F3DR network (64 x 48, 8-d features, the real
/// models' I/O) into `dir` and returns the config layer that flies them.
pub fn tiny_models_layer(dir: &Path) -> String {
    use halo_tasks::perception::fixtures::{tiny_image_encoder_onnx, tiny_vggt_onnx};
    let encoder = dir.join("encoder.onnx");
    std::fs::write(&encoder, tiny_image_encoder_onnx(64, 48, 16, 8)).unwrap();
    let vggt = dir.join("vggt.onnx");
    std::fs::write(&vggt, tiny_vggt_onnx(64, 48, false)).unwrap();
    format!(
        "[perception.image_encoder]\nmodel = \"{}\"\nwidth = 64\nheight = 48\n\
         [geometry.model]\nbackend = \"tract\"\n\
         [geometry.model.tract]\nmodel = \"{}\"\nwidth = 64\nheight = 48\n\
         [perception]\nfeature_dim = 8\n",
        encoder.display(),
        vggt.display()
    )
}

/// Writes `DIR/area.plan`: home at `origin`, the inclusion fence the rectangle from `lo` to
/// `hi` (ENU metres), 10-120 m altitude, no waypoints. Returns its path.
pub fn write_area_plan(
    dir: &Path,
    origin: halo_tasks::link::Geodetic,
    lo: [f64; 2],
    hi: [f64; 2],
) -> PathBuf {
    use halo_tasks::link::{Fence, LocalFrame, Polygon, export};
    let fence = Fence {
        frame: LocalFrame::new(origin),
        inclusion: Polygon {
            vertices: vec![lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]],
        },
        exclusions: Vec::new(),
        min_altitude_m: 10.0,
        max_altitude_m: 120.0,
        margin_m: 5.0,
    };
    let plan = dir.join("area.plan");
    std::fs::write(&plan, export::plan_json(&fence, &[], 40.0).to_string()).unwrap();
    plan
}
