"""Meshes for bench_real_meshes.py beyond ../shared/meshes, written as make_scenes.py writes its
own (a PLY with vertex normals and a Mitsuba file per material and light, the same camera,
floor and lights):

* `teapot`: a teapot-like concave object of ~6k triangles: a body of revolution (a bulging
  profile, open lid rim), a spout (a tapered tube along a rising curve) and a handle (a tube
  along a half circle), three closed-or-open pieces that see each other everywhere, with
  area-weighted normals per piece. As gold, its RR paths run between body, spout and handle.
* `spot_scan`: Spot subdivided twice (each triangle into four at its edges' midpoints: 93,696
  triangles) with the subdivided vertex normals tilted by noise of ~3 degrees (seeded), as a
  scan's are.

    python benchmarks/extra_meshes.py OUTDIR
"""

from __future__ import annotations

import importlib.util
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SHARED = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "meshes"))


def _make_scenes(meshes=SHARED):
    spec = importlib.util.spec_from_file_location("make_scenes", os.path.join(meshes, "make_scenes.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def tube(path, radius, segments=24):
    """A tube around the polyline `path` (K, 3) with radii `radius` (K,): (positions, faces),
    open at both ends."""
    K = len(path)
    t = np.gradient(path, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    ref = np.array([0.0, 0.0, 1.0]) if abs(t[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    frames = []
    u = np.cross(t[0], ref)
    u /= np.linalg.norm(u)
    for k in range(K):  # parallel transport of the frame along the path
        u = u - (u @ t[k]) * t[k]
        u /= np.linalg.norm(u)
        frames.append((u, np.cross(t[k], u)))
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    P = np.array([path[k] + radius[k] * (np.cos(x) * frames[k][0] + np.sin(x) * frames[k][1])
                  for k in range(K) for x in a])
    F = []
    for k in range(K - 1):
        for j in range(segments):
            a0, a1 = k * segments + j, k * segments + (j + 1) % segments
            b0, b1 = a0 + segments, a1 + segments
            F += [[a0, a1, b0], [a1, b1, b0]]
    return P, np.array(F)


def revolution(profile_r, profile_y, segments=64):
    """A surface of revolution about y of the profile (r_k, y_k): (positions, faces), the rings
    joined in order (outward normals for a profile that rises)."""
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    P = np.array([[r * np.cos(x), y, r * np.sin(x)] for r, y in zip(profile_r, profile_y) for x in a])
    F = []
    for k in range(len(profile_r) - 1):
        for j in range(segments):
            a0, a1 = k * segments + j, k * segments + (j + 1) % segments
            b0, b1 = a0 + segments, a1 + segments
            F += [[a0, b0, a1], [a1, b0, b1]]
    return P, np.array(F)


def teapot():
    """(positions, normals, faces) of the teapot-like object, ~6k triangles."""
    ms = _make_scenes()
    s = np.linspace(0, 1, 40)
    r = 0.05 + 0.95 * np.sin(np.pi * (0.08 + 0.8 * s)) * (1 - 0.25 * s)  # bulging body
    y = 0.9 * s
    parts = [revolution(0.4 * r, y, 64)]
    q = np.linspace(0, 1, 24)
    spout = np.c_[0.32 + 0.38 * q, 0.25 + 0.45 * q ** 1.5, np.zeros_like(q)]
    parts.append(tube(spout, 0.07 - 0.035 * q, 24))
    h = np.linspace(-0.5 * np.pi, 0.5 * np.pi, 24)
    handle = np.c_[-0.36 - 0.22 * np.cos(h), 0.45 + 0.22 * np.sin(h), np.zeros_like(h)]
    parts.append(tube(handle, np.full(24, 0.035), 16))
    P, N, F = [], [], []
    off = 0
    for p, f in parts:
        P.append(p)
        N.append(ms.area_weighted_normals(p, f))
        F.append(f + off)
        off += len(p)
    P, N, F = np.concatenate(P), np.concatenate(N), np.concatenate(F)
    P[:, 1] += 0.002 - P[:, 1].min()
    return P, N, F


def spot_scan(seed=5, noise_deg=3.0):
    """(positions, normals, faces) of Spot subdivided twice with noisy normals, scaled and placed
    as make_scenes.py places Spot."""
    ms = _make_scenes()
    v, f, _ = ms.read_obj(os.path.join(SHARED, "spot.obj"))
    lo, hi = v.min(0), v.max(0)
    v = (v - (lo + hi) / 2) * (0.8 / (hi[1] - lo[1]))
    v[:, 1] -= v[:, 1].min() - 0.002
    n = ms.area_weighted_normals(v, f)
    for _ in range(2):
        edges = {}
        V, Nn = list(v), list(n)

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in edges:
                edges[key] = len(V)
                V.append(0.5 * (v[a] + v[b]))
                m = n[a] + n[b]
                Nn.append(m / np.linalg.norm(m))
            return edges[key]

        out = []
        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            out += [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]
        v, n, f = np.array(V), np.array(Nn), np.array(out)
    rng = np.random.default_rng(seed)
    n = n + np.radians(noise_deg) * rng.normal(size=n.shape)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return v, n, f


def write(out, name, P, N, F, materials=None):
    """name.ply and one Mitsuba file per material and light, as make_scenes.py writes them."""
    ms = _make_scenes()
    os.makedirs(out, exist_ok=True)
    ms.write_ply(os.path.join(out, name + ".ply"), P, N, F)
    paths = []
    for mat, bsdf in ms.MATERIALS.items():
        if materials and mat not in materials:
            continue
        for light, emitter in ms.LIGHTS.items():
            path = os.path.join(out, f"{name}_{mat}_{light}.xml")
            with open(path, "w") as fh:
                fh.write(ms.SCENE.format(light=emitter, mesh=name + ".ply", bsdf=bsdf))
            paths.append(path)
    return paths


def write_all(out):
    P, N, F = teapot()
    paths = write(out, "teapot", P, N, F, ("gold",))
    P, N, F = spot_scan()
    paths += write(out, "spot_scan", P, N, F, ("glass",))
    return paths


if __name__ == "__main__":
    for p in write_all(sys.argv[1] if len(sys.argv) > 1 else "extra-scenes"):
        print(p)
