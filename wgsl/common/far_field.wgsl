// The far field of the hybrid gather (docs/VPL_FORM_FACTOR.md "2. Hybrid gather"):
// coarse VPLs, each a cluster of CLUSTER×CLUSTER texels of the fine VPL map the smooth kernel
// gathers from, weighted so that near + far counts every fine texel once. Needs
// common/rsm_kernel.wgsl (KERNEL_SIZE, KernelAnchor, nine_block_weight).

override FAR_SIZE: u32 = 32u;  // C: coarse VPLs per side of the light's view
override CLUSTER: u32 = 2u;    // q: fine VPL-map texels per coarse VPL, per side

// The kernel's weight w of fine texel column (row) i of the (K+1)-wide union: the nine-block
// weight inside it, 0 outside.
fn kernel_weight_1d(i: i32, s: f32) -> f32 {
    if (i < 0 || i > i32(KERNEL_SIZE)) {
        return 0.0;
    }
    return nine_block_weight(i, s);
}

// The part of cluster c's flux phi_c that the near field does not gather:
// Φ_c·(1 − w̄_c) = Φ_c − Σ_{t∈c} w(t)·Φ_t, per colour channel (w̄_c is the flux-weighted mean
// of w over the cluster's fine texels), so near + far holds every fine texel's flux once.
// Clusters wholly outside the union need no fine texels (all of Φ_c), those wholly inside its
// interior (w = 1) none either (nothing left); only the ~4·K/q clusters its border crosses read
// their q² fine texels. A receiver not in front of the light gets no kernel: all of Φ_c.
fn far_flux(fine_flux: texture_2d<f32>, c: vec2i, phi_c: vec3f, k: KernelAnchor) -> vec3f {
    if (!k.valid) {
        return phi_c;
    }
    let q = i32(CLUSTER);
    let lo = c * q - k.origin;  // the cluster's first fine texel in union coordinates
    let hi = lo + vec2i(q - 1);
    let last = i32(KERNEL_SIZE);
    if (any(hi < vec2i(0)) || any(lo > vec2i(last))) {
        return phi_c;
    }
    if (all(lo >= vec2i(1)) && all(hi <= vec2i(last - 1))) {
        return vec3f(0.0);
    }
    var near = vec3f(0.0);
    for (var y = 0; y < q; y++) {
        let wy = kernel_weight_1d(lo.y + y, k.sub.y);
        for (var x = 0; x < q; x++) {
            let w = kernel_weight_1d(lo.x + x, k.sub.x) * wy;
            near += w * textureLoad(fine_flux, c * q + vec2i(x, y), 0).rgb;
        }
    }
    return max(phi_c - near, vec3f(0.0));  // ≥ 0: only rounding could make it negative
}
