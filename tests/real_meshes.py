"""Public meshes in tests/data, set up as a user would (../shared/meshes/make_scenes.py): Keenan
Crane's Spot (CC0), scaled to a height of 0.8 resting on a diffuse floor, area-weighted vertex
normals (the file has none), under a point light above and to the side, seen by the same camera."""

import os

import numpy as np

from specpoly import scene as S

DATA = os.path.join(os.path.dirname(__file__), "data")


def read_obj(path):
    """Positions (V, 3) and triangles (F, 3) of an OBJ file (polygons fanned)."""
    v, f = [], []
    with open(path) as fh:
        for line in fh:
            t = line.split()
            if t and t[0] == "v":
                v.append([float(x) for x in t[1:4]])
            elif t and t[0] == "f":
                idx = [int(a.split("/")[0]) - 1 for a in t[1:]]
                f += [[idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1)]
    return np.array(v), np.array(f)


def area_weighted_normals(v, f):
    n = np.zeros_like(v)
    g = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    for k in range(3):
        np.add.at(n, f[:, k], g)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def spot(material, width, height, center=None, radius=np.inf):
    """Spot as `material` (y up, height 0.8 on the floor y = 0) under a point light; with `center`,
    only the faces whose centroids lie within `radius` of it (a patch: exhaustive enumeration of
    its pairs stays affordable). The faces keep the whole mesh's normals."""
    v, f = read_obj(os.path.join(DATA, "spot.obj"))
    lo, hi = v.min(0), v.max(0)
    v = (v - (lo + hi) / 2) * (0.8 / (hi[1] - lo[1]))
    v[:, 1] -= v[:, 1].min() - 0.002
    n = area_weighted_normals(v, f)
    if center is not None:
        f = f[np.linalg.norm(v[f].mean(1) - np.asarray(center), axis=1) < radius]
    used = np.unique(f)
    remap = np.full(len(v), -1)
    remap[used] = np.arange(len(used))
    floor = S.Mesh(np.array([[-3, 0, -3], [3, 0, -3], [3, 0, 3], [-3, 0, 3.0]]), np.tile([0, 1.0, 0], (4, 1)),
                   np.array([[0, 2, 1], [0, 3, 2]]), S.Diffuse(), "floor")
    cam = S.PerspectiveCamera(np.array([1.4, 1.8, 2.2]), np.array([0, 0.3, 0]), np.array([0, 1.0, 0]), 40.0, width, height)
    light = S.PointLight(np.array([-1.0, 2.6, 0.8]), (12.0,) * 3)
    return S.Scene([S.Mesh(v[used], n[used], remap[f], material, "spot"), floor], [light], cam, "spot").validate()
