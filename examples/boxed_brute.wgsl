// Toy shadow structure "boxed-brute" (examples/add_shadow_structure.py): brute force, but each
// blocker mesh's triangles are tested only when the segment passes through the mesh's bounding
// box (a slab test). Exact: a hit lies inside its mesh's box, so the answer is brute force's.
//
// Bindings (BoxedBrutePass.trace_bindings): grid (GridParams: walk.y meshes, origin.w the
// endpoint lift), positions, indices, blocker_ranges (one (first triangle, count) per mesh),
// mesh_boxes (min, max per mesh).
#include "common/brute_force.wgsl"

// The segment p0 + t·d, t ∈ [0, 1], meets the box [lo, hi] (slabs; a flat axis must lie inside).
fn segment_meets_box(p0: vec3f, d: vec3f, lo: vec3f, hi: vec3f) -> bool {
    let flat = d == vec3f(0.0);
    if (any(flat & ((p0 < lo) | (p0 > hi)))) {
        return false;
    }
    let inv = 1.0 / select(d, vec3f(1.0), flat);
    let ta = (lo - p0) * inv;
    let tb = (hi - p0) * inv;
    let near = select(min(ta, tb), vec3f(-1e30), flat);
    let far = select(max(ta, tb), vec3f(1e30), flat);
    return max(0.0, max(near.x, max(near.y, near.z))) <= min(1.0, min(far.x, min(far.y, far.z)));
}

fn trace_segment(p0: vec3f, p1: vec3f) -> Trace {
    var tr = Trace(false, false, 0u, 0u);
    let d = p1 - p0;
    var meshes = 0u;
    for (; meshes < grid.walk.y && !tr.blocked; meshes++) {
        tr.steps++;  // boxes tested
        if (!segment_meets_box(p0, d, mesh_boxes[2u * meshes].xyz, mesh_boxes[2u * meshes + 1u].xyz)) {
            continue;
        }
        let range = blocker_ranges[meshes];
        let chunks = (range.y + LIST_CHUNK - 1u) / LIST_CHUNK;
        for (var c = 0u; c < chunks && !tr.blocked; c++) {
            for (var k = 0u; k < LIST_CHUNK; k++) {
                let i = c * LIST_CHUNK + k;
                if (i >= range.y) {
                    break;
                }
                tr.visits++;
                if (hit_indexed(range.x + i, p0, d)) {
                    tr.blocked = true;
                    break;
                }
            }
        }
    }
    // complete when it found a hit or went through every mesh
    tr.complete = tr.blocked || meshes == grid.walk.y;
    return tr;
}
