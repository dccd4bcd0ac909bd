// The Möller–Trumbore test on the packed blocker vertices a list structure's build writes
// (3 vec4f per triangle): one level of indirection less than through the index buffer. The
// including shader declares `grid_vertices: array<vec4f>`.
#include "common/trace_core.wgsl"

fn hit_packed(tri: u32, o: vec3f, d: vec3f) -> bool {
    return hit_triangle(grid_vertices[3u * tri].xyz, grid_vertices[3u * tri + 1u].xyz,
                        grid_vertices[3u * tri + 2u].xyz, o, d);
}

