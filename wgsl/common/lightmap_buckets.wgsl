// The light map's depth buckets, as its build (lightmap_build.wgsl) files triangles and its
// trace (structures/lightmap.wgsl) looks segments up: both must agree to the bit. The including
// shader declares `lightmap` (LightmapParams).

// Buckets overlapping the depth range [d_lo, d_hi], padded by buckets.z, clamped to [0, B − 1]
// (depths beyond the bucketed range fall into the end buckets, for triangles and segments
// alike); log-spaced when buckets.w = 1 (spot: d = w > 0 wherever buckets are looked up).
fn lightmap_bucket_range(d_lo: f32, d_hi: f32) -> vec2u {
    let top = f32(lightmap.dims.y) - 1.0;
    var d = vec2f(d_lo, d_hi);
    if (lightmap.buckets.w == 1.0) {
        d = log(max(d, vec2f(1e-30)));
    }
    let a = (d.x - lightmap.buckets.x) * lightmap.buckets.y - lightmap.buckets.z;
    let b = (d.y - lightmap.buckets.x) * lightmap.buckets.y + lightmap.buckets.z;
    return vec2u(clamp(floor(vec2f(a, b)), vec2f(0.0), vec2f(top)));
}
