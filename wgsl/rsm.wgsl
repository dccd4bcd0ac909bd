// Reflective shadow map: from the light, each texel's world position, normal and reflected flux Φ.
#include <layouts>
#include "common/material.wgsl"
#include "common/lighting.wgsl"

@group(0) @binding(0) var<uniform> light: LightUniforms;

struct RsmOut {
    @location(0) position: vec4f,  // w = 1 where a surface was drawn (cleared to 0)
    @location(1) normal: vec4f,
    @location(2) flux: vec4f,      // rgb: Φ_j in W (per unit RGB)
}

@vertex
fn vs_main(v: VertexIn) -> Varyings {
    return make_varyings(v, light.clip_from_world);
}

@fragment
fn fs_main(in: Varyings, @builtin(front_facing) front_facing: bool) -> RsmOut {
    let albedo = material_albedo(in.uv);
    // The fragment sits on its texel's central ray, so the direction light → fragment is the
    // texel direction: cos β (solid-angle term) and cos α (cone falloff) are the same angle.
    let s = sample_light(light, in.world);
    var texel_measure: f32;
    if (light.position.w == 0.0) {
        texel_measure = light.rsm.w;  // A_j = a² m², perpendicular to the light
    } else {
        let cos_beta = s.cos_alpha;
        texel_measure = light.rsm.w * cos_beta * cos_beta * cos_beta;  // ΔΩ_j = a² cos³β sr
    }
    let flux = albedo * light.radiant.rgb * cone_falloff(light, s.cos_alpha) * texel_measure;
    var out: RsmOut;
    out.position = vec4f(in.world, 1.0);
    out.normal = vec4f(facing_normal(in.normal, front_facing), 0.0);
    out.flux = vec4f(flux, 1.0);
    return out;
}
