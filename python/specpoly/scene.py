"""Scenes for the renderer (issue 4): triangle meshes with vertex normals and a material each,
point and small area lights, a pinhole camera. Built in (procedural `plane`, `pool`, `slab`), or
read from a Mitsuba 3 scene file through the `mitsuba` package (variant `scalar_rgb`), and
exportable to a Mitsuba 3 scene so that the same scene renders in both.

Units are the scene's own. Colours are linear RGB triples. Normals point to the outside of a
dielectric (index 1 there); a dielectric mesh carries the index of its inside.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import tempfile
from typing import Union

import numpy as np


class SceneError(ValueError):
    """A scene that cannot be used, with a one-line reason naming what is wrong."""


# --- materials, lights, camera ---------------------------------------------------------------

@dataclasses.dataclass
class Diffuse:
    albedo: tuple = (0.8, 0.8, 0.8)


@dataclasses.dataclass
class Conductor:
    """A smooth conductor: complex index eta + i k per RGB channel (Fresnel), times
    `specular_reflectance`."""
    eta: tuple = (0.143, 0.374, 1.442)  # gold (RGB)
    k: tuple = (3.983, 2.385, 1.603)
    specular_reflectance: tuple = (1.0, 1.0, 1.0)


@dataclasses.dataclass
class Dielectric:
    """A smooth dielectric interface with index `eta` inside and 1 outside."""
    eta: float = 1.5


Material = Union[Diffuse, Conductor, Dielectric]


@dataclasses.dataclass
class PointLight:
    position: np.ndarray
    intensity: tuple = (1.0, 1.0, 1.0)  # radiant intensity (W / sr per channel)


@dataclasses.dataclass
class SphereLight:
    """A sphere emitting `radiance` (W / m^2 / sr per channel) outwards from its surface. Seen
    from afar it is a point light of intensity pi radius^2 radiance."""
    center: np.ndarray
    radius: float
    radiance: tuple = (1.0, 1.0, 1.0)


@dataclasses.dataclass
class RectangleLight:
    """A parallelogram center + s u + t v (s, t in [-1, 1]; u, v half-edge vectors) emitting
    `radiance` from its front side, along u x v (Mitsuba's `rectangle` with an area emitter)."""
    center: np.ndarray
    u: np.ndarray
    v: np.ndarray
    radiance: tuple = (1.0, 1.0, 1.0)

    @property
    def normal(self):
        n = np.cross(self.u, self.v)
        return n / np.linalg.norm(n)


@dataclasses.dataclass
class PerspectiveCamera:
    origin: np.ndarray
    target: np.ndarray
    up: np.ndarray
    fov: float = 40.0  # horizontal field of view, degrees
    width: int = 256
    height: int = 256


@dataclasses.dataclass
class Mesh:
    """Vertices (V, 3), unit vertex normals (V, 3), faces (F, 3) of vertex indices."""
    positions: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    material: Material
    name: str = "mesh"

    @property
    def specular(self) -> bool:
        return not isinstance(self.material, Diffuse)


@dataclasses.dataclass
class Scene:
    """Meshes, lights and a camera. `chains`: the specular chains a render gathers by default
    (the built-in scenes name theirs; a loaded scene gets R for conductors and T for
    dielectrics, since two-vertex chains cost far more)."""
    meshes: list
    lights: list
    camera: PerspectiveCamera
    name: str = "scene"
    chains: tuple = ("R", "T")

    def validate(self) -> "Scene":
        """Raises SceneError naming the first defect: no camera, no light, NaN/inf values,
        indices out of range, zero normals, degenerate triangles, bad material parameters."""
        if self.camera is None:
            raise SceneError(f"{self.name}: the scene has no camera (sensor)")
        if not self.lights:
            raise SceneError(f"{self.name}: the scene has no light")
        for i, light in enumerate(self.lights):
            _check_light(light, i)
        cam = self.camera
        for field in ("origin", "target", "up"):
            v = np.asarray(getattr(cam, field), float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise SceneError(f"camera: {field} must be 3 finite numbers")
        if np.linalg.norm(np.subtract(cam.target, cam.origin)) == 0:
            raise SceneError("camera: origin and target coincide")
        if not (0 < cam.fov < 180) or cam.width < 1 or cam.height < 1:
            raise SceneError("camera: fov must be in (0, 180) degrees and the film at least 1x1")
        for m in self.meshes:
            p, n, f = np.asarray(m.positions), np.asarray(m.normals), np.asarray(m.faces)
            if p.ndim != 2 or p.shape[1] != 3 or n.shape != p.shape:
                raise SceneError(f"mesh {m.name!r}: positions and normals must both be (V, 3)")
            if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
                raise SceneError(f"mesh {m.name!r}: faces must be (F, 3) with F >= 1")
            if not (np.all(np.isfinite(p)) and np.all(np.isfinite(n))):
                raise SceneError(f"mesh {m.name!r}: vertex positions or normals contain NaN or inf")
            if f.min() < 0 or f.max() >= len(p):
                raise SceneError(f"mesh {m.name!r}: face index {int(f.max() if f.max() >= len(p) else f.min())} "
                                 f"out of range for {len(p)} vertices")
            if np.any(np.linalg.norm(n, axis=1) == 0):
                raise SceneError(f"mesh {m.name!r}: a vertex normal is zero")
            area = np.linalg.norm(np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]), axis=1)
            if np.any(area == 0):
                raise SceneError(f"mesh {m.name!r}: face {int(np.argmin(area))} has zero area")
            if isinstance(m.material, Dielectric) and not (m.material.eta > 0 and m.material.eta != 1):
                raise SceneError(f"mesh {m.name!r}: dielectric eta must be > 0 and != 1")
        return self


def _check_light(light, i):
    def vec(name):
        v = np.asarray(getattr(light, name), float)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise SceneError(f"light {i}: {name} must be 3 finite numbers")
        return v

    def colour(name):
        c = np.asarray(getattr(light, name), float)
        if c.shape != (3,) or not np.all(np.isfinite(c)) or np.any(c < 0):
            raise SceneError(f"light {i}: {name} must be 3 finite numbers >= 0")

    if isinstance(light, PointLight):
        vec("position")
        colour("intensity")
    elif isinstance(light, SphereLight):
        vec("center")
        colour("radiance")
        if not (np.isfinite(light.radius) and light.radius > 0):
            raise SceneError(f"light {i}: sphere radius must be finite and > 0, got {light.radius}")
    elif isinstance(light, RectangleLight):
        vec("center")
        u, v = vec("u"), vec("v")
        colour("radiance")
        if np.linalg.norm(np.cross(u, v)) == 0:
            raise SceneError(f"light {i}: rectangle edges u and v are parallel or zero (no area)")
    else:
        raise SceneError(f"light {i}: unsupported light type {type(light).__name__}")


# --- procedural scenes -----------------------------------------------------------------------

def _grid_for(triangles: int) -> int:
    if not 2 <= triangles <= 2_000_000:
        raise SceneError(f"triangles: expected 2 to 2000000 specular triangles, got {triangles}")
    return max(1, int(round(math.sqrt(triangles / 2))))


def height_field(grid: int, size: float, height, gradient, z0=0.0, down=False, name="surface", material=None) -> Mesh:
    """A (grid x grid x 2)-triangle height field over [-size/2, size/2]^2 at z0 + height(x, y),
    with exact normals from `gradient(x, y) -> (dz/dx, dz/dy)`; facing +z, or -z when `down`."""
    xs = np.linspace(-size / 2, size / 2, grid + 1)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    Z = z0 + height(X, Y)
    gx, gy = gradient(X, Y)
    P = np.stack([X, Y, Z], -1).reshape(-1, 3)
    N = np.stack([-gx, -gy, np.ones_like(Z)], -1).reshape(-1, 3)
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    idx = np.arange((grid + 1) ** 2).reshape(grid + 1, grid + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    F = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    if down:
        N = -N
        F = F[:, [0, 2, 1]]
    return Mesh(P, N, F.astype(np.int64), material if material is not None else Diffuse(), name)


def _waves(amp, fx, fy, phase=0.0):
    def h(x, y):
        return amp * np.sin(fx * x + phase) * np.cos(fy * y)

    def g(x, y):
        return amp * fx * np.cos(fx * x + phase) * np.cos(fy * y), -amp * fy * np.sin(fx * x + phase) * np.sin(fy * y)

    return h, g


def _flat(z=0.0):
    return (lambda x, y: np.zeros_like(x)), (lambda x, y: (np.zeros_like(x), np.zeros_like(x)))


def make_plane(triangles: int = 2048, width: int = 256, height: int = 256) -> Scene:
    """A wavy gold height field over a diffuse floor, a point light above: reflective caustics
    on the floor (chain R)."""
    g = _grid_for(triangles)
    h, grad = _waves(0.04, 5.0, 4.0)
    # the gold sheet hangs 0.8 above the floor, facing down; the light is beside it, below it
    gold = height_field(g, 1.6, h, grad, z0=0.8, down=True, name="gold", material=Conductor())
    fh, fg = _flat()
    floor = height_field(1, 6.0, fh, fg, z0=0.0, name="floor", material=Diffuse((0.8, 0.8, 0.8)))
    light = PointLight(np.array([0.0, 0.0, 0.45]), (4.0, 4.0, 4.0))
    cam = PerspectiveCamera(np.array([0.0, -2.6, 1.9]), np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]),
                            45.0, width, height)
    return Scene([gold, floor], [light], cam, "plane", ("R",)).validate()


def make_pool(triangles: int = 2048, width: int = 256, height: int = 256) -> Scene:
    """A water surface (eta 1.33) over a diffuse pool floor, a point light above: refractive
    caustics on the floor (chain T)."""
    g = _grid_for(triangles)
    h, grad = _waves(0.04, 8.0, 7.0, 0.3)
    water = height_field(g, 2.0, h, grad, z0=0.0, name="water", material=Dielectric(1.33))
    fh, fg = _flat()
    floor = height_field(1, 2.0, fh, fg, z0=-0.6, name="pool_floor", material=Diffuse((0.7, 0.8, 0.9)))
    light = PointLight(np.array([0.2, 0.1, 1.5]), (6.0, 6.0, 6.0))
    # The camera looks at the floor from below the water line (from outside the pool's extent),
    # so no interface lies between the floor and the camera: Mitsuba's light tracer, the reference,
    # cannot connect a diffuse point to a pinhole camera through a delta interface.
    cam = PerspectiveCamera(np.array([0.0, -1.5, -0.05]), np.array([0.0, -0.1, -0.6]), np.array([0.0, 0.0, 1.0]),
                            50.0, width, height)
    return Scene([water, floor], [light], cam, "pool", ("T",)).validate()


def make_slab(triangles: int = 2048, width: int = 256, height: int = 256) -> Scene:
    """A glass slab (eta 1.5) with two wavy faces over a diffuse floor, a point light above:
    caustics through both faces (chain TT). `triangles` counts both faces."""
    g = _grid_for(max(2, triangles // 2))
    ht, gt = _waves(0.02, 5.0, 4.0)
    hb, gb = _waves(0.02, 4.0, 6.0, 1.1)
    top = height_field(g, 1.2, ht, gt, z0=0.3, name="slab_top", material=Dielectric(1.5))
    bottom = height_field(g, 1.2, hb, gb, z0=0.1, down=True, name="slab_bottom", material=Dielectric(1.5))
    fh, fg = _flat()
    floor = height_field(1, 4.0, fh, fg, z0=-0.5, name="floor", material=Diffuse((0.8, 0.8, 0.8)))
    light = PointLight(np.array([0.1, 0.05, 2.0]), (8.0, 8.0, 8.0))
    cam = PerspectiveCamera(np.array([0.0, -2.4, 1.4]), np.array([0.0, 0.0, -0.3]), np.array([0.0, 0.0, 1.0]),
                            45.0, width, height)
    return Scene([top, bottom, floor], [light], cam, "slab", ("TT",)).validate()


def _weld(P, N, F, decimals=12):
    """Merges vertices with equal positions (rounded to `decimals`), so that a mesh built face by
    face is closed where its pieces meet; the first vertex's normal is kept."""
    key = np.round(P, decimals)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return P[first], N[first], inverse.reshape(-1)[F]


def cube_sphere(triangles: int, radius: float, center, name="sphere", material=None) -> Mesh:
    """A closed sphere of about `triangles` triangles (12 n^2): each face of a cube cut into an
    n x n grid, mapped to the sphere by equal angles (triangles of nearly equal size, no poles);
    exact normals, pointing out."""
    n = max(1, int(round(math.sqrt(triangles / 12))))
    t = np.tan(np.linspace(-np.pi / 4, np.pi / 4, n + 1))
    A, B = np.meshgrid(t, t, indexing="ij")
    one = np.ones_like(A)
    P, Q = [], []
    # the six faces (a, b) -> point, oriented so that (d/da x d/db) points out
    for axis in range(3):
        for sign in (1.0, -1.0):
            c = [None, None, None]
            c[axis] = sign * one
            c[(axis + 1) % 3] = A if sign > 0 else B
            c[(axis + 2) % 3] = B if sign > 0 else A
            idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1) + sum(len(p) for p in P)
            Q.append(np.stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()], 1))
            P.append(np.stack(c, -1).reshape(-1, 3))
    U = np.concatenate(P)
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    a, b, c, d = np.concatenate(Q).T
    # Each quad is cut along the diagonal that keeps the surface convex (its four corners lie on
    # the sphere, so one diagonal folds outwards and the other inwards; symmetric quads are flat).
    fold = np.einsum("ij,ij->i", U[d] - U[a], np.cross(U[b] - U[a], U[c] - U[a])) > 0
    F = np.concatenate([np.where(fold[:, None], np.stack([a, b, d], 1), np.stack([a, b, c], 1)),
                        np.where(fold[:, None], np.stack([b, c, d], 1), np.stack([a, c, d], 1))])
    Pw, Nw, Fw = _weld(np.asarray(center, float) + radius * U, U, F)
    return Mesh(Pw, Nw, Fw.astype(np.int64), material if material is not None else Diffuse(), name)


def half_cylinder(triangles: int, radius: float, height: float, name="ring", material=None) -> Mesh:
    """The inside of half a vertical cylinder (axis z, angles 0 to pi: the half at y >= 0), from
    z = 0 to `height`, as a concave mirror: about `triangles` triangles, exact normals pointing
    to the axis."""
    rows = max(1, int(round(math.sqrt(triangles / (2.0 * math.pi * radius / height)))))
    cols = max(1, int(round(triangles / (2 * rows))))
    th = np.linspace(0.0, np.pi, cols + 1)
    z = np.linspace(0.0, height, rows + 1)
    T, Z = np.meshgrid(th, z, indexing="ij")
    P = np.stack([radius * np.cos(T), radius * np.sin(T), Z], -1).reshape(-1, 3)
    N = np.stack([-np.cos(T), -np.sin(T), np.zeros_like(T)], -1).reshape(-1, 3)
    idx = np.arange((cols + 1) * (rows + 1)).reshape(cols + 1, rows + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    F = np.concatenate([np.stack([a, c, b], 1), np.stack([a, d, c], 1)])  # winding along the inward normals
    return Mesh(P, N, F.astype(np.int64), material if material is not None else Conductor(), name)


def make_ring(triangles: int = 570, width: int = 256, height: int = 256) -> Scene:
    """A concave gold mirror, half a cylinder standing on a diffuse floor, lit by a point light
    on the cylinder's circle at the open side: the cardioid caustic of one reflection (chain R)
    and the arcs of two (RR) on the floor inside, as in the SMS and Specular Polynomials
    papers."""
    ring = half_cylinder(triangles, 1.0, 0.5, material=Conductor())
    fh, fg = _flat()
    floor = height_field(1, 6.0, fh, fg, z0=0.0, name="floor", material=Diffuse((0.8, 0.8, 0.8)))
    light = PointLight(np.array([0.0, -1.0, 0.8]), (3.0, 3.0, 3.0))
    cam = PerspectiveCamera(np.array([0.0, -2.4, 2.6]), np.array([0.0, 0.25, 0.0]), np.array([0.0, 0.0, 1.0]),
                            45.0, width, height)
    return Scene([ring, floor], [light], cam, "ring", ("R", "RR")).validate()


def make_ball(triangles: int = 2028, width: int = 256, height: int = 256) -> Scene:
    """A smooth glass ball (eta 1.5, a closed mesh) above a diffuse floor, a point light above
    and to the side: the ball's focused caustic through both surfaces (chain TT) and the faint
    reflection off its outside (R) on the floor."""
    ball = cube_sphere(triangles, 0.5, (0.0, 0.0, 0.75), name="ball", material=Dielectric(1.5))
    fh, fg = _flat()
    floor = height_field(1, 6.0, fh, fg, z0=0.0, name="floor", material=Diffuse((0.8, 0.8, 0.8)))
    light = PointLight(np.array([-1.0, 0.3, 2.6]), (6.0, 6.0, 6.0))
    cam = PerspectiveCamera(np.array([0.4, -2.6, 1.5]), np.array([0.3, 0.0, 0.3]), np.array([0.0, 0.0, 1.0]),
                            45.0, width, height)
    return Scene([ball, floor], [light], cam, "ball", ("R", "TT")).validate()


BUILTIN = {"plane": make_plane, "pool": make_pool, "slab": make_slab, "ring": make_ring, "ball": make_ball}


def builtin(name: str, triangles: int = 2048, width: int = 256, height: int = 256) -> Scene:
    if name not in BUILTIN:
        raise SceneError(f"unknown built-in scene {name!r}; choose one of: {', '.join(sorted(BUILTIN))}")
    return BUILTIN[name](triangles, width, height)


# --- Mitsuba 3 -------------------------------------------------------------------------------

def _mitsuba():
    try:
        import mitsuba as mi
    except ImportError as exc:  # pragma: no cover - mitsuba is a dependency of the test extra
        raise SceneError("reading or writing Mitsuba scenes needs the 'mitsuba' package "
                         "(pip install mitsuba)") from exc
    if mi.variant() is None:
        mi.set_variant("scalar_rgb")
    return mi


def _rgb(v):
    v = np.ravel(np.asarray(v, float))
    return tuple(float(x) for x in (np.repeat(v, 3) if v.size == 1 else v[:3]))


_SUPPORTED_BSDFS = {"SmoothDiffuse": "diffuse", "SmoothConductor": "conductor", "SmoothDielectric": "dielectric"}


def load_mitsuba(path: str) -> Scene:
    """A scene from a Mitsuba 3 XML file: meshes in world space with their normals (faceted
    meshes get area-weighted vertex normals), diffuse / conductor / dielectric BSDFs (smooth;
    others are refused by name), point lights and sphere area lights, the first perspective
    sensor; area emitters on spheres and rectangles. Raises SceneError with one line for a missing or malformed file, unsupported
    plugins, bad meshes and a missing camera."""
    if not os.path.isfile(path):
        raise SceneError(f"{path}: no such file")
    mi = _mitsuba()
    try:
        ms = mi.load_file(path)
    except Exception as exc:  # Mitsuba reports XML, plugin and mesh errors as RuntimeError
        msg = " ".join(str(exc).split())
        raise SceneError(f"{path}: Mitsuba could not load the scene: {msg[:300]}") from None
    meshes, lights = [], []
    for shape in ms.shapes():
        name = shape.id() or f"shape{len(meshes)}"
        if shape.is_emitter():
            cls = shape.class_name()
            if cls not in ("Sphere", "Rectangle"):
                raise SceneError(f"{path}: shape {name!r}: area emitters are supported on spheres and rectangles "
                                 f"only, not on {cls}")
            params = mi.traverse(shape)
            m = np.array(params["to_world"].matrix, float) if "to_world" in params else np.eye(4)
            ep = mi.traverse(shape.emitter())
            if "radiance.value" not in ep:
                raise SceneError(f"{path}: shape {name!r}: only a constant (rgb or spectrum) area radiance is supported")
            radiance = _rgb(ep["radiance.value"])
            if cls == "Sphere":
                lights.append(SphereLight(m[:3, 3].copy(), float(np.linalg.norm(m[:3, 0])), radiance))
            else:
                u, v = m[:3, 0].copy(), m[:3, 1].copy()
                # Mitsuba's normal is to_world's inverse transpose applied to +z: along u x v for
                # an orientation-preserving transform, against it otherwise
                if np.linalg.det(m[:3, :3]) < 0:
                    u, v = v, u
                lights.append(RectangleLight(m[:3, 3].copy(), u, v, radiance))
            continue
        if not shape.is_mesh():
            raise SceneError(f"{path}: shape {name!r}: unsupported shape plugin {shape.class_name()} "
                             "(use a triangle mesh)")
        bsdf = shape.bsdf()
        kind = _SUPPORTED_BSDFS.get(bsdf.class_name())
        if kind is None:
            raise SceneError(f"{path}: shape {name!r}: unsupported BSDF plugin {bsdf.class_name()} "
                             "(supported: diffuse, conductor, dielectric)")
        bp = mi.traverse(bsdf)
        if kind == "diffuse":
            mat = Diffuse(_rgb(bp["reflectance.value"]))
        elif kind == "conductor":
            mat = Conductor(_rgb(bp["eta.value"]), _rgb(bp["k.value"]), _rgb(bp["specular_reflectance.value"]))
        else:
            mat = Dielectric(float(np.ravel(bp["eta"])[0]))
        P = np.array(shape.vertex_positions_buffer(), float).reshape(-1, 3)
        F = np.array(shape.faces_buffer(), np.int64).reshape(-1, 3)
        if shape.has_vertex_normals():
            N = np.array(shape.vertex_normals_buffer(), float).reshape(-1, 3)
        else:
            N = np.zeros_like(P)
            fn = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
            for k in range(3):
                np.add.at(N, F[:, k], fn)
        lengths = np.linalg.norm(N, axis=1, keepdims=True)
        N = np.divide(N, lengths, out=np.zeros_like(N), where=lengths > 0)
        meshes.append(Mesh(P, N, F, mat, name))
    for em in ms.emitters():
        cls = em.class_name()
        if cls == "PointLight":
            ep = mi.traverse(em)
            lights.append(PointLight(np.array(ep["position"], float).ravel()[:3], _rgb(ep["intensity.value"])))
        elif cls == "AreaLight":
            continue  # attached to a shape, handled above
        else:
            raise SceneError(f"{path}: unsupported emitter plugin {cls} (supported: point, area on a sphere or rectangle)")
    sensors = ms.sensors()
    if not sensors:
        raise SceneError(f"{path}: the scene has no sensor (camera)")
    sensor = sensors[0]
    if sensor.class_name() != "PerspectiveCamera":
        raise SceneError(f"{path}: unsupported sensor plugin {sensor.class_name()} (supported: perspective)")
    sp = mi.traverse(sensor)
    m = np.array(sp["to_world"].matrix, float)
    origin = m[:3, 3].copy()
    forward, up = m[:3, 2].copy(), m[:3, 1].copy()
    w, h = (int(x) for x in sensor.film().size())
    cam = PerspectiveCamera(origin, origin + forward, up, float(sp["x_fov"]), w, h)
    chains = tuple(c for c, kind in (("R", Conductor), ("T", Dielectric)) if any(isinstance(m.material, kind) for m in meshes))
    return Scene(meshes, lights, cam, os.path.splitext(os.path.basename(path))[0], chains or ("R", "T")).validate()


def _write_ply(path, P, N, F):
    """A binary little-endian PLY with float positions and normals (what Mitsuba reads)."""
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(P)}\n"
              "property float x\nproperty float y\nproperty float z\n"
              "property float nx\nproperty float ny\nproperty float nz\n"
              f"element face {len(F)}\nproperty list uchar int vertex_indices\nend_header\n")
    verts = np.hstack([P, N]).astype("<f4")
    faces = np.zeros(len(F), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    faces["n"] = 3
    faces["i"] = F
    with open(path, "wb") as fh:
        fh.write(header.encode("ascii"))
        fh.write(verts.tobytes())
        fh.write(faces.tobytes())


def _atomic_write(path, text):
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=os.path.basename(path))
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600
    os.replace(tmp, path)


def export_mitsuba(scene: Scene, path: str, spp: int = 64, max_depth: int = 8, integrator: str = "ptracer") -> str:
    """Writes `path` (a Mitsuba 3 XML scene) and one PLY per mesh beside it, so that Mitsuba
    renders the same scene; returns `path`."""
    scene.validate()
    base = os.path.splitext(os.path.abspath(path))[0]
    rgb = lambda v: ", ".join(f"{x:.9g}" for x in v)  # noqa: E731
    vec = lambda v: ", ".join(f"{float(x):.17g}" for x in v)  # noqa: E731
    lines = ['<scene version="3.0.0">',
             f'  <integrator type="{integrator}"><integer name="max_depth" value="{max_depth}"/></integrator>']
    cam = scene.camera
    lines += ['  <sensor type="perspective">',
              f'    <float name="fov" value="{cam.fov:.17g}"/><string name="fov_axis" value="x"/>',
              f'    <transform name="to_world"><lookat origin="{vec(cam.origin)}" target="{vec(cam.target)}" '
              f'up="{vec(cam.up)}"/></transform>',
              f'    <sampler type="independent"><integer name="sample_count" value="{spp}"/></sampler>',
              f'    <film type="hdrfilm"><integer name="width" value="{cam.width}"/>'
              f'<integer name="height" value="{cam.height}"/><rfilter type="box"/></film>',
              '  </sensor>']
    for i, m in enumerate(scene.meshes):
        ply = f"{base}.mesh{i}.ply"
        _write_ply(ply, np.asarray(m.positions, float), np.asarray(m.normals, float), np.asarray(m.faces))
        mat = m.material
        if isinstance(mat, Diffuse):
            bsdf = f'<bsdf type="diffuse"><rgb name="reflectance" value="{rgb(mat.albedo)}"/></bsdf>'
        elif isinstance(mat, Conductor):
            bsdf = (f'<bsdf type="conductor"><rgb name="eta" value="{rgb(mat.eta)}"/><rgb name="k" value="{rgb(mat.k)}"/>'
                    f'<rgb name="specular_reflectance" value="{rgb(mat.specular_reflectance)}"/></bsdf>')
        else:
            bsdf = (f'<bsdf type="dielectric"><float name="int_ior" value="{mat.eta:.17g}"/>'
                    '<float name="ext_ior" value="1"/></bsdf>')
        ident = re.sub(r"[^A-Za-z0-9_]", "_", m.name) or f"mesh{i}"
        lines.append(f'  <shape type="ply" id="{ident}"><string name="filename" value="{os.path.basename(ply)}"/>'
                     f'<boolean name="face_normals" value="false"/>{bsdf}</shape>')
    for light in scene.lights:
        if isinstance(light, PointLight):
            lines.append(f'  <emitter type="point"><point name="position" value="{vec(light.position)}"/>'
                         f'<rgb name="intensity" value="{rgb(light.intensity)}"/></emitter>')
        elif isinstance(light, SphereLight):
            lines.append(f'  <shape type="sphere"><point name="center" value="{vec(light.center)}"/>'
                         f'<float name="radius" value="{light.radius:.17g}"/>'
                         f'<emitter type="area"><rgb name="radiance" value="{rgb(light.radiance)}"/></emitter></shape>')
        else:
            u, v, c = (np.asarray(x, float) for x in (light.u, light.v, light.center))
            M = np.eye(4)
            M[:3, 0], M[:3, 1], M[:3, 2], M[:3, 3] = u, v, light.normal, c
            lines.append(f'  <shape type="rectangle"><transform name="to_world"><matrix value="{vec(M.ravel())}"/>'
                         f'</transform><emitter type="area"><rgb name="radiance" value="{rgb(light.radiance)}"/>'
                         '</emitter></shape>')
    lines.append("</scene>\n")
    _atomic_write(path, "\n".join(lines))
    return path
