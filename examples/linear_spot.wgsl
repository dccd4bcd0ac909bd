// Light kind "linear-spot" (examples/add_light_kind.py): Mitsuba 3's `spot` emitter, a point
// light whose falloff ramps linearly in the angle α to its axis, from 1 at the beam width to 0 at
// the cutoff angle. Its RSM and shadow map: the perspective view over the cutoff cone, as the
// built-in spot's (wgsl/lights/spot.wgsl) over its outer cone. Defines LightUniforms and the
// kind's radiometry for the passes that include <light> (RSM, shadow map, direct light).
#include "common/lighting.wgsl"

alias LightUniforms = LinearSpotLightUniforms;

// Mitsuba's falloff_curve: 1 for α ≤ beam, (cutoff − α) / (cutoff − beam) up to the cutoff, 0
// beyond. One clamp does all three: cone.y = 1 / (cutoff − beam) is precomputed on the host
// (1e6 for a hard edge, beam = cutoff). cos_alpha: between the light axis and the direction from
// the light to the shaded point.
fn cone_falloff(light: LightUniforms, cos_alpha: f32) -> f32 {
    let alpha = acos(clamp(cos_alpha, -1.0, 1.0));
    return clamp((light.cone.x - alpha) * light.cone.y, 0.0, 1.0);
}

fn sample_light(light: LightUniforms, x: vec3f) -> LightSample {
    var s = positional_light_sample(light.position, x);  // position.w: 0 (no range)
    s.cos_alpha = dot(-s.to_light, light.direction.xyz);
    return s;
}

// Metres at x per unit of the light's image-plane measures (rsm.z, shadow.yz: on the image
// plane at distance 1): the distance along the axis.
fn view_scale(light: LightUniforms, x: vec3f) -> f32 {
    return max(dot(x - light.position.xyz, light.direction.xyz), 0.0);
}

// Measure of the RSM texel whose central ray makes angle β with the axis: ΔΩ_j = a² cos³β sr
// (a perspective image plane at distance 1, as the spot's).
fn rsm_texel_measure(light: LightUniforms, cos_beta: f32) -> f32 {
    return light.rsm.w * cos_beta * cos_beta * cos_beta;
}

// Where a traced direct-shadow segment from x towards the light ends: the light.
fn shadow_segment_end(light: LightUniforms, x: vec3f, beyond: f32) -> vec3f {
    return light.position.xyz;
}
