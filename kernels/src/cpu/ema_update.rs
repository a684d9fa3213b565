//! CPU twin of `shaders/ema_update.wgsl`:
//! stored = keep * stored + alpha * frame_mean (keep = 1 - alpha), and a
//! never-observed slot stores frame_mean as is. Rows are addressed by slot.

use half::f16;
use half::slice::HalfFloatSliceExt;

use crate::layout::EmaParams;

/// Entry point `ema_f32`: `means` is `slots.len() x dim`, `rows` is slot-major.
pub fn ema_f32(
    params: &EmaParams,
    means: &[f32],
    slots: &[u32],
    rows: &mut [f32],
    observed: &mut [bool],
) {
    let dim = params.dim as usize;
    // One "workgroup" per touched cell, the invocation loop runs over d.
    for (t, &slot) in slots.iter().enumerate() {
        let slot = slot as usize;
        let mean = &means[t * dim..(t + 1) * dim];
        let row = &mut rows[slot * dim..(slot + 1) * dim];
        if observed[slot] {
            for (s, &m) in row.iter_mut().zip(mean) {
                *s = params.keep * *s + params.alpha * m;
            }
        } else {
            row.copy_from_slice(mean);
        }
        observed[slot] = true;
    }
}

/// Entry point `ema_f16`: as [`ema_f32`] on f16 rows, arithmetic in f32
/// (`unpack2x16float` / `pack2x16float` on the GPU, round to nearest even here).
/// `row_f32` is scratch of at least `dim`.
pub fn ema_f16(
    params: &EmaParams,
    means: &[f32],
    slots: &[u32],
    rows: &mut [f16],
    observed: &mut [bool],
    row_f32: &mut Vec<f32>,
) {
    let dim = params.dim as usize;
    row_f32.resize(dim, 0.0);
    for (t, &slot) in slots.iter().enumerate() {
        let slot = slot as usize;
        let mean = &means[t * dim..(t + 1) * dim];
        let row = &mut rows[slot * dim..(slot + 1) * dim];
        if observed[slot] {
            row.convert_to_f32_slice(row_f32);
            for (s, &m) in row_f32.iter_mut().zip(mean) {
                *s = params.keep * *s + params.alpha * m;
            }
            row.convert_from_f32_slice(row_f32);
        } else {
            row.convert_from_f32_slice(mean);
        }
        observed[slot] = true;
    }
}
