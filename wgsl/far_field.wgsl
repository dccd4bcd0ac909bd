// Far field of the hybrid gather: at each (¼-res) pixel, Σ over all C×C coarse VPLs of their
// irradiance, each with the flux the near-field kernel does not gather (common/far_field.wgsl).
// The near field is indirect.wgsl's kernel mode, unchanged.
#include <layouts>
#include <bindings>
#include "common/lighting.wgsl"
#include "common/rsm_kernel.wgsl"
#include "common/lowres_gather.wgsl"
#include "common/far_field.wgsl"

// Σ over the coarse VPLs at low-res pixel `low`.
fn gathered(low: vec2u, surface: LowresReceiver) -> vec3f {
    let x = surface.position.xyz;
    let n = surface.normal;
    let k = kernel_anchor(light_view.clip_from_world, params.scale.w, x);
    var irradiance = vec3f(0.0);
    // Loop bounds are override constants (no uniform control flow: lavapipe's per-dispatch
    // pipeline copies), C² ≤ 16,384 iterations (settings: far_vpls ≤ 128).
    for (var cy = 0; cy < i32(FAR_SIZE); cy++) {
        for (var cx = 0; cx < i32(FAR_SIZE); cx++) {
            let c = vec2i(cx, cy);
            let xc = textureLoad(far_position, c, 0);
            if (xc.w == 0.0) {
                continue;
            }
            let cluster = textureLoad(far_flux_map, c, 0);  // rgb: Φ_c, w: the cluster's area
            let phi = far_flux(fine_flux, c, cluster.rgb, k);
            if (all(phi == vec3f(0.0))) {
                continue;
            }
            let nc = textureLoad(far_normal, c, 0).xyz;
            irradiance += vpl_irradiance(x, n, xc.xyz, nc, phi, cluster.w, params.scale.z);
        }
    }
    return irradiance;
}

fn store_gathered(low: vec2u, value: vec4f) {
    textureStore(far_out, vec2i(low), value);
}
