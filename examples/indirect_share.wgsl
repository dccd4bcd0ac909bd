// The indirect light's share of the frame's radiance, per pixel (examples/add_pass.py):
// luminance(indirect) / luminance(hdr), 0 where the frame is black. `indirect` and `hdr` are
// the composite's outputs; the bindings are generated from the pass's `bindings`.
#include <bindings>

override WORKGROUP: u32 = 8;

// Rec. 709 luminance of linear RGB
const LUMA = vec3f(0.2126, 0.7152, 0.0722);

@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u) {
    let size = textureDimensions(share_out);
    if (id.x >= size.x || id.y >= size.y) {
        return;
    }
    let pixel = vec2i(id.xy);
    let total = dot(textureLoad(hdr, pixel, 0).rgb, LUMA);
    let bounced = dot(textureLoad(indirect, pixel, 0).rgb, LUMA);
    textureStore(share_out, pixel, vec4f(select(0.0, bounced / total, total > 0.0), 0.0, 0.0, 1.0));
}
