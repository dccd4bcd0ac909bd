// Far field of the hybrid gather: at each (¼-res) pixel, Σ over all 2·C×C coarse VPLs (two
// orientation groups per cluster, far_vpl_split.wgsl) of their irradiance, each with the flux
// the near-field kernel does not gather (common/far_field.wgsl). The near field is
// indirect.wgsl's kernel mode, unchanged.
//
// Every pixel visits every coarse VPL, so a workgroup reads them into shared memory TILE at a
// time, one VPL per invocation, and each invocation then weighs the tile from there: 4 texture
// loads per VPL per workgroup instead of per pixel (the per-receiver kernel subtraction still
// reads the fine texels of the ~4·K/q clusters on the kernel's border).
#include <layouts>
#include <bindings>
#include "common/lighting.wgsl"
#include "common/rsm_kernel.wgsl"
#include "common/far_field.wgsl"
#include "common/lowres_receiver.wgsl"

override WORKGROUP: u32 = 8;
// One coarse VPL per invocation of an 8×8 workgroup (FarFieldPass.workgroup = 8)
const TILE: u32 = 64u;

var<workgroup> tile: array<FarCluster, TILE>;

@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u, @builtin(local_invocation_index) lane: u32) {
    // Every invocation takes part in loading the tiles and in the barriers (uniform control
    // flow), also those outside the image or on the background, which then add nothing.
    let inside = id.x < params.size.x && id.y < params.size.y;
    var surface = LowresReceiver(vec4f(0.0), vec3f(0.0));
    if (inside) {
        surface = lowres_receiver(id.xy);
    }
    let has_surface = surface.position.w != 0.0;
    let x = surface.position.xyz;
    let n = surface.normal;
    let k = kernel_anchor(light_view.clip_from_world, params.scale.w, x);
    var irradiance = vec3f(0.0);
    // Loop bounds are override constants (no uniform control flow: lavapipe's per-dispatch
    // pipeline copies), 2·C² ≤ 32,768 iterations in all (settings: far_vpls ≤ 128).
    let total = 2u * FAR_SIZE * FAR_SIZE;
    for (var base = 0u; base < total; base += TILE) {
        if (base + lane < total) {
            tile[lane] = far_cluster(far_position, far_normal, far_flux_map, base + lane);
        }
        workgroupBarrier();
        if (has_surface) {
            for (var j = 0u; j < min(TILE, total - base); j++) {
                let v = weighted_vpl(fine_flux, fine_normal, tile[j], base + j, k);
                if (any(v.phi != vec3f(0.0))) {
                    irradiance += vpl_irradiance(x, n, v.position, v.normal, v.phi, v.area,
                                                 params.scale.z);
                }
            }
        }
        workgroupBarrier();
    }
    if (inside) {
        // background: 0 (as lowres_gather.wgsl stores it)
        textureStore(far_out, vec2i(id.xy), select(vec4f(0.0), vec4f(irradiance, 1.0), has_surface));
    }
}
