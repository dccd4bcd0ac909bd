// Reference visibility: the segment against every blocker triangle, read through the index
// buffer. The including shader declares grid: GridParams (walk.y: blocker ranges, dims.z:
// blocker triangles), positions: array<f32>, indices: array<u32>, blocker_ranges: array<vec2u>
// (structures/brute.py, BRUTE_BINDINGS).
#include "common/trace_core.wgsl"

fn trace_vertex(i: u32) -> vec3f {
    return vec3f(positions[3u * i], positions[3u * i + 1u], positions[3u * i + 2u]);
}

fn hit_indexed(tri: u32, o: vec3f, d: vec3f) -> bool {
    return hit_triangle(trace_vertex(indices[3u * tri]), trace_vertex(indices[3u * tri + 1u]),
                        trace_vertex(indices[3u * tri + 2u]), o, d);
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
