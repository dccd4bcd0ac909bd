// Light kind "point" (wgpu_il/lights/kinds.py): one face of the point light's cube, a 90° square
// perspective view along ±axis. Each face lights only the directions whose major axis is its
// own (ties to the lower axis index), so the six faces partition the sphere and every
// direction is lit exactly once however the frame sums them.
#include "common/lighting.wgsl"

alias LightUniforms = PointLightUniforms;

// 1 inside the face's share of directions (sample_light flags the others with cos_alpha < 0).
fn cone_falloff(light: LightUniforms, cos_alpha: f32) -> f32 {
    return select(0.0, 1.0, cos_alpha > 0.0);
}

// The face whose share holds direction d: its axis index, major component, ties to the lower.
fn major_axis(d: vec3f) -> u32 {
    let a = abs(d);
    if (a.x >= a.y && a.x >= a.z) {
        return 0u;
    }
    return select(2u, 1u, a.y >= a.z);
}

fn sample_light(light: LightUniforms, x: vec3f) -> LightSample {
    var s = positional_light_sample(light.position, x);  // position.w: 1 / range (0: none)
    let d = -s.to_light;
    let cos_axis = dot(d, light.direction.xyz);
    // cos β to the face's axis; negative outside the face's share (no light from this face)
    let own = major_axis(d) == u32(light.direction.w) && cos_axis > 0.0;
    s.cos_alpha = select(-abs(cos_axis), cos_axis, own);
    return s;
}

// Metres at x per unit of the face's image-plane measures: the distance along its axis.
fn view_scale(light: LightUniforms, x: vec3f) -> f32 {
    return max(dot(x - light.position.xyz, light.direction.xyz), 0.0);
}

// ΔΩ_j = a²/(1+u²+v²)^{3/2} = a² cos³β sr (docs/PIPELINE.md "Cube RSM for a point light").
fn rsm_texel_measure(light: LightUniforms, cos_beta: f32) -> f32 {
    let c = abs(cos_beta);
    return light.rsm.w * c * c * c;
}

// Where a shadow segment from x towards the light ends (traced direct shadows): the light.
fn shadow_segment_end(light: LightUniforms, x: vec3f, beyond: f32) -> vec3f {
    return light.position.xyz;
}

// The light of a direct-only record (direct_batch.wgsl: one record a point light, its first
// face's uniforms) as it lights x: the face whose share holds the direction to x, so that
// sample_light lights x as that face's view would, and the one record lights the whole sphere.
// The face is picked from the direction exactly as sample_light computes it (normalised):
// normalising can round two near-equal components to a tie (which goes to the lower axis), so
// a pick from x − position gave the face whose share does not hold x, and left x dark.
fn whole_light(light: LightUniforms, x: vec3f) -> LightUniforms {
    var face = light;
    let d = -positional_light_sample(light.position, x).to_light;
    let axis = major_axis(d);
    var direction = vec4f(0.0, 0.0, 0.0, f32(axis));
    direction[axis] = select(-1.0, 1.0, d[axis] >= 0.0);
    face.direction = direction;
    return face;
}
