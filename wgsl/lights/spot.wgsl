// Light kind "spot" (wgpu_il/lights.py): a point light with the glTF cone, its RSM a perspective
// projection over the outer cone. Defines LightUniforms and the kind's radiometry for the passes
// that include <light> (RSM, direct light).
#include "common/lighting.wgsl"

alias LightUniforms = SpotLightUniforms;

// glTF KHR_lights_punctual reference falloff; cos_alpha is the cosine between the light axis and
// the direction from the light to the shaded point.
fn cone_falloff(light: LightUniforms, cos_alpha: f32) -> f32 {
    let scale = light.cone.z;  // 1 / max(1e-3, cos(inner) − cos(outer)), precomputed on the host
    let t = clamp(cos_alpha * scale - light.cone.y * scale, 0.0, 1.0);
    return t * t;
}

fn sample_light(light: LightUniforms, x: vec3f) -> LightSample {
    var s = positional_light_sample(light.position, x);  // position.w: 1 / range (0: none)
    s.cos_alpha = dot(-s.to_light, light.direction.xyz);
    return s;
}

// Metres at x per unit of the light's image-plane measures (rsm.z, shadow.yz: on the image
// plane at distance 1): the distance along the axis.
fn view_scale(light: LightUniforms, x: vec3f) -> f32 {
    return max(dot(x - light.position.xyz, light.direction.xyz), 0.0);
}

// Measure of the RSM texel whose central ray makes angle β with the axis: ΔΩ_j = a² cos³β sr.
fn rsm_texel_measure(light: LightUniforms, cos_beta: f32) -> f32 {
    return light.rsm.w * cos_beta * cos_beta * cos_beta;
}

// Where a shadow segment from x towards the light ends (traced direct shadows): the light.
// `beyond` (a length past every blocker) is a directional light's; a point light needs none.
fn shadow_segment_end(light: LightUniforms, x: vec3f, beyond: f32) -> vec3f {
    return light.position.xyz;
}
