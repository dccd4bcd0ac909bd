// Far field of the hybrid gather: at each (¼-res) pixel, Σ over all 2·C×C coarse VPLs (two
// orientation groups per cluster, far_vpl_split.wgsl) of their irradiance, each with the flux the near-field kernel does not gather (common/far_field.wgsl).
// The near field is indirect.wgsl's kernel mode, unchanged.
#include <layouts>
#include <bindings>
#include "common/lighting.wgsl"
#include "common/rsm_kernel.wgsl"
#include "common/far_field.wgsl"

override WORKGROUP: u32 = 8;


@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u) {
    if (id.x >= params.size.x || id.y >= params.size.y) {
        return;
    }
    let full = receiver_pixel(id.xy, params.scale.xy, params.size.zw);
    let position = textureLoad(gbuffer_position, full, 0);
    if (position.w == 0.0) {
        textureStore(far_out, vec2i(id.xy), vec4f(0.0));
        return;
    }
    let x = position.xyz;
    let n = textureLoad(gbuffer_normal, full, 0).xyz;
    let k = kernel_anchor(light_view.clip_from_world, params.scale.w, x);
    var irradiance = vec3f(0.0);
    // Loop bounds are override constants (no uniform control flow: lavapipe's per-dispatch
    // pipeline copies), 2·C² ≤ 32,768 iterations (settings: far_vpls ≤ 128).
    for (var i = 0u; i < 2u * FAR_SIZE * FAR_SIZE; i++) {
        let v = coarse_vpl(far_position, far_normal, far_flux_map, fine_flux, fine_normal, i, k);
        if (all(v.phi == vec3f(0.0))) {
            continue;
        }
        irradiance += vpl_irradiance(x, n, v.position, v.normal, v.phi, v.area, params.scale.z);
    }
    textureStore(far_out, vec2i(id.xy), vec4f(irradiance, 1.0));
}
