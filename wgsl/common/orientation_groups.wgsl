// The orientation groups of a set of surface samples, shared by the far field's clusters
// (far_vpl_split.wgsl, common/far_field.wgsl) and the second bounce's screen tiles
// (bounce2_vpls.wgsl): group A is within acos(SPLIT_COS) of a seed normal, group B the rest,
// and every sample then goes to the group whose (luminance-weighted) mean normal is nearer.

// The luminance of a flux or irradiance: the weight of the groups' means and of the seeds.
fn luminance(phi: vec3f) -> f32 {
    return dot(phi, vec3f(0.2126, 0.7152, 0.0722));
}

// A group's mean normal from its weighted sum of normals; `fallback` for an empty group.
fn mean_normal(weighted: vec3f, fallback: vec3f) -> vec3f {
    let len = length(weighted);
    return select(fallback, weighted / len, len > 0.0);
}

// The group (0: A, 1: B) of a sample of normal n when the groups have the normals na and nb
// (has_b: B is not empty): the nearer normal, A on a tie. far_vpl_split.wgsl and
// bounce2_vpls.wgsl build the groups with this test and far_flux subtracts the kernel's part
// with it.
fn far_group(n: vec3f, na: vec3f, nb: vec3f, has_b: bool) -> u32 {
    if (!has_b) {
        return 0u;
    }
    return select(1u, 0u, dot(n, na) >= dot(n, nb));
}
