// Segment "visibility" through the occupancy grid (occupancy_build.wgsl): one bit per cell, no
// triangle tests. The segment walks the grid as trace_grid does (common/grid_space.wgsl's
// 3D DDA) and is blocked when it crosses an occupied cell, except
// the first grid.walk.w cells when it starts inside the grid and the last grid.walk.w cells when
// it ends inside it: the receiver's and the VPL's own surfaces occupy those.
//
// Guarantee (docs/SHADOW_STRUCTURES.md): every cell a blocker triangle overlaps is occupied, so
// if a brute-force hit lies in a cell the walk does not ignore, the segment is blocked (up to
// f32 rounding where the hit lies on a cell face). It over-blocks whenever it crosses an occupied
// cell without hitting a triangle there, and under-blocks only through hits in the ignored
// end cells. Bindings: grid, grid_head (the bits).
#include "common/trace_core.wgsl"
#include "common/grid_space.wgsl"

fn occupied(c: vec3i) -> bool {
    let i = grid_cell_index(c);
    return (grid_head[i >> 5u] & (1u << (i & 31u))) != 0u;
}

fn trace_occupancy(p0: vec3f, p1: vec3f) -> Trace {
    var tr = Trace(false, true, 0u, 0u);
    var walk = grid_walk_start(p0, p1);
    if (!walk.enters) {
        return tr;
    }
    let skip = min(grid.walk.w, 30u);
    // ends inside the grid: their cells are ignored
    let skip_first = select(0u, skip, walk.t_enter <= 0.0);
    let skip_last = select(0u, skip, walk.t_exit >= 1.0);
    // The occupancy of the last skip_last + 1 cells visited (bit 0: the current one): a cell
    // counts only once skip_last cells have followed it, or when the walk leaves the grid.
    var pending = 0u;
    let keep = (2u << skip_last) - 1u;
    var done = false;
    // The loop also ends on `!done`, and the walk's end sets `done` without a break: a loop that
    // ends on `s < uniform` alone makes lavapipe (Mesa 22.3) inline the uniform and compile the
    // pipeline anew at every dispatch, never freeing the old one (~370 KB of host memory per
    // frame with shadows="occupancy"). Same steps and result as the break.
    for (var s = 0u; s < 3u * grid.dims.x && !done; s++) {
        tr.steps++;
        var bit = 0u;
        if (s >= skip_first && occupied(walk.cell)) {
            bit = 1u;
        }
        pending = ((pending << 1u) | bit) & keep;
        if ((pending >> skip_last) != 0u) {
            tr.blocked = true;  // an occupied cell with skip_last cells after it
            done = true;
            break;
        }
        done = !grid_walk_next(&walk);  // the segment ends in this cell, or left the grid
    }
    // The walk ended: if the segment's end lies inside the grid, its last skip_last cells are
    // ignored (pending); otherwise it left the grid and skip_last is 0 (nothing pending).
    tr.complete = done;
    return tr;
}

fn trace_segment(p0: vec3f, p1: vec3f) -> Trace {
    return trace_occupancy(p0, p1);
}
