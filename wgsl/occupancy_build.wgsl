// Occupancy-grid build (docs/PIPELINE.md "Variants": occupancy-only grid): the world-space N³ grid of
// the triangle-list grid, but one bit per cell (set when any blocker triangle overlaps the cell)
// instead of a list: no node pool, no per-triangle tests in the trace.
//
// Same conservative insertion as grid_build.wgsl (exact triangle/box separating-axis test,
// Akenine-Möller 2001, touching counts; the functions below mirror it line for line), the same
// split of big triangles into one cell row per invocation, and the same GridParams.
//
// Entry points, in this order inside one compute pass:
//   clear       one invocation per 32-cell word: bits = 0; counters reset
//   insert      one invocation per blocker triangle; big triangles are queued
//   prepare_big one invocation: indirect dispatch arguments for insert_big
//   insert_big  one invocation per (queued triangle, row of its cells along x)
#include <layouts>
// build_bindings of passes/structures/<structure>.py; group 1: big_args
#include <bindings>
#include "common/grid_cells.wgsl"
#include "common/structure_build.wgsl"

override WORKGROUP: u32 = 64;
override BIG_CELLS: u32 = 64u;
override CELL_PAD: f32 = 1e-4;


// bit c & 31 of word c >> 5: cell c = (z·N + y)·N + x is occupied
// state: [0] occupied cells, [1] overflow bits, [2] big triangles queued, [3] most cell rows

fn mark_if_overlapping(t: Triangle, c: vec3i) {
    let n = grid.dims.x;
    let i = (u32(c.z) * n + u32(c.y)) * n + u32(c.x);
    let bit = 1u << (i & 31u);
    if ((atomicLoad(&bits[i >> 5u]) & bit) != 0u) {
        return;  // already occupied: no test needed
    }
    let h = 0.5 * grid.cell.xyz;
    let centre = grid.origin.xyz + (vec3f(c) + 0.5) * grid.cell.xyz;
    if (!triangle_overlaps_box(t, centre, h)) {
        return;
    }
    if ((atomicOr(&bits[i >> 5u], bit) & bit) == 0u) {
        atomicAdd(&state[0], 1u);  // this invocation occupied the cell
    }
}

@compute @workgroup_size(WORKGROUP)
fn clear(@builtin(global_invocation_id) id: vec3u, @builtin(num_workgroups) groups: vec3u) {
    let i = linear_index(id, groups);
    let n = grid.dims.x;
    if (i < (n * n * n + 31u) / 32u) {
        atomicStore(&bits[i], 0u);
    }
    if (i == 0u) {
        reset_state();
    }
}

@compute @workgroup_size(WORKGROUP)
fn insert(@builtin(global_invocation_id) id: vec3u, @builtin(num_workgroups) groups: vec3u) {
    let i = linear_index(id, groups);
    if (i >= grid.dims.z) {
        return;
    }
    let tri = blocker_triangle(i);
    let t = load_triangle(tri);
    let r = cell_range(t);
    let n = r.hi - r.lo + 1;
    if (u32(n.x) * u32(n.y) * u32(n.z) > BIG_CELLS) {
        queue_big(tri, u32(n.y) * u32(n.z), grid.walk.z);
        return;
    }
    for (var z = r.lo.z; z <= r.hi.z; z++) {
        for (var y = r.lo.y; y <= r.hi.y; y++) {
            for (var x = r.lo.x; x <= r.hi.x; x++) {
                mark_if_overlapping(t, vec3i(x, y, z));
            }
        }
    }
}

@compute @workgroup_size(1)
fn prepare_big() {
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
    for (var x = r.lo.x; x <= r.hi.x; x++) {
        mark_if_overlapping(t, vec3i(x, y, z));
    }
}
