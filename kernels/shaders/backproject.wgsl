// Depth image -> grid cell per pixel, plus the box of touched cells.
// CPU twin: src/cpu/backproject.rs.

//!include shared/camera.wgsl
//!include shared/grid.wgsl

struct BackprojectParams {
    // Column-major, as glam stores it.
    world_from_camera: mat4x4<f32>,
    camera: Pinhole,
    grid: GridGeometry,
    image_width: u32,
    image_height: u32,
    // Limit on depth (z along the optical axis), metres.
    max_range: f32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> params: BackprojectParams;
@group(0) @binding(1) var<storage, read> depth: array<f32>;
@group(0) @binding(2) var<storage, read_write> cell_of_pixel: array<u32>;
// Frame counters: [min_ix, min_iy, max_ix, max_iy, touched, pairs, 0, 0].
// The host initialises the box empty (min = u32::MAX, max = 0).
@group(0) @binding(3) var<storage, read_write> frame: array<atomic<u32>, 8>;

// The workgroup reduces its box first so only one invocation in 256 touches
// the global atomics.
var<workgroup> wg_box: array<atomic<u32>, 4>;

fn backproject_pixel(u: u32, v: u32) -> u32 {
    let d = depth[v * params.image_width + u];
    if !depth_is_usable(d, params.max_range) {
        return INVALID_CELL;
    }
    let ray = ray_of_pixel(params.camera, u, v);
    let x = ray.x * d;
    let y = ray.y * d;
    let m = params.world_from_camera;
    // Spelled out rather than `m * p` so the summation order is the CPU twin's.
    let wx = m[0].x * x + m[1].x * y + m[2].x * d + m[3].x;
    let wy = m[0].y * x + m[1].y * y + m[2].y * d + m[3].y;
    return cell_of_world_xy(params.grid, wx, wy);
}

@compute @workgroup_size(16, 16, 1)
fn main(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    if lid == 0u {
        atomicStore(&wg_box[0], INVALID_CELL);
        atomicStore(&wg_box[1], INVALID_CELL);
        atomicStore(&wg_box[2], 0u);
        atomicStore(&wg_box[3], 0u);
    }
    workgroupBarrier();
    if gid.x < params.image_width && gid.y < params.image_height {
        let cell = backproject_pixel(gid.x, gid.y);
        cell_of_pixel[gid.y * params.image_width + gid.x] = cell;
        if cell != INVALID_CELL {
            let ix = cell % params.grid.width;
            let iy = cell / params.grid.width;
            atomicMin(&wg_box[0], ix);
            atomicMin(&wg_box[1], iy);
            atomicMax(&wg_box[2], ix);
            atomicMax(&wg_box[3], iy);
        }
    }
    workgroupBarrier();
    if lid == 0u {
        let min_x = atomicLoad(&wg_box[0]);
        if min_x != INVALID_CELL {
            atomicMin(&frame[0], min_x);
            atomicMin(&frame[1], atomicLoad(&wg_box[1]));
            atomicMax(&frame[2], atomicLoad(&wg_box[2]));
            atomicMax(&frame[3], atomicLoad(&wg_box[3]));
        }
    }
}
