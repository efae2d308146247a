"""Mitsuba 3's analytic shapes (`sphere`, `disk`, `cylinder`) as triangle meshes with exact
normals: the solver and the renderer take triangles, so each shape becomes triangles at a
resolution the user sets, whose vertex normals are the true surface's normals at the vertices.

Positions are exact at the vertices and chords between them; normals are exact at the vertices,
and inside a triangle the interpolated normal is that of the true surface wherever the surface
is a cylinder (the normalized mean of two radial normals is radial) and within the chord's angle
elsewhere. Each shape is tessellated in its object space (Mitsuba's unit sphere at the origin,
the unit disk in z = 0, the unit cylinder of radius 1 from z = 0 to 1, open) and carried to the
world by its to_world: positions by the affine map, normals by its inverse transpose (so an
ellipsoid keeps exact normals). Which side is outside is read from Mitsuba itself: a ray at the
shape alone tells the side its normal faces (flip_normals, reflections in to_world).
"""

from __future__ import annotations

import numpy as np

# Segments around a full circle: 64 keeps a chord within 0.12% of the radius (1 - cos(pi / 64)).
DEFAULT_SEGMENTS = 64
SHAPES = ("Sphere", "Disk", "Cylinder")


def _object_space(cls: str, segments: int):
    """(positions, outward normals, faces) of the unit shape in its object space."""
    if cls == "Sphere":
        from .scene import cube_sphere

        # a cube face spans a quarter of a great circle: segments / 4 cells along its edge
        m = cube_sphere(12 * max(1, segments // 4) ** 2, 1.0, np.zeros(3))
        return m.positions, m.normals, m.faces
    t = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], 1)
    i = np.arange(segments)
    j = (i + 1) % segments
    if cls == "Disk":  # a fan around the centre, wound along +z
        P = np.vstack([np.zeros(3), ring])
        N = np.tile([0.0, 0.0, 1.0], (len(P), 1))
        F = np.stack([np.zeros(segments, np.int64), i + 1, j + 1], 1)
        return P, N, F
    # cylinder: a ring at z = 0 and one at z = 1, quads wound outwards
    P = np.vstack([ring, ring + [0.0, 0.0, 1.0]])
    N = np.vstack([ring, ring])
    F = np.concatenate([np.stack([i, j, j + segments], 1), np.stack([i, j + segments, i + segments], 1)])
    return P, N, F


def _outside_flipped(shape, mi, p, n) -> bool:
    """Whether Mitsuba's normal of `shape` at world point p faces against n: a ray from outside
    along -n at the shape alone (nothing else can be in front of it)."""
    alone = mi.load_dict({"type": "scene", "shape": shape})
    size = float(np.linalg.norm(np.asarray(alone.bbox().extents(), float))) or 1.0
    si = alone.ray_intersect(mi.Ray3f(mi.Point3f(*(p + size * n)), mi.Vector3f(*(-n))))
    if not si.is_valid():
        return False
    return float(np.dot(np.asarray(si.n, float), n)) < 0.0


def tessellate(shape, mi, segments: int = DEFAULT_SEGMENTS):
    """(positions, unit normals, faces) in world space of Mitsuba's analytic `shape` (a sphere,
    disk or cylinder; SHAPES names their classes), `segments` around a full circle."""
    cls = shape.class_name()
    if cls not in SHAPES:
        raise ValueError(f"tessellate: {cls} is not one of {', '.join(SHAPES)}")
    M = np.array(mi.traverse(shape)["to_world"].matrix, float)
    A, b = M[:3, :3], M[:3, 3]
    P, N, F = _object_space(cls, segments)
    Pw = P @ A.T + b
    Nw = N @ np.linalg.inv(A)  # the inverse transpose, applied to rows
    Nw /= np.linalg.norm(Nw, axis=1, keepdims=True)
    # a point of the analytic surface, off edges and poles, and its outward normal
    q = {"Sphere": np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93]), "Disk": np.array([0.3, 0.2, 0.0]),
         "Cylinder": np.array([np.cos(0.3), np.sin(0.3), 0.5])}[cls]
    nq = {"Sphere": q, "Disk": np.array([0.0, 0.0, 1.0]), "Cylinder": np.array([q[0], q[1], 0.0])}[cls]
    nq = nq @ np.linalg.inv(A)
    if _outside_flipped(shape, mi, A @ q + b, nq / np.linalg.norm(nq)):
        Nw = -Nw
    return Pw, Nw, np.asarray(F, np.int64)
