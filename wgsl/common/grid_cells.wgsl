// Shared by the grid builds (grid_build.wgsl, occupancy_build.wgsl): the cells a blocker triangle
// (common/blocker_triangles.wgsl) overlaps. The including shader declares `grid` (GridParams)
// and the override CELL_PAD.

struct CellRange {
    lo: vec3i,
    hi: vec3i,
}

// Cells the triangle's bounding box touches, clamped to the grid.
fn cell_range(t: Triangle) -> CellRange {
    let top = f32(grid.dims.x) - 1.0;
    let a = (min(min(t.a, t.b), t.c) - grid.origin.xyz) * grid.inv_cell.xyz - CELL_PAD;
    let b = (max(max(t.a, t.b), t.c) - grid.origin.xyz) * grid.inv_cell.xyz + CELL_PAD;
    return CellRange(vec3i(clamp(floor(a), vec3f(0.0), vec3f(top))),
                     vec3i(clamp(floor(b), vec3f(0.0), vec3f(top))));
}

// Does axis `axis` separate the triangle (vertices relative to the box centre) from the box of
// half size h? Touching counts as overlap, so insertion is conservative.
fn separated(axis: vec3f, v0: vec3f, v1: vec3f, v2: vec3f, h: vec3f) -> bool {
    let p0 = dot(axis, v0);
    let p1 = dot(axis, v1);
    let p2 = dot(axis, v2);
    let r = dot(h, abs(axis));
    return min(p0, min(p1, p2)) > r || max(p0, max(p1, p2)) < -r;
}

// Akenine-Möller's triangle/box overlap: 3 box normals, the triangle normal, 9 edge cross products.
fn triangle_overlaps_box(t: Triangle, centre: vec3f, h: vec3f) -> bool {
    let v0 = t.a - centre;
    let v1 = t.b - centre;
    let v2 = t.c - centre;
    if (any(min(v0, min(v1, v2)) > h) || any(max(v0, max(v1, v2)) < -h)) {
        return false;
    }
    let e0 = v1 - v0;
    let e1 = v2 - v1;
    let e2 = v0 - v2;
    let n = cross(e0, e1);
    if (abs(dot(n, v0)) > dot(h, abs(n))) {
        return false;
    }
    // axes x̂ × e, ŷ × e, ẑ × e for each edge e, written out (no loop: no iteration budget used)
    return !(separated(vec3f(0.0, -e0.z, e0.y), v0, v1, v2, h)
          || separated(vec3f(e0.z, 0.0, -e0.x), v0, v1, v2, h)
          || separated(vec3f(-e0.y, e0.x, 0.0), v0, v1, v2, h)
          || separated(vec3f(0.0, -e1.z, e1.y), v0, v1, v2, h)
          || separated(vec3f(e1.z, 0.0, -e1.x), v0, v1, v2, h)
          || separated(vec3f(-e1.y, e1.x, 0.0), v0, v1, v2, h)
          || separated(vec3f(0.0, -e2.z, e2.y), v0, v1, v2, h)
          || separated(vec3f(e2.z, 0.0, -e2.x), v0, v1, v2, h)
          || separated(vec3f(-e2.y, e2.x, 0.0), v0, v1, v2, h));
}
