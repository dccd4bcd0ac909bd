// The world-space N³ grid of GridParams (`grid`: origin, cell size, N = dims.x), shared by the
// triangle-list grid and the occupancy grid, their builds and their traces: the cells' numbering
// and the walk of a segment through the cells (3D DDA, Amanatides & Woo 1987).

// Cell c's index (z·N + y)·N + x: its list head (grid) or its bit (occupancy).
fn grid_cell_index(c: vec3i) -> u32 {
    let n = grid.dims.x;
    return (u32(c.z) * n + u32(c.y)) * n + u32(c.x);
}

// A segment p0 + t·(p1 − p0), t ∈ [0, 1], walked cell by cell.
struct GridWalk {
    enters: bool,     // false: the segment misses the grid box (nothing below is set)
    t_enter: f32,     // where it enters the box (0: p0 lies inside) …
    t_exit: f32,      // … and leaves it (1: p1 lies inside)
    cell: vec3i,      // the current cell
    step: vec3i,      // ±1 per axis (0 along an axis the segment is parallel to)
    t_max: vec3f,     // t of the next cell boundary per axis
    t_delta: vec3f,   // t between boundaries per axis
}

// Clip the segment to the grid box; on entry, the cell it enters first.
fn grid_walk_start(p0: vec3f, p1: vec3f) -> GridWalk {
    var w: GridWalk;
    w.enters = false;
    let n = grid.dims.x;
    let lo = grid.origin.xyz;
    let hi = lo + grid.cell.xyz * f32(n);
    let d = p1 - p0;
    let flat = d == vec3f(0.0);
    if (any(flat & ((p0 < lo) | (p0 > hi)))) {
        return w;  // parallel to a slab and outside it: never enters the box
    }
    let inv = 1.0 / select(d, vec3f(1.0), flat);
    let ta = (lo - p0) * inv;
    let tb = (hi - p0) * inv;
    let near = select(min(ta, tb), vec3f(-1e30), flat);
    let far = select(max(ta, tb), vec3f(1e30), flat);
    w.t_enter = max(0.0, max(near.x, max(near.y, near.z)));
    w.t_exit = min(1.0, min(far.x, min(far.y, far.z)));
    if (w.t_enter > w.t_exit) {
        return w;  // misses the box
    }
    w.enters = true;
    let top = f32(n) - 1.0;
    let entry = p0 + d * w.t_enter;
    w.cell = vec3i(clamp(floor((entry - lo) * grid.inv_cell.xyz), vec3f(0.0), vec3f(top)));
    w.step = vec3i(sign(d));
    let boundary = lo + (vec3f(w.cell) + select(vec3f(0.0), vec3f(1.0), d > vec3f(0.0))) * grid.cell.xyz;
    w.t_max = select((boundary - p0) * inv, vec3f(1e30), flat);
    w.t_delta = select(grid.cell.xyz * abs(inv), vec3f(1e30), flat);
    return w;
}

// Step to the next cell along the segment; false when there is none: the segment ends (or leaves
// the box) inside the current cell, or the step left the grid. A segment crosses at most 3N − 2
// cells of an N³ grid, so 3N steps always reach false.
fn grid_walk_next(w: ptr<function, GridWalk>) -> bool {
    let m = min((*w).t_max.x, min((*w).t_max.y, (*w).t_max.z));
    if (m > (*w).t_exit) {
        return false;
    }
    var axis = 2;
    if ((*w).t_max.x == m) {
        axis = 0;
    } else if ((*w).t_max.y == m) {
        axis = 1;
    }
    (*w).cell[axis] += (*w).step[axis];
    (*w).t_max[axis] += (*w).t_delta[axis];  // unused once the step left the grid
    return (*w).cell[axis] >= 0 && (*w).cell[axis] < i32(grid.dims.x);
}
