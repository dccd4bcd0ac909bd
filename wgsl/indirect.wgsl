// Indirect light: irradiance at each low-res pixel, gathered from RSM texels acting as VPLs.
#include <layouts>
#include <bindings>
#include "common/lighting.wgsl"
#include "common/rsm_kernel.wgsl"
#include "common/lowres_gather.wgsl"

// The VPLs: the RSM itself, or a merged level of it (vpl_downsample.wgsl); "full" uses the RSM.
// Running sum of the full gather across its chunks (one vec4 per low-res pixel).

// Contribution of VPL-map texel t (zero outside the map or where the light saw no surface).
fn vpl(x: vec3f, n: vec3f, t: vec2i) -> vec3f {
    let r = i32(params.scale.w);
    if (any(t < vec2i(0)) || any(t >= vec2i(r))) {
        return vec3f(0.0);
    }
    let xj = textureLoad(rsm_position, t, 0);
    if (xj.w == 0.0) {
        return vec3f(0.0);
    }
    let nj = textureLoad(rsm_normal, t, 0).xyz;
    let phi = textureLoad(rsm_flux, t, 0);  // rgb: Φ_j, w: the patch's area A_j
    return vpl_irradiance(x, n, xj.xyz, nj, phi.rgb, phi.w, params.scale.z);
}

// The irradiance at low-res pixel `low` (of this chunk's rows and the chunks before, for the
// full gather).
fn gathered(low: vec2u, surface: LowresReceiver) -> vec3f {
    let x = surface.position.xyz;
    let n = surface.normal;
    var irradiance = vec3f(0.0);
    if (IL_MODE == IL_FULL) {
        // Reference: every texel, a band of rows per dispatch. Lavapipe ends an invocation's
        // loops after 65,535 iterations in all, so the host splits the R² texels into chunks of
        // at most FULL_GATHER_CHUNK (passes/indirect.py) and this sum runs across dispatches.
        // Mesa 22.3's lavapipe recompiles (and never frees) a copy of the pipeline at every
        // dispatch for loops and ifs whose conditions depend on uniforms alone (~240 KB of host
        // memory per frame here). `opaque_zero` (0: surface.position.w is 1 for every receiver
        // that gets here) ties the loop bounds to per-invocation data, and the chunk bookkeeping
        // uses select() and unconditional stores instead of uniform ifs; the sums are the same.
        let opaque_zero = i32(min(surface.position.w, 0.0));
        let r = i32(params.scale.w) + opaque_zero;
        let row_end = i32(params.rows.y) + opaque_zero;
        for (var ty = i32(params.rows.x); ty < row_end; ty++) {
            for (var tx = 0; tx < r; tx++) {
                irradiance += vpl(x, n, vec2i(tx, ty));
            }
        }
        let index = low.y * params.size.x + low.x;
        // Earlier chunks' sum (the first chunk starts from 0). Every chunk stores its running
        // sum in partial_sum and in il_out; the last chunk's store is the one that remains.
        irradiance += select(vec3f(0.0), partial_sum[index].rgb, params.rows.z == 0u);
        partial_sum[index] = vec4f(irradiance, 1.0);
    } else {
        let k = kernel_anchor(light_view.clip_from_world, params.scale.w, x);
        if (k.valid) {  // in front of the light, its union on the map (kernel_anchor)
            if (IL_MODE == IL_KERNEL) {
                // Nine-block form: each of the (K+1)² texels once, with separable weights
                // wx·wy where the first/last column (row) weighs (1 − s) / s and inner ones 1.
                for (var j = 0; j <= i32(KERNEL_SIZE); j++) {
                    let wy = nine_block_weight(j, k.sub.y);
                    for (var i = 0; i <= i32(KERNEL_SIZE); i++) {
                        let w = nine_block_weight(i, k.sub.x) * wy;
                        irradiance += w * vpl(x, n, k.origin + vec2i(i, j));
                    }
                }
            } else {
                // naive4: four K×K kernels centred on t0..t3, blended bilinearly (4·K² VPLs).
                for (var c = 0; c < 4; c++) {
                    let corner = vec2i(c & 1, c >> 1u);
                    let w = bilinear_weight(corner, k.sub);
                    var kernel_sum = vec3f(0.0);
                    for (var j = 0; j < i32(KERNEL_SIZE); j++) {
                        for (var i = 0; i < i32(KERNEL_SIZE); i++) {
                            kernel_sum += vpl(x, n, k.origin + corner + vec2i(i, j));
                        }
                    }
                    irradiance += w * kernel_sum;
                }
            }
        }
    }
    return irradiance;
}

fn store_gathered(low: vec2u, value: vec4f) {
    textureStore(il_out, vec2i(low), value);
}
