// Direct light with traced shadows (direct_shadows="traced", passes/direct_traced.py): the
// radiance of direct.wgsl, but the visibility is one segment per pixel from the lifted surface
// point to the light, traced through the BVH (common/bvh_trace.wgsl): hard, exact shadows with
// no shadow-map resolution, bias or acne. A directional light's segment ends beyond every
// blocker (params.centre_far).
#include <layouts>
#include "common/lighting.wgsl"
#include "common/grid_trace.wgsl"
#include "common/bvh_trace.wgsl"

override WORKGROUP: u32 = 8;

@group(0) @binding(0) var<uniform> light: LightUniforms;
@group(0) @binding(1) var gbuffer_position: texture_2d<f32>;
@group(0) @binding(2) var gbuffer_normal: texture_2d<f32>;
@group(0) @binding(3) var gbuffer_albedo: texture_2d<f32>;
@group(0) @binding(4) var direct_out: texture_storage_2d<rgba32float, write>;
// the BVH's trace bindings, as the blocked-IL pass binds them (grid_trace.wgsl names)
@group(0) @binding(5) var<uniform> grid: GridParams;
@group(0) @binding(6) var<storage, read> positions: array<f32>;
@group(0) @binding(7) var<storage, read> indices: array<u32>;
@group(0) @binding(8) var<storage, read> grid_head: array<u32>;
@group(0) @binding(9) var<storage, read> grid_nodes: array<vec2u>;
@group(0) @binding(10) var<storage, read> blocker_ranges: array<vec2u>;
@group(0) @binding(11) var<storage, read> grid_vertices: array<vec4f>;
// [0] traces whose loops were cut short (driver iteration limit); [1..3] unused
@group(0) @binding(12) var<storage, read_write> stats: array<atomic<u32>, 4>;
// xyz: centre of the blocker box; w: a directional light's segment length beyond the centre
@group(0) @binding(13) var<uniform> centre_far: vec4f;

@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u) {
    let size = textureDimensions(direct_out);
    if (id.x >= size.x || id.y >= size.y) {
        return;
    }
    let pixel = vec2i(id.xy);
    let position = textureLoad(gbuffer_position, pixel, 0);
    if (position.w == 0.0) {
        textureStore(direct_out, pixel, vec4f(0.0));  // background: no surface, no light
        return;
    }
    let x = position.xyz;
    let n = textureLoad(gbuffer_normal, pixel, 0).xyz;
    let albedo = textureLoad(gbuffer_albedo, pixel, 0).rgb;
    let s = sample_light(light, x);
    let cos_theta = max(dot(n, s.to_light), 0.0);
    var radiance = vec3f(0.0);
    let falloff = cone_falloff(light, s.cos_alpha);
    if (cos_theta > 0.0 && falloff > 0.0) {
        // the receiver lifted off its surface as for the indirect shadows (GridParams origin.w)
        let p0 = x + grid.origin.w * n;
        let far = length(x - centre_far.xyz) + centre_far.w;
        let p1 = select(p0 + s.to_light * far, light.position.xyz, light.position.w != 0.0);
        let t = trace_bvh(p0, p1);
        if (!t.complete) {
            atomicAdd(&stats[0], 1u);
        }
        // L = ρ/π · c·I · f(α) · max(0, n·l) / r² · V   (PIPELINE.md "Radiometry")
        let irradiance = light.radiant.rgb * falloff * cos_theta * s.inv_r2;
        radiance = albedo / PI * irradiance * select(1.0, 0.0, t.blocked);
    }
    textureStore(direct_out, pixel, vec4f(radiance, 1.0));
}
