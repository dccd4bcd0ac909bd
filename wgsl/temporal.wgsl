// Temporal filter: blend the net indirect irradiance (IL − blocked IL) with last frame's,
// reprojected through last frame's camera, where last frame saw the same surface point.
#include <layouts>
#include <bindings>

override WORKGROUP: u32 = 8;

// history: last frame's il.temporal
// history_position: last frame's gbuffer.position

@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u) {
    let size = textureDimensions(temporal_out);
    if (id.x >= size.x || id.y >= size.y) {
        return;
    }
    let pixel = vec2i(id.xy);
    var current = textureLoad(il_irradiance, pixel, 0).rgb;
    if (params.flags.y == 1u) {
        current -= textureLoad(blocked_irradiance, pixel, 0).rgb;
    }
    current = max(current, vec3f(0.0));
    let position = textureLoad(gbuffer_position, pixel, 0);
    var result = current;
    if (params.flags.x == 1u && position.w != 0.0) {
        // Where was this surface point on last frame's screen?
        let clip = params.previous_clip_from_world * vec4f(position.xyz, 1.0);
        let ndc = clip.xy / clip.w;
        let p = vec2i(floor(vec2f(ndc.x * 0.5 + 0.5, 0.5 - ndc.y * 0.5) * vec2f(size)));
        let inside = clip.w > 0.0 && all(p >= vec2i(0)) && all(p < vec2i(size));
        let q = clamp(p, vec2i(0), vec2i(size) - 1);
        let seen = textureLoad(history_position, q, 0);
        // Accept the history only if last frame saw (nearly) the same point there: a moved
        // object, a disocclusion or the screen edge otherwise ghost last frame's light.
        let tolerance = params.weights.y * max(distance(position.xyz, params.eye.xyz), 1e-3);
        let same = seen.w != 0.0 && distance(seen.xyz, position.xyz) <= tolerance;
        let previous = textureLoad(history, q, 0).rgb;
        result = select(current, mix(current, previous, params.weights.x), inside && same);
    }
    textureStore(temporal_out, pixel, vec4f(result, 1.0));
}
