// Per cell: cosine of the stored feature against unit embeddings
// [task, negatives...], then either the task's probability under
// softmax(temperature * cos) or the plain task cosine. Never-observed cells
// score 0. CPU twin: src/cpu/relevancy.rs.

//!include shared/half.wgsl

struct RelevancyParams {
    dim: u32,
    // Words per row: dim for f32, ceil(dim / 2) for packed f16.
    row_words: u32,
    cell_count: u32,
    embedding_count: u32,
    temperature: f32,
    f16_rows: u32,
    softmax: u32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> params: RelevancyParams;
// Unit length, embedding_count x dim, task first (normalised on the host).
@group(0) @binding(1) var<storage, read> embeddings: array<f32>;
@group(0) @binding(2) var<storage, read> rows: array<u32>;
@group(0) @binding(3) var<storage, read> observed: array<u32>;
@group(0) @binding(4) var<storage, read_write> scores: array<f32>;

const REL_THREADS: u32 = 64u;
const MAX_EMBEDDINGS: u32 = 16u;
// [0] = |f|^2, [1 + k] = f . e_k
const ACC_LEN: u32 = 17u;

var<workgroup> partial: array<array<f32, 17>, 64>;

fn accumulate(acc: ptr<function, array<f32, 17>>, f: f32, d: u32) {
    (*acc)[0] += f * f;
    for (var k = 0u; k < params.embedding_count; k++) {
        (*acc)[1u + k] += f * embeddings[k * params.dim + d];
    }
}

fn score(acc: array<f32, 17>) -> f32 {
    let norm = sqrt(acc[0]);
    if norm == 0.0 {
        // Zero feature: every cosine is 0.
        if params.softmax == 0u {
            return 0.0;
        }
        return 1.0 / f32(params.embedding_count);
    }
    let cos_task = acc[1] / norm;
    if params.softmax == 0u {
        return cos_task;
    }
    var top = params.temperature * cos_task;
    for (var k = 1u; k < params.embedding_count; k++) {
        top = max(top, params.temperature * (acc[1u + k] / norm));
    }
    var sum = 0.0;
    for (var k = 0u; k < params.embedding_count; k++) {
        sum += exp(params.temperature * (acc[1u + k] / norm) - top);
    }
    return exp(params.temperature * cos_task - top) / sum;
}

@compute @workgroup_size(64, 1, 1)
fn relevancy(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    for (var c = wid.x; c < params.cell_count; c += nwg.x) {
        var acc: array<f32, 17>;
        let row = c * params.row_words;
        if params.f16_rows != 0u {
            for (var w = lid; w < params.row_words; w += REL_THREADS) {
                let pair = unpack_half2(rows[row + w]);
                accumulate(&acc, pair.x, 2u * w);
                if 2u * w + 1u < params.dim {
                    accumulate(&acc, pair.y, 2u * w + 1u);
                }
            }
        } else {
            for (var d = lid; d < params.dim; d += REL_THREADS) {
                accumulate(&acc, bitcast<f32>(rows[row + d]), d);
            }
        }
        partial[lid] = acc;
        workgroupBarrier();
        for (var stride = REL_THREADS / 2u; stride > 0u; stride >>= 1u) {
            if lid < stride {
                for (var j = 0u; j < ACC_LEN; j++) {
                    partial[lid][j] += partial[lid + stride][j];
                }
            }
            workgroupBarrier();
        }
        if lid == 0u {
            if observed[c] == 0u {
                scores[c] = 0.0;
            } else {
                scores[c] = score(partial[0]);
            }
        }
        // partial is rewritten for the next cell.
        workgroupBarrier();
    }
}
