// Shadow structure "proxies" (passes/structures/proxies.py): each blocker mesh casts indirect
// shadows through one fitted primitive instead of its triangles: an oriented box or an
// ellipsoid (the `shadow_proxies` setting), approximate. Bindings (ProxyStructure.trace_bindings):
// proxy_prims: array<vec4f>, 4 per primitive: (centre, kind: 0 box, 1 ellipsoid), then the
// three rows of the world → unit-primitive map A (axis_i / semi-axis_i, 0): u = A·(p − centre),
// the primitive is |u|∞ ≤ 1 (box) or |u| ≤ 1 (ellipsoid). The kind is data, not a uniform, so
// no branch depends on uniforms alone (Mesa 22.3 lavapipe leaks a pipeline copy per dispatch
// then).
//
// A segment is blocked when it crosses a primitive that contains neither of its ends: a mesh
// does not shadow points on (or inside the proxy of) itself — proxies lose self-shadowing.
#include "common/trace_core.wgsl"

fn proxy_blocks(i: u32, p0: vec3f, p1: vec3f) -> bool {
    let c = proxy_prims[4u * i];
    let a = mat3x3f(proxy_prims[4u * i + 1u].xyz, proxy_prims[4u * i + 2u].xyz,
                    proxy_prims[4u * i + 3u].xyz);
    // rows of A were loaded as columns: u = transpose(columns)·v = A·v
    let o = (p0 - c.xyz) * a;
    let e = (p1 - c.xyz) * a;
    let d = e - o;
    if (c.w < 0.5) {  // box: both ends outside and the slabs overlap inside (0, 1)
        if (all(abs(o) <= vec3f(1.0)) || all(abs(e) <= vec3f(1.0))) {
            return false;
        }
        let inv = 1.0 / select(d, vec3f(1e-30), d == vec3f(0.0));
        let ta = (vec3f(-1.0) - o) * inv;
        let tb = (vec3f(1.0) - o) * inv;
        let near = min(ta, tb);
        let far = max(ta, tb);
        let t_in = max(max(near.x, near.y), max(near.z, 0.0));
        let t_out = min(min(far.x, far.y), min(far.z, 1.0));
        return t_in <= t_out;
    }
    // ellipsoid: both ends outside the unit sphere and the chord inside (0, 1)
    let cc = dot(o, o) - 1.0;
    if (cc <= 0.0 || dot(e, e) <= 1.0) {
        return false;
    }
    let aa = max(dot(d, d), 1e-30);
    let b = dot(o, d);
    let disc = b * b - aa * cc;
    if (disc < 0.0) {
        return false;
    }
    let t = (-b - sqrt(disc)) / aa;
    return t > 0.0 && t < 1.0;
}

fn trace_segment(p0: vec3f, p1: vec3f) -> Trace {
    var tr = Trace(false, true, 0u, 0u);
    // the loop ends on the data (arrayLength), not on a uniform
    let count = arrayLength(&proxy_prims) / 4u;
    var i = 0u;
    for (; i < count && !tr.blocked; i++) {
        tr.visits++;
        tr.blocked = proxy_blocks(i, p0, p1);
    }
    tr.complete = tr.blocked || i == count;  // a loop cut short by the driver ends early
    return tr;
}
