// Shared radiometry: the light sample every light kind returns (wgsl/lights/*.wgsl defines
// sample_light and cone_falloff per kind) and the VPL irradiance kernel (docs/PIPELINE.md).

const PI: f32 = 3.14159265358979;

// Unit vector from the shaded point x towards the light, the inverse-square factor (1 for a
// directional light, whose intensity is already an irradiance) and the cosine to the light's axis.
struct LightSample {
    to_light: vec3f,
    inv_r2: f32,
    cos_alpha: f32,
}

// Irradiance at receiver (x, n) from a VPL of flux phi at (xj, nj) (docs/PIPELINE.md "Radiometry"):
// E = Φ/π · max(0, nj·ω) · max(0, −n·ω) / max(d², d_min²), ω = (x − xj)/|x − xj|.
fn vpl_irradiance(x: vec3f, n: vec3f, xj: vec3f, nj: vec3f, phi: vec3f, d_min2: f32) -> vec3f {
    let v = x - xj;
    let d2 = dot(v, v);
    if (d2 <= 0.0) {
        return vec3f(0.0);  // receiver on the VPL itself: no direction, no transfer
    }
    let w = v * inverseSqrt(d2);
    let geometry = max(0.0, dot(nj, w)) * max(0.0, -dot(n, w)) / max(d2, d_min2);
    return phi * (geometry / PI);
}
