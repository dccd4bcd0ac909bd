// The direct light of many direct-only lights of one kind at once (passes/direct_batch.py):
// lights beyond both budgets (`max_il_lights`, `max_shadowed_lights`), lit with visibility 1.
// Each pixel reads the G-buffer once and loops over its share of the lights: their uniforms
// are the light views' own slots of the frame's uniform buffer (bound here as storage, so a
// light edited between frames is read as its views' slots are written), `records` holds the
// slot index of each light (a point light's first face: whole_light picks the face per pixel),
// and `batch.lights` which of them this dispatch sums: [x, x + y). The radiometry is the kind's
// `<light>` (sample_light, cone_falloff) and common/light_irradiance.wgsl, as direct.wgsl's.
#include <layouts>
#include <bindings>
#include <light>
#include "common/light_irradiance.wgsl"

override WORKGROUP: u32 = 8;

// One slot of the frame's uniforms (gpu/uniforms.py SLOT_ALIGNMENT: 256 bytes, asserted by
// passes/direct_batch.py), holding a light view's uniforms at its start.
struct LightSlot {
    @size(256) light: LightUniforms,
}

// The light of this iteration: one light at a time, as the kind's functions take it.
var<private> light: LightUniforms;

@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u) {
    let size = textureDimensions(direct_out);
    if (id.x >= size.x || id.y >= size.y) {
        return;
    }
    let pixel = vec2i(id.xy);
    let position = textureLoad(gbuffer_position, pixel, 0);
    if (position.w == 0.0) {
        textureStore(direct_out, pixel, vec4f(0.0));  // background: no surface, no light
        return;
    }
    let x = position.xyz;
    let n = textureLoad(gbuffer_normal, pixel, 0).xyz;
    let albedo = textureLoad(gbuffer_albedo, pixel, 0).rgb;
    // at most passes/direct_batch.py LIGHTS_PER_DISPATCH iterations: lavapipe ends an
    // invocation's loops after 65,535 iterations in all
    var irradiance = vec3f(0.0);
    let end = batch.lights.x + batch.lights.y;
    for (var i = batch.lights.x; i < end; i++) {
        light = whole_light(slots[records[i]].light, x);
        irradiance += light_irradiance(light, sample_light(light, x), n).rgb;
    }
    // L = ρ/π · Σ c·I · f(α) · max(0, n·l) / r²   (docs/PIPELINE.md "Radiometry"), V = 1
    textureStore(direct_out, pixel, vec4f(albedo / PI * irradiance, 1.0));
}
