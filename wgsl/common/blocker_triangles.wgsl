// The blocker triangles, as every structure build reads them (grid_build.wgsl,
// occupancy_build.wgsl, lightmap_build.wgsl, bvh_build.wgsl): one invocation per blocker
// triangle, its vertices from the scene's index and position buffers. The including shader
// declares `positions`, `indices`, `blocker_ranges` (first triangle, count) and the override
// WORKGROUP.

struct Triangle {
    a: vec3f,
    b: vec3f,
    c: vec3f,
}

fn vertex(i: u32) -> vec3f {
    return vec3f(positions[3u * i], positions[3u * i + 1u], positions[3u * i + 2u]);
}

fn load_triangle(t: u32) -> Triangle {
    return Triangle(vertex(indices[3u * t]), vertex(indices[3u * t + 1u]), vertex(indices[3u * t + 2u]));
}

// Linear invocation index of a 1D problem dispatched as a 2D grid of workgroups (beyond 65,535
// workgroups in x the host spreads the dispatch over y).
fn linear_index(id: vec3u, groups: vec3u) -> u32 {
    return id.x + id.y * groups.x * WORKGROUP;
}

// Blocker triangle i of the first `range_count` blocker_ranges (the chosen meshes' triangles; one
// range: all of them); LIST_END past the last. The loop ends on its data as well as its bound: a
// loop whose exit depends on uniforms alone makes lavapipe (Mesa 22.3) inline them into a fresh
// pipeline copy at every dispatch and never free it (~140 KB of host memory per frame in the
// BVH's small morton shader).
fn blocker_triangle(i: u32, range_count: u32) -> u32 {
    var rest = i;
    var tri = LIST_END;
    for (var r = 0u; r < range_count && tri == LIST_END; r++) {
        let range = blocker_ranges[r];
        let inside = rest < range.y;
        tri = select(LIST_END, range.x + rest, inside);
        rest = select(rest - range.y, rest, inside);
    }
    return tri;
}
