// The entry point of the full-resolution passes that filter a low-res buffer with the bilateral
// weights of common/bilateral.wgsl: the IL upsampler (upsample.wgsl), the hybrid gather's
// far-field upsample-and-add (far_upsample.wgsl) and the blocked-IL blur (blocked_blur.wgsl).
// Each pixel with a surface gets `filtered(pixel, n, depth)` (n: its normal, depth: its distance
// to the camera), each background pixel 0. The including shader defines
// `fn filtered(pixel: vec2i, n: vec3f, depth: f32) -> vec3f` and
// `fn store_filtered(pixel: vec2i, value: vec4f)` (the write to its output texture).

override WORKGROUP: u32 = 8;

@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u) {
    let size = params.size.zw;
    if (id.x >= size.x || id.y >= size.y) {
        return;
    }
    let pixel = vec2i(id.xy);
    let position = textureLoad(gbuffer_position, pixel, 0);
    if (position.w == 0.0) {
        store_filtered(pixel, vec4f(0.0));
        return;
    }
    let n = textureLoad(gbuffer_normal, pixel, 0).xyz;
    let depth = distance(position.xyz, camera.eye.xyz);
    store_filtered(pixel, vec4f(filtered(pixel, n, depth), 1.0));
}
