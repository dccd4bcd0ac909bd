// Segment visibility against the blocker triangles: through the world-space grid of triangle
// lists (3D DDA, Amanatides & Woo 1987) or, as the reference, against every blocker triangle.
// Triangle test: Möller–Trumbore 1997, both faces. A segment p0 → p1 is blocked by a hit at
// parameter t ∈ (EPS_T, 1 − EPS_T).
//
// The including shader declares these module-scope bindings (any group/binding numbers):
//   grid: GridParams (uniform), positions: array<f32>, indices: array<u32>,
//   grid_head: array<u32>, grid_nodes: array<vec2u>, blocker_ranges: array<vec2u>,
//   grid_vertices: array<vec4f> (3 per triangle, written by the grid build for blockers)
//
// Every loop has a known bound (DDA ≤ 3N steps, list walks ≤ the node capacity, brute force ≤ the
// blocker triangle count, each nested so no single loop exceeds 65,535 iterations), and every
// result says whether each loop reached one of its real exits (`complete`): lavapipe silently
// stops an invocation's loops after 65,535 iterations in total, and the callers must notice.

// Hits this close to an endpoint (as a fraction of the segment) are ignored: the endpoints are
// already lifted off their surfaces along the normals, this only rejects the surface itself when
// the lift is lost to rounding. 1e-4 of a metre-long segment is 0.1 mm.
override EPS_T: f32 = 1e-4;
// Inner loop length of the nested list walk and brute-force loops: below 65,535.
override LIST_CHUNK: u32 = 32768u;

const TRACE_END: u32 = 0xffffffffu;

struct Trace {
    blocked: bool,
    complete: bool,  // false: a loop was cut short (driver iteration limit): result unreliable
    steps: u32,      // DDA cells visited
    visits: u32,     // triangles tested
}

fn trace_vertex(i: u32) -> vec3f {
    return vec3f(positions[3u * i], positions[3u * i + 1u], positions[3u * i + 2u]);
}

// Möller–Trumbore against triangle (v0, v1, v2) for o + t·d, t ∈ (EPS_T, 1 − EPS_T); edges
// inclusive. The grid walk reads the vertices from the build's packed copy (one level of
// indirection less), brute force through the index buffer: the same values either way.
fn hit_indexed(tri: u32, o: vec3f, d: vec3f) -> bool {
    return hit_triangle(trace_vertex(indices[3u * tri]), trace_vertex(indices[3u * tri + 1u]),
                        trace_vertex(indices[3u * tri + 2u]), o, d);
}

fn hit_packed(tri: u32, o: vec3f, d: vec3f) -> bool {
    return hit_triangle(grid_vertices[3u * tri].xyz, grid_vertices[3u * tri + 1u].xyz,
                        grid_vertices[3u * tri + 2u].xyz, o, d);
}

fn hit_triangle(v0: vec3f, v1: vec3f, v2: vec3f, o: vec3f, d: vec3f) -> bool {
    let e1 = v1 - v0;
    let e2 = v2 - v0;
    let p = cross(d, e2);
    let det = dot(e1, p);
    if (det == 0.0) {
        return false;  // segment parallel to the triangle's plane
    }
    let inv = 1.0 / det;
    let s = o - v0;
    let u = dot(s, p) * inv;
    if (u < 0.0 || u > 1.0) {
        return false;
    }
    let q = cross(s, e1);
    let v = dot(d, q) * inv;
    if (v < 0.0 || u + v > 1.0) {
        return false;
    }
    let t = dot(e2, q) * inv;
    return t > EPS_T && t < 1.0 - EPS_T;
}

struct CellWalk {
    hit: bool,
    complete: bool,
    visits: u32,
}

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
            if (node == TRACE_END) {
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
        w.complete = w.hit || node == TRACE_END;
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
    var recent = vec4u(TRACE_END);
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

// Reference: the segment against every blocker triangle.
fn trace_brute(p0: vec3f, p1: vec3f) -> Trace {
    var tr = Trace(false, false, 0u, 0u);
    let d = p1 - p0;
    for (var r = 0u; r < grid.walk.y; r++) {
        let range = blocker_ranges[r];
        let chunks = (range.y + LIST_CHUNK - 1u) / LIST_CHUNK;
        for (var c = 0u; c < chunks; c++) {
            for (var k = 0u; k < LIST_CHUNK; k++) {
                let i = c * LIST_CHUNK + k;
                if (i >= range.y || tr.blocked) {
                    break;
                }
                tr.visits++;
                tr.blocked = hit_indexed(range.x + i, p0, d);
            }
            if (tr.blocked) {
                break;
            }
        }
        if (tr.blocked) {
            break;
        }
    }
    // Complete when it found a hit or tested every blocker triangle (grid.dims.z of them).
    tr.complete = tr.blocked || tr.visits == grid.dims.z;
    return tr;
}
