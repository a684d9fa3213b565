//! Host mirrors of the WGSL structs: the one place their layout is written
//! down on the Rust side. `tests::layouts_match_wgsl` checks every size and
//! member offset against what naga reflects from the shaders.

use bytemuck::{Pod, Zeroable};

use crate::types::{GridGeometry as Grid, Intrinsics};

/// WGSL `Pinhole` (shared/camera.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Pinhole {
    pub cx: f32,
    pub cy: f32,
    pub inv_fx: f32,
    pub inv_fy: f32,
}

impl Pinhole {
    /// Reciprocals are taken once here so CPU and GPU multiply by the same bits.
    pub fn new(k: &Intrinsics) -> Self {
        Self {
            cx: k.cx,
            cy: k.cy,
            inv_fx: 1.0 / k.fx,
            inv_fy: 1.0 / k.fy,
        }
    }
}

/// WGSL `GridGeometry` (shared/grid.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GridGeometry {
    pub origin_x: f32,
    pub origin_y: f32,
    pub cell_size: f32,
    pub inv_cell_size: f32,
    pub width: u32,
    pub height: u32,
    pub _pad0: u32,
    pub _pad1: u32,
}

impl GridGeometry {
    pub fn new(g: &Grid) -> Self {
        Self {
            origin_x: g.origin_x,
            origin_y: g.origin_y,
            cell_size: g.cell_size,
            inv_cell_size: 1.0 / g.cell_size,
            width: g.width,
            height: g.height,
            _pad0: 0,
            _pad1: 0,
        }
    }
}

/// WGSL `BackprojectParams` (backproject.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct BackprojectParams {
    pub world_from_camera: [[f32; 4]; 4],
    pub camera: Pinhole,
    pub grid: GridGeometry,
    pub image_width: u32,
    pub image_height: u32,
    pub max_range: f32,
    pub _pad: u32,
}

/// WGSL `FuseParams` (grid_fuse.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct FuseParams {
    pub image_width: u32,
    pub image_height: u32,
    pub patch_w: u32,
    pub patch_h: u32,
    pub patches_x: u32,
    pub patches_y: u32,
    pub dim: u32,
    pub grid_width: u32,
    pub cell_capacity: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub _pad2: u32,
}

/// WGSL `TouchedCell` (grid_fuse.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct TouchedCell {
    pub cell: u32,
    pub pixels: u32,
    pub pair_start: u32,
    pub pair_count: u32,
}

/// WGSL `PatchCount` (grid_fuse.wgsl): one (patch, cell) pair, grouped by cell.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct PatchCount {
    pub patch_id: u32,
    pub pixels: u32,
}

/// WGSL `EmaParams` (ema_update.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct EmaParams {
    pub dim: u32,
    pub row_words: u32,
    pub alpha: f32,
    pub keep: f32,
}

impl EmaParams {
    /// `keep` is computed once here so both backends use the same 1 - alpha.
    pub fn new(dim: u32, row_words: u32, alpha: f32) -> Self {
        Self {
            dim,
            row_words,
            alpha,
            keep: 1.0 - alpha,
        }
    }
}

/// WGSL `RelevancyParams` (relevancy.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct RelevancyParams {
    pub dim: u32,
    pub row_words: u32,
    pub cell_count: u32,
    pub embedding_count: u32,
    pub temperature: f32,
    pub f16_rows: u32,
    pub softmax: u32,
    pub _pad: u32,
}

/// The `frame` counters buffer, `array<atomic<u32>, 8>` in WGSL:
/// [min_ix, min_iy, max_ix, max_iy, touched, pairs, 0, 0].
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct FrameCounters {
    pub min_x: u32,
    pub min_y: u32,
    pub max_x: u32,
    pub max_y: u32,
    pub touched: u32,
    pub pairs: u32,
    pub _pad0: u32,
    pub _pad1: u32,
}

impl FrameCounters {
    /// Empty box, zero counts: what backproject's atomics start from.
    pub const START: Self = Self {
        min_x: u32::MAX,
        min_y: u32::MAX,
        max_x: 0,
        max_y: 0,
        touched: 0,
        pairs: 0,
        _pad0: 0,
        _pad1: 0,
    };
}

const _: () = assert!(size_of::<FrameCounters>() == 32);

#[cfg(test)]
mod tests {
    use std::mem::offset_of;

    use super::*;
    use crate::shader_source;

    type Members = Vec<(&'static str, u32)>;

    /// (span, member offsets) of WGSL struct `name` in shader `stem`.
    fn reflect(stem: &str, name: &str) -> (u32, Vec<(String, u32)>) {
        let source = shader_source::shader(stem).expect("resolves");
        let module = naga::front::wgsl::parse_str(&source).expect("parses");
        for (_, ty) in module.types.iter() {
            if ty.name.as_deref() == Some(name)
                && let naga::TypeInner::Struct { members, span } = &ty.inner
            {
                let offsets = members
                    .iter()
                    .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                    .collect();
                return (*span, offsets);
            }
        }
        panic!("struct {name} not found in {stem}.wgsl");
    }

    macro_rules! members {
        ($t:ty, $($f:ident),+) => {
            vec![$((stringify!($f), offset_of!($t, $f) as u32)),+]
        };
    }

    fn check(stem: &str, name: &str, size: usize, host: Members) {
        let (span, wgsl) = reflect(stem, name);
        assert_eq!(span as usize, size, "{name}: size");
        let host: Vec<(String, u32)> = host.into_iter().map(|(n, o)| (n.to_string(), o)).collect();
        assert_eq!(wgsl, host, "{name}: members / offsets");
    }

    #[test]
    fn layouts_match_wgsl() {
        check(
            "backproject",
            "Pinhole",
            size_of::<Pinhole>(),
            members!(Pinhole, cx, cy, inv_fx, inv_fy),
        );
        let grid = members!(
            GridGeometry,
            origin_x,
            origin_y,
            cell_size,
            inv_cell_size,
            width,
            height,
            _pad0,
            _pad1
        );
        check(
            "backproject",
            "GridGeometry",
            size_of::<GridGeometry>(),
            grid.clone(),
        );
        check("grid_fuse", "GridGeometry", size_of::<GridGeometry>(), grid);
        check(
            "backproject",
            "BackprojectParams",
            size_of::<BackprojectParams>(),
            members!(
                BackprojectParams,
                world_from_camera,
                camera,
                grid,
                image_width,
                image_height,
                max_range,
                _pad
            ),
        );
        check(
            "grid_fuse",
            "FuseParams",
            size_of::<FuseParams>(),
            members!(
                FuseParams,
                image_width,
                image_height,
                patch_w,
                patch_h,
                patches_x,
                patches_y,
                dim,
                grid_width,
                cell_capacity,
                _pad0,
                _pad1,
                _pad2
            ),
        );
        check(
            "grid_fuse",
            "TouchedCell",
            size_of::<TouchedCell>(),
            members!(TouchedCell, cell, pixels, pair_start, pair_count),
        );
        check(
            "grid_fuse",
            "PatchCount",
            size_of::<PatchCount>(),
            members!(PatchCount, patch_id, pixels),
        );
        check(
            "ema_update",
            "EmaParams",
            size_of::<EmaParams>(),
            members!(EmaParams, dim, row_words, alpha, keep),
        );
        check(
            "relevancy",
            "RelevancyParams",
            size_of::<RelevancyParams>(),
            members!(
                RelevancyParams,
                dim,
                row_words,
                cell_count,
                embedding_count,
                temperature,
                f16_rows,
                softmax,
                _pad
            ),
        );
    }

    #[test]
    fn includes_resolve_and_unknown_include_fails() {
        for (stem, _) in shader_source::SHADERS {
            let s = shader_source::shader(stem).expect("resolves");
            assert!(
                !s.lines().any(|l| l.trim().starts_with("//!include")),
                "{stem}"
            );
        }
        assert!(shader_source::resolve("//!include shared/nope.wgsl\n").is_err());
    }
}
