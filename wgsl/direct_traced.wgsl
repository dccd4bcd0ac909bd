// Direct light with traced shadows (direct_shadows="traced", passes/direct_traced.py): the
// radiance of direct.wgsl (common/direct_light.wgsl), but the visibility is one segment per pixel
// from the lifted surface point to the light (the light kind's shadow_segment_end), traced
// through the BVH (structures/bvh.wgsl, group 2: the BVH's trace bindings): hard, exact shadows
// with no shadow-map resolution, bias or acne.
#include <layouts>
#include <bindings>
#include <light>
#include <structure>
#include "common/direct_light.wgsl"

// 1 where the segment from x (lifted off its surface as for the indirect shadows: the
// structure's offset) to the light is clear, 0 where a blocker cuts it. A trace cut short by the
// driver's loop limit counts in stats[0] (the host re-records with a message).
fn light_visibility(x: vec3f, n: vec3f, to_light: vec3f) -> f32 {
    let p0 = x + traced.extent.w * n;
    let beyond = length(x - traced.extent.xyz) + traced.beyond.x;
    let t = trace_segment(p0, shadow_segment_end(light, p0, beyond));
    if (!t.complete) {
        atomicAdd(&stats[0], 1u);
    }
    return select(1.0, 0.0, t.blocked);
}
