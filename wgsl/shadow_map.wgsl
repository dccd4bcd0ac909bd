// Shadow map for direct light: depth only, from the light, at its own size (passes/shadow_map.py).
// No fragment stage: the rasteriser's depth (plus its slope-scaled bias) is all that is written,
// so GPUs keep early depth testing and write 4 bytes per texel.
#include <layouts>
#include <bindings>
#include <light>
#include "common/material.wgsl"

@vertex
fn vs_main(v: VertexIn) -> @builtin(position) vec4f {
    return light.clip_from_world * vec4f(v.position, 1.0);
}
