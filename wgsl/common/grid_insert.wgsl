// The insertion of the grid builds (grid_build.wgsl: triangle lists, occupancy_build.wgsl: one
// bit per cell): each blocker triangle goes into every cell of its bounding box that it overlaps,
// a small triangle in one invocation, a big one (more than BIG_CELLS cells) one row of cells along
// x per invocation through the big-triangle queue (common/structure_build.wgsl). Splitting big
// triangles into rows keeps every invocation's loop work small: lavapipe stops a shader
// invocation's loops after 65,535 iterations in total (all loops together, nesting does not
// help), and on a GPU one thread walking 262,144 cells would serialise the build.
//
// The including shader defines `fn add_to_cell(t: Triangle, tri: u32, c: vec3i)` (test cell c
// against triangle t, number tri, and record an overlap), `fn keep_vertices(t: Triangle,
// tri: u32)` (what its trace needs of the triangle's vertices) and the override BIG_CELLS.

// One invocation per blocker triangle: every cell of its bounding box, or its place in the
// big-triangle queue.
@compute @workgroup_size(WORKGROUP)
fn insert(@builtin(global_invocation_id) id: vec3u, @builtin(num_workgroups) groups: vec3u) {
    let i = linear_index(id, groups);
    if (i >= grid.dims.z) {
        return;
    }
    let tri = blocker_triangle(i, grid.walk.y);
    let t = load_triangle(tri);
    keep_vertices(t, tri);
    let r = cell_range(t);
    let n = r.hi - r.lo + 1;
    if (u32(n.x) * u32(n.y) * u32(n.z) > BIG_CELLS) {
        queue_big(tri, u32(n.y) * u32(n.z), grid.walk.z);
        return;
    }
    // Three nested per-axis loops: at most BIG_CELLS cells in all.
    for (var z = r.lo.z; z <= r.hi.z; z++) {
        for (var y = r.lo.y; y <= r.hi.y; y++) {
            for (var x = r.lo.x; x <= r.hi.x; x++) {
                add_to_cell(t, tri, vec3i(x, y, z));
            }
        }
    }
}

@compute @workgroup_size(1)
fn prepare_big() {
    // one invocation per cell row of the queued triangle with the most rows (≤ N²)
    write_big_args(grid.walk.z);
}

@compute @workgroup_size(WORKGROUP)
fn insert_big(@builtin(global_invocation_id) id: vec3u) {
    let tri = big[id.y];
    let t = load_triangle(tri);
    let r = cell_range(t);
    let n = r.hi - r.lo + 1;
    let row = id.x;
    if (row >= u32(n.y) * u32(n.z)) {
        return;
    }
    let y = r.lo.y + i32(row % u32(n.y));
    let z = r.lo.z + i32(row / u32(n.y));
    for (var x = r.lo.x; x <= r.hi.x; x++) {  // at most N iterations
        add_to_cell(t, tri, vec3i(x, y, z));
    }
}
