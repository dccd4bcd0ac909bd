// Shadow structure "grid": segment visibility through the world-space grid of triangle lists
// (3D DDA, Amanatides & Woo 1987), built by grid_build.wgsl (passes/structures/grid.py).
// Bindings (GridStructure.trace_bindings): grid: GridParams, grid_head: array<u32>,
// grid_nodes: array<vec2u>, grid_vertices: array<vec4f>.
#include "common/trace_core.wgsl"
#include "common/packed_hit.wgsl"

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
    let n = grid.dims.x;
    let lo = grid.origin.xyz;
    let hi = lo + grid.cell.xyz * f32(n);
    let d = p1 - p0;
    let flat = d == vec3f(0.0);
    if (any(flat & ((p0 < lo) | (p0 > hi)))) {
        return tr;  // parallel to a slab and outside it: never enters the box
    }
    let inv = 1.0 / select(d, vec3f(1.0), flat);
    let ta = (lo - p0) * inv;
    let tb = (hi - p0) * inv;
    let near = select(min(ta, tb), vec3f(-1e30), flat);
    let far = select(max(ta, tb), vec3f(1e30), flat);
    let t_enter = max(0.0, max(near.x, max(near.y, near.z)));
    let t_exit = min(1.0, min(far.x, min(far.y, far.z)));
    if (t_enter > t_exit) {
        return tr;  // misses the box
    }
    let top = f32(n) - 1.0;
    let entry = p0 + d * t_enter;
    var cell = vec3i(clamp(floor((entry - lo) * grid.inv_cell.xyz), vec3f(0.0), vec3f(top)));
    let step = vec3i(sign(d));
    let boundary = lo + (vec3f(cell) + select(vec3f(0.0), vec3f(1.0), d > vec3f(0.0))) * grid.cell.xyz;
    var t_max = select((boundary - p0) * inv, vec3f(1e30), flat);
    let t_delta = select(grid.cell.xyz * abs(inv), vec3f(1e30), flat);
    var done = false;
    var recent = vec4u(LIST_END);
    // A segment crosses at most 3N − 2 cells of an N³ grid: 3N steps always reach an exit.
    for (var s = 0u; s < 3u * n; s++) {
        tr.steps++;
        let w = walk_cell((u32(cell.z) * n + u32(cell.y)) * n + u32(cell.x), p0, d, &recent);
        tr.visits += w.visits;
        if (!w.complete) {
            break;  // cut short: done stays false
        }
        if (w.hit) {
            tr.blocked = true;
            done = true;
            break;
        }
        let m = min(t_max.x, min(t_max.y, t_max.z));
        if (m > t_exit) {
            done = true;  // the segment ends (or leaves the box) inside this cell
            break;
        }
        var axis = 2;
        if (t_max.x == m) {
            axis = 0;
        } else if (t_max.y == m) {
            axis = 1;
        }
        cell[axis] += step[axis];
        if (cell[axis] < 0 || cell[axis] >= i32(n)) {
            done = true;
            break;
        }
        t_max[axis] += t_delta[axis];
    }
    tr.complete = done;
    return tr;
}

fn trace_segment(p0: vec3f, p1: vec3f) -> Trace {
    return trace_grid(p0, p1);
}
