// RSM unpack: the raster's packed texel (common/rsm_packing.wgsl) → the world position, normal
// and reflected flux Φ_j (rgba32float) that the VPL map, the IL gathers and the blocked IL read.
// The flux depends on the light kind (its <light> include, lights/kinds.py): one pipeline per kind.
#include <layouts>
#include <bindings>
#include <light>
#include "common/rsm_packing.wgsl"

override WORKGROUP: u32 = 8;

// The VPL patch's cos θ_s (surface normal · direction to the light) is clamped to at least this:
// a texel seen edge-on covers an unbounded area, and its disk would spread Φ_j over all of it.
// 0.1 caps A_j at 10× the texel's footprint perpendicular to the light (84° incidence).
const MIN_PATCH_COSINE: f32 = 0.1;

// `depth`: the RSM's depth (cleared to 1, biased below 1 where a surface was drawn: rsm.wgsl),
// bound as an unfilterable-float texture as the G-buffer unpack binds its own (wgpu's GL
// backend cannot translate textureLoad from a depth texture).
@compute @workgroup_size(WORKGROUP, WORKGROUP, 1)
fn main(@builtin(global_invocation_id) id: vec3u) {
    let r = u32(light.rsm.x);
    if (id.x >= r || id.y >= r) {
        return;
    }
    let t = vec2i(id.xy);
    if (textureLoad(depth, t, 0).x >= 1.0) {
        // w = 0 marks "no surface" in position, which every reader checks
        textureStore(position_out, t, vec4f(0.0));
        textureStore(normal_out, t, vec4f(0.0));
        textureStore(flux_out, t, vec4f(0.0));
        return;
    }
    let surface = textureLoad(packed, t, 0);
    let material = textureLoad(packed_albedo, t, 0).xy;
    let x = rsm_position(surface);
    let normal = rsm_normal(surface);
    // The fragment sat on its texel's central ray, so the direction light → x is the texel
    // direction: cos β (solid-angle term) and cos α (cone falloff) are the same angle.
    let s = sample_light(light, x);
    // ΔΩ_j = a² cos³β sr (spot) or A_j = a² m² perpendicular to the light (directional)
    let texel_measure = rsm_texel_measure(light, s.cos_alpha);
    let flux = rsm_albedo(material) * light.radiant.rgb
        * (cone_falloff(light, s.cos_alpha) * s.window) * texel_measure;
    // The patch the texel covers (docs/VPL_FORM_FACTOR.md): A_j = ΔΩ_j·r_j²/cos θ_s for a spot,
    // a² m² / cos θ_s for a directional light (1/r² is 1 there: sample_light's inv_r2).
    let cos_surface = max(abs(dot(normal, s.to_light)), MIN_PATCH_COSINE);
    let area = texel_measure / (s.inv_r2 * cos_surface);
    textureStore(position_out, t, vec4f(x, 1.0));
    textureStore(normal_out, t, vec4f(normal, 0.0));
    textureStore(flux_out, t, select(vec4f(0.0), vec4f(flux, area), rsm_reflects(material)));
}
