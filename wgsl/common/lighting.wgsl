// Shared radiometry: the light sample every light kind returns (wgsl/lights/*.wgsl defines
// sample_light and cone_falloff per kind) and the VPL irradiance kernel (docs/PIPELINE.md).

const PI: f32 = 3.14159265358979;

// Unit vector from the shaded point x towards the light, the inverse-square factor (1 for a
// directional light, whose intensity is already an irradiance) and the cosine to the light's axis.
// `window`: glTF's range cutoff clamp(1 − (d/range)⁴, 0, 1)² (1 without a range, and for a
// directional light), multiplying the light's irradiance, not the geometric 1/r².
struct LightSample {
    to_light: vec3f,
    inv_r2: f32,
    cos_alpha: f32,
    window: f32,
}

// The smooth range cutoff clamp(1 − (d/range)⁴, 0, 1)²: the square of KHR_lights_punctual's
// recommended max(min(1 − (d/range)⁴, 1), 0) (Karis 2013; three.js and Filament square it too), so
// that the light reaches zero at the range with zero slope, not with a kink (the spec allows any
// smooth falloff near the range). At d = 0.8·range it is 0.35 where the spec's is 0.59.
// inv_range 0: no range (exactly 1).
fn range_window(r2: f32, inv_range: f32) -> f32 {
    let q = r2 * inv_range * inv_range;
    let w = clamp(1.0 - q * q, 0.0, 1.0);
    return w * w;
}

// The sample of a light at `position` (w: 1 / range, 0: none) from x, as the positional kinds
// (spot, point) share it: direction, inverse square and range window; cos_alpha (0 here) is the
// kind's own.
fn positional_light_sample(position: vec4f, x: vec3f) -> LightSample {
    var s: LightSample;
    let v = position.xyz - x;
    let r2 = max(dot(v, v), 1e-12);
    s.to_light = v * inverseSqrt(r2);
    s.inv_r2 = 1.0 / r2;
    s.window = range_window(r2, position.w);
    return s;
}

// Irradiance at receiver (x, n) from a VPL of flux phi at (xj, nj) that stands for a patch of
// area `area` (docs/VPL_FORM_FACTOR.md): the patch as a Lambertian disk of radius R, R² = A/π,
// E = Φ/π · max(0, nj·ω) · max(0, −n·ω) / max(d² + R², d_min²), ω = (x − xj)/|x − xj|.
// On the disk's axis this is exact; for d ≫ R it is the point form Φ/π·cos·cos/d², and unlike
// the point form it stays finite as d → 0 (no d_min clamp needed: d_min defaults to 0).
fn vpl_irradiance(x: vec3f, n: vec3f, xj: vec3f, nj: vec3f, phi: vec3f, area: f32,
                  d_min2: f32) -> vec3f {
    let v = x - xj;
    let d2 = dot(v, v);
    if (d2 <= 0.0) {
        return vec3f(0.0);  // receiver on the VPL itself: no direction, no transfer
    }
    let w = v * inverseSqrt(d2);
    let geometry = max(0.0, dot(nj, w)) * max(0.0, -dot(n, w)) / max(d2 + area / PI, d_min2);
    return phi * (geometry / PI);
}
