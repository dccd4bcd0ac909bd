// What every shadow structure's trace shares (wgsl/structures/*.wgsl): the Trace result, the
// overrides of the loop bounds, and the Möller–Trumbore segment-triangle test (1997, both faces).
// A segment p0 → p1 is blocked by a hit at parameter t ∈ (EPS_T, 1 − EPS_T). No bindings.
//
// Every loop of a trace has a known bound (DDA ≤ 3N steps, list walks ≤ the node capacity, brute
// force ≤ the blocker triangle count, each nested so no single loop exceeds 65,535 iterations),
// and every result says whether each loop reached one of its real exits (`complete`): lavapipe
// silently stops an invocation's loops after 65,535 iterations in total, and the callers must
// notice.

// Hits this close to an endpoint (as a fraction of the segment) are ignored: the endpoints are
// already lifted off their surfaces along the normals, this only rejects the surface itself when
// the lift is lost to rounding. 1e-4 of a metre-long segment is 0.1 mm.
override EPS_T: f32 = 1e-4;
// Inner loop length of the nested list walk and brute-force loops: below 65,535.
override LIST_CHUNK: u32 = 32768u;


struct Trace {
    blocked: bool,
    complete: bool,  // false: a loop was cut short (driver iteration limit): result unreliable
    steps: u32,      // DDA cells visited
    visits: u32,     // triangles tested
}

// Möller–Trumbore against triangle (v0, v1, v2) for o + t·d, t ∈ (EPS_T, 1 − EPS_T); edges
// inclusive. List walks read the vertices from the build's packed copy (one level of
// indirection less), brute force through the index buffer: the same values either way.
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

