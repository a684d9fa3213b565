use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::accelerator::Accelerator;
use super::check::{Checker, Validate};

/// Which network reconstructs the batches, `[geometry.model]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct F3drModelConfig {
    pub backend: F3drBackend,
    pub tract: TractF3drConfig,
}

impl Default for F3drModelConfig {
    fn default() -> Self {
        Self {
            backend: F3drBackend::Sim,
            tract: TractF3drConfig::default(),
        }
    }
}

impl Validate for F3drModelConfig {
    fn validate(&self, check: &mut Checker) {
        // The tract section is only read when it is the backend; a default path that is not
        // there is no error for a simulated run.
        if self.backend == F3drBackend::Tract {
            check.section("tract", &self.tract);
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum F3drBackend {
    /// The simulator's true geometry through a model of VGGT's errors (`[sim.f3dr]`).
    Sim,
    /// An ONNX export with VGGT's inputs and outputs, run by tract.
    Tract,
}

/// An ONNX F3DR with the public VGGT export's I/O: `images` `[S, 3, H, W]` (or
/// `[1, S, 3, H, W]`), RGB in [0, 1] → pose encoding `[1, S, 9]`, depth `[1, S, H, W, 1]`,
/// depth confidence `[1, S, H, W]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TractF3drConfig {
    pub model: PathBuf,
    /// Expected sha256 (hex) of `model`; `None` skips the check.
    pub model_sha256: Option<String>,
    /// The size the network runs at (VGGT: 518 wide, both sides multiples of its 14 px
    /// patch). Frames are resized to it and the outputs back to the frame's size.
    pub width: u32,
    pub height: u32,
    /// Output names: VGGT's export names them so; other exports are mapped here.
    pub pose_output: String,
    pub depth_output: String,
    pub confidence_output: String,
    pub accelerator: Accelerator,
}

impl Default for TractF3drConfig {
    fn default() -> Self {
        Self {
            model: PathBuf::from("models/vggt/vggt-1b.onnx"),
            model_sha256: None,
            width: 518,
            height: 392,
            pose_output: "pose_enc".to_owned(),
            depth_output: "depth".to_owned(),
            confidence_output: "depth_conf".to_owned(),
            accelerator: Accelerator::Cpu,
        }
    }
}

impl Validate for TractF3drConfig {
    fn validate(&self, check: &mut Checker) {
        if self.model.as_os_str().is_empty() {
            check.fail(
                "model",
                "expected a path to an ONNX file, got an empty string",
            );
        }
        if let Some(sha) = &self.model_sha256
            && !(sha.len() == 64 && sha.chars().all(|c| c.is_ascii_hexdigit()))
        {
            check.fail(
                "model_sha256",
                format!("expected 64 hex digits of sha256, got {sha:?}"),
            );
        }
        check.at_least_one("width", self.width.into(), "pixels");
        check.at_least_one("height", self.height.into(), "pixels");
        for (key, name) in [
            ("pose_output", &self.pose_output),
            ("depth_output", &self.depth_output),
            ("confidence_output", &self.confidence_output),
        ] {
            if name.trim().is_empty() {
                check.fail(key, "expected an output name, got an empty string");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::config::HaloConfig;

    /// (key, message) of every problem the layer has.
    fn problems(toml: &str) -> Vec<(String, String)> {
        match HaloConfig::from_layers(&[("g.toml", toml)]) {
            Ok(_) => Vec::new(),
            Err(e) => e.problems.into_iter().map(|p| (p.key, p.message)).collect(),
        }
    }

    fn keys(toml: &str) -> Vec<String> {
        problems(toml).into_iter().map(|(k, _)| k).collect()
    }

    #[test]
    fn geometry_values_are_checked_by_key() {
        let found = keys(
            "[geometry]\nfirst_batch_frames = 3\noverlap_frames = 3\n\
             confidence_drop_percentile = 120\nmodelled_latency_ms = -1\n\
             [geometry.icp]\nstages_m = []\n[geometry.pose_graph]\ngps_vertical_sigma_m = 0\n\
             [geometry.loop_closure]\nmax_descriptor_distance = 3\n",
        );
        for key in [
            "geometry.overlap_frames",
            "geometry.confidence_drop_percentile",
            "geometry.modelled_latency_ms",
            "geometry.icp.stages_m",
            "geometry.pose_graph.gps_vertical_sigma_m",
            "geometry.loop_closure.max_descriptor_distance",
        ] {
            assert!(found.iter().any(|k| k == key), "{key} not in {found:?}");
        }
    }

    #[test]
    fn the_tract_network_is_checked_only_when_it_is_the_backend() {
        let bad_tract = "width = 0\ndepth_output = \" \"\nmodel_sha256 = \"abc\"\n";
        assert!(keys(&format!("[geometry.model.tract]\n{bad_tract}")).is_empty());
        let found = keys(&format!(
            "[geometry.model]\nbackend = \"tract\"\n[geometry.model.tract]\n{bad_tract}"
        ));
        assert_eq!(
            found,
            [
                "geometry.model.tract.model_sha256",
                "geometry.model.tract.width",
                "geometry.model.tract.depth_output"
            ]
        );
        let typo = problems("[geometry.model]\nbackend = \"tracct\"\n");
        assert_eq!(typo[0].0, "geometry.model.backend");
        assert!(typo[0].1.contains("did you mean `tract`?"), "{typo:?}");
    }
}
