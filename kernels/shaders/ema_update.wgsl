// Exponential moving average of each touched cell's stored feature:
//   stored = keep * stored + alpha * frame_mean   (keep = 1 - alpha, from the host)
// and a never-observed slot stores frame_mean as is.
// CPU twin: src/cpu/ema_update.rs.
//
// Storage is addressed by slot (rows[slot * row_words ..]), so a tiled map can
// hand over a slot per touched cell. Rows are u32 words: f32 bits, or two f16
// packed by shared/half.wgsl (shader-f16 is not available everywhere).

//!include shared/half.wgsl

struct EmaParams {
    dim: u32,
    // Words per row: dim for f32, ceil(dim / 2) for f16.
    row_words: u32,
    alpha: f32,
    keep: f32,
}

@group(0) @binding(0) var<uniform> params: EmaParams;
// frame[4] = number of touched cells (written by grid_fuse, or by the host).
@group(0) @binding(1) var<storage, read> frame: array<u32, 8>;
@group(0) @binding(2) var<storage, read> means: array<f32>;
@group(0) @binding(3) var<storage, read> slots: array<u32>;
@group(0) @binding(4) var<storage, read_write> rows: array<u32>;
@group(0) @binding(5) var<storage, read_write> observed: array<u32>;

const EMA_THREADS: u32 = 64u;

var<workgroup> ema_count: u32;

@compute @workgroup_size(64, 1, 1)
fn ema_f32(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    if lid == 0u {
        ema_count = frame[4];
    }
    let n = workgroupUniformLoad(&ema_count);
    for (var t = wid.x; t < n; t += nwg.x) {
        let slot = slots[t];
        let seen = observed[slot] != 0u;
        let row = slot * params.row_words;
        for (var d = lid; d < params.dim; d += EMA_THREADS) {
            let m = means[t * params.dim + d];
            var s = m;
            if seen {
                s = params.keep * bitcast<f32>(rows[row + d]) + params.alpha * m;
            }
            rows[row + d] = bitcast<u32>(s);
        }
        // Every invocation has read the flag before it is set.
        workgroupBarrier();
        if lid == 0u {
            observed[slot] = 1u;
        }
    }
}

@compute @workgroup_size(64, 1, 1)
fn ema_f16(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    if lid == 0u {
        ema_count = frame[4];
    }
    let n = workgroupUniformLoad(&ema_count);
    for (var t = wid.x; t < n; t += nwg.x) {
        let slot = slots[t];
        let seen = observed[slot] != 0u;
        let row = slot * params.row_words;
        for (var w = lid; w < params.row_words; w += EMA_THREADS) {
            let d = 2u * w;
            var m = vec2<f32>(means[t * params.dim + d], 0.0);
            if d + 1u < params.dim {
                m.y = means[t * params.dim + d + 1u];
            }
            var s = m;
            if seen {
                s = params.keep * unpack_half2(rows[row + w]) + params.alpha * m;
            }
            if d + 1u >= params.dim {
                // Padding half of an odd-length row stays zero.
                s.y = 0.0;
            }
            rows[row + w] = pack_half2(s);
        }
        workgroupBarrier();
        if lid == 0u {
            observed[slot] = 1u;
        }
    }
}
