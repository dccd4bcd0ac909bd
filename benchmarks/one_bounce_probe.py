"""Where the one-bounce light comes from, independently of the renderer (issue 13, the Cornell
box's bottom third): cosine-weighted hemisphere rays from chosen receivers against every
triangle (numpy), split by the mesh each ray hits, shadowed (first hit) and unshadowed (every
front-facing hit); and each face's exitant flux integrated over the face against the flux the
RSM's texels on it carry. It showed that the RSM gives faces lit at grazing incidence (the
boxes' sides facing the spot) a fraction of their flux, which no gather can recover.

    .venv/bin/python benchmarks/one_bounce_probe.py [--rsm-size 128]
"""

import argparse
import math

import numpy as np

from wgpu_il.reference.indirect import cone_falloff
from wgpu_il.renderer import Renderer
from wgpu_il.scenes.builtins import builtin_scene

scene = builtin_scene("cornell")
light = scene.lights[0]
tris, tmesh, tnorm, talb = [], [], [], []
for mi, m in enumerate(scene.meshes):
    P = m.world_positions()
    N = m.world_normals()
    for t in m.indices:
        tri = P[t]
        tris.append(tri)
        tmesh.append(mi)
        nn = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        nn /= np.linalg.norm(nn)
        tnorm.append(nn)
        talb.append(np.asarray(scene.materials[m.material].base_color[:3]))
tris = np.array(tris)
tmesh = np.array(tmesh)
tnorm = np.array(tnorm)
talb = np.array(talb)
lp = np.asarray(light.position, float)
ld = np.asarray(light.direction, float)
ld /= np.linalg.norm(ld)
intensity = np.asarray(light.radiant_color, float)


def intersect(o, d, eps=1e-7):
    """t (R, T) of every ray against every triangle, inf where none."""
    e1 = tris[:, 1] - tris[:, 0]
    e2 = tris[:, 2] - tris[:, 0]
    p = np.cross(d[:, None, :], e2[None])
    det = np.einsum("tk,rtk->rt", e1, p)
    inv = 1 / np.where(np.abs(det) < 1e-12, np.nan, det)
    s = o[:, None, :] - tris[None, :, 0]
    u = np.einsum("rtk,rtk->rt", s, p) * inv
    q = np.cross(s, e1[None])
    v = np.einsum("rk,rtk->rt", d, q) * inv
    t = np.einsum("tk,rtk->rt", e2, q) * inv
    ok = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > eps)
    return np.where(ok, t, np.inf)


def radiance_at(y, tri_idx):
    """outgoing radiance of the directly lit surface point y on triangle tri_idx (toward anything in front)."""
    n = tnorm[tri_idx]
    v = lp - y
    r2 = (v * v).sum(-1)
    w = v / np.sqrt(r2)[:, None]
    cos_l = np.maximum((n * w).sum(-1), 0)
    f = cone_falloff(light, (-w * ld).sum(-1))
    # light visibility
    o = y + 1e-5 * n
    t = intersect(o, w)
    vis = ~(t < np.sqrt(r2)[:, None] * (1 - 1e-5)).any(1)
    return talb[tri_idx] / math.pi * intensity * (f * cos_l / r2 * vis)[:, None]


def irradiance(x, n, rays=20000, seed=0):
    rng = np.random.default_rng(seed)
    n = n / np.linalg.norm(n)
    a = np.array([1, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1, 0])
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    # stratified cosine-weighted
    k = int(math.sqrt(rays))
    i, j = np.meshgrid(np.arange(k), np.arange(k))
    r1 = (i.ravel() + rng.random(k * k)) / k
    r2 = (j.ravel() + rng.random(k * k)) / k
    phi = 2 * math.pi * r1
    r = np.sqrt(r2)
    d = (r * np.cos(phi))[:, None] * u + (r * np.sin(phi))[:, None] * v + np.sqrt(1 - r2)[:, None] * n
    o = np.broadcast_to(x + 1e-5 * n, d.shape)
    out_sh = np.zeros((len(scene.meshes), 3))
    out_un = np.zeros((len(scene.meshes), 3))
    for c in range(0, len(d), 2000):
        dd, oo = d[c : c + 2000], o[c : c + 2000]
        t = intersect(oo, dd)
        front = (np.einsum("tk,rk->rt", tnorm, dd) < 0) & np.isfinite(t)
        first = np.argmin(t, 1)
        hit = np.isfinite(t[np.arange(len(dd)), first])
        # shadowed
        idx = np.nonzero(hit)[0]
        ti = first[idx]
        y = oo[idx] + t[idx, ti][:, None] * dd[idx]
        L = radiance_at(y, ti) * (front[idx, ti])[:, None]
        np.add.at(out_sh, tmesh[ti], L)
        # unshadowed: every front-facing hit
        rr, tt = np.nonzero(front)
        y = oo[rr] + t[rr, tt][:, None] * dd[rr]
        L = radiance_at(y, tt)
        np.add.at(out_un, tmesh[tt], L)
    return math.pi * out_sh / len(d), math.pi * out_un / len(d)


def face_fluxes(rsm_size: int):
    """Per face with light on it: (mesh, normal, exact exitant flux, RSM texels' flux, texels)."""
    r = Renderer(64, 64, il="full", rsm_size=rsm_size, shadows="off")
    b = r.render(scene, buffers=["rsm.position", "rsm.normal", "rsm.flux"]).buffers
    P, N, F = (b[k].reshape(-1, 4).astype(float) for k in ("rsm.position", "rsm.normal", "rsm.flux"))
    ok = P[:, 3] != 0
    P, N, F = P[ok], N[ok], F[ok]
    w = P[:, :3] - lp
    w /= np.linalg.norm(w, axis=1)[:, None]
    mesh_of = np.concatenate(
        [
            tmesh[np.argmin(intersect(np.broadcast_to(lp, (len(w[c : c + 2000]), 3)), w[c : c + 2000]), 1)]
            for c in range(0, len(P), 2000)
        ]
    )
    rows = []
    rng = np.random.default_rng(0)
    for mi, m in enumerate(scene.meshes):
        ts = np.nonzero(tmesh == mi)[0]
        for k in range(0, len(ts), 2):  # every face is two triangles
            exact = 0.0
            for ti in ts[k : k + 2]:
                tri = tris[ti]
                area = 0.5 * np.linalg.norm(np.cross(tri[1] - tri[0], tri[2] - tri[0]))
                uv = rng.random((20000, 2))
                uv[uv.sum(1) > 1] = 1 - uv[uv.sum(1) > 1]
                y = tri[0] + uv[:, :1] * (tri[1] - tri[0]) + uv[:, 1:] * (tri[2] - tri[0])
                exact += math.pi * radiance_at(y, np.full(len(y), ti)).mean(0).sum() * area
            sel = (mesh_of == mi) & ((N[:, :3] * tnorm[ts[k]]).sum(1) > 0.99)
            if exact > 1e-4 or sel.any():
                rows.append((m.name, tnorm[ts[k]].round(2), exact, F[sel, :3].sum(), int(sel.sum())))
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rsm-size", type=int, default=128)
    a = ap.parse_args()
    for x in ((-0.124, 0.0, 0.078), (-0.2, 0.0, 0.2), (0.085, 0.0, 0.238)):
        sh, un = irradiance(np.array(x), np.array([0.0, 1.0, 0.0]))
        print(f"floor at {x}: irradiance (RGB summed) shadowed {sh.sum():.3f}, unshadowed {un.sum():.3f}")
        for mi, m in enumerate(scene.meshes):
            if un[mi].sum() > 0:
                print(f"   from {m.name:11s} shadowed {sh[mi].sum():.4f} unshadowed {un[mi].sum():.4f}")
    print(f"exitant flux per face (RGB summed, W) against the {a.rsm_size}² RSM's texels on it:")
    for name, n, exact, rsm, texels in face_fluxes(a.rsm_size):
        print(f"   {name:10s} n={n} exact {exact:.4f}  RSM {rsm:.4f} ({texels} texels)")


if __name__ == "__main__":
    main()
