// Composite: direct + ρ/π · (IL − blocked IL), clamped at 0, plus emission L_e, in linear HDR
// radiance.
#include <layouts>
#include <bindings>
#include "common/lighting.wgsl"
#include "common/emissive_texel.wgsl"

override WORKGROUP: u32 = 8;


// L_e = emissive × strength (× the emissive texture's texel) of the surface seen at `pixel`;
// the packed texel is stale where nothing was drawn (position.w = 0 there).
fn emitted_radiance(pixel: vec2i) -> vec3f {
    if (textureLoad(gbuffer_position, pixel, 0).w == 0.0) {
        return vec3f(0.0);
    }
    // gbuffer_packing.wgsl's gbuffer_emissive_code (not included: its gbuffer_normal() would
    // collide with the FRAME group's texture of that name)
    let code = textureLoad(gbuffer_packed, pixel, 0).w >> 16u;
    if (code == EMISSIVE_NONE || code == 0u || code > arrayLength(&emission)) {
        return vec3f(0.0);
    }
    let e = emission[code - 1u];
    if (e.w == 0.0) {
        return e.rgb;
    }
    return e.rgb * unpack_emissive_texel(textureLoad(emissive_texel, pixel, 0).x);
}

@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u) {
    let size = textureDimensions(hdr_out);
    if (id.x >= size.x || id.y >= size.y) {
        return;
    }
    let pixel = vec2i(id.xy);
    let albedo = textureLoad(gbuffer_albedo, pixel, 0).rgb;
    var irradiance = vec3f(0.0);
    if (params.flags.x == 1u) {
        irradiance = textureLoad(il_irradiance, pixel, 0).rgb;
        if (params.flags.y == 1u) {
            irradiance -= textureLoad(blocked_irradiance, pixel, 0).rgb;
        }
    }
    let indirect = albedo / PI * max(irradiance, vec3f(0.0));
    textureStore(indirect_out, pixel, vec4f(indirect, 1.0));
    textureStore(hdr_out, pixel, vec4f(textureLoad(direct, pixel, 0).rgb + indirect
                                       + emitted_radiance(pixel), 1.0));
}
