// Shared radiometry: the glTF spot cone falloff and the VPL irradiance kernel (PIPELINE.md).

const PI: f32 = 3.14159265358979;

// glTF KHR_lights_punctual reference falloff; cos_alpha is the cosine between the light axis and
// the direction from the light to the shaded point. Directional lights have no cone: 1.
fn cone_falloff(light: LightUniforms, cos_alpha: f32) -> f32 {
    if (light.position.w == 0.0) {
        return 1.0;
    }
    let scale = light.cone.z;  // 1 / max(1e-3, cos(inner) − cos(outer)), precomputed on the host
    let t = clamp(cos_alpha * scale - light.cone.y * scale, 0.0, 1.0);
    return t * t;
}

// Unit vector from the shaded point x towards the light, and the inverse-square factor
// (1 for a directional light, whose intensity is already an irradiance).
struct LightSample {
    to_light: vec3f,
    inv_r2: f32,
    cos_alpha: f32,
}

fn sample_light(light: LightUniforms, x: vec3f) -> LightSample {
    var s: LightSample;
    if (light.position.w == 0.0) {
        s.to_light = -light.direction.xyz;
        s.inv_r2 = 1.0;
        s.cos_alpha = 1.0;
    } else {
        let v = light.position.xyz - x;
        let r2 = max(dot(v, v), 1e-12);
        s.to_light = v * inverseSqrt(r2);
        s.inv_r2 = 1.0 / r2;
        s.cos_alpha = dot(-s.to_light, light.direction.xyz);
    }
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
