//! One typed schema for all of halo, loaded from layered TOML profiles.
//!
//! Every section has defaults that reproduce HALO's (REFERENCE.md); a profile in `config/`
//! overrides only what it names. Loading checks everything once and reports every problem
//! with the file and dotted key that caused it; unknown keys are errors, with a suggestion.

mod accelerator;
mod camera;
mod check;
mod f3dr_model;
mod geometry;
mod image_encoder;
mod layers;
mod link;
mod loop_closure;
mod mapping;
mod mission;
mod perception;
mod planner;
mod recorder;
mod ros2;
mod runtime;

use std::path::Path;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

pub use accelerator::Accelerator;
pub use camera::CameraConfig;
pub use check::{Checker, Validate};
pub use f3dr_model::{F3drBackend, F3drModelConfig, TractF3drConfig};
pub use geometry::{GeometryConfig, IcpConfig, PoseGraphConfig};
pub use image_encoder::ImageEncoderConfig;
pub use link::{CommandMode, FailsafeAction, LinkConfig, SigningConfig};
pub use loop_closure::LoopClosureConfig;
pub use mapping::{FeatureStorage, FrontierConfig, GeometrySource, KernelBackend, MappingConfig};
pub use mission::{MissionConfig, TaskConfig, TerminationKind};
pub use perception::{
    MINILM_MODEL_SHA256, MINILM_TOKENIZER_SHA256, PerceptionConfig, RelevancyConfig,
    TextEncoderConfig,
};
pub use planner::{PLANNERS, PlannerConfig};
pub use recorder::RecorderConfig;
pub use ros2::{Ros2CameraConfig, Ros2Config, Ros2Topics};
pub use runtime::{DemoConfig, DemoTask, RuntimeSection, SystemQueues, SystemTasks};

use crate::ConfigError;

/// The whole configuration of a halo run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HaloConfig {
    pub runtime: RuntimeSection,
    pub camera: CameraConfig,
    pub vehicle: VehicleConfig,
    pub perception: PerceptionConfig,
    pub mapping: MappingConfig,
    pub geometry: GeometryConfig,
    pub planner: PlannerConfig,
    pub mission: MissionConfig,
    pub link: LinkConfig,
    pub recorder: RecorderConfig,
    pub ros2: Ros2Config,
    /// The simulator's own section, carried unparsed: its schema lives with the simulator
    /// (`halo_sim::config`), which reads it with [`HaloConfig::parse_section`]. Nothing that
    /// flies reads it.
    #[serde(skip_serializing_if = "toml::Table::is_empty")]
    pub sim: toml::Table,
    /// The files this config was layered from, for blaming problems in `sim` on one of them.
    #[serde(skip)]
    pub layers: layers::Layers,
}

pub use vehicle::VehicleConfig;
mod vehicle;

impl Validate for HaloConfig {
    fn validate(&self, check: &mut Checker) {
        check.section("runtime", &self.runtime);
        check.section("camera", &self.camera);
        check.section("vehicle", &self.vehicle);
        check.section("perception", &self.perception);
        check.section("mapping", &self.mapping);
        check.section("geometry", &self.geometry);
        check.section("planner", &self.planner);
        check.section("mission", &self.mission);
        check.section("link", &self.link);
        check.section("recorder", &self.recorder);
        check.section("ros2", &self.ros2);
        if self.link.max_altitude_m < self.vehicle.altitude_m
            || self.link.min_altitude_m > self.vehicle.altitude_m
        {
            check.fail(
                "vehicle.altitude_m",
                format!(
                    "expected metres inside the link's altitude band [{}, {}], got {}",
                    self.link.min_altitude_m, self.link.max_altitude_m, self.vehicle.altitude_m
                ),
            );
        }
    }
}

impl HaloConfig {
    /// `table`, the section at `key` of this config (e.g. `("sim", &config.sim)`), as a `T`,
    /// checked: each problem names the file and dotted key, as for halo's own sections.
    pub fn parse_section<T: DeserializeOwned + Validate>(
        &self,
        key: &str,
        table: &toml::Table,
    ) -> Result<T, ConfigError> {
        self.layers.parse_section(key, table)
    }

    /// The defaults layered with each file in order (later files win), checked.
    pub fn load(files: &[impl AsRef<Path>]) -> Result<Self, ConfigError> {
        let mut stack = layers::LayerStack::default();
        for file in files {
            stack.push_file(file.as_ref());
        }
        stack.resolve()
    }

    /// The defaults, a built-in profile, files, then in-memory overrides (e.g. from flags).
    pub fn load_with_overrides(
        profile: (&str, &str),
        files: &[impl AsRef<Path>],
        overrides: &[(&str, &str)],
    ) -> Result<Self, ConfigError> {
        let mut stack = layers::LayerStack::default();
        stack.push_text(profile.0, profile.1);
        for file in files {
            stack.push_file(file.as_ref());
        }
        for (label, text) in overrides {
            stack.push_text(label, text);
        }
        stack.resolve()
    }

    /// The defaults layered with in-memory TOML documents `(label, text)`, checked.
    pub fn from_layers(documents: &[(&str, &str)]) -> Result<Self, ConfigError> {
        let mut stack = layers::LayerStack::default();
        for (label, text) in documents {
            stack.push_text(label, text);
        }
        stack.resolve()
    }

    /// The effective config as TOML, for `halo config check` and run reports.
    pub fn to_toml(&self) -> String {
        // Serialising plain data structs cannot fail; an error here is a schema bug.
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot serialise: {e}\n"))
    }
}
