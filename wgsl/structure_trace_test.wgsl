// Debug entry point for the tests: trace a buffer of segments through a built structure (its
// trace, `#include <structure>`, chosen when the pipeline is made) and against every blocker
// triangle, with the code the blocked-IL pass uses (passes/blocked.py, trace_segments).
#include <layouts>
#include <bindings>
#include <structure>
#include "common/brute_force.wgsl"

override WORKGROUP: u32 = 64;

fn bits(t: Trace) -> u32 {
    return u32(t.blocked) | (u32(t.complete) << 1u);
}

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u, @builtin(num_workgroups) groups: vec3u) {
    let i = id.x + id.y * groups.x * WORKGROUP;
    if (i >= arrayLength(&results)) {
        return;
    }
    let p0 = segments[2u * i].xyz;
    let p1 = segments[2u * i + 1u].xyz;
    let s = trace_segment(p0, p1);
    let b = trace_brute(p0, p1);
    results[i] = vec4u(bits(s), bits(b), s.steps, s.visits);
}
