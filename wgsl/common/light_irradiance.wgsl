// The unshadowed irradiance a light sends to the surface point x with normal n, from its
// `<light>` kind's sample `s` at x: c·I · f(α) · window · max(0, n·l) / r² (docs/PIPELINE.md
// "Radiometry"). Shared by the direct light of one view (common/direct_light.wgsl, which
// multiplies it by its visibility) and the batch of direct-only lights (direct_batch.wgsl), so
// the two cannot disagree.

// .w: 1 where the light reaches x (facing it, inside its cone and range), else 0 (rgb 0 too).
fn light_irradiance(l: LightUniforms, s: LightSample, n: vec3f) -> vec4f {
    let cos_theta = max(dot(n, s.to_light), 0.0);
    let falloff = cone_falloff(l, s.cos_alpha) * s.window;  // s.window: the glTF range
    if (cos_theta > 0.0 && falloff > 0.0) {
        return vec4f(l.radiant.rgb * falloff * cos_theta * s.inv_r2, 1.0);
    }
    return vec4f(0.0);
}
