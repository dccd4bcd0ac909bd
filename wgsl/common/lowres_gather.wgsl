// The entry point of the low-resolution gathers: the IL (indirect.wgsl: the kernel, naive4 or
// full gather, the hybrid's near field) and the hybrid's far field (far_field.wgsl). Each
// low-res pixel with a surface gets `gathered(low, surface)`, its irradiance; background pixels
// 0. The including shader defines `fn gathered(low: vec2u, surface: LowresReceiver) -> vec3f`
// and `fn store_gathered(low: vec2u, value: vec4f)` (the write to its output texture), and
// declares what common/lowres_receiver.wgsl needs.
#include "common/lowres_receiver.wgsl"

override WORKGROUP: u32 = 8;

@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u) {
    if (id.x >= params.size.x || id.y >= params.size.y) {
        return;
    }
    let surface = lowres_receiver(id.xy);
    if (surface.position.w == 0.0) {
        // Background: 0 (in every chunk of the full gather too, so it may be stored
        // unconditionally. A store nested in `if (params.rows.w == 1u)` makes lavapipe (Mesa
        // 22.3) leak ~300 KB of host memory per dispatch: see benchmarks/temporal_stability.md.)
        store_gathered(id.xy, vec4f(0.0));
        return;
    }
    store_gathered(id.xy, vec4f(gathered(id.xy, surface), 1.0));
}
