// Composite: direct + ρ/π · (IL − blocked IL), clamped at 0, in linear HDR radiance.
#include <layouts>
#include <bindings>
#include "common/lighting.wgsl"

override WORKGROUP: u32 = 8;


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
    textureStore(hdr_out, pixel, vec4f(textureLoad(direct, pixel, 0).rgb + indirect, 1.0));
}
