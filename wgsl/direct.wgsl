// Direct light (direct_shadows="map", passes/direct.py): radiance of each G-buffer pixel lit by
// the light (common/direct_light.wgsl), shadowed by PCF over the shadow map.
#include <layouts>
#include <bindings>
#include <light>
#include "common/direct_light.wgsl"

override PCF_RADIUS: i32 = 1;  // (2r+1)² bilinear comparison taps: 3×3 by default
// false: a light over the `max_shadowed_lights` budget, lit without a shadow (its shadow map is
// never rasterised: passes/direct.py UnshadowedDirectPass binds a 1×1 stand-in). An override,
// not a uniform: Mesa 22.3 leaks a pipeline copy per dispatch on uniform-only control flow.
override SHADOWED: bool = true;


// A unit basis of the plane orthogonal to n (Duff et al. 2017, branchless).
fn tangent_basis(n: vec3f) -> mat2x3f {
    let sign = select(-1.0, 1.0, n.z >= 0.0);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    return mat2x3f(vec3f(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
                   vec3f(b, sign + n.y * n.y * a, -n.y));
}

// Fraction of the light that reaches x, filtered over the shadow map (its own size, not the
// RSM's: passes/shadow_map.py). light.shadow = (normal offset in texels, texel side of the map,
// PCF radius, the share of the texture's side the view's map fills); sides and radius in the
// units of light.rsm.z, which the light kind's view_scale turns into metres at x
// (wgsl/lights/).
fn light_visibility(x: vec3f, n: vec3f, to_light: vec3f) -> f32 {
    if (!SHADOWED) {
        return 1.0;  // over the shadow budget: the stand-in shadow map is never read
    }
    // World size of one shadow-map texel at x (it grows with distance for a perspective map).
    let to_world = view_scale(light, x);
    let texel_world = light.shadow.y * to_world;
    // Normal offset: push the lookup point off the surface by about one texel so a surface does
    // not shadow itself.
    let slope = 1.0 - max(dot(n, to_light), 0.0);
    let p = x + n * (texel_world * light.shadow.x * (0.25 + slope));
    // PCF taps on a (2r+1)² grid in the receiver's tangent plane, spanning a radius fixed in
    // world units at x: the penumbra is the same for any map size, and each tap lies on the
    // receiver's own plane, so a sloped receiver needs no more depth bias for wide kernels. A map
    // too coarse for the radius gets 0.35 of a texel instead (lights/kinds.py PCF_REFERENCE_SIZE: the
    // Cornell box's direct light at 1024² is 0.0290 rel. RMSE from the path tracer, 0.0301 with
    // half a texel; fewer metres would alias).
    let radius = max(light.shadow.z, 0.35 * light.shadow.y) * to_world;
    let spacing = radius / f32(max(PCF_RADIUS, 1));
    let tangents = tangent_basis(n);
    var lit = 0.0;
    for (var dy = -PCF_RADIUS; dy <= PCF_RADIUS; dy++) {
        for (var dx = -PCF_RADIUS; dx <= PCF_RADIUS; dx++) {
            let tap = p + tangents * (vec2f(f32(dx), f32(dy)) * spacing);
            let clip = light.clip_from_world * vec4f(tap, 1.0);
            // behind a spot light the cone falloff is 0 anyway; outside the map nothing can
            // cast a shadow: both count as lit here
            let ndc = clip.xyz / max(clip.w, 1e-20);
            let uv = vec2f(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5);
            let outside = clip.w <= 0.0 || any(uv < vec2f(0.0)) || any(uv > vec2f(1.0));
            // the view's map is the top left light.shadow.w of the texture (a cube face: ½)
            let v = textureSampleCompareLevel(shadow_map, shadow_sampler, uv * light.shadow.w,
                                              ndc.z);
            lit += select(v, 1.0, outside);
        }
    }
    let taps = f32((2 * PCF_RADIUS + 1) * (2 * PCF_RADIUS + 1));
    return lit / taps;
}
