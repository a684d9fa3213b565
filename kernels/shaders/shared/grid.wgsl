// 2-D world grid over world x / y, shared by backproject and grid_fuse.
// Included textually by `//!include shared/grid.wgsl` (see src/shader_source.rs).

const INVALID_CELL: u32 = 0xffffffffu;

struct GridGeometry {
    // World x / y (metres) of the outer corner of cell (0, 0).
    origin_x: f32,
    origin_y: f32,
    cell_size: f32,
    // Host-computed 1 / cell_size, for the same reason as Pinhole.inv_fx.
    inv_cell_size: f32,
    width: u32,
    height: u32,
    _pad0: u32,
    _pad1: u32,
}

// Row-major cell (iy * width + ix) holding world point (x, y), or INVALID_CELL.
fn cell_of_world_xy(grid: GridGeometry, x: f32, y: f32) -> u32 {
    let gx = (x - grid.origin_x) * grid.inv_cell_size;
    let gy = (y - grid.origin_y) * grid.inv_cell_size;
    if !(gx >= 0.0 && gy >= 0.0 && gx < f32(grid.width) && gy < f32(grid.height)) {
        return INVALID_CELL;
    }
    // Truncation is floor here: both coordinates are non-negative.
    return u32(gy) * grid.width + u32(gx);
}
