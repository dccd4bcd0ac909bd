// The radiometry of a light at a point whose light views are perspective projections along its
// axis (the spot kinds: lights/spot.wgsl, examples/linear_spot.wgsl): everything of the <light>
// include but its cone_falloff. The includer aliases LightUniforms to a struct with `position`
// (w: 1 / range, 0: none), `direction` and LIGHT_VIEW_FIELDS' `rsm`.
#include "common/lighting.wgsl"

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
