// The packed G-buffer texel (rgba32uint), written by gbuffer.wgsl, read by gbuffer_unpack.wgsl:
//   x  distance from the eye to the surface along the pixel's ray (f32 bits): the position is
//      eye + distance·ray, as exact as the f32 position itself (no depth-buffer nonlinearity)
//   y  unit normal, octahedral (Cigolle et al. 2014), 2 × 16-bit snorm: ≤ 1e-4 rad of error
//      (6.1e-5 measured over 4,000 random normals, tests/test_gbuffer_packing.py),
//      axis-aligned normals exact
//   z  albedo r, g as 16-bit unorm (within one step, 1.5e-5: drivers round ties either way)
//   w  albedo b as 16-bit unorm, and in the high half the emissive code: EMISSIVE_NONE (0xffff)
//      for a surface that does not emit, else 1 + its material index, which the composite looks
//      up in the materials' emission table (never 0: "a surface was drawn"; the G-buffer pass
//      does not clear its target and reads the depth buffer for that; tests use the flag).
//      The emission thus costs no raster bytes: a wider target would cost the H100 ~0.05 ms per
//      byte per pixel at 1.3 MP (an emissive texture adds one rgba8 target: gbuffer.wgsl).

fn octahedral_encode(n: vec3f) -> vec2f {
    let p = n.xy / (abs(n.x) + abs(n.y) + abs(n.z));
    if (n.z >= 0.0) {
        return p;
    }
    return (1.0 - abs(p.yx)) * select(vec2f(-1.0), vec2f(1.0), p >= vec2f(0.0));
}

fn octahedral_decode(e: vec2f) -> vec3f {
    var n = vec3f(e, 1.0 - abs(e.x) - abs(e.y));
    let fold = max(-n.z, 0.0);
    n.x += select(fold, -fold, n.x >= 0.0);
    n.y += select(fold, -fold, n.y >= 0.0);
    return normalize(n);
}

fn pack_gbuffer(ray_distance: f32, normal: vec3f, albedo: vec3f, emissive_code: u32) -> vec4u {
    return vec4u(bitcast<u32>(ray_distance), pack2x16snorm(octahedral_encode(normal)),
                 pack2x16unorm(albedo.rg),
                 (pack2x16unorm(vec2f(albedo.b, 0.0)) & 0xffffu) | (emissive_code << 16u));
}

// EMISSIVE_NONE, or 1 + the index of the emitting material
fn gbuffer_emissive_code(texel: vec4u) -> u32 {
    return texel.w >> 16u;
}

fn gbuffer_drawn(texel: vec4u) -> bool {
    return (texel.w >> 16u) != 0u;
}

fn gbuffer_ray_distance(texel: vec4u) -> f32 {
    return bitcast<f32>(texel.x);
}

fn gbuffer_normal(texel: vec4u) -> vec3f {
    return octahedral_decode(unpack2x16snorm(texel.y));
}

fn gbuffer_albedo(texel: vec4u) -> vec3f {
    return vec3f(unpack2x16unorm(texel.z), unpack2x16unorm(texel.w).x);
}
