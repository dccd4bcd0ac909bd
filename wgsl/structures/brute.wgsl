// Shadow structure "brute": no structure, every segment against every blocker triangle (the
// reference the others are checked against; passes/structures/brute.py).
#include "common/brute_force.wgsl"

fn trace_segment(p0: vec3f, p1: vec3f) -> Trace {
    return trace_brute(p0, p1);
}
