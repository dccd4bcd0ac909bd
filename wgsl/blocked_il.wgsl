// Blocked indirect light: for each low-res pixel, the irradiance of the kernel's VPLs whose segment
// to the receiver is blocked by a triangle (docs/PIPELINE.md "Indirect shadows"). Same receiver, kernel
// anchor and per-VPL weights as the IL pass, so IL − blocked = Σ_j w_j·E_j·V_j exactly when each
// VPL is traced; il="hybrid" traces the kernel's texels as NEAR_GROUP² groups that share one
// segment (settings.py near_shadows), and one in FAR_TRACE_STRIDE of the far field's weak VPLs.
//
// Entry points, in one compute pass:
//   trace    one invocation per (pixel, chunk of VPLs): dispatch z is the chunk. Spreading a
//            pixel's VPLs over several invocations bounds each invocation's loop work (lavapipe
//            stops an invocation's loops after 65,535 iterations in total) and adds parallelism.
//            Writes the chunk's partial sum (rgb, segments traced) to `partial`.
//   resolve  one invocation per pixel: Σ over chunks → blocked_out (rgb, alpha = segments traced).
//
// FUSED_FAR (il="hybrid", the trace at the far field's resolution: passes/far_field.py
// far_field_fused): the loop weighs every coarse VPL of the far field anyway, so it also sums
// them, exactly as far_field.wgsl does, into the second half of `partial`, and resolve writes
// that sum to far_out (il.far_lowres): the far field pass is then not recorded.
#include <layouts>
#include <bindings>
#include "common/lighting.wgsl"
#include "common/rsm_kernel.wgsl"
#include "common/lowres_receiver.wgsl"
#include "common/far_field.wgsl"
// the coarse VPLs' records or the map's textures (passes/far_field.py CoarseVplRecords)
#include <coarse_vpls>
// The shadow structure's trace, chosen when the pipeline is made (passes/structures/): it
// defines trace_segment(p0, p1) -> Trace and its bindings come from the structure's
// trace_bindings (group 2); `blocked.lift.x` is the structure's endpoint lift.
#include <structure>

override WORKGROUP: u32 = 8;
// il="hybrid": one in FAR_TRACE_STRIDE of the far field's weak VPLs is traced (1: all of them);
// a far VPL is weak below FAR_IMPORTANCE × the chunk's mean far contribution (passes/blocked.py)
override FAR_TRACE_STRIDE: u32 = 1u;
override FAR_IMPORTANCE: f32 = 1.0;
// and one in FAR_STRONG_STRIDE of its strong ones (1: all), the untraced ones blocked in the ratio
// of the traced strong ones (else of the traced weak ones): a view with a small share of the
// frame's power under the shared trace budget (lights/trace_budget.py, passes/blocked.py STRONG_SHARE)
override FAR_STRONG_STRIDE: u32 = 1u;
// the kernel's (K+1)² VPLs (passes/blocked.py NEAR_SHADOWS): NEAR_GROUP² texels merged into one
// segment (1: each its own), and one in NEAR_STRIDE of those units traced (1: all)
override NEAR_GROUP: u32 = 1u;
override NEAR_STRIDE: u32 = 1u;
// a merged group is traced texel by texel when its VPLs' bounds span more than NEAR_SPLIT × the
// distance to its centroid (0: never)
override NEAR_SPLIT: f32 = 0.0;
// The first of this trace's own three words of `stats` (most DDA steps, most triangles of one
// segment, invocations cut short): 2 for the lights' trace, 9 for the emissive view's, so that
// each pass checks its own (passes/blocked.py OWN_STATS_WORDS)
override OWN_STATS: u32 = 2u;
override FUSED_FAR: bool = false;
// the thinned units a pixel traces are collected in a bit mask per window of this many
// units and traced after it (trace_pixel)
const DEFER_WINDOW: u32 = 64u;

// luminance: common/orientation_groups.wgsl (through common/far_field.wgsl)

struct Vpl {
    irradiance: vec3f,
    position: vec3f,
    normal: vec3f,
}

// The IL pass's `vpl`, also returning where the VPL is (zero irradiance: no VPL). The VPL map
// (the RSM or a merged level of it, as the IL pass gathers) is params.scale.w texels on a side.
fn load_vpl(x: vec3f, n: vec3f, t: vec2i) -> Vpl {
    var v = Vpl(vec3f(0.0), vec3f(0.0), vec3f(0.0));
    let r = i32(params.scale.w);
    if (any(t < vec2i(0)) || any(t >= vec2i(r))) {
        return v;
    }
    let xj = textureLoad(rsm_position, t, 0);
    if (xj.w == 0.0) {
        return v;
    }
    v.position = xj.xyz;
    v.normal = textureLoad(rsm_normal, t, 0).xyz;
    let phi = textureLoad(rsm_flux, t, 0);  // rgb: Φ_j, w: the patch's area A_j
    v.irradiance = vpl_irradiance(x, n, v.position, v.normal, phi.rgb, phi.w, params.scale.z);
    return v;
}

// Coarse VPL i of the hybrid gather's far field (two orientation groups per cluster), with the
// flux the kernel leaves to it (the far field pass's weighting, common/coarse_vpl_buffer.wgsl). Other
// modes bind a placeholder record and never read it.
fn load_far_vpl(x: vec3f, n: vec3f, i: u32, k: KernelAnchor) -> Vpl {
    var v = Vpl(vec3f(0.0), vec3f(0.0), vec3f(0.0));
    let c = coarse_vpl(rsm_flux, rsm_normal, i, k);
    if (all(c.phi == vec3f(0.0))) {
        return v;
    }
    v.position = c.position;
    v.normal = c.normal;
    v.irradiance = vpl_irradiance(x, n, c.position, c.normal, c.phi, c.area, params.scale.z);
    return v;
}

struct PixelTrace {
    sum: vec3f,        // the blocked VPLs' irradiance
    far: vec3f,        // FUSED_FAR: the far field's irradiance, every coarse VPL of the chunk
    surface: bool,     // the receiver is a surface (not background)
    segments: u32,
    most_steps: u32,
    most_visits: u32,
    steps: vec2u,      // in all, as 64-bit (low, high) words: a chunk of thousands of VPLs
    visits: vec2u,     // against brute force on a million triangles passes 2³²
    complete: bool,
}

// a + b for a 64-bit a = (low, high)
fn add_wide(a: vec2u, b: u32) -> vec2u {
    let low = a.x + b;
    return vec2u(low, a.y + select(0u, 1u, low < b));
}

// A traced segment's far end and the contribution its visibility decides: one VPL, or (near
// field, NEAR_GROUP > 1) a group of the kernel's texels merged into one segment
struct Unit {
    e: vec3f,        // Σ w·E of the unit's VPLs (0: nothing to block)
    end: vec3f,      // the segment's far end, lifted off the VPL's surface
    lo: vec3f,       // the bounds of the contributing VPLs' lifted ends
    hi: vec3f,
    count: u32,      // contributing VPLs
}

// Near unit u of the (K+1)² union (kernel, naive4, hybrid): texel u (NEAR_GROUP 1) or the
// NEAR_GROUP² texels of group u, traced to their contribution-weighted centroid (the texels'
// lifted ends weighted by luminance(w·E)), the group's summed contribution behind it. A group
// with one contributing texel ends exactly at that texel.
fn near_unit(x: vec3f, n: vec3f, k: KernelAnchor, u: u32, row: u32, offset: f32) -> Unit {
    var unit: Unit;
    unit.lo = vec3f(3e38);
    unit.hi = vec3f(-3e38);
    let g = vec2i(i32(u % row), i32(u / row)) * i32(NEAR_GROUP);
    var weighted = vec3f(0.0);
    var total = 0.0;
    for (var t = 0u; t < NEAR_GROUP * NEAR_GROUP; t++) {
        let ij = g + vec2i(i32(t % NEAR_GROUP), i32(t / NEAR_GROUP));
        if (any(ij > vec2i(i32(KERNEL_SIZE)))) {
            continue;  // K + 1 not a multiple of NEAR_GROUP: the last groups are partial
        }
        let vpl = near_vpl(x, n, k, ij);
        let e = vpl.irradiance;
        let end = vpl.position + offset * vpl.normal;
        if (all(e == vec3f(0.0))) {
            continue;
        }
        let l = max(luminance(e), 1e-30);
        unit.e += e;
        unit.end = end;
        unit.lo = min(unit.lo, end);
        unit.hi = max(unit.hi, end);
        weighted += l * end;
        total += l;
        unit.count++;
    }
    if (unit.count > 1u) {
        unit.end = weighted / total;
    }
    return unit;
}

// Texel ij of the union with its nine-block weight in the irradiance (naive4's per-texel
// weights sum to the same)
fn near_vpl(x: vec3f, n: vec3f, k: KernelAnchor, ij: vec2i) -> Vpl {
    var vpl = load_vpl(x, n, k.origin + ij);
    vpl.irradiance *= nine_block_weight(ij.x, k.sub.x) * nine_block_weight(ij.y, k.sub.y);
    return vpl;
}

// Trace receiver → end into r's counters; true when blocked
fn trace_into(r: ptr<function, PixelTrace>, receiver: vec3f, end: vec3f) -> bool {
    (*r).segments++;
    let tr = trace_segment(receiver, end);
    (*r).most_steps = max((*r).most_steps, tr.steps);
    (*r).most_visits = max((*r).most_visits, tr.visits);
    (*r).steps = add_wide((*r).steps, tr.steps);
    (*r).visits = add_wide((*r).visits, tr.visits);
    (*r).complete = (*r).complete && tr.complete;
    return tr.blocked;
}

// A group too spread out to merge (NEAR_SPLIT, NEAR_GROUP 2): each contributing texel of near
// unit u its own segment; the blocked ones' contribution. The texels are loaded again (as
// near_unit loads them: the same values, bit for bit) rather than kept in the Unit: four ends
// and contributions (24 floats) were live through every unit of the walk, near or far, for the
// few groups that split. Lavapipe (cornell 320×256, hybrid + grid) cannot tell the two apart
// (frame medians 1223 and 1222 ms at load 3); a GPU's trace keeps 24 fewer live registers.
fn trace_group_texels(r: ptr<function, PixelTrace>, x: vec3f, n: vec3f, k: KernelAnchor, u: u32,
                      row: u32, offset: f32, receiver: vec3f) -> vec3f {
    let g = vec2i(i32(u % row), i32(u / row)) * i32(NEAR_GROUP);
    var blocked_part = vec3f(0.0);
    for (var t = 0u; t < NEAR_GROUP * NEAR_GROUP; t++) {
        let ij = g + vec2i(i32(t % NEAR_GROUP), i32(t / NEAR_GROUP));
        if (any(ij > vec2i(i32(KERNEL_SIZE)))) {
            continue;  // outside the union: a partial group
        }
        let vpl = near_vpl(x, n, k, ij);
        let e = vpl.irradiance;
        if (all(e == vec3f(0.0))) {
            continue;  // no contribution
        }
        if (trace_into(r, receiver, vpl.position + offset * vpl.normal)) {
            blocked_part += e;
        }
    }
    return blocked_part;
}

// Unit v of a pixel's VPLs: near-field unit v (the (K+1)² union's texels or groups), the full
// gather's texel v, or (hybrid, v ≥ near_units) coarse VPL v − near_units of the far field,
// weighted inside load_far_vpl
fn unit_at(x: vec3f, n: vec3f, k: KernelAnchor, v: u32, near_units: u32, offset: f32) -> Unit {
    var unit: Unit;
    // (the far field's branch first: with the full gather's first, lavapipe (Mesa 22.3,
    // LLVM 15) crashed running the hybrid's pipeline)
    if (IL_MODE == IL_HYBRID && v >= near_units) {
        let vpl = load_far_vpl(x, n, v - near_units, k);
        unit.e = vpl.irradiance;
        unit.end = vpl.position + offset * vpl.normal;
        unit.count = 1u;
    } else if (IL_MODE == IL_FULL) {
        // full: every texel of the RSM, weighing 1
        let vpl = load_vpl(x, n, vec2i(i32(v % blocked.vpls.w), i32(v / blocked.vpls.w)));
        unit.e = vpl.irradiance;
        unit.end = vpl.position + offset * vpl.normal;
        unit.count = 1u;
    } else {
        unit = near_unit(x, n, k, v, blocked.vpls.w, offset);
    }
    return unit;
}

// Trace a unit from the receiver: the part of its contribution that is blocked. A merged group
// whose VPLs spread over more than NEAR_SPLIT × its distance (across a depth step of the
// light's view, where the centroid floats off every surface) is traced texel by texel.
fn trace_unit(r: ptr<function, PixelTrace>, unit: Unit, receiver: vec3f, x: vec3f, n: vec3f,
              k: KernelAnchor, v: u32, offset: f32) -> vec3f {
    let split = NEAR_SPLIT > 0.0 && unit.count > 1u
                && length(unit.hi - unit.lo) > NEAR_SPLIT * length(unit.end - receiver);
    if (split) {
        return trace_group_texels(r, x, n, k, v, blocked.vpls.w, offset, receiver);
    }
    return select(vec3f(0.0), unit.e, trace_into(r, receiver, unit.end));
}

// One pixel's chunk of VPLs (the body of `trace`).
fn trace_pixel(id: vec3u) -> PixelTrace {
    var r = PixelTrace(vec3f(0.0), vec3f(0.0), false, 0u, 0u, 0u, vec2u(0u), vec2u(0u), true);
    let surface = lowres_receiver(id.xy);
    if (surface.position.w == 0.0) {
        return r;  // background
    }
    r.surface = true;
    let x = surface.position.xyz;
    let n = surface.normal;
    let k = kernel_anchor(light_view.clip_from_world, params.scale.w, x);
    let offset = blocked.lift.x;
    let receiver = x + offset * n;  // lifted off its own surface
    let first = id.z * blocked.vpls.y;
    let last = min(first + blocked.vpls.y, blocked.vpls.x);
    var v = first;
    // the near field's units: the (K+1)² union's texels, or their NEAR_GROUP² groups
    // (blocked.vpls.w units a row); il="full": none (every VPL is one of the RSM's texels)
    let groups = (KERNEL_SIZE + NEAR_GROUP) / NEAR_GROUP;
    let near_units = select(groups * groups, 0u, IL_MODE == IL_FULL);
    // A receiver without a kernel (kernel_anchor: outside the light's view, or its union
    // wholly off the map, as most of a point light's cube faces' receivers) skips its near
    // units at once
    if (IL_MODE != IL_FULL && !k.valid) {
        v = max(v, min(near_units, last));
    }
    // hybrid: the far field's weak VPLs (below FAR_IMPORTANCE × the chunk's mean far
    // contribution) are traced one in FAR_TRACE_STRIDE, interleaved over the coarse map and
    // the pixels; the untraced ones are taken as blocked in the ratio of the traced weak ones
    var far_mean = 0.0;
    let thin_far = IL_MODE == IL_HYBRID && FAR_TRACE_STRIDE > 1u && last > near_units;
    if (thin_far) {
        var total = 0.0;
        var count = 0.0;
        // with each group's whole flux: its record alone, none of the fine texels that
        // far_flux_border reads where the kernel's border crosses a cluster (a threshold needs
        // no more)
        for (var u = max(first, near_units); u < last; u++) {
            let c = coarse_record(u - near_units);
            if ((c.flags & COARSE_VPL_LIVE) == 0u) {
                continue;
            }
            let l = luminance(vpl_irradiance(x, n, c.position, c.normal, c.flux, c.area,
                                             params.scale.z));
            if (l > 0.0) {
                total += l;
                count += 1.0;
            }
        }
        far_mean = total / max(count, 1.0);
    }
    let parity = (id.x + id.y) % FAR_TRACE_STRIDE;
    let near_parity = (id.x + id.y) % NEAR_STRIDE;
    // the thinned units' contributions: traced, of those blocked, untraced (far, near)
    var weak_traced = vec3f(0.0);
    var weak_blocked = vec3f(0.0);
    var weak_skipped = vec3f(0.0);
    var strong_traced = vec3f(0.0);
    var strong_blocked = vec3f(0.0);
    var strong_skipped = vec3f(0.0);
    // the strong ones interleave on other diagonals than the weak ones (c.x + 2c.y)
    let strong_parity = (id.x + 2u * id.y) % FAR_STRONG_STRIDE;
    var near_traced = vec3f(0.0);
    var near_blocked = vec3f(0.0);
    var near_skipped = vec3f(0.0);
    // The thinned units this pixel traces (one in FAR_TRACE_STRIDE / NEAR_STRIDE) are traced
    // after each window of DEFER_WINDOW units, from a bit mask, rather than where the walk
    // meets them: neighbouring pixels trace different ones (parity), so in the walk a SIMD
    // group would stop at every unit that any of its lanes traces, and pay the full stride-1
    // cost (the H100, rev 2bc4562: far_shadow_stride 4 halved the far segments and none of the
    // frame time). From the masks every lane traces its own next unit at each step, so the
    // group's steps are the most one lane traces. Same units, same sums, in the same order
    // within each of the thinned sums.
    for (var window = v; window < last; window += DEFER_WINDOW) {
        let window_end = min(window + DEFER_WINDOW, last);
        var deferred = array<u32, 2>(0u, 0u);
        // which deferred units are strong far ones, kept rather than classified again below
        // (a second luminance test might round otherwise and move a unit between the ratios)
        var deferred_strong = array<u32, 2>(0u, 0u);
        for (v = window; v < window_end; v++) {
            let far = IL_MODE == IL_HYBRID && v >= near_units;
            let unit = unit_at(x, n, k, v, near_units, offset);
            let e = unit.e;
            if (far) {
                r.far += e;  // FUSED_FAR: far_field.wgsl's sum
            }
            if (all(e == vec3f(0.0))) {
                continue;  // no contribution: nothing to block
            }
            // hybrid's far field: a weak VPL of a thinned far field
            let weak = far && thin_far && luminance(e) < FAR_IMPORTANCE * far_mean;
            // near field, NEAR_STRIDE > 1: one of the thinned units
            let thin = IL_MODE != IL_FULL && NEAR_STRIDE > 1u && v < near_units;
            let strong = far && thin_far && !weak && FAR_STRONG_STRIDE > 1u;
            if (weak) {
                let c = far_vpl_index(v - near_units).cluster;
                if (u32(c.x + c.y) % FAR_TRACE_STRIDE != parity) {
                    weak_skipped += e;
                    continue;
                }
            } else if (strong) {
                let c = far_vpl_index(v - near_units).cluster;
                if (u32(c.x + 2 * c.y) % FAR_STRONG_STRIDE != strong_parity) {
                    strong_skipped += e;
                    continue;
                }
            } else if (thin) {
                // the units' own diagonals, shifted by one each pixel (the 5×5 blur mixes them)
                if ((v % blocked.vpls.w + v / blocked.vpls.w) % NEAR_STRIDE != near_parity) {
                    near_skipped += e;
                    continue;
                }
            }
            if (weak || strong || thin) {
                let bit = v - window;
                deferred[bit / 32u] |= 1u << (bit % 32u);
                deferred_strong[bit / 32u] |= select(0u, 1u << (bit % 32u), strong);
                continue;
            }
            r.sum += trace_unit(&r, unit, receiver, x, n, k, v, offset);
        }
        for (var word = 0u; word < 2u; word++) {
            for (var bits = deferred[word]; bits != 0u; bits &= bits - 1u) {
                let bit = countTrailingZeros(bits);
                let u = window + 32u * word + bit;
                let unit = unit_at(x, n, k, u, near_units, offset);
                let blocked_part = trace_unit(&r, unit, receiver, x, n, k, u, offset);
                r.sum += blocked_part;
                if ((deferred_strong[word] & (1u << bit)) != 0u) {
                    strong_traced += unit.e;
                    strong_blocked += blocked_part;
                } else if (IL_MODE == IL_HYBRID && u >= near_units) {
                    weak_traced += unit.e;
                    weak_blocked += blocked_part;
                } else {
                    near_traced += unit.e;
                    near_blocked += blocked_part;
                }
            }
        }
    }
    r.complete = r.complete && v == last;
    let strong_ratio = select(blocked_ratio(weak_blocked, weak_traced),
                              blocked_ratio(strong_blocked, strong_traced),
                              any(strong_traced > vec3f(0.0)));
    r.sum += strong_skipped * strong_ratio + weak_skipped * blocked_ratio(weak_blocked, weak_traced)
             + near_skipped * blocked_ratio(near_blocked, near_traced);
    return r;
}

// The blocked share of the traced thinned contributions, per channel (none traced: 0)
fn blocked_ratio(blocked_part: vec3f, traced: vec3f) -> vec3f {
    return select(vec3f(0.0), blocked_part / max(traced, vec3f(1e-30)), traced > vec3f(0.0));
}

// The workgroup's share of `stats`, gathered here first: one global atomic per workgroup and
// counter instead of one per invocation (hundreds of thousands, all on the same few words).
var<workgroup> wg_segments: atomic<u32>;
var<workgroup> wg_most_steps: atomic<u32>;
var<workgroup> wg_most_visits: atomic<u32>;
var<workgroup> wg_incomplete: atomic<u32>;
var<workgroup> wg_totals: array<atomic<u32>, 4>;  // steps, visits: (low, high word) each

// wg_totals[i..i+1] += value, both 64-bit (low word, high word)
fn add_wide_workgroup(i: u32, value: vec2u) {
    let old = atomicAdd(&wg_totals[i], value.x);
    let carry = select(0u, 1u, old + value.x < old);
    if (value.y + carry > 0u) {
        atomicAdd(&wg_totals[i + 1u], value.y + carry);
    }
}

fn add_wide_global(i: u32, low: u32, high: u32) {
    let old = atomicAdd(&stats[i], low);
    atomicAdd(&stats[i + 1u], high + select(0u, 1u, old + low < old));
}

// The frame's first trace zeroes the shared stats block itself (one invocation a word), a
// dispatch before its trace inside the compute pass the frame's passes share: a clear_buffer
// there ended that pass and began another (frame/encoder.py; passes/blocked.py says what that
// cost).
@compute @workgroup_size(12)
fn clear_stats(@builtin(local_invocation_index) local: u32) {
    atomicStore(&stats[local], 0u);
}

@compute @workgroup_size(WORKGROUP, WORKGROUP, 1)
fn trace(@builtin(global_invocation_id) id: vec3u, @builtin(local_invocation_index) local: u32) {
    // Zeroed here, not trusted to start at 0: lavapipe's workgroup memory held garbage.
    if (local == 0u) {
        atomicStore(&wg_segments, 0u);
        atomicStore(&wg_most_steps, 0u);
        atomicStore(&wg_most_visits, 0u);
        atomicStore(&wg_incomplete, 0u);
        for (var i = 0u; i < 4u; i++) {
            atomicStore(&wg_totals[i], 0u);
        }
    }
    workgroupBarrier();
    // No early return: every invocation must reach the barrier below.
    if (id.x < params.size.x && id.y < params.size.y) {
        let r = trace_pixel(id);
        let at = (id.z * params.size.y + id.y) * params.size.x + id.x;
        partial[at] = vec4f(r.sum, f32(r.segments));
        if (FUSED_FAR) {
            // alpha as far_field.wgsl's: 1 on a surface (chunk 0's; the resolve sums them)
            let surface_once = select(0.0, 1.0, r.surface && id.z == 0u);
            partial[blocked.vpls.z * params.size.x * params.size.y + at] = vec4f(r.far, surface_once);
        }
        if (r.segments > 0u) {
            atomicAdd(&wg_segments, r.segments);  // ≤ 64 × 65,536: no overflow
            atomicMax(&wg_most_steps, r.most_steps);
            atomicMax(&wg_most_visits, r.most_visits);
            add_wide_workgroup(0u, r.steps);
            add_wide_workgroup(2u, r.visits);
        }
        if (!r.complete) {
            atomicAdd(&wg_incomplete, 1u);
        }
    }
    workgroupBarrier();
    if (local == 0u) {
        let segments = atomicLoad(&wg_segments);
        if (segments > 0u) {
            let old = atomicAdd(&stats[0], segments);
            if (old + segments < old) {
                atomicAdd(&stats[1], 1u);  // carry: the count is 64-bit
            }
            atomicMax(&stats[OWN_STATS], atomicLoad(&wg_most_steps));
            atomicMax(&stats[OWN_STATS + 1u], atomicLoad(&wg_most_visits));
            add_wide_global(5u, atomicLoad(&wg_totals[0]), atomicLoad(&wg_totals[1]));
            add_wide_global(7u, atomicLoad(&wg_totals[2]), atomicLoad(&wg_totals[3]));
        }
        let incomplete = atomicLoad(&wg_incomplete);
        if (incomplete > 0u) {
            atomicAdd(&stats[OWN_STATS + 2u], incomplete);
        }
    }
}

@compute @workgroup_size(WORKGROUP, WORKGROUP, 1)
fn resolve(@builtin(global_invocation_id) id: vec3u) {
    if (id.x >= params.size.x || id.y >= params.size.y) {
        return;
    }
    var sum = vec4f(0.0);
    var far = vec4f(0.0);
    let far_base = blocked.vpls.z * params.size.x * params.size.y;
    for (var c = 0u; c < blocked.vpls.z; c++) {
        let at = (c * params.size.y + id.y) * params.size.x + id.x;
        sum += partial[at];
        if (FUSED_FAR) {
            far += partial[far_base + at];
        }
    }
    textureStore(blocked_out, vec2i(id.xy), sum);
    if (FUSED_FAR) {
        textureStore(far_out, vec2i(id.xy), far);
    }
}
