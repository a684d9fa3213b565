// IEEE binary16 <-> f32 by bit manipulation. WGSL's pack2x16float / unpack2x16float need
// the SHADER_F16_IN_F32 downlevel capability, which llvmpipe grants only with native f16
// (not on arm64, e.g. under qemu); these need nothing. Rounding is to nearest, ties to even,
// as the CPU twins' `half` crate does, so stored bits match exactly.

fn half_to_f32(h: u32) -> f32 {
    let sign = (h >> 15u) & 1u;
    let exponent = (h >> 10u) & 0x1fu;
    let mantissa = h & 0x3ffu;
    if exponent == 0u {
        // Zero or subnormal: mantissa * 2^-24.
        let v = f32(mantissa) * 5.9604644775390625e-8;
        return select(v, -v, sign == 1u);
    }
    var bits: u32;
    if exponent == 31u {
        bits = (sign << 31u) | 0x7f800000u | (mantissa << 13u);
    } else {
        bits = (sign << 31u) | ((exponent + 112u) << 23u) | (mantissa << 13u);
    }
    return bitcast<f32>(bits);
}

fn f32_to_half(x: f32) -> u32 {
    let b = bitcast<u32>(x);
    let sign = (b >> 16u) & 0x8000u;
    let magnitude = b & 0x7fffffffu;
    if magnitude > 0x7f800000u {
        return sign | 0x7e00u;
    }
    let e = i32(magnitude >> 23u) - 112;
    let m = b & 0x7fffffu;
    if e >= 31 {
        return sign | 0x7c00u;
    }
    if e <= 0 {
        if e < -10 {
            return sign;
        }
        let full = m | 0x800000u;
        let shift = u32(14 - e);
        let kept = full >> shift;
        let rest = full & ((1u << shift) - 1u);
        let halfway = 1u << (shift - 1u);
        let up = rest > halfway || (rest == halfway && (kept & 1u) == 1u);
        return sign | (kept + select(0u, 1u, up));
    }
    let kept = (u32(e) << 10u) | (m >> 13u);
    let rest = m & 0x1fffu;
    let up = rest > 0x1000u || (rest == 0x1000u && (kept & 1u) == 1u);
    // A carry out of the mantissa correctly bumps the exponent (up to infinity).
    return sign | (kept + select(0u, 1u, up));
}

fn unpack_half2(w: u32) -> vec2<f32> {
    return vec2<f32>(half_to_f32(w & 0xffffu), half_to_f32(w >> 16u));
}

fn pack_half2(v: vec2<f32>) -> u32 {
    return f32_to_half(v.x) | (f32_to_half(v.y) << 16u);
}
