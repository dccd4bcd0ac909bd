// The far field of the hybrid gather (docs/VPL_FORM_FACTOR.md "2. Hybrid gather"):
// coarse VPLs, each one of the (up to) two orientation groups of a cluster of CLUSTER×CLUSTER
// texels of the fine VPL map the smooth kernel gathers from (far_vpl_split.wgsl), weighted so
// that near + far counts every fine texel once. The coarse map is 2·FAR_SIZE × FAR_SIZE: group A
// of cluster c at c, group B at c + (FAR_SIZE, 0). Needs common/rsm_kernel.wgsl (KERNEL_SIZE,
// KernelAnchor, nine_block_weight). The passes that gather the coarse VPLs read them from their
// records (common/coarse_vpl_buffer.wgsl; on lavapipe at C ≥ 32 from the map's textures,
// common/coarse_vpl_map.wgsl).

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

// Where cluster c lies against the kernel's (K+1)² union of a receiver with anchor k, which
// says how much of a coarse VPL's flux Φ_g the near field leaves to the far field:
const FAR_OUTSIDE: u32 = 0u;  // wholly outside the union, or no kernel: all of Φ_g
const FAR_INSIDE: u32 = 1u;   // wholly in its interior (w = 1): nothing
const FAR_BORDER: u32 = 2u;   // its border crosses the cluster: far_flux_border
// Only the ~4·K/q clusters the border crosses need their q² fine texels. A receiver not in
// front of the light gets no kernel.
fn far_coverage(c: vec2i, k: KernelAnchor) -> u32 {
    if (!k.valid) {
        return FAR_OUTSIDE;
    }
    let q = i32(CLUSTER);
    let lo = c * q - k.origin;  // the cluster's first fine texel in union coordinates
    let hi = lo + vec2i(q - 1);
    let last = i32(KERNEL_SIZE);
    if (any(hi < vec2i(0)) || any(lo > vec2i(last))) {
        return FAR_OUTSIDE;
    }
    if (all(lo >= vec2i(1)) && all(hi <= vec2i(last - 1))) {
        return FAR_INSIDE;
    }
    return FAR_BORDER;
}

// The part of coarse VPL (cluster c, group g)'s flux phi_g that the near field does not gather,
// for a cluster the kernel's border crosses (far_coverage): Φ_g − Σ_{t∈c, t∈g} w(t)·Φ_t per
// colour channel, so near + far holds every fine texel's flux once. na, nb, has_b: the
// cluster's group normals (far_group).
fn far_flux_border(fine_flux: texture_2d<f32>, fine_normal: texture_2d<f32>, c: vec2i, g: u32,
                   na: vec3f, nb: vec3f, has_b: bool, phi_g: vec3f, k: KernelAnchor) -> vec3f {
    let q = i32(CLUSTER);
    let lo = c * q - k.origin;
    // only the cluster's texels inside the union (union coordinates 0 … K): the others weigh
    // 0. A K = 15 union over q = 8 clusters (the defaults) crosses up to 3×3 of them, so
    // walking every texel of each took 9·64 steps for the union's 256 texels.
    let first = clamp(-lo, vec2i(0), vec2i(q));
    let end = clamp(vec2i(i32(KERNEL_SIZE) + 1) - lo, vec2i(0), vec2i(q));
    var near = vec3f(0.0);
    for (var y = first.y; y < end.y; y++) {
        let wy = kernel_weight_1d(lo.y + y, k.sub.y);
        for (var x = first.x; x < end.x; x++) {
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
