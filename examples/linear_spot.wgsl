// Light kind "linear-spot" (examples/add_light_kind.py): Mitsuba 3's `spot` emitter, a point
// light whose falloff ramps linearly in the angle α to its axis, from 1 at the beam width to 0 at
// the cutoff angle. Its RSM and shadow map: the perspective view over the cutoff cone, as the
// built-in spot's (wgsl/lights/spot.wgsl) over its outer cone. Defines LightUniforms and the
// kind's radiometry for the passes that include <light> (RSM, shadow map, direct light): its
// falloff here; sample_light, view_scale, rsm_texel_measure and shadow_segment_end are any
// perspective light's (the package's common/perspective_light.wgsl, as the spot's).
#include "common/perspective_light.wgsl"

alias LightUniforms = LinearSpotLightUniforms;

// Mitsuba's falloff_curve: 1 for α ≤ beam, (cutoff − α) / (cutoff − beam) up to the cutoff, 0
// beyond. One clamp does all three: cone.y = 1 / (cutoff − beam) is precomputed on the host
// (1e6 for a hard edge, beam = cutoff). cos_alpha: between the light axis and the direction from
// the light to the shaded point.
fn cone_falloff(light: LightUniforms, cos_alpha: f32) -> f32 {
    let alpha = acos(clamp(cos_alpha, -1.0, 1.0));
    return clamp((light.cone.x - alpha) * light.cone.y, 0.0, 1.0);
}
