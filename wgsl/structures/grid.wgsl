// Shadow structure "grid": segment visibility through the world-space grid of triangle lists
// (common/grid_space.wgsl's 3D DDA), built by grid_build.wgsl (passes/structures/grid.py).
// Bindings (GridStructure.trace_bindings): grid: GridParams, grid_head: array<u32>,
// grid_nodes: array<vec2u>, grid_vertices: array<vec4f>.
#include "common/trace_core.wgsl"
#include "common/packed_hit.wgsl"
#include "common/grid_space.wgsl"

// Test the triangles listed in one cell until the first hit. `recent` is a mailbox of the last
// four triangles tested along this segment: a big triangle (a floor, a wall) is listed in every
// cell of its layer, and a segment running along it would otherwise retest it cell after cell.
fn walk_cell(cell: u32, o: vec3f, d: vec3f, recent: ptr<function, vec4u>) -> CellWalk {
    var w = CellWalk(false, false, 0u);
    var node = grid_head[cell];
    // A list never holds more nodes than the pool: grid.walk.x · LIST_CHUNK ≥ capacity.
    // The outer loop ends on `!w.complete` as well, not on the uniform bound alone: a loop that
    // ends on `i < uniform` makes lavapipe (Mesa 22.3) inline that uniform and compile the
    // pipeline anew at every dispatch, never freeing the old one (~430 KB of host memory per
    // frame with shadows="grid"). Same iterations and result as breaking on completion.
    for (var outer = 0u; outer < grid.walk.x && !w.complete; outer++) {
        for (var k = 0u; k < LIST_CHUNK; k++) {
            if (node == LIST_END) {
                break;
            }
            let entry = grid_nodes[node];
            node = entry.y;
            if (any(*recent == vec4u(entry.x))) {
                continue;  // tested already: a miss, or the walk would have ended
            }
            *recent = vec4u(entry.x, (*recent).xyz);
            w.visits++;
            if (hit_packed(entry.x, o, d)) {
                w.hit = true;
                break;
            }
        }
        w.complete = w.hit || node == LIST_END;
    }
    return w;
}

// The segment p0 → p1 through the grid: clip it to the grid box, then step cell by cell.
fn trace_grid(p0: vec3f, p1: vec3f) -> Trace {
    var tr = Trace(false, true, 0u, 0u);
    var walk = grid_walk_start(p0, p1);
    if (!walk.enters) {
        return tr;
    }
    let d = p1 - p0;
    var done = false;
    var recent = vec4u(LIST_END);
    // 3N steps always reach the segment's end or the grid's side (grid_walk_next).
    for (var s = 0u; s < 3u * grid.dims.x; s++) {
        tr.steps++;
        let w = walk_cell(grid_cell_index(walk.cell), p0, d, &recent);
        tr.visits += w.visits;
        if (!w.complete) {
            break;  // cut short: done stays false
        }
        if (w.hit) {
            tr.blocked = true;
            done = true;
            break;
        }
        if (!grid_walk_next(&walk)) {
            done = true;  // the segment ends (or leaves the grid) inside this cell
            break;
        }
    }
    tr.complete = done;
    return tr;
}

fn trace_segment(p0: vec3f, p1: vec3f) -> Trace {
    return trace_grid(p0, p1);
}
