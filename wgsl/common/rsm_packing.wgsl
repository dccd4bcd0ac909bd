// The packed RSM texel, written by rsm.wgsl, read by rsm_unpack.wgsl: 24 bytes of raster output
// instead of the 48 of three rgba32float targets (passes/rsm.py says why).
//   rsm.packed (rgba32uint)  xyz  world position (f32 bits, exactly the fragment's)
//                            w    unit normal, octahedral, 2 × 16-bit snorm (the G-buffer's:
//                                 ≤ 1e-4 rad, common/gbuffer_packing.wgsl)
//   rsm.albedo (rg32uint)    x    albedo r, g as 16-bit unorm
//                            y    albedo b as 16-bit unorm; bit 16: the surface reflects (a
//                                 single-sided surface seen from behind blocks but reflects
//                                 nothing: rsm.wgsl DOUBLE_SIDED)
// Where nothing was drawn the targets are stale (they are loaded, not cleared): the depth says.
#include "common/gbuffer_packing.wgsl"

const RSM_REFLECTS: u32 = 0x10000u;

fn pack_rsm_surface(position: vec3f, normal: vec3f) -> vec4u {
    return vec4u(bitcast<vec3u>(position), pack2x16snorm(octahedral_encode(normal)));
}

fn pack_rsm_albedo(albedo: vec3f, reflects: bool) -> vec2u {
    return vec2u(pack2x16unorm(albedo.rg), (pack2x16unorm(vec2f(albedo.b, 0.0)) & 0xffffu)
                 | select(0u, RSM_REFLECTS, reflects));
}

fn rsm_position(surface: vec4u) -> vec3f {
    return bitcast<vec3f>(surface.xyz);
}

fn rsm_normal(surface: vec4u) -> vec3f {
    return octahedral_decode(unpack2x16snorm(surface.w));
}

fn rsm_albedo(albedo: vec2u) -> vec3f {
    return vec3f(unpack2x16unorm(albedo.x), unpack2x16unorm(albedo.y).x);
}

fn rsm_reflects(albedo: vec2u) -> bool {
    return (albedo.y & RSM_REFLECTS) != 0u;
}
