// Tonemap: exposure, a filmic operator and sRGB encoding of the linear HDR image for display.
#include <layouts>
#include <bindings>

override WORKGROUP: u32 = 8;



fn aces(x: vec3f) -> vec3f {
    return clamp((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), vec3f(0.0), vec3f(1.0));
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
    }
    textureStore(display_out, vec2i(id.xy), vec4f(srgb_encode(mapped), 1.0));
}
