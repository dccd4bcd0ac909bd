// Light kind "spot" (wgpu_il/lights/kinds.py): a point light with the glTF cone, its RSM a perspective
// projection over the outer cone. Defines LightUniforms and the kind's radiometry for the passes
// that include <light> (RSM, direct light): its falloff here, the rest a perspective light's.
#include "common/perspective_light.wgsl"

alias LightUniforms = SpotLightUniforms;

// glTF KHR_lights_punctual reference falloff; cos_alpha is the cosine between the light axis and
// the direction from the light to the shaded point.
fn cone_falloff(light: LightUniforms, cos_alpha: f32) -> f32 {
    let scale = light.cone.z;  // 1 / max(1e-3, cos(inner) − cos(outer)), precomputed on the host
    let t = clamp(cos_alpha * scale - light.cone.y * scale, 0.0, 1.0);
    return t * t;
}

// The light of a direct-only record (direct_batch.wgsl) as it lights x: the record itself.
fn whole_light(light: LightUniforms, x: vec3f) -> LightUniforms {
    return light;
}
