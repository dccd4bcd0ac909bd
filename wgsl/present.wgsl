// Present: blit the viewer's 8-bit display image onto the canvas (the swap-chain texture).
//
// One fullscreen triangle; each canvas pixel inside `params.rect` fetches its source texel by
// nearest lookup (textureLoad, no sampler), so at equal sizes the canvas gets the image's bytes
// exactly. Pixels outside the rect (letterboxing of square RSM views) get the background colour.
// The image is already sRGB-encoded: the viewer configures a non-sRGB canvas format when it can,
// or uploads the image as rgba8unorm-srgb so that decode and encode cancel.

struct PresentParams {
    rect: vec4f,        // destination rectangle in canvas pixels: x0, y0, width, height
    background: vec4f,  // colour outside the rectangle
}

@group(0) @binding(0) var<uniform> params: PresentParams;
@group(0) @binding(1) var image: texture_2d<f32>;

@vertex
fn vs_main(@builtin(vertex_index) index: u32) -> @builtin(position) vec4f {
    // (0,0), (2,0), (0,2) in uv → a triangle covering the whole clip square
    let uv = vec2f(f32((index << 1u) & 2u), f32(index & 2u));
    return vec4f(uv * 2.0 - 1.0, 0.0, 1.0);
}

@fragment
fn fs_main(@builtin(position) frag: vec4f) -> @location(0) vec4f {
    let local = (frag.xy - params.rect.xy) / params.rect.zw;  // 0..1 inside the rectangle
    if (any(local < vec2f(0.0)) || any(local >= vec2f(1.0))) {
        return params.background;
    }
    let size = vec2f(textureDimensions(image));
    let texel = vec2i(min(floor(local * size), size - 1.0));
    return vec4f(textureLoad(image, texel, 0).rgb, 1.0);
}
