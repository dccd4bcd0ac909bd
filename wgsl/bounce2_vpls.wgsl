// The second bounce's secondary VPLs (docs/PIPELINE.md "A second bounce"): the screen cut into
// GRID×GRID tiles, each tile's visible pixels re-emitting their shadowed first-bounce light.
// Pixel p of albedo ρ, first-bounce irradiance E1 (il.upsampled − shadow.blocked, ≥ 0) and world
// footprint A_p (its solid angle from the eye × r² / |cos θ_view|) is a Lambertian patch of flux
// Φ_p = ρ·E1·A_p. A tile's pixels split into up to two orientation groups, as the far field's
// clusters (far_vpl_split.wgsl: group A within acos(SPLIT_COS) of the brightest pixel's normal,
// B the rest, then each pixel to the nearer group normal): one VPL per group, flux and area
// summed, normal the flux-weighted mean, position the group's pixel nearest its flux-weighted
// mean (snapped onto a surface). Layout as the far field's: 2·GRID × GRID, group A of tile t
// at t, group B at t + (GRID, 0); position.w = 0: no VPL (no surface, or no flux).
//
// One workgroup of 64 lanes per tile, reductions in workgroup memory: a tile of 40×32 pixels
// (1280×1024, G = 32) is 20 pixels a lane per phase instead of 1280 for one invocation.
// Every loop's bound comes from the G-buffer's size and override constants, not a uniform
// (lavapipe's per-dispatch pipeline copies).
#include <layouts>
#include <bindings>
// luminance, mean_normal, far_group (the far field's clusters' orientation groups)
#include "common/orientation_groups.wgsl"

override WORKGROUP: u32 = 8;       // 8×8 = LANES lanes per tile
override GRID: u32 = 32u;          // G: tiles per side
override SUBTRACT_BLOCKED: bool = false;  // indirect shadows on: E1 = IL − blocked IL
override SPLIT_COS: f32 = 0.5;     // far_vpl_split.wgsl's cone of group A
const LANES: u32 = 64u;
// |cos θ| between the view ray and the surface below which a pixel's footprint stops growing
// (rsm_unpack.wgsl's MIN_PATCH_COSINE for the RSM's texels: an edge-on pixel covers an unbounded area)
const MIN_VIEW_COSINE: f32 = 0.1;

var<workgroup> lane_a: array<vec4f, 64>;
var<workgroup> lane_b: array<vec4f, 64>;
var<workgroup> lane_c: array<vec4f, 64>;
var<workgroup> lane_d: array<vec4f, 64>;

struct Patch {
    valid: bool,
    position: vec3f,
    normal: vec3f,
    flux: vec3f,   // ρ·E1·A
    area: f32,     // A: the pixel's footprint on its surface (m²)
}

struct Tile {
    origin: vec2u,
    size: vec2u,    // pixels per tile side (the last row/column of tiles may be cut by the image)
    image: vec2u,
}

fn tile_of(t: vec2u) -> Tile {
    let image = textureDimensions(gbuffer_position);
    let size = (image + vec2u(GRID - 1u)) / GRID;
    return Tile(t * size, size, image);
}

// Pixel i (row-major) of tile `tile` as a patch; invalid outside the image or on no surface.
fn patch_at(tile: Tile, i: u32) -> Patch {
    var p = Patch(false, vec3f(0.0), vec3f(0.0), vec3f(0.0), 0.0);
    let pixel = tile.origin + vec2u(i % tile.size.x, i / tile.size.x);
    if (i >= tile.size.x * tile.size.y || any(pixel >= tile.image)) {
        return p;
    }
    let q = vec2i(pixel);
    let x = textureLoad(gbuffer_position, q, 0);
    if (x.w == 0.0) {
        return p;
    }
    let n = textureLoad(gbuffer_normal, q, 0).xyz;
    var e1 = textureLoad(il_irradiance, q, 0).rgb;
    if (SUBTRACT_BLOCKED) {
        e1 -= textureLoad(blocked_irradiance, q, 0).rgb;
    }
    e1 = max(e1, vec3f(0.0));  // as the composite clamps it
    // footprint: the pixel's solid angle ΔΩ = a_x·a_y·cos³β (a: its sides on the image plane at
    // distance 1, β: off the axis), times r²/|cos θ| on a surface at distance r, tilt θ
    let v = x.xyz - camera.eye.xyz;
    let r2 = max(dot(v, v), 1e-12);
    let dir = v * inverseSqrt(r2);
    let cos_beta = dot(dir, normalize(camera.ray_forward.xyz));
    let plane_area = 4.0 * length(camera.ray_right.xyz) * length(camera.ray_up.xyz)
        / (f32(tile.image.x) * f32(tile.image.y));
    let solid_angle = plane_area * cos_beta * cos_beta * cos_beta;
    p.area = solid_angle * r2 / max(abs(dot(n, dir)), MIN_VIEW_COSINE);
    p.valid = true;
    p.position = x.xyz;
    p.normal = n;
    p.flux = textureLoad(gbuffer_albedo, q, 0).rgb * e1 * p.area;
    return p;
}

// Σ over the lanes of lane_a..lane_d, into index 0 (every lane calls it: it has barriers).
fn reduce_sums(lane: u32) {
    workgroupBarrier();
    for (var s = LANES / 2u; s > 0u; s = s >> 1u) {
        if (lane < s) {
            lane_a[lane] += lane_a[lane + s];
            lane_b[lane] += lane_b[lane + s];
            lane_c[lane] += lane_c[lane + s];
            lane_d[lane] += lane_d[lane + s];
        }
        workgroupBarrier();
    }
}

// (value, pixel index) pairs in lane_a and lane_b: the largest value (lane_a, `largest`) or the
// smallest (lane_b), the lower index on a tie, into index 0.
fn better(a: vec4f, b: vec4f, largest: bool) -> vec4f {
    let smaller = (b.x < a.x);
    let larger = (b.x > a.x);
    let b_wins = select(smaller, larger, largest) || ((b.x == a.x) && (b.y < a.y));
    return select(a, b, b_wins);
}

fn reduce_extremes(lane: u32, a_largest: bool, b_largest: bool) {
    workgroupBarrier();
    for (var s = LANES / 2u; s > 0u; s = s >> 1u) {
        if (lane < s) {
            lane_a[lane] = better(lane_a[lane], lane_a[lane + s], a_largest);
            lane_b[lane] = better(lane_b[lane], lane_b[lane + s], b_largest);
        }
        workgroupBarrier();
    }
}

fn store_vpl(out: vec2i, flux_area: vec4f, normal: vec3f, snapped: Patch) {
    textureStore(vpl_normal, out, vec4f(normal, 0.0));
    if (!snapped.valid || luminance(flux_area.rgb) <= 0.0) {
        textureStore(vpl_position, out, vec4f(0.0));
        textureStore(vpl_flux, out, vec4f(0.0));
        return;
    }
    textureStore(vpl_position, out, vec4f(snapped.position, 1.0));
    textureStore(vpl_flux, out, flux_area);
}

@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(workgroup_id) group: vec3u, @builtin(local_invocation_index) lane: u32) {
    // every lane runs every phase (barriers need uniform control flow); tiles past the grid
    // (none: the host dispatches G×G workgroups) would only store nothing
    let tile = tile_of(group.xy);
    let count = tile.size.x * tile.size.y;
    let steps = (count + LANES - 1u) / LANES;
    // 1. the seed: the brightest pixel (the lowest index on a tie)
    var best = vec4f(-1.0, 3.0e38, 0.0, 0.0);
    for (var k = 0u; k < steps; k++) {
        let i = lane + k * LANES;
        let p = patch_at(tile, i);
        let w = luminance(p.flux);
        if (p.valid && w > best.x) {
            best = vec4f(w, f32(i), 0.0, 0.0);
        }
    }
    lane_a[lane] = best;
    lane_b[lane] = best;
    reduce_extremes(lane, true, true);
    let seed_index = lane_a[0].y;
    let any_surface = lane_a[0].x >= 0.0;
    let seed = patch_at(tile, u32(max(seed_index, 0.0))).normal;
    // 2. the groups' mean normals by the seed's cone (luminance-weighted), and B's count
    var a = vec4f(0.0);
    var b = vec4f(0.0);
    for (var k = 0u; k < steps; k++) {
        let p = patch_at(tile, lane + k * LANES);
        if (!p.valid) {
            continue;
        }
        let w = luminance(p.flux);
        if (dot(p.normal, seed) >= SPLIT_COS) {
            a += vec4f(w * p.normal, 1.0);
        } else {
            b += vec4f(w * p.normal, 1.0);
        }
    }
    workgroupBarrier();  // every lane has read lane_a[0] (the seed) before it is overwritten
    lane_a[lane] = a;
    lane_b[lane] = b;
    lane_c[lane] = vec4f(0.0);
    lane_d[lane] = vec4f(0.0);
    reduce_sums(lane);
    let na = mean_normal(lane_a[0].xyz, seed);
    let has_b = lane_b[0].w > 0.0;
    let nb = mean_normal(lane_b[0].xyz, -seed);
    // 3. every pixel to the nearer group normal: flux, area, weighted position, weight
    var flux_a = vec4f(0.0);
    var place_a = vec4f(0.0);
    var flux_b = vec4f(0.0);
    var place_b = vec4f(0.0);
    for (var k = 0u; k < steps; k++) {
        let p = patch_at(tile, lane + k * LANES);
        if (!p.valid) {
            continue;
        }
        let w = luminance(p.flux);
        if (far_group(p.normal, na, nb, has_b) == 0u) {
            flux_a += vec4f(p.flux, p.area);
            place_a += vec4f(w * p.position, w);
        } else {
            flux_b += vec4f(p.flux, p.area);
            place_b += vec4f(w * p.position, w);
        }
    }
    workgroupBarrier();
    lane_a[lane] = flux_a;
    lane_b[lane] = place_a;
    lane_c[lane] = flux_b;
    lane_d[lane] = place_b;
    reduce_sums(lane);
    let sum_a = lane_a[0];
    let sum_b = lane_c[0];
    let mean_a = lane_b[0].xyz / max(lane_b[0].w, 1e-30);
    let mean_b = lane_d[0].xyz / max(lane_d[0].w, 1e-30);
    // 4. snap each group onto its pixel nearest its flux-weighted mean (vpl_downsample.wgsl's
    // SNAP_TO_SURFACE: a tile over a box's edge has its mean in the air or inside the box)
    var near_a = vec4f(3.0e38, 3.0e38, 0.0, 0.0);
    var near_b = vec4f(3.0e38, 3.0e38, 0.0, 0.0);
    for (var k = 0u; k < steps; k++) {
        let i = lane + k * LANES;
        let p = patch_at(tile, i);
        if (!p.valid) {
            continue;
        }
        if (far_group(p.normal, na, nb, has_b) == 0u) {
            let d = dot(p.position - mean_a, p.position - mean_a);
            if (d < near_a.x) {
                near_a = vec4f(d, f32(i), 0.0, 0.0);
            }
        } else {
            let d = dot(p.position - mean_b, p.position - mean_b);
            if (d < near_b.x) {
                near_b = vec4f(d, f32(i), 0.0, 0.0);
            }
        }
    }
    workgroupBarrier();
    lane_a[lane] = near_a;
    lane_b[lane] = near_b;
    reduce_extremes(lane, false, false);
    if (lane != 0u || group.x >= GRID || group.y >= GRID) {
        return;
    }
    var snapped_a = patch_at(tile, u32(min(lane_a[0].y, 1.0e9)));
    var snapped_b = patch_at(tile, u32(min(lane_b[0].y, 1.0e9)));
    snapped_a.valid = snapped_a.valid && any_surface && lane_a[0].x < 3.0e38;
    snapped_b.valid = snapped_b.valid && any_surface && lane_b[0].x < 3.0e38;
    let out = vec2i(group.xy);
    store_vpl(out, sum_a, na, snapped_a);
    store_vpl(out + vec2i(i32(GRID), 0), sum_b, nb, snapped_b);
}
