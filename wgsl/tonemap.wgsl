// Tonemap: exposure, a filmic operator and sRGB encoding of the linear HDR image for display.
#include <layouts>
#include <bindings>

override WORKGROUP: u32 = 8;



// Narkowicz's fit of ACES. Above SATURATED the fit is past 1 (it tends to 2.51/2.43), so the
// clamp gives 1 whatever x is; without the min, x·x overflowed float32 beyond ~1.8e19 and
// inf/inf = NaN was clamped to black: a 1e15 cd light at +20 EV drew its lit floor black.
const SATURATED: f32 = 1e4;

fn aces(x: vec3f) -> vec3f {
    let y = min(x, vec3f(SATURATED));
    return clamp((y * (2.51 * y + 0.03)) / (y * (2.43 * y + 0.59) + 0.14), vec3f(0.0), vec3f(1.0));
}

// IEC 61966-2-1 sRGB transfer function (the storage format is plain unorm, so we encode here).
fn srgb_encode(c: vec3f) -> vec3f {
    let lo = c * 12.92;
    let hi = 1.055 * pow(c, vec3f(1.0 / 2.4)) - 0.055;
    return select(hi, lo, c <= vec3f(0.0031308));
}

@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u) {
    let size = textureDimensions(display_out);
    if (id.x >= size.x || id.y >= size.y) {
        return;
    }
    let linear = max(textureLoad(hdr, vec2i(id.xy), 0).rgb * params.exposure.x, vec3f(0.0));
    var mapped = clamp(linear, vec3f(0.0), vec3f(1.0));
    if (params.exposure.y == TONEMAP_ACES) {
        mapped = aces(linear);
    } else if (params.exposure.y == TONEMAP_REINHARD) {
        mapped = linear / (1.0 + linear);
        mapped = select(mapped, vec3f(1.0), linear > vec3f(1e30));  // inf / inf: white, not NaN
    }
    textureStore(display_out, vec2i(id.xy), vec4f(srgb_encode(mapped), 1.0));
}
