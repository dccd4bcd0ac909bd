// The hybrid gather's coarse VPLs (common/coarse_vpl_buffer.wgsl says what they are and who reads
// them) from the coarse map's textures far_position, far_normal, far_flux_map instead: what
// lavapipe reads when the 2C² records do not fit a uniform array (C ≥ 32), since its storage
// loads loop over the SIMD lanes one by one where its texel fetches are gathers (passes/
// far_field.py records_binding). The same values as the records (far_vpl_split.wgsl writes both)
// and the far field's reading of them before the records, so the same sums.

// Record i whole from its texels; flags: COARSE_VPL_LIVE only (the blocked IL's weak-VPL
// threshold reads no more).
fn coarse_record(i: u32) -> CoarseVplRecord {
    let t = far_vpl_index(i).texel;
    let xc = textureLoad(far_position, t, 0);
    let phi = textureLoad(far_flux_map, t, 0);  // rgb: Φ_g, w: the group's area
    return CoarseVplRecord(xc.xyz, phi.w, textureLoad(far_normal, t, 0).xyz,
                           select(0u, COARSE_VPL_LIVE, xc.w != 0.0), phi.rgb, 0.0);
}

// coarse_vpl of common/coarse_vpl_buffer.wgsl, from the map's texels.
fn coarse_vpl(fine_flux: texture_2d<f32>, fine_normal: texture_2d<f32>, i: u32,
              k: KernelAnchor) -> CoarseVpl {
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
    let coverage = far_coverage(f.cluster, k);
    if (coverage == FAR_OUTSIDE) {
        v.phi = cluster.rgb;
    } else if (coverage == FAR_BORDER) {
        v.phi = far_flux_border(fine_flux, fine_normal, f.cluster, f.group, na, nb, has_b,
                                cluster.rgb, k);
    }
    return v;
}
