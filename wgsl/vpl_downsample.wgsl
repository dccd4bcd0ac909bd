// VPL map: merge each 2^L×2^L block of RSM texels into one VPL (summed flux and patch area,
// flux-weighted position and normal), so a K×K kernel spans 2^L times more of the light's view.
#include <layouts>
#include <bindings>

override WORKGROUP: u32 = 8;
override LEVEL: u32 = 3u;
// Put the merged VPL on a surface: at the block's texel nearest to the flux-weighted mean. A
// block that straddles a depth edge (a box's top and the floor beyond it) has its mean in the
// air or inside geometry: floating in front of the Cornell short box's front face, 4×4-texel
// VPLs lit it in two bright spots (with the bounded form factor, d_min 0); the hybrid gather's
// 8×8 clusters inside the box blocked every traced segment (Cornell 64², grid shadows: blocked
// irradiance 0.159 with the mean, 0.109 snapped, full gather 0.102). The renderer sets it for
// both maps; off, the mean stays (the VPL-map tests' numpy mirror has both).
override SNAP_TO_SURFACE: bool = false;


@compute @workgroup_size(WORKGROUP, WORKGROUP)
fn main(@builtin(global_invocation_id) id: vec3u) {
    let size = textureDimensions(vpl_flux);
    if (id.x >= size.x || id.y >= size.y) {
        return;
    }
    let block = 1 << LEVEL;
    let base = vec2i(id.xy) * block;
    var flux = vec3f(0.0);
    var area = 0.0;  // Σ A_j: the merged VPL stands for all of its texels' patches
    var weighted_position = vec3f(0.0);
    var weighted_normal = vec3f(0.0);
    var weight = 0.0;
    var plain_position = vec3f(0.0);
    var covered = 0.0;
    for (var y = 0; y < block; y++) {
        for (var x = 0; x < block; x++) {
            let t = base + vec2i(x, y);
            let p = textureLoad(rsm_position, t, 0);
            if (p.w == 0.0) {
                continue;
            }
            let texel = textureLoad(rsm_flux, t, 0);
            let phi = texel.rgb;
            area += texel.w;
            // Weigh by the flux's luminance so the merged VPL sits where its light comes from.
            let w = dot(phi, vec3f(0.2126, 0.7152, 0.0722));
            flux += phi;
            weighted_position += w * p.xyz;
            weighted_normal += w * textureLoad(rsm_normal, t, 0).xyz;
            weight += w;
            plain_position += p.xyz;
            covered += 1.0;
        }
    }
    let out = vec2i(id.xy);
    if (covered == 0.0) {
        textureStore(vpl_position, out, vec4f(0.0));
        textureStore(vpl_normal, out, vec4f(0.0));
        textureStore(vpl_flux, out, vec4f(0.0));
        return;
    }
    var position = plain_position / covered;
    var normal = vec3f(0.0, 0.0, 0.0);
    if (weight > 0.0) {
        position = weighted_position / weight;
        let len = length(weighted_normal);
        normal = select(vec3f(0.0), weighted_normal / len, len > 0.0);
    }
    if (SNAP_TO_SURFACE) {
        var nearest = 3.4e38;
        var snapped = position;
        for (var y = 0; y < block; y++) {
            for (var x = 0; x < block; x++) {
                let p = textureLoad(rsm_position, base + vec2i(x, y), 0);
                let d = dot(p.xyz - position, p.xyz - position);
                if (p.w != 0.0 && d < nearest) {
                    nearest = d;
                    snapped = p.xyz;
                }
            }
        }
        position = snapped;
    }
    textureStore(vpl_position, out, vec4f(position, 1.0));
    textureStore(vpl_normal, out, vec4f(normal, 0.0));
    textureStore(vpl_flux, out, vec4f(flux, area));
}
