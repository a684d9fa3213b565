use serde::{Deserialize, Serialize};

use super::check::{Checker, Validate};

/// Where camera poses and depth come from for mapping.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GeometrySource {
    /// True depth with GPS-noised poses (simulation).
    Truth,
    /// The learned-geometry pipeline: F3DR submaps in a GPS-scaled pose graph.
    F3dr,
}

/// Storage precision of the per-cell language features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureStorage {
    F16,
    F32,
}

/// Which compute path runs the map kernels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KernelBackend {
    /// GPU when an adapter exists, else CPU.
    Auto,
    Gpu,
    Cpu,
}

impl KernelBackend {
    pub fn backend(self) -> halo_kernels::Backend {
        match self {
            Self::Auto => halo_kernels::Backend::Auto,
            Self::Gpu => halo_kernels::Backend::Gpu,
            Self::Cpu => halo_kernels::Backend::Cpu,
        }
    }
}

/// The 2-D known grid, feature grid and frontier detection (HALO's defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MappingConfig {
    pub cell_size_m: f64,
    /// EMA weight of a new frame's mean feature in a cell.
    pub ema_alpha: f64,
    pub feature_storage: FeatureStorage,
    /// Side of a square feature tile, allocated on first touch. Small, so that what is
    /// allocated follows the explored area closely: at 4 cells a tile of 384-d f16 features is
    /// 12 KiB, and even a 6 s mission holds under 1 KiB per explored m^2 (64-cell tiles held
    /// 1.2-2.3 KiB, 8-cell tiles up to 1.16).
    pub tile_cells: u32,
    /// Cap on feature storage, MiB (0 = none): tiles past it are refused and counted, their
    /// cells stay known without features.
    pub max_feature_mib: u32,
    pub backend: KernelBackend,
    pub geometry: GeometrySource,
    /// Image gating: frames at this rate, kept only after this much motion.
    pub frame_rate_hz: f64,
    pub min_motion_m: f64,
    pub frontier: FrontierConfig,
}

impl Default for MappingConfig {
    fn default() -> Self {
        Self {
            cell_size_m: 1.0,
            ema_alpha: 0.1,
            feature_storage: FeatureStorage::F16,
            tile_cells: 4,
            max_feature_mib: 0,
            backend: KernelBackend::Auto,
            geometry: GeometrySource::Truth,
            frame_rate_hz: 2.0,
            min_motion_m: 2.0,
            frontier: FrontierConfig::default(),
        }
    }
}

impl Validate for MappingConfig {
    fn validate(&self, check: &mut Checker) {
        check.positive("cell_size_m", self.cell_size_m, "metres");
        check.within(
            "ema_alpha",
            self.ema_alpha,
            f64::MIN_POSITIVE,
            1.0,
            "a weight",
        );
        check.at_least_one("tile_cells", u64::from(self.tile_cells), "cells");
        check.positive("frame_rate_hz", self.frame_rate_hz, "Hz");
        check.non_negative("min_motion_m", self.min_motion_m, "metres");
        check.section("frontier", &self.frontier);
    }
}

/// Frontier clusters: 4-neighbourhood, incremental search in the inflated update box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FrontierConfig {
    pub search_inflate_cells: u32,
    pub min_cluster_cells: u32,
    /// Clusters are split along their first principal axis while a cell is farther than this.
    pub split_radius_m: f64,
    /// Clusters this close to the vehicle are cleared.
    pub clear_radius_m: f64,
}

impl Default for FrontierConfig {
    fn default() -> Self {
        Self {
            search_inflate_cells: 3,
            min_cluster_cells: 3,
            split_radius_m: 5.0,
            clear_radius_m: 5.0,
        }
    }
}

impl Validate for FrontierConfig {
    fn validate(&self, check: &mut Checker) {
        check.at_least_one(
            "min_cluster_cells",
            u64::from(self.min_cluster_cells),
            "cells",
        );
        check.positive("split_radius_m", self.split_radius_m, "metres");
        check.non_negative("clear_radius_m", self.clear_radius_m, "metres");
    }
}
