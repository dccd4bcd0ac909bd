// Debug entry point for the tests: trace a buffer of segments through a built structure (the
// blocked-IL pass's STRUCTURE: 0 grid, 2 light map, 3 occupancy grid, 4 BVH) and against every blocker
// triangle, with the code the blocked-IL pass uses (common/*_trace.wgsl).
#include <layouts>
#include "common/grid_trace.wgsl"
#include "common/lightmap_trace.wgsl"
#include "common/occupancy_trace.wgsl"
#include "common/bvh_trace.wgsl"

override WORKGROUP: u32 = 64;
override STRUCTURE: u32 = 0u;

@group(0) @binding(0) var<uniform> grid: GridParams;
@group(0) @binding(1) var<storage, read> positions: array<f32>;
@group(0) @binding(2) var<storage, read> indices: array<u32>;
@group(0) @binding(3) var<storage, read> grid_head: array<u32>;
@group(0) @binding(4) var<storage, read> grid_nodes: array<vec2u>;
@group(0) @binding(5) var<storage, read> blocker_ranges: array<vec2u>;
@group(0) @binding(6) var<storage, read> segments: array<vec4f>;  // p0, p1 per segment (xyz)
// per segment: structure (bit 0 blocked, bit 1 complete), brute force (same bits), DDA steps,
// triangles tested by the structure's walk
@group(0) @binding(7) var<storage, read_write> results: array<vec4u>;
@group(0) @binding(8) var<storage, read> grid_vertices: array<vec4f>;
@group(0) @binding(9) var<uniform> lightmap: LightmapParams;  // the light map's; zeros otherwise

fn bits(t: Trace) -> u32 {
    return u32(t.blocked) | (u32(t.complete) << 1u);
}

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u, @builtin(num_workgroups) groups: vec3u) {
    let i = id.x + id.y * groups.x * WORKGROUP;
    if (i >= arrayLength(&results)) {
        return;
    }
    let p0 = segments[2u * i].xyz;
    let p1 = segments[2u * i + 1u].xyz;
    var s: Trace;
    if (STRUCTURE == 4u) {
        s = trace_bvh(p0, p1);
    } else if (STRUCTURE == 3u) {
        s = trace_occupancy(p0, p1);
    } else if (STRUCTURE == 2u) {
        s = trace_lightmap(p0, p1);
    } else {
        s = trace_grid(p0, p1);
    }
    let b = trace_brute(p0, p1);
    results[i] = vec4u(bits(s), bits(b), s.steps, s.visits);
}
