// The second bounce's gather: at each ¼-res pixel, Σ over the 2·GRID² secondary VPLs
// (bounce2_vpls.wgsl) of their irradiance, with the VPL disk form factor of every other gather
// (common/lighting.wgsl vpl_irradiance, docs/VPL_FORM_FACTOR.md) and the low-res entry point
// of the IL and far-field gathers (common/lowres_gather.wgsl). No visibility: the second
// bounce is not shadowed (docs/PIPELINE.md "A second bounce" measures what that costs).
#include <layouts>
#include <bindings>
#include "common/lighting.wgsl"
#include "common/rsm_kernel.wgsl"
#include "common/lowres_gather.wgsl"

override GRID: u32 = 32u;  // G: screen tiles per side (2 VPLs each)

fn gathered(low: vec2u, surface: LowresReceiver) -> vec3f {
    let x = surface.position.xyz;
    let n = surface.normal;
    var irradiance = vec3f(0.0);
    let width = 2u * GRID;
    // bounded by an override constant, 2·G² ≤ 8192 iterations (settings: bounce2_grid ≤ 64)
    for (var i = 0u; i < width * GRID; i++) {
        let t = vec2i(i32(i % width), i32(i / width));
        let xj = textureLoad(vpl_position, t, 0);
        if (xj.w == 0.0) {
            continue;
        }
        let phi = textureLoad(vpl_flux, t, 0);  // rgb: Φ, w: the tile group's area
        irradiance += vpl_irradiance(x, n, xj.xyz, textureLoad(vpl_normal, t, 0).xyz, phi.rgb,
                                     phi.w, params.scale.z);
    }
    return irradiance;
}

fn store_gathered(low: vec2u, value: vec4f) {
    textureStore(bounce_out, vec2i(low), value);
}
