// Pinhole camera model shared by the kernels that read depth.
// Included textually by `//!include shared/camera.wgsl` (see src/shader_source.rs).
// Camera frame: x right, y down, z forward (the optical axis).

struct Pinhole {
    cx: f32,
    cy: f32,
    // Reciprocals computed once on the host: WGSL division is only accurate to
    // 2.5 ulp, a multiply rounds exactly, so CPU and GPU get the same bits.
    inv_fx: f32,
    inv_fy: f32,
}

// (x/z, y/z) of the ray through the centre of pixel (u, v).
fn ray_of_pixel(cam: Pinhole, u: u32, v: u32) -> vec2<f32> {
    return vec2<f32>(
        (f32(u) + 0.5 - cam.cx) * cam.inv_fx,
        (f32(v) + 0.5 - cam.cy) * cam.inv_fy,
    );
}

// Finite depth in (0, max_range]. NaN / inf are tested on the bits because
// shader compilers may assume floats are never NaN or infinite.
fn depth_is_usable(d: f32, max_range: f32) -> bool {
    let exponent = (bitcast<u32>(d) >> 23u) & 0xffu;
    return exponent != 0xffu && d > 0.0 && d <= max_range;
}
