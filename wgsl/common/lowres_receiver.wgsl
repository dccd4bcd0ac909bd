// The surface a low-resolution pixel gathers light for: the G-buffer at the full-res pixel that
// holds its centre (receiver_pixel, common/rsm_kernel.wgsl). Shared by the IL gather
// (indirect.wgsl), the hybrid far field (far_field.wgsl) and the blocked IL (blocked_il.wgsl);
// the including shader declares `params` (.scale.xy: full / low-res size, .size.zw: the full
// size) and the FRAME group's G-buffer textures.

struct LowresReceiver {
    position: vec4f,  // xyz: world position; w = 0: background (no surface, nothing gathered)
    normal: vec3f,
}

fn lowres_receiver(low: vec2u) -> LowresReceiver {
    let full = receiver_pixel(low, params.scale.xy, params.size.zw);
    let position = textureLoad(gbuffer_position, full, 0);
    return LowresReceiver(position, textureLoad(gbuffer_normal, full, 0).xyz);
}
