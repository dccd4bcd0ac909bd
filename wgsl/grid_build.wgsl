// Grid build (docs/PIPELINE.md "Indirect shadows: 3D grid of triangle lists"): every frame, insert each
// blocker triangle into the per-cell linked list of every cell of the world-space N³ grid it
// overlaps (exact triangle/box separating-axis test, Akenine-Möller 2001).
//
// Entry points, dispatched in this order inside one compute pass:
//   clear       one invocation per cell: head = LIST_END; counters reset
//   insert      one invocation per blocker triangle: loops over the cells of its bounding box;
//               triangles covering more than BIG_CELLS cells are queued instead
//   prepare_big one invocation: indirect dispatch arguments for insert_big
//   insert_big  one invocation per (queued triangle, row of its cells along x)
// (clear: common/structure_build.wgsl; insert, prepare_big, insert_big:
// common/grid_insert.wgsl, shared with occupancy_build.wgsl)
#include <layouts>
// build_bindings of passes/structures/<structure>.py; group 1: big_args
#include <bindings>
#include "common/grid_cells.wgsl"
#include "common/grid_space.wgsl"
#include "common/structure_build.wgsl"
#include "common/grid_insert.wgsl"

override WORKGROUP: u32 = 64;
// Triangles whose bounding box covers more cells than this go to the row-per-invocation path.
// Each insertion is a chain of two dependent atomics (~1 µs of latency on a GPU), so one thread
// must not insert thousands of nodes: at 4096 a Cornell floor took 14 ms on an H100 in a single
// thread. 64 (4³) keeps every thread's chain short (≤ 64, or ≤ N cells per row), the typical
// 1–8-cell triangle on the one-dispatch path, and lavapipe far below its 65,535-iteration budget.
override BIG_CELLS: u32 = 64u;
// Cell-range padding in cells: the bounding box is widened by this much before flooring so a
// vertex exactly on a cell face also selects the neighbour it touches (the SAT test decides);
// 1e-4 cells is far above f32 rounding of (x − origin)/cell for N ≤ 1024.
override CELL_PAD: f32 = 1e-4;


// blocker_ranges: (first triangle, count)
// nodes: (triangle, next)
// state: [0] node counter (keeps counting past the capacity: the host's growth target),
// [1] overflow bits, [2] big triangles queued, [3] most cell rows of a queued triangle
// packed: the blocker triangles' vertices, 3 per triangle (by global triangle index), for the trace.
// big_args: indirect dispatch arguments of insert_big (x, y, z): a group of its own, bound only for
// prepare_big, because a dispatch may not read a buffer as INDIRECT while it is bound as storage.

// Test cell c and, on overlap, push triangle `tri` onto its list.
fn add_to_cell(t: Triangle, tri: u32, c: vec3i) {
    let h = 0.5 * grid.cell.xyz;
    let centre = grid.origin.xyz + (vec3f(c) + 0.5) * grid.cell.xyz;
    if (!triangle_overlaps_box(t, centre, h)) {
        return;
    }
    let i = atomicAdd(&state[0], 1u);
    if (i < grid.dims.y) {
        nodes[i] = vec2u(tri, atomicExchange(&head[grid_cell_index(c)], i));
    } else {
        atomicOr(&state[1], NODES_FULL);
    }
}

fn clear_item(i: u32) {
    let n = grid.dims.x;
    if (i < n * n * n) {
        atomicStore(&head[i], LIST_END);
    }
}

// The trace tests the triangles' vertices packed by global triangle index.
fn keep_vertices(t: Triangle, tri: u32) {
    packed[3u * tri] = vec4f(t.a, 0.0);
    packed[3u * tri + 1u] = vec4f(t.b, 0.0);
    packed[3u * tri + 2u] = vec4f(t.c, 0.0);
}
