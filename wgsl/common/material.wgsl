// Shared material code for the passes that rasterise the scene: G-buffer and RSM. Their group 1
// is gpu_scene.MATERIAL_GROUP: material, base_color_texture (rgba8unorm-srgb: reads linear),
// base_color_sampler, emissive_texture (rgba8unorm-srgb, a 1×1 white one without a texture).

// Linear albedo ρ = baseColorFactor × baseColorTexture (glTF metallic-roughness, diffuse only).
fn material_albedo(uv: vec2f) -> vec3f {
    // Sampled unconditionally (a 1×1 white texture stands in) so the sample stays in uniform
    // control flow, as WGSL requires for implicit-derivative sampling.
    let texel = textureSample(base_color_texture, base_color_sampler, uv).rgb;
    return material.base_color.rgb * select(vec3f(1.0), texel, material.flags.x == 1u);
}

// The emissive texture's linear texel (glTF emissiveTexture, the base colour texture's UVs and
// sampler): the composite multiplies it by the material's emissive × strength.
fn material_emissive_texel(uv: vec2f) -> vec3f {
    return textureSample(emissive_texture, base_color_sampler, uv).rgb;
}

struct VertexIn {
    @location(0) position: vec3f,   // world space: transforms are applied on upload
    @location(1) normal: vec3f,
    @location(2) uv: vec2f,
}

struct Varyings {
    @builtin(position) clip: vec4f,
    @location(0) world: vec3f,
    @location(1) normal: vec3f,
    @location(2) uv: vec2f,
}

fn make_varyings(v: VertexIn, clip_from_world: mat4x4f) -> Varyings {
    var out: Varyings;
    out.clip = clip_from_world * vec4f(v.position, 1.0);
    out.world = v.position;
    out.normal = v.normal;
    out.uv = v.uv;
    return out;
}

// Double-sided surfaces are seen from both sides; their normal faces the viewer (glTF 3.9.2).
fn facing_normal(n: vec3f, front_facing: bool) -> vec3f {
    let unit = normalize(n);
    return select(-unit, unit, front_facing);
}
