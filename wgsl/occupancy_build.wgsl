// Occupancy-grid build (docs/PIPELINE.md "Variants": occupancy-only grid): the world-space N³ grid of
// the triangle-list grid, but one bit per cell (set when any blocker triangle overlaps the cell)
// instead of a list: no node pool, no per-triangle tests in the trace.
//
// Same conservative insertion as grid_build.wgsl (exact triangle/box separating-axis test,
// Akenine-Möller 2001, touching counts), the same split of big triangles into one cell row per
// invocation (common/grid_insert.wgsl, shared with it), and the same GridParams.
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
#include "common/grid_space.wgsl"
#include "common/structure_build.wgsl"
#include "common/grid_insert.wgsl"

override WORKGROUP: u32 = 64;
override BIG_CELLS: u32 = 64u;
override CELL_PAD: f32 = 1e-4;


// bit c & 31 of word c >> 5: cell c = (z·N + y)·N + x is occupied
// state: [0] occupied cells, [1] overflow bits, [2] big triangles queued, [3] most cell rows

// Test cell c and, on overlap, set its bit (triangle `tri` itself is not recorded).
fn add_to_cell(t: Triangle, tri: u32, c: vec3i) {
    let i = grid_cell_index(c);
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

fn clear_item(i: u32) {
    let n = grid.dims.x;
    if (i < (n * n * n + 31u) / 32u) {
        atomicStore(&bits[i], 0u);
    }
}

// Nothing: the occupancy trace tests no triangles, only cells.
fn keep_vertices(t: Triangle, tri: u32) {
}
