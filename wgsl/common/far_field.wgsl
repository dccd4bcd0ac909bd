// The far field of the hybrid gather (docs/VPL_FORM_FACTOR.md "2. Hybrid gather"):
// coarse VPLs, each one of the (up to) two orientation groups of a cluster of CLUSTER×CLUSTER
// texels of the fine VPL map the smooth kernel gathers from (far_vpl_split.wgsl), weighted so
// that near + far counts every fine texel once. The coarse map is 2·FAR_SIZE × FAR_SIZE: group A
// of cluster c at c, group B at c + (FAR_SIZE, 0). Needs common/rsm_kernel.wgsl (KERNEL_SIZE,
// KernelAnchor, nine_block_weight).

override FAR_SIZE: u32 = 32u;  // C: coarse VPLs per side of the light's view
override CLUSTER: u32 = 2u;    // q: fine VPL-map texels per coarse VPL, per side

// far_group: the group (0: A, 1: B) of a fine texel in its cluster (common/orientation_groups.wgsl)
#include "common/orientation_groups.wgsl"

// The kernel's weight w of fine texel column (row) i of the (K+1)-wide union: the nine-block
// weight inside it, 0 outside.
fn kernel_weight_1d(i: i32, s: f32) -> f32 {
    if (i < 0 || i > i32(KERNEL_SIZE)) {
        return 0.0;
    }
    return nine_block_weight(i, s);
}

// The part of coarse VPL (cluster c, group g)'s flux phi_g that the near field does not gather:
// Φ_g − Σ_{t∈c, t∈g} w(t)·Φ_t per colour channel, so near + far holds every fine texel's flux
// once. na, nb, has_b: the cluster's group normals (far_group). Clusters wholly outside the
// union need no fine texels (all of Φ_g), those wholly inside its interior (w = 1) none either
// (nothing left); only the ~4·K/q clusters its border crosses read their q² fine texels. A
// receiver not in front of the light gets no kernel: all of Φ_g.
fn far_flux(fine_flux: texture_2d<f32>, fine_normal: texture_2d<f32>, c: vec2i, g: u32,
            na: vec3f, nb: vec3f, has_b: bool, phi_g: vec3f, k: KernelAnchor) -> vec3f {
    if (!k.valid) {
        return phi_g;
    }
    let q = i32(CLUSTER);
    let lo = c * q - k.origin;  // the cluster's first fine texel in union coordinates
    let hi = lo + vec2i(q - 1);
    let last = i32(KERNEL_SIZE);
    if (any(hi < vec2i(0)) || any(lo > vec2i(last))) {
        return phi_g;
    }
    if (all(lo >= vec2i(1)) && all(hi <= vec2i(last - 1))) {
        return vec3f(0.0);
    }
    var near = vec3f(0.0);
    for (var y = 0; y < q; y++) {
        let wy = kernel_weight_1d(lo.y + y, k.sub.y);
        for (var x = 0; x < q; x++) {
            let w = kernel_weight_1d(lo.x + x, k.sub.x) * wy;
            let t = c * q + vec2i(x, y);
            if (w == 0.0 || far_group(textureLoad(fine_normal, t, 0).xyz, na, nb, has_b) != g) {
                continue;
            }
            near += w * textureLoad(fine_flux, t, 0).rgb;
        }
    }
    return max(phi_g - near, vec3f(0.0));  // ≥ 0: only rounding could make it negative
}

// Coarse VPL i (0 ≤ i < 2·FAR_SIZE²) of the far field, as (cluster, group) and its texel.
struct FarVpl {
    cluster: vec2i,
    group: u32,
    texel: vec2i,
}

fn far_vpl_index(i: u32) -> FarVpl {
    let width = 2u * FAR_SIZE;
    let texel = vec2i(i32(i % width), i32(i / width));
    let group = u32(texel.x) / FAR_SIZE;
    return FarVpl(vec2i(texel.x - i32(group * FAR_SIZE), texel.y), group, texel);
}

struct CoarseVpl {
    position: vec3f,
    normal: vec3f,
    phi: vec3f,   // the flux the kernel leaves to it (0: nothing to add)
    area: f32,
}

// Coarse VPL i of the far field at a receiver with kernel anchor k: where it is, and the flux
// the kernel leaves to it (far_flux). An empty group has phi 0.
fn coarse_vpl(far_position: texture_2d<f32>, far_normal: texture_2d<f32>,
              far_flux_map: texture_2d<f32>, fine_flux: texture_2d<f32>,
              fine_normal: texture_2d<f32>, i: u32, k: KernelAnchor) -> CoarseVpl {
    var v = CoarseVpl(vec3f(0.0), vec3f(0.0), vec3f(0.0), 0.0);
    let f = far_vpl_index(i);
    let xc = textureLoad(far_position, f.texel, 0);
    if (xc.w == 0.0) {
        return v;
    }
    let b = f.cluster + vec2i(i32(FAR_SIZE), 0);
    let na = textureLoad(far_normal, f.cluster, 0).xyz;
    let nb = textureLoad(far_normal, b, 0).xyz;
    let has_b = textureLoad(far_position, b, 0).w != 0.0;
    let cluster = textureLoad(far_flux_map, f.texel, 0);  // rgb: Φ_g, w: the group's area
    v.position = xc.xyz;
    v.normal = select(na, nb, f.group == 1u);
    v.area = cluster.w;
    v.phi = far_flux(fine_flux, fine_normal, f.cluster, f.group, na, nb, has_b, cluster.rgb, k);
    return v;
}
