// Pixel -> cell map + patch features -> per touched cell: pixel count and mean
// feature; touched cells are marked in the known bitmask.
// CPU twin: src/cpu/grid_fuse.rs.
//
// Feature traffic is per (patch, cell) pair, not per pixel: every pixel of a
// patch carries the same (nearest-upsampled) feature, so a cell's mean is
// sum(count_pair * feature_patch) / sum(count_pair).
//
// Passes, in dispatch order:
//   clear_cells    zero the per-cell counters of the frame's cell box
//   count_pairs    per patch: distinct cells + pixel counts -> per-cell totals
//   scan_cells     prefix sums -> ascending touched-cell list, pair offsets
//   scatter_pairs  per patch again: write (patch, count) pairs grouped by cell
//   mean_cells     per touched cell: sort its pairs by patch, weighted mean
// Integer results come from atomics + a scan, so they do not depend on
// scheduling; the float sums run in ascending patch order as on the CPU.

//!include shared/grid.wgsl

struct FuseParams {
    image_width: u32,
    image_height: u32,
    patch_w: u32,
    patch_h: u32,
    patches_x: u32,
    patches_y: u32,
    dim: u32,
    grid_width: u32,
    // Length of each of the three sections of `cells`.
    cell_capacity: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

struct TouchedCell {
    cell: u32,
    pixels: u32,
    pair_start: u32,
    pair_count: u32,
}

struct PatchCount {
    patch_id: u32,
    pixels: u32,
}

@group(0) @binding(0) var<uniform> params: FuseParams;
@group(0) @binding(1) var<storage, read> cell_of_pixel: array<u32>;
// [min_ix, min_iy, max_ix, max_iy, touched, pairs, 0, 0], box from backproject.
@group(0) @binding(2) var<storage, read_write> frame: array<atomic<u32>, 8>;
@group(0) @binding(3) var<storage, read> features: array<f32>;
// Indexed by box-local cell; three sections of cell_capacity:
// [0, C) pixel count, [C, 2C) pair count (then fill cursor), [2C, 3C) pair base.
@group(0) @binding(4) var<storage, read_write> cells: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read_write> touched: array<TouchedCell>;
@group(0) @binding(6) var<storage, read_write> pairs: array<PatchCount>;
@group(0) @binding(7) var<storage, read_write> means: array<f32>;
@group(0) @binding(8) var<storage, read_write> known: array<atomic<u32>>;

const BIN_THREADS: u32 = 256u;
const SCAN_THREADS: u32 = 256u;
const MEAN_THREADS: u32 = 64u;

struct CellBox {
    min_x: u32,
    min_y: u32,
    width: u32,
    height: u32,
}

fn frame_box() -> CellBox {
    let min_x = atomicLoad(&frame[0]);
    let min_y = atomicLoad(&frame[1]);
    let max_x = atomicLoad(&frame[2]);
    let max_y = atomicLoad(&frame[3]);
    if min_x > max_x || min_y > max_y {
        return CellBox(0u, 0u, 0u, 0u);
    }
    return CellBox(min_x, min_y, max_x - min_x + 1u, max_y - min_y + 1u);
}

// Box-local index of a grid cell, or INVALID_CELL if it lies outside the box.
fn local_of_cell(b: CellBox, cell: u32) -> u32 {
    let ix = cell % params.grid_width;
    let iy = cell / params.grid_width;
    if ix < b.min_x || iy < b.min_y || ix - b.min_x >= b.width || iy - b.min_y >= b.height {
        return INVALID_CELL;
    }
    return (iy - b.min_y) * b.width + (ix - b.min_x);
}

@compute @workgroup_size(256, 1, 1)
fn clear_cells(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let b = frame_box();
    let n = b.width * b.height;
    for (var i = gid.x; i < n; i += nwg.x * 256u) {
        atomicStore(&cells[i], 0u);
        atomicStore(&cells[params.cell_capacity + i], 0u);
    }
}

// Box of grid cells (ix, iy) hit by the current patch: [min_x, min_y, max_x, max_y].
var<workgroup> patch_box: array<atomic<u32>, 4>;
var<workgroup> patch_box_plain: vec4<u32>;
// Pixel counts for one block of BIN_THREADS cells of the patch's cell box.
var<workgroup> block_counts: array<atomic<u32>, 256>;

// Cell of pixel i of the patch, or INVALID_CELL (outside image / invalid / outside box).
fn patch_pixel_cell(px0: u32, py0: u32, i: u32, b: CellBox) -> u32 {
    let u = px0 + i % params.patch_w;
    let v = py0 + i / params.patch_w;
    if u >= params.image_width || v >= params.image_height {
        return INVALID_CELL;
    }
    let cell = cell_of_pixel[v * params.image_width + u];
    if cell == INVALID_CELL || local_of_cell(b, cell) == INVALID_CELL {
        return INVALID_CELL;
    }
    return cell;
}

// Shared by count_pairs (scatter = false) and scatter_pairs (scatter = true):
// both must see exactly the same distinct (patch, cell) pairs.
fn bin_patch(wid: vec3<u32>, lid: u32, scatter: bool) {
    let b = frame_box();
    let patch_id = wid.y * params.patches_x + wid.x;
    let px0 = wid.x * params.patch_w;
    let py0 = wid.y * params.patch_h;
    let patch_pixels = params.patch_w * params.patch_h;
    if lid == 0u {
        atomicStore(&patch_box[0], INVALID_CELL);
        atomicStore(&patch_box[1], INVALID_CELL);
        atomicStore(&patch_box[2], 0u);
        atomicStore(&patch_box[3], 0u);
    }
    workgroupBarrier();
    for (var i = lid; i < patch_pixels; i += BIN_THREADS) {
        let cell = patch_pixel_cell(px0, py0, i, b);
        if cell != INVALID_CELL {
            let ix = cell % params.grid_width;
            let iy = cell / params.grid_width;
            atomicMin(&patch_box[0], ix);
            atomicMin(&patch_box[1], iy);
            atomicMax(&patch_box[2], ix);
            atomicMax(&patch_box[3], iy);
        }
    }
    workgroupBarrier();
    if lid == 0u {
        patch_box_plain = vec4<u32>(
            atomicLoad(&patch_box[0]),
            atomicLoad(&patch_box[1]),
            atomicLoad(&patch_box[2]),
            atomicLoad(&patch_box[3]),
        );
    }
    let pb = workgroupUniformLoad(&patch_box_plain);
    if pb.x > pb.z {
        return;
    }
    let pb_w = pb.z - pb.x + 1u;
    let pb_cells = pb_w * (pb.w - pb.y + 1u);
    for (var block = 0u; block < pb_cells; block += BIN_THREADS) {
        atomicStore(&block_counts[lid], 0u);
        workgroupBarrier();
        for (var i = lid; i < patch_pixels; i += BIN_THREADS) {
            let cell = patch_pixel_cell(px0, py0, i, b);
            if cell != INVALID_CELL {
                let ix = cell % params.grid_width;
                let iy = cell / params.grid_width;
                let k = (iy - pb.y) * pb_w + (ix - pb.x);
                if k >= block && k - block < BIN_THREADS {
                    atomicAdd(&block_counts[k - block], 1u);
                }
            }
        }
        workgroupBarrier();
        let count = atomicLoad(&block_counts[lid]);
        let k = block + lid;
        if count > 0u && k < pb_cells {
            let cell = (pb.y + k / pb_w) * params.grid_width + pb.x + k % pb_w;
            let local = local_of_cell(b, cell);
            if scatter {
                let slot = atomicAdd(&cells[params.cell_capacity + local], 1u);
                let base = atomicLoad(&cells[2u * params.cell_capacity + local]);
                pairs[base + slot] = PatchCount(patch_id, count);
            } else {
                atomicAdd(&cells[local], count);
                atomicAdd(&cells[params.cell_capacity + local], 1u);
                atomicOr(&known[cell / 32u], 1u << (cell % 32u));
            }
        }
        workgroupBarrier();
    }
}

@compute @workgroup_size(256, 1, 1)
fn count_pairs(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    bin_patch(wid, lid, false);
}

@compute @workgroup_size(256, 1, 1)
fn scatter_pairs(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    bin_patch(wid, lid, true);
}

var<workgroup> scan_touched: array<u32, 256>;
var<workgroup> scan_pairs: array<u32, 256>;

// One workgroup; each invocation owns a contiguous chunk of the box so the
// touched list comes out in ascending box-local (= row-major) order.
@compute @workgroup_size(256, 1, 1)
fn scan_cells(@builtin(local_invocation_index) lid: u32) {
    let b = frame_box();
    let n = b.width * b.height;
    let chunk = (n + SCAN_THREADS - 1u) / SCAN_THREADS;
    let start = min(lid * chunk, n);
    let end = min(start + chunk, n);
    var my_touched = 0u;
    var my_pairs = 0u;
    for (var i = start; i < end; i++) {
        if atomicLoad(&cells[i]) > 0u {
            my_touched += 1u;
            my_pairs += atomicLoad(&cells[params.cell_capacity + i]);
        }
    }
    scan_touched[lid] = my_touched;
    scan_pairs[lid] = my_pairs;
    workgroupBarrier();
    // Hillis-Steele inclusive scan over the 256 chunk totals.
    for (var offset = 1u; offset < SCAN_THREADS; offset <<= 1u) {
        var add_touched = 0u;
        var add_pairs = 0u;
        if lid >= offset {
            add_touched = scan_touched[lid - offset];
            add_pairs = scan_pairs[lid - offset];
        }
        workgroupBarrier();
        scan_touched[lid] += add_touched;
        scan_pairs[lid] += add_pairs;
        workgroupBarrier();
    }
    var t = scan_touched[lid] - my_touched;
    var p = scan_pairs[lid] - my_pairs;
    for (var i = start; i < end; i++) {
        let pixels = atomicLoad(&cells[i]);
        if pixels > 0u {
            let n_pairs = atomicLoad(&cells[params.cell_capacity + i]);
            let cell = (b.min_y + i / b.width) * params.grid_width + b.min_x + i % b.width;
            touched[t] = TouchedCell(cell, pixels, p, n_pairs);
            atomicStore(&cells[2u * params.cell_capacity + i], p);
            // Reused as the fill cursor by scatter_pairs.
            atomicStore(&cells[params.cell_capacity + i], 0u);
            t += 1u;
            p += n_pairs;
        }
    }
    if lid == SCAN_THREADS - 1u {
        atomicStore(&frame[4], scan_touched[lid]);
        atomicStore(&frame[5], scan_pairs[lid]);
    }
}

var<workgroup> mean_count: u32;

@compute @workgroup_size(64, 1, 1)
fn mean_cells(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    if lid == 0u {
        mean_count = atomicLoad(&frame[4]);
    }
    let n = workgroupUniformLoad(&mean_count);
    for (var t = wid.x; t < n; t += nwg.x) {
        let tc = touched[t];
        if lid == 0u {
            // scatter_pairs fills a cell's pairs in scheduling order; sorting by
            // patch makes the float sum order fixed (and the CPU twin's).
            for (var i = 1u; i < tc.pair_count; i++) {
                let item = pairs[tc.pair_start + i];
                var j = i;
                while j > 0u && pairs[tc.pair_start + j - 1u].patch_id > item.patch_id {
                    pairs[tc.pair_start + j] = pairs[tc.pair_start + j - 1u];
                    j -= 1u;
                }
                pairs[tc.pair_start + j] = item;
            }
        }
        storageBarrier();
        let inv_pixels = 1.0 / f32(tc.pixels);
        for (var d = lid; d < params.dim; d += MEAN_THREADS) {
            var acc = 0.0;
            for (var k = 0u; k < tc.pair_count; k++) {
                let pc = pairs[tc.pair_start + k];
                acc += f32(pc.pixels) * features[pc.patch_id * params.dim + d];
            }
            means[t * params.dim + d] = acc * inv_pixels;
        }
        storageBarrier();
    }
}
