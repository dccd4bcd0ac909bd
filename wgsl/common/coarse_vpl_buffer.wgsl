// The hybrid gather's coarse VPLs as the far field (far_field.wgsl) and the blocked IL
// (blocked_il.wgsl) gather them (their <coarse_vpls>): from the records far_vpl_split.wgsl writes
// beside the coarse map (CoarseVplRecord, gpu/layouts.py), bound as `coarse_vpls`, an array of
// CoarseVplRecord in their own bind group: a uniform array when the 2C² records fit one
// (C ≤ 16), else storage (passes/far_field.py CoarseVplRecords, records_binding). Every
// invocation reads the same record at the same time: a broadcast from the constant cache (or
// one load per warp) where the map's textures cost five texture loads per VPL and invocation
// (an H100 issues few texture instructions per clock: the far field gathered ~80 G VPL/s there
// against the kernel's ~390). common/coarse_vpl_map.wgsl defines the same from the map's
// textures (lavapipe, C ≥ 32). Needs common/far_field.wgsl.

// Record i whole (the blocked IL's weak-VPL threshold; HAS_B read from it too).
fn coarse_record(i: u32) -> CoarseVplRecord {
    return coarse_vpls[i];
}

// Coarse VPL i of the far field at a receiver with kernel anchor k: where it is, and the flux
// the kernel leaves to it. phi 0 (and nothing else set): nothing to add, for an empty or unlit
// group or one the kernel gathers wholly. The same sums as from the map's texels: the records
// hold their values bit for bit.
fn coarse_vpl(fine_flux: texture_2d<f32>, fine_normal: texture_2d<f32>, i: u32,
              k: KernelAnchor) -> CoarseVpl {
    var v = CoarseVpl(vec3f(0.0), vec3f(0.0), vec3f(0.0), 0.0);
    let f = far_vpl_index(i);
    let coverage = far_coverage(f.cluster, k);
    // FAR_INSIDE: the kernel gathers all of it, nothing to read
    if (coverage != FAR_INSIDE) {
        // the flux first: an empty group (most clusters have no group B) needs nothing else
        let flux_area = vec4f(coarse_vpls[i].flux, coarse_vpls[i].area);
        var phi = flux_area.rgb;  // FAR_OUTSIDE: all of Φ_g
        if (any(phi != vec3f(0.0))) {
            let normal = coarse_vpls[i].normal;
            if (coverage == FAR_BORDER) {
                // the fine texels' group test needs both group normals: the other group's
                // record is FAR_SIZE on (A's partner B) or back (B's partner A)
                let is_b = f.group == 1u;
                let other = coarse_vpls[select(i + FAR_SIZE, i - FAR_SIZE, is_b)].normal;
                let has_b = (coarse_vpls[i].flags & COARSE_VPL_HAS_B) != 0u;
                phi = far_flux_border(fine_flux, fine_normal, f.cluster, f.group,
                                      select(normal, other, is_b), select(other, normal, is_b),
                                      has_b, phi, k);
            }
            if (any(phi != vec3f(0.0))) {
                v.position = coarse_vpls[i].position;
                v.normal = normal;
                v.area = flux_area.w;
                v.phi = phi;
            }
        }
    }
    return v;
}
