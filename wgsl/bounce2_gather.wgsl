// The second bounce's gather: at each ¼-res pixel, Σ over the secondary VPLs (bounce2_vpls.wgsl,
// packed into a dense list by bounce2_compact.wgsl: only the slots that hold a VPL) of their
// irradiance, with the VPL disk form factor of every other gather (common/lighting.wgsl
// vpl_irradiance, docs/VPL_FORM_FACTOR.md) and the low-res entry point of the IL and far-field
// gathers (common/lowres_gather.wgsl). No visibility: the second bounce is not shadowed
// (docs/PIPELINE.md "A second bounce" measures what that costs).
#include <layouts>
#include <bindings>
#include "common/lighting.wgsl"
#include "common/rsm_kernel.wgsl"
#include "common/lowres_gather.wgsl"
#include "common/bounce2_list.wgsl"

override GRID: u32 = 32u;  // G: screen tiles per side (2 VPL slots each)

fn gathered(low: vec2u, surface: LowresReceiver) -> vec3f {
    let x = surface.position.xyz;
    let n = surface.normal;
    var irradiance = vec3f(0.0);
    // the loop's bound is the list's count, read from a storage buffer: data-dependent control
    // flow (a bound from a uniform alone makes Mesa 22.3 copy the pipeline on every dispatch),
    // and ≤ 2·G² ≤ 8192 iterations (bounce2_grid ≤ 64), under lavapipe's 65,535 an invocation
    let count = min(vpl_count[0], 2u * GRID * GRID);
    for (var i = 0u; i < count; i++) {
        let t = bounce2_list_texel(i);
        let phi = textureLoad(list_flux, t, 0);  // rgb: Φ, w: the tile group's area
        irradiance += vpl_irradiance(x, n, textureLoad(list_position, t, 0).xyz,
                                     textureLoad(list_normal, t, 0).xyz, phi.rgb, phi.w,
                                     params.scale.z);
    }
    return irradiance;
}

fn store_gathered(low: vec2u, value: vec4f) {
    textureStore(bounce_out, vec2i(low), value);
}
