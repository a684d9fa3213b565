//! CPU twin of `shaders/backproject.wgsl`: depth -> cell per pixel + touched box.
//!
//! The arithmetic is the shader's, operation for operation (same reciprocals,
//! same summation order), so on a GPU that rounds each operation the cell
//! indices are bit-identical.

use crate::layout::{BackprojectParams, GridGeometry, Pinhole};
use crate::types::{CellBox, INVALID_CELL};

/// `@workgroup_size(16, 16, 1)`.
pub const WORKGROUP: u32 = 16;

/// `depth_is_usable` (shared/camera.wgsl).
#[inline]
pub fn depth_is_usable(d: f32, max_range: f32) -> bool {
    let exponent = (d.to_bits() >> 23) & 0xff;
    exponent != 0xff && d > 0.0 && d <= max_range
}

/// `ray_of_pixel` (shared/camera.wgsl).
#[inline]
pub fn ray_of_pixel(cam: &Pinhole, u: u32, v: u32) -> [f32; 2] {
    [
        (u as f32 + 0.5 - cam.cx) * cam.inv_fx,
        (v as f32 + 0.5 - cam.cy) * cam.inv_fy,
    ]
}

/// `cell_of_world_xy` (shared/grid.wgsl).
#[inline]
pub fn cell_of_world_xy(grid: &GridGeometry, x: f32, y: f32) -> u32 {
    let gx = (x - grid.origin_x) * grid.inv_cell_size;
    let gy = (y - grid.origin_y) * grid.inv_cell_size;
    if !(gx >= 0.0 && gy >= 0.0 && gx < grid.width as f32 && gy < grid.height as f32) {
        return INVALID_CELL;
    }
    (gy as u32) * grid.width + gx as u32
}

/// `backproject_pixel`.
#[inline]
pub fn backproject_pixel(params: &BackprojectParams, depth: &[f32], u: u32, v: u32) -> u32 {
    let d = depth[(v * params.image_width + u) as usize];
    if !depth_is_usable(d, params.max_range) {
        return INVALID_CELL;
    }
    let [rx, ry] = ray_of_pixel(&params.camera, u, v);
    let x = rx * d;
    let y = ry * d;
    let m = &params.world_from_camera;
    let wx = m[0][0] * x + m[1][0] * y + m[2][0] * d + m[3][0];
    let wy = m[0][1] * x + m[1][1] * y + m[2][1] * d + m[3][1];
    cell_of_world_xy(&params.grid, wx, wy)
}

/// Entry point `main`. `cell_of_pixel` must hold `image_width * image_height`.
pub fn backproject(
    params: &BackprojectParams,
    depth: &[f32],
    cell_of_pixel: &mut [u32],
) -> CellBox {
    let mut frame_box = CellBox::EMPTY;
    let groups_x = params.image_width.div_ceil(WORKGROUP);
    let groups_y = params.image_height.div_ceil(WORKGROUP);
    for wg_y in 0..groups_y {
        for wg_x in 0..groups_x {
            let mut wg_box = CellBox::EMPTY;
            for local_y in 0..WORKGROUP {
                let v = wg_y * WORKGROUP + local_y;
                if v >= params.image_height {
                    break;
                }
                for local_x in 0..WORKGROUP {
                    let u = wg_x * WORKGROUP + local_x;
                    if u >= params.image_width {
                        break;
                    }
                    let cell = backproject_pixel(params, depth, u, v);
                    cell_of_pixel[(v * params.image_width + u) as usize] = cell;
                    if cell != INVALID_CELL {
                        let iy = cell / params.grid.width;
                        wg_box.include(cell - iy * params.grid.width, iy);
                    }
                }
            }
            frame_box.merge(&wg_box);
        }
    }
    frame_box
}

#[cfg(test)]
mod tests {
    use glam::{Mat4, Vec3, Vec4};
    use proptest::prelude::*;

    use super::*;
    use crate::types::{GridGeometry as Grid, Intrinsics};

    fn params(pose: Mat4, grid: &Grid, k: &Intrinsics, w: u32, h: u32) -> BackprojectParams {
        BackprojectParams {
            world_from_camera: pose.to_cols_array_2d(),
            camera: Pinhole::new(k),
            grid: GridGeometry::new(grid),
            image_width: w,
            image_height: h,
            max_range: 1000.0,
            _pad: 0,
        }
    }

    proptest! {
        /// A ground point seen through pixel (u, v)'s centre at depth d comes
        /// back in the cell that contains it (computed independently in f64).
        #[test]
        fn backprojected_point_lands_in_its_cell(
            u in 0u32..64, v in 0u32..48, d in 1.0f32..120.0,
            yaw in -3.1f32..3.1, tx in -20.0f32..20.0, ty in -20.0f32..20.0,
        ) {
            let k = Intrinsics { fx: 52.0, fy: 50.0, cx: 32.0, cy: 24.0 };
            let grid = Grid { origin_x: -60.0, origin_y: -50.0, cell_size: 1.5, width: 80, height: 70 };
            let nadir = Mat4::from_cols(Vec4::X, -Vec4::Y, -Vec4::Z, Vec4::W);
            let pose = Mat4::from_translation(Vec3::new(tx, ty, 100.0)) * Mat4::from_rotation_z(yaw) * nadir;
            let p = params(pose, &grid, &k, 64, 48);
            let mut depth = vec![f32::NAN; 64 * 48];
            depth[(v * 64 + u) as usize] = d;
            let mut cells = vec![0; 64 * 48];
            let bbox = backproject(&p, &depth, &mut cells);

            let m = pose.as_dmat4();
            let (xn, yn) = ((u as f64 + 0.5 - 32.0) / 52.0, (v as f64 + 0.5 - 24.0) / 50.0);
            let world = m.transform_point3(glam::DVec3::new(xn * d as f64, yn * d as f64, d as f64));
            let gx = (world.x + 60.0) / 1.5;
            let gy = (world.y + 50.0) / 1.5;
            // Points within float noise of a cell edge may go either way.
            prop_assume!((gx - gx.round()).abs() > 1e-3 && (gy - gy.round()).abs() > 1e-3);
            let expected = if gx >= 0.0 && gy >= 0.0 && gx < 80.0 && gy < 70.0 {
                gy.floor() as u32 * 80 + gx.floor() as u32
            } else {
                INVALID_CELL
            };
            prop_assert_eq!(cells[(v * 64 + u) as usize], expected);
            prop_assert_eq!(cells.iter().filter(|&&c| c != INVALID_CELL).count(), (expected != INVALID_CELL) as usize);
            if expected != INVALID_CELL {
                prop_assert_eq!(bbox, CellBox { min_x: expected % 80, min_y: expected / 80, max_x: expected % 80, max_y: expected / 80 });
            } else {
                prop_assert!(bbox.is_empty());
            }
        }
    }

    #[test]
    fn unusable_depths() {
        for d in [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            0.0,
            -0.0,
            -3.0,
            10.5,
        ] {
            assert!(!depth_is_usable(d, 10.0), "{d}");
        }
        assert!(depth_is_usable(10.0, 10.0));
        assert!(depth_is_usable(f32::MIN_POSITIVE, 10.0));
    }
}
