// Light kind "directional" (wgpu_il/lights/kinds.py): parallel light of a given illuminance, its RSM an
// orthographic projection fitted to the scene. Defines LightUniforms and the kind's radiometry
// for the passes that include <light> (RSM, direct light).
#include "common/lighting.wgsl"

alias LightUniforms = DirectionalLightUniforms;

// No cone: 1.
fn cone_falloff(light: LightUniforms, cos_alpha: f32) -> f32 {
    return 1.0;
}

// Towards the light, and no inverse-square factor (the intensity is already an irradiance).
fn sample_light(light: LightUniforms, x: vec3f) -> LightSample {
    var s: LightSample;
    s.to_light = -light.direction.xyz;
    s.inv_r2 = 1.0;
    s.cos_alpha = 1.0;
    s.window = 1.0;
    return s;
}

// Metres per unit of the light's view measures (rsm.z, shadow.yz are metres already): 1.
fn view_scale(light: LightUniforms, x: vec3f) -> f32 {
    return 1.0;
}

// Measure of an RSM texel: A_j = a² m², perpendicular to the light.
fn rsm_texel_measure(light: LightUniforms, cos_beta: f32) -> f32 {
    return light.rsm.w;
}

// Where a shadow segment from x towards the light ends (traced direct shadows): `beyond` metres
// towards the light, past every blocker (the light is at infinity).
fn shadow_segment_end(light: LightUniforms, x: vec3f, beyond: f32) -> vec3f {
    return x - light.direction.xyz * beyond;
}

// The light of a direct-only record (direct_batch.wgsl) as it lights x: the record itself.
fn whole_light(light: LightUniforms, x: vec3f) -> LightUniforms {
    return light;
}
