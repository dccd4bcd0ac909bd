// Far field of the hybrid gather: at each (¼-res) pixel, Σ over all 2·C×C coarse VPLs (two
// orientation groups per cluster, far_vpl_split.wgsl) of their irradiance, each with the flux
// the near-field kernel does not gather (common/far_field.wgsl), read from their records
// (common/coarse_vpl_buffer.wgsl: the same record in every invocation at once). The near field is
// indirect.wgsl's kernel mode, unchanged.
#include <layouts>
#include <bindings>
#include "common/lighting.wgsl"
#include "common/rsm_kernel.wgsl"
#include "common/lowres_gather.wgsl"
#include "common/far_field.wgsl"
// the coarse VPLs' records or the map's textures (passes/far_field.py CoarseVplRecords)
#include <coarse_vpls>

// Σ over the coarse VPLs at low-res pixel `low`.
fn gathered(low: vec2u, surface: LowresReceiver) -> vec3f {
    let x = surface.position.xyz;
    let n = surface.normal;
    let k = kernel_anchor(light_view.clip_from_world, params.scale.w, x);
    var irradiance = vec3f(0.0);
    // Loop bounds are override constants (no uniform control flow: lavapipe's per-dispatch
    // pipeline copies), 2·C² ≤ 32,768 iterations (settings: far_vpls ≤ 128).
    for (var i = 0u; i < 2u * FAR_SIZE * FAR_SIZE; i++) {
        let v = coarse_vpl(fine_flux, fine_normal, i, k);
        if (all(v.phi == vec3f(0.0))) {
            continue;
        }
        irradiance += vpl_irradiance(x, n, v.position, v.normal, v.phi, v.area, params.scale.z);
    }
    return irradiance;
}

fn store_gathered(low: vec2u, value: vec4f) {
    textureStore(far_out, vec2i(low), value);
}
