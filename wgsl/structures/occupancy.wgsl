// Segment "visibility" through the occupancy grid (occupancy_build.wgsl): one bit per cell, no
// triangle tests. The segment walks the grid as in trace_grid (3D DDA, Amanatides & Woo; the
// code mirrors structures/grid.wgsl) and is blocked when it crosses an occupied cell, except
// the first grid.walk.w cells when it starts inside the grid and the last grid.walk.w cells when
// it ends inside it: the receiver's and the VPL's own surfaces occupy those.
//
// Guarantee (docs/SHADOW_STRUCTURES.md): every cell a blocker triangle overlaps is occupied, so
// if a brute-force hit lies in a cell the walk does not ignore, the segment is blocked (up to
// f32 rounding where the hit lies on a cell face). It over-blocks whenever it crosses an occupied
// cell without hitting a triangle there, and under-blocks only through hits in the ignored
// end cells. Bindings: grid, grid_head (the bits).
#include "common/trace_core.wgsl"

fn occupied(c: vec3i) -> bool {
    let n = grid.dims.x;
    let i = (u32(c.z) * n + u32(c.y)) * n + u32(c.x);
    return (grid_head[i >> 5u] & (1u << (i & 31u))) != 0u;
}

fn trace_occupancy(p0: vec3f, p1: vec3f) -> Trace {
    var tr = Trace(false, true, 0u, 0u);
    let n = grid.dims.x;
    let lo = grid.origin.xyz;
    let hi = lo + grid.cell.xyz * f32(n);
    let d = p1 - p0;
    let flat = d == vec3f(0.0);
    if (any(flat & ((p0 < lo) | (p0 > hi)))) {
        return tr;
    }
    let inv = 1.0 / select(d, vec3f(1.0), flat);
    let ta = (lo - p0) * inv;
    let tb = (hi - p0) * inv;
    let near = select(min(ta, tb), vec3f(-1e30), flat);
    let far = select(max(ta, tb), vec3f(1e30), flat);
    let t_enter = max(0.0, max(near.x, max(near.y, near.z)));
    let t_exit = min(1.0, min(far.x, min(far.y, far.z)));
    if (t_enter > t_exit) {
        return tr;
    }
    let skip = min(grid.walk.w, 30u);
    // ends inside the grid: their cells are ignored
    let skip_first = select(0u, skip, t_enter <= 0.0);
    let skip_last = select(0u, skip, t_exit >= 1.0);
    let top = f32(n) - 1.0;
    let entry = p0 + d * t_enter;
    var cell = vec3i(clamp(floor((entry - lo) * grid.inv_cell.xyz), vec3f(0.0), vec3f(top)));
    let step = vec3i(sign(d));
    let boundary = lo + (vec3f(cell) + select(vec3f(0.0), vec3f(1.0), d > vec3f(0.0))) * grid.cell.xyz;
    var t_max = select((boundary - p0) * inv, vec3f(1e30), flat);
    let t_delta = select(grid.cell.xyz * abs(inv), vec3f(1e30), flat);
    // The occupancy of the last skip_last + 1 cells visited (bit 0: the current one): a cell
    // counts only once skip_last cells have followed it, or when the walk leaves the grid.
    var pending = 0u;
    let keep = (2u << skip_last) - 1u;
    var done = false;
    // The loop also ends on `!done`, and leaving the grid sets `done` without a break: a loop that
    // ends on `s < uniform` alone makes lavapipe (Mesa 22.3) inline the uniform and compile the
    // pipeline anew at every dispatch, never freeing the old one (~370 KB of host memory per
    // frame with shadows="occupancy"). Same steps and result as the break.
    for (var s = 0u; s < 3u * n && !done; s++) {
        tr.steps++;
        var bit = 0u;
        if (s >= skip_first && occupied(cell)) {
            bit = 1u;
        }
        pending = ((pending << 1u) | bit) & keep;
        if ((pending >> skip_last) != 0u) {
            tr.blocked = true;  // an occupied cell with skip_last cells after it
            done = true;
            break;
        }
        let m = min(t_max.x, min(t_max.y, t_max.z));
        if (m > t_exit) {
            done = true;
            break;
        }
        var axis = 2;
        if (t_max.x == m) {
            axis = 0;
        } else if (t_max.y == m) {
            axis = 1;
        }
        cell[axis] += step[axis];
        done = cell[axis] < 0 || cell[axis] >= i32(n);  // left the grid (t_max is unused after)
        t_max[axis] += t_delta[axis];
    }
    // The walk ended: if the segment's end lies inside the grid, its last skip_last cells are
    // ignored (pending); otherwise it left the grid and skip_last is 0 (nothing pending).
    tr.complete = done;
    return tr;
}

fn trace_segment(p0: vec3f, p1: vec3f) -> Trace {
    return trace_occupancy(p0, p1);
}
