"""Scenes for the renderer: triangle meshes with vertex normals and a material each,
point and small area lights, a pinhole camera. Built in (procedural `plane`, `pool`, `slab`,
`ring`, `ball`, `foil`, `mirror-pair`, `bumps`), or read from a Mitsuba 3 scene file through
the `mitsuba` package (variant `scalar_rgb`), and exportable to a Mitsuba 3 scene so that the
same scene renders in both. A scene analysis (`analyse_chains`: closed and convex meshes, what
lies inside them) finds which specular chains can find a path, the defaults of a loaded scene.

Units are the scene's own. Colours are linear RGB triples. Normals point to the outside of a
dielectric (index 1 there); a dielectric mesh carries the index of its inside.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import os
import re
import tempfile
from typing import Optional, Union

import numpy as np

from ._api import degenerate_triangles
from . import tessellate


class SceneError(ValueError):
    """A scene that cannot be used, with a one-line reason naming what is wrong."""


# Film bounds: the renderer keeps the image in float64 RGB (24 bytes a pixel), so 2^26 pixels
# (8192 x 8192) take 1.5 GiB, and a side of 16384 keeps every index in an int.
MAX_FILM_SIDE = 16384
MAX_FILM_PIXELS = 1 << 26
# Specular triangles of a built-in scene.
MAX_TRIANGLES = 2_000_000


# --- materials, lights, camera ---------------------------------------------------------------

@dataclasses.dataclass
class Checkerboard:
    """Mitsuba's `checkerboard` texture: color0 where the fractional parts of the transformed
    texture coordinates (to_uv, a 3 x 3 affine matrix, applied to (u, v, 1)) are both above 0.5
    or both not, color1 elsewhere."""
    color0: tuple = (0.4, 0.4, 0.4)
    color1: tuple = (0.2, 0.2, 0.2)
    to_uv: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(3))


@dataclasses.dataclass
class Bitmap:
    """Mitsuba's `bitmap` texture: (height, width, 3) linear RGB texels, row 0 at v in
    [0, 1 / height), looked up bilinearly (texel centres at (i + 1/2) / width) or at the nearest
    texel, with wrap "repeat", "mirror" or "clamp", after to_uv."""
    texels: np.ndarray
    bilinear: bool = True
    wrap: str = "repeat"
    to_uv: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(3))


Texture = Union[Checkerboard, Bitmap]
WRAP_MODES = ("repeat", "mirror", "clamp")


@dataclasses.dataclass
class Diffuse:
    """A Lambertian surface of reflectance `albedo`, or `texture` (a Checkerboard or Bitmap,
    evaluated at the mesh's texture coordinates) where one is given. As Mitsuba's `diffuse`, it
    is lit and seen only on the side its shading normals face (black from behind) unless
    `twosided` (Mitsuba's `twosided` wrapper)."""
    albedo: tuple = (0.8, 0.8, 0.8)
    twosided: bool = False
    texture: Optional[Texture] = None


@dataclasses.dataclass
class Conductor:
    """A smooth conductor: complex index eta + i k per RGB channel (Fresnel), times
    `specular_reflectance`. As Mitsuba's `conductor`, it reflects only on the side its shading
    normals face (black from behind) unless `twosided`."""
    eta: tuple = (0.143, 0.374, 1.442)  # gold (RGB)
    k: tuple = (3.983, 2.385, 1.603)
    specular_reflectance: tuple = (1.0, 1.0, 1.0)
    twosided: bool = False


@dataclasses.dataclass
class RoughConductor:
    """Mitsuba's `roughconductor` (isotropic): microfacets of roughness `alpha` distributed as
    "beckmann" (Mitsuba's default) or "ggx", conductor Fresnel eta + i k, times
    `specular_reflectance`; one-sided unless `twosided`. A receiver: it shows direct light and
    the caustics that reach it with its glossy BSDF; the light it scatters on to other surfaces
    is not rendered (it casts no exact chain), and the CLI's summary says so."""
    eta: tuple = (0.143, 0.374, 1.442)
    k: tuple = (3.983, 2.385, 1.603)
    specular_reflectance: tuple = (1.0, 1.0, 1.0)
    alpha: float = 0.1
    distribution: str = "beckmann"
    twosided: bool = False


@dataclasses.dataclass
class Plastic:
    """Mitsuba's `plastic`: a Lambertian base of `diffuse_reflectance` (or `texture`) under a
    smooth dielectric coating of index `eta` (int_ior / ext_ior; Mitsuba's default is
    polypropylene in air), whose mirror reflection is scaled by `specular_reflectance`;
    `nonlinear` as Mitsuba's; one-sided unless `twosided`. A receiver: direct light and caustics
    reach its base through the coating, and camera rays see the coating's reflection; the light
    the coating reflects on to other surfaces is not rendered, and the CLI's summary says so."""
    diffuse_reflectance: tuple = (0.5, 0.5, 0.5)
    specular_reflectance: tuple = (1.0, 1.0, 1.0)
    eta: float = 1.49 / 1.000277
    nonlinear: bool = False
    twosided: bool = False
    texture: Optional[Texture] = None


@dataclasses.dataclass
class RoughPlastic:
    """Mitsuba's `roughplastic`: the Lambertian base of `Plastic` under a rough dielectric coating
    of index `eta`, microfacets of roughness `alpha` distributed as "beckmann" (Mitsuba's
    default) or "ggx". Its BSDF is the coating's glossy reflection (times
    `specular_reflectance`) plus the base's light through the coating's rough transmittance,
    tabulated as Mitsuba tabulates it (render/microfacet.hpp); one-sided unless `twosided`. A
    receiver: direct light and caustics reach it with that BSDF; the light it scatters on to
    other surfaces is not rendered, and the CLI's summary says so."""
    diffuse_reflectance: tuple = (0.5, 0.5, 0.5)
    specular_reflectance: tuple = (1.0, 1.0, 1.0)
    eta: float = 1.49 / 1.000277
    alpha: float = 0.1
    distribution: str = "beckmann"
    nonlinear: bool = False
    twosided: bool = False
    texture: Optional[Texture] = None


@dataclasses.dataclass
class Dielectric:
    """A smooth dielectric interface with index `eta` inside and 1 outside."""
    eta: float = 1.5


Material = Union[Diffuse, Conductor, Dielectric, RoughConductor, Plastic, RoughPlastic]


@dataclasses.dataclass
class PointLight:
    position: np.ndarray
    intensity: tuple = (1.0, 1.0, 1.0)  # radiant intensity (W / sr per channel)


@dataclasses.dataclass
class SpotLight(PointLight):
    """Mitsuba's `spot`: a point light sending `intensity` (W / sr) along `direction`, all of it
    within `beam_width` degrees of it (default three quarters of the cutoff), none beyond
    `cutoff_angle` degrees, falling linearly in the angle between."""
    direction: np.ndarray = dataclasses.field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))
    cutoff_angle: float = 20.0
    beam_width: Optional[float] = None

    @property
    def beam(self) -> float:
        return 0.75 * self.cutoff_angle if self.beam_width is None else self.beam_width


@dataclasses.dataclass
class ConstantLight:
    """Mitsuba's `constant` emitter: `radiance` (W / m^2 / sr per channel) from every direction
    at infinity. The renderer samples its direct light (RenderConfig's light samples per pixel
    sample) and shows it where camera rays leave the scene; it casts no caustics."""
    radiance: tuple = (1.0, 1.0, 1.0)


@dataclasses.dataclass
class EnvironmentMap:
    """Mitsuba's `envmap`: an equirectangular image (height, width, 3) of linear radiance at
    infinity, times `scale`, oriented by `to_world` (3 x 3, a rotation: the map's +y pole is its
    second column). Looked up as Mitsuba does (environment.hpp); direct light from it is sampled
    as a constant environment's; it casts no caustics."""
    texels: np.ndarray
    scale: float = 1.0
    to_world: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(3))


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
    # a camera transform with a reflection (Mitsuba's to_world with a negative determinant, as
    # `<scale x="-1"/>` gives): the film's x runs along up x forward instead of forward x up
    mirror: bool = False

    def pixel_rays(self, jx: float = 0.5, jy: float = 0.5) -> np.ndarray:
        """(height, width, 3) directions (not unit) of the rays through the pixel centres (or
        through the points (jx, jy) of each pixel, in [0, 1)^2 from its top-left corner), row 0
        at the top: the renderer's pinhole model (forward + sx right + sy up, with sx, sy
        spanning tan(fov / 2) across the width and its share of it across the height; right is
        forward x up, or its opposite for a mirroring camera)."""
        origin, target, up = (np.asarray(x, float) for x in (self.origin, self.target, self.up))
        f = (target - origin) / np.linalg.norm(target - origin)
        r = np.cross(f, up)
        r /= np.linalg.norm(r)
        u = np.cross(r, f)
        if self.mirror:
            r = -r
        tx = np.tan(np.radians(self.fov) / 2)
        ty = tx * self.height / self.width
        ys, xs = np.mgrid[0:self.height, 0:self.width]
        sx = (2 * (xs + jx) / self.width - 1) * tx
        sy = (1 - 2 * (ys + jy) / self.height) * ty
        return f + sx[..., None] * r + sy[..., None] * u


@dataclasses.dataclass
class Mesh:
    """Vertices (V, 3), unit vertex normals (V, 3), faces (F, 3) of vertex indices, and texture
    coordinates (V, 2) or None (a face's barycentrics, as Mitsuba has it without them)."""
    positions: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    material: Material
    name: str = "mesh"
    texcoords: Optional[np.ndarray] = None

    @property
    def specular(self) -> bool:
        return isinstance(self.material, (Conductor, Dielectric))


@dataclasses.dataclass
class Scene:
    """Meshes, lights and a camera. `chains`: the specular chains a render gathers by default.
    The built-in scenes name theirs; a loaded scene gets those `analyse_chains` finds possible
    within its integrator's max_depth, and `left_out` says which chains its materials allowed
    but the analysis proved pathless, and why (chain -> reason)."""
    meshes: list
    lights: list
    camera: PerspectiveCamera
    name: str = "scene"
    chains: tuple = ("R", "T")
    left_out: dict = dataclasses.field(default_factory=dict)

    def validate(self) -> "Scene":
        """Raises SceneError naming the first defect: no camera, no light, NaN/inf values,
        indices out of range, zero normals, degenerate triangles, bad material parameters."""
        if self.camera is None:
            raise SceneError(f"{self.name}: the scene has no camera (sensor)")
        if not self.meshes:
            raise SceneError(f"{self.name}: the scene has no shapes (triangle meshes) to render")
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
        if not isinstance(cam.mirror, (bool, np.bool_)):
            raise SceneError(f"camera: mirror must be True or False, got {cam.mirror!r}")
        if not (0 < cam.fov < 180):
            raise SceneError(f"camera: fov must be in (0, 180) degrees, got {cam.fov}")
        check_film(cam.width, cam.height)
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
            if m.texcoords is not None:
                uv = np.asarray(m.texcoords)
                if uv.shape != (len(p), 2) or not np.all(np.isfinite(uv)):
                    raise SceneError(f"mesh {m.name!r}: texcoords must be (V, 2) finite numbers")
            flat = degenerate_triangles(p[f])
            if np.any(flat):
                bad = int(np.argmax(flat))
                raise SceneError(f"mesh {m.name!r}: face {bad} (vertices {f[bad].tolist()}) has zero area "
                                 "(collinear or coincident vertices)")
            _check_material(m)
        return self


def _check_material(mesh):
    """SceneError naming the mesh and the parameter where a material's values are not finite and
    in range (Mitsuba loads a NaN index of refraction; the Fresnel terms would then be NaN)."""
    mat = mesh.material

    def channels(name, positive=False):
        x = np.asarray(getattr(mat, name), float)
        if x.shape != (3,) or not np.all(np.isfinite(x)) or np.any(x < 0) or (positive and np.any(x == 0)):
            raise SceneError(f"mesh {mesh.name!r}: {type(mat).__name__.lower()} {name} must be 3 finite numbers "
                             f"{'> 0' if positive else '>= 0'}, got {getattr(mat, name)!r}")
        return x

    kind = type(mat).__name__.lower()
    if isinstance(mat, (Diffuse, Conductor, RoughConductor, Plastic, RoughPlastic)) and \
            not isinstance(mat.twosided, (bool, np.bool_)):
        raise SceneError(f"mesh {mesh.name!r}: {kind} twosided must be True or False, got {mat.twosided!r}")
    if isinstance(mat, (RoughConductor, RoughPlastic)):
        if not (isinstance(mat.alpha, (int, float, np.floating)) and np.isfinite(mat.alpha) and mat.alpha > 0):
            raise SceneError(f"mesh {mesh.name!r}: {kind} alpha must be finite and > 0, got {mat.alpha!r}")
        if mat.distribution not in ("beckmann", "ggx"):
            raise SceneError(f"mesh {mesh.name!r}: {kind} distribution must be 'beckmann' or 'ggx', "
                             f"got {mat.distribution!r}")
    if isinstance(mat, Diffuse):
        channels("albedo")
        _check_texture(mesh, mat.texture)
    elif isinstance(mat, (Plastic, RoughPlastic)):
        channels("diffuse_reflectance")
        channels("specular_reflectance")
        _check_texture(mesh, mat.texture)
        if not (isinstance(mat.eta, (int, float, np.floating)) and 1e-4 <= mat.eta <= 1e4 and mat.eta != 1):
            raise SceneError(f"mesh {mesh.name!r}: {kind} eta must be in [1e-4, 1e4] and != 1 (real coatings: 1.3 to "
                             f"2.5), got {mat.eta!r}")
        if isinstance(mat, Plastic) and not 0 <= _fresnel_diffuse_reflectance(1 / mat.eta) < 1:
            raise SceneError(f"mesh {mesh.name!r}: plastic eta {mat.eta:g} is outside the range of Mitsuba's fit of "
                             f"the coating's internal reflectance ({_fresnel_diffuse_reflectance(1 / mat.eta):.3g} "
                             "there, not in [0, 1): its BSDF would be negative or infinite); roughplastic has no such "
                             "limit")
        if not isinstance(mat.nonlinear, (bool, np.bool_)):
            raise SceneError(f"mesh {mesh.name!r}: {kind} nonlinear must be True or False, got {mat.nonlinear!r}")
    elif isinstance(mat, (Conductor, RoughConductor)):
        eta, k = channels("eta"), channels("k")
        channels("specular_reflectance")
        if np.any((eta == 0) & (k == 0)):
            raise SceneError(f"mesh {mesh.name!r}: conductor eta + i k must not be 0 in any channel")
    elif isinstance(mat, Dielectric):
        if not (np.isfinite(mat.eta) and mat.eta > 0 and mat.eta != 1):
            raise SceneError(f"mesh {mesh.name!r}: dielectric eta must be finite, > 0 and != 1, got {mat.eta!r}")
    else:
        raise SceneError(f"mesh {mesh.name!r}: unsupported material {type(mat).__name__}")


def _fresnel_diffuse_reflectance(eta: float) -> float:
    """Mitsuba's fit (Egan and Hilgeman 1973) of the diffuse Fresnel reflectance of an interface of
    relative index eta, as render/receiver_bsdf.hpp evaluates it: a smooth plastic's internal
    reflectance at eta = 1 / its index. It leaves [0, 1) above an index of about 3.9."""
    if eta < 1:
        return 0.0636 / eta + eta * (eta * -1.4399 + 0.7099) + 0.6681
    r = 1 / eta
    return 0.919317 - 3.4793 * r + 6.75335 * r ** 2 - 7.80989 * r ** 3 + 4.98554 * r ** 4 - 1.36881 * r ** 5


def _check_texture(mesh, tex):
    """SceneError naming the mesh and the field where a diffuse texture is not usable."""
    if tex is None:
        return
    at = f"mesh {mesh.name!r}: {type(tex).__name__.lower()}"
    if not isinstance(tex, (Checkerboard, Bitmap)):
        raise SceneError(f"mesh {mesh.name!r}: texture must be a Checkerboard or a Bitmap, got {type(tex).__name__}")
    m = np.asarray(tex.to_uv, float)
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        raise SceneError(f"{at} to_uv must be a 3 x 3 matrix of finite numbers")
    if isinstance(tex, Checkerboard):
        for name in ("color0", "color1"):
            x = np.asarray(getattr(tex, name), float)
            if x.shape != (3,) or not np.all(np.isfinite(x)) or np.any(x < 0):
                raise SceneError(f"{at} {name} must be 3 finite numbers >= 0")
        return
    t = np.asarray(tex.texels)
    if t.ndim != 3 or t.shape[2] != 3 or min(t.shape[:2]) < 1 or max(t.shape[:2]) > 65536 or \
            not np.all(np.isfinite(t)) or np.any(t < 0):
        raise SceneError(f"{at} texels must be (height, width, 3) finite numbers >= 0, sides 1 to 65536")
    if tex.wrap not in WRAP_MODES or not isinstance(tex.bilinear, (bool, np.bool_)):
        raise SceneError(f"{at} wrap must be one of {', '.join(WRAP_MODES)} and bilinear True or False")


def check_film(width, height):
    """Raises SceneError unless the film is width x height integers in 1..MAX_FILM_SIDE with at
    most MAX_FILM_PIXELS pixels."""
    if not all(isinstance(x, (int, np.integer)) and not isinstance(x, bool) for x in (width, height)):
        raise SceneError(f"camera: the film size must be integers, got {width!r} x {height!r}")
    if not (1 <= width <= MAX_FILM_SIDE and 1 <= height <= MAX_FILM_SIDE) or width * height > MAX_FILM_PIXELS:
        raise SceneError(f"camera: film {width}x{height} is out of range (each side 1 to {MAX_FILM_SIDE}, "
                         f"at most {MAX_FILM_PIXELS} pixels)")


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
        if isinstance(light, SpotLight):
            if np.linalg.norm(vec("direction")) == 0:
                raise SceneError(f"light {i}: spot direction must not be zero")
            if not (np.isfinite(light.cutoff_angle) and 0 < light.cutoff_angle < 180 and np.isfinite(light.beam)
                    and 0 < light.beam <= light.cutoff_angle):
                raise SceneError(f"light {i}: spot angles must satisfy 0 < beam_width <= cutoff_angle < 180 degrees, "
                                 f"got {light.beam!r} and {light.cutoff_angle!r}")
    elif isinstance(light, ConstantLight):
        colour("radiance")
    elif isinstance(light, EnvironmentMap):
        t = np.asarray(light.texels)
        if t.ndim != 3 or t.shape[2] != 3 or t.shape[0] < 2 or t.shape[1] < 1 or max(t.shape[:2]) > 65536 or \
                not np.all(np.isfinite(t)) or np.any(t < 0):
            raise SceneError(f"light {i}: envmap texels must be (height >= 2, width, 3) finite numbers >= 0")
        m = np.asarray(light.to_world, float)
        if m.shape != (3, 3) or not np.all(np.isfinite(m)) or not abs(np.linalg.det(m)) > 1e-12:
            raise SceneError(f"light {i}: envmap to_world must be an invertible 3 x 3 matrix")
        if not (np.isfinite(light.scale) and light.scale >= 0):
            raise SceneError(f"light {i}: envmap scale must be finite and >= 0, got {light.scale!r}")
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

def _check_triangles(triangles) -> int:
    if isinstance(triangles, bool) or not isinstance(triangles, (int, np.integer)) or \
            not 2 <= triangles <= MAX_TRIANGLES:
        raise SceneError(f"triangles: expected 2 to {MAX_TRIANGLES} specular triangles, got {triangles!r}")
    return int(triangles)


def _grid_for(triangles: int) -> int:
    return max(1, int(round(math.sqrt(_check_triangles(triangles) / 2))))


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
    h, grad = _waves(0.04, 5.0, 4.0)
    return _gold_sheet(h, grad, triangles, width, height, "plane")


def _gold_sheet(h, grad, triangles, width, height, name) -> Scene:
    """The gold height field z = 0.8 + h(x, y) over [-0.8, 0.8]^2, facing down to a diffuse
    floor at z = 0, a point light between them, the camera above and in front: `plane`'s
    layout, one reflection (chain R) from the light to the floor."""
    gold = height_field(_grid_for(triangles), 1.6, h, grad, z0=0.8, down=True, name="gold", material=Conductor())
    fh, fg = _flat()
    floor = height_field(1, 6.0, fh, fg, z0=0.0, name="floor", material=Diffuse((0.8, 0.8, 0.8)))
    light = PointLight(np.array([0.0, 0.0, 0.45]), (4.0, 4.0, 4.0))
    cam = PerspectiveCamera(np.array([0.0, -2.6, 1.9]), np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]),
                            45.0, width, height)
    return Scene([gold, floor], [light], cam, name, ("R",)).validate()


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


ALUMINIUM = dict(eta=(1.657, 0.880, 0.521), k=(9.224, 6.270, 4.837))  # Mitsuba's "Al" at R, G, B


def _crumples(seed: int, waves: int = 60, slope: float = 0.5):
    """A crumpled sheet's height field: `waves` plane waves of random directions and phases,
    wavenumbers 10 to 120 spread evenly in log, amplitudes falling as 1 / k^1.5 and scaled so that
    the rms slope is `slope` (steep enough that the normals turn a glint's way all over the
    sheet); seeded. Returns (height, gradient)."""
    rng = np.random.default_rng(seed)
    k = np.exp(rng.uniform(np.log(10.0), np.log(120.0), waves))
    theta = rng.uniform(0.0, 2.0 * np.pi, waves)
    phase = rng.uniform(0.0, 2.0 * np.pi, waves)
    amp = k ** -1.5
    amp *= slope / np.sqrt(0.5 * np.sum((amp * k) ** 2))
    return _wave_sum(amp, k * np.cos(theta), k * np.sin(theta), phase)


def _wave_sum(amp, kx, ky, phase):
    """The height field sum_i amp_i sin(kx_i x + ky_i y + phase_i) and its exact gradient, one
    wave at a time over the whole grid (a grid-by-waves array would take gigabytes at a million
    triangles). Returns (height, gradient)."""
    def h(x, y):
        return sum(a * np.sin(u * x + v * y + p) for a, u, v, p in zip(amp, kx, ky, phase))

    def g(x, y):
        gx = gy = 0
        for a, u, v, p in zip(amp, kx, ky, phase):
            c = a * np.cos(u * x + v * y + p)
            gx = gx + c * u
            gy = gy + c * v
        return gx, gy

    return h, g


def _bumps(seed: int, amplitude: float, waves: int, k):
    """Fine random bumps: `waves` plane waves of random directions and phases, wavenumbers
    spread evenly in log over k, amplitudes falling as 1 / k^2 (each wave bends the surface
    alike, and curvature is what focuses light into caustics) and scaled to sum to `amplitude`,
    so that |height| <= amplitude everywhere; seeded. Returns (height, gradient)."""
    rng = np.random.default_rng(seed)
    kk = np.exp(rng.uniform(np.log(k[0]), np.log(k[1]), waves))
    theta = rng.uniform(0.0, 2.0 * np.pi, waves)
    phase = rng.uniform(0.0, 2.0 * np.pi, waves)
    amp = kk ** -2.0
    amp *= amplitude / amp.sum()
    return _wave_sum(amp, kk * np.cos(theta), kk * np.sin(theta), phase)


# `bumps`' sheet: |height| <= BUMPS_AMPLITUDE (the waves' amplitudes sum to it)
BUMPS_AMPLITUDE = 0.012
BUMPS_SEED = 11


def bumps_height(amplitude: float = BUMPS_AMPLITUDE, seed: int = BUMPS_SEED):
    """`bumps`' height field and its gradient: 150 random waves of wavenumbers 50 to 100
    (wavelengths 0.06 to 0.13 on the 1.6-wide sheet: about 250 bumps, slopes up to 0.15). A
    curvature of about 2 folds the reflected light before it reaches the floor (the light 0.35
    below the sheet and the floor 0.8 below it: (1 + 0.8 / 0.35) / (2 * 0.8)); the waves' rms
    curvature is 1.9, and a third of the sheet bends past that in the focusing sense, so that
    the folds close into a network of separate sharp curves. Much flatter and few folds form,
    much rougher and they tangle into a glitter."""
    return _bumps(seed, amplitude, 150, (50.0, 100.0))


def make_bumps(triangles: int = 100352, width: int = 256, height: int = 256) -> Scene:
    """`plane` with fine random bumps (bumps_height) instead of two smooth waves, as the
    Specular Polynomials paper's Plane: its reflected caustic on the floor is a network of
    sharp folds (chain R), which sampling renders as fireflies. The default is 224 x 224 x 2
    triangles, enough to resolve every bump (seven or more grid cells a wavelength)."""
    h, grad = bumps_height()
    return _gold_sheet(h, grad, triangles, width, height, "bumps")


# make_foil's crumple for a strongly crushed sheet: facets tilted 47 degrees on average (the
# default 0.5: 22 degrees), as the Specular Polynomials authors' tin foil, whose facing facets
# make RR glints everywhere.
FOIL_CRUSHED = 1.5


def make_foil(triangles: int = 16928, width: int = 256, height: int = 256, crumple: float = 0.5) -> Scene:
    """Crumpled aluminium foil (a height field of random waves, interpolated normals) lit by a
    point light, seen from above at an angle: single-reflection glints (chain R), as the Specular
    Polynomials paper's tin foil (16,809 triangles at 256 x 256; the default here is the nearest
    grid, 92 x 92 x 2). `crumple`: the waves' rms slope (FOIL_CRUSHED: strongly crushed)."""
    if isinstance(crumple, bool) or not isinstance(crumple, (int, float, np.integer, np.floating)) \
            or not np.isfinite(crumple) or crumple <= 0:
        raise ValueError(f"crumple: expected a finite slope > 0, got {crumple!r}")
    h, grad = _crumples(7, slope=float(crumple))
    foil = height_field(_grid_for(triangles), 2.0, h, grad, name="foil", material=Conductor(**ALUMINIUM))
    light = PointLight(np.array([-0.6, 0.9, 1.6]), (2.0, 2.0, 2.0))
    cam = PerspectiveCamera(np.array([0.0, -1.9, 1.5]), np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]),
                            45.0, width, height)
    return Scene([foil], [light], cam, "foil", ("R",)).validate()


def bumpy_sphere(triangles: int, radius: float, center, seed: int = 3, slope: float = 0.6, name="object",
                 material=None) -> Mesh:
    """A closed sphere (cube_sphere) with its radius modulated by random waves over the sphere
    (48 waves, wavenumbers 20 to 40 per radius, amplitudes falling as 1 / k and scaled so that
    the rms slope is `slope`), normals averaged from the faces around each vertex (weighted by
    area): a detailed, non-convex metal object whose highlight breaks into glints."""
    base = cube_sphere(triangles, 1.0, (0.0, 0.0, 0.0))
    U = base.positions
    rng = np.random.default_rng(seed)
    waves = 48
    d = rng.normal(size=(waves, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    k = np.exp(rng.uniform(np.log(20.0), np.log(40.0), waves))
    amp = k ** -1.0
    amp *= slope / np.sqrt(0.5 * np.sum((amp * k) ** 2))
    phase = rng.uniform(0.0, 2.0 * np.pi, waves)
    bump = np.sin((U @ d.T) * k + phase) @ amp
    P = np.asarray(center, float) + radius * (1.0 + bump)[:, None] * U
    F = base.faces
    fn = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])  # area-weighted, outwards
    N = np.zeros_like(P)
    for j in range(3):
        np.add.at(N, F[:, j], fn)
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    return Mesh(P, N, F, material if material is not None else Conductor(), name)


def make_mirror_pair(triangles: int = 20000, width: int = 256, height: int = 256) -> Scene:
    """A bumpy gold object (bumpy_sphere, `triangles` of them) standing on a planar silver-like
    mirror, lit by a point light: the object's glints (chain R), and glints of two reflections
    (RR), object then mirror and mirror then object, as the Specular Polynomials paper's metal
    dragons on a mirror."""
    obj = bumpy_sphere(triangles, 0.4, (0.0, 0.0, 0.42), material=Conductor())
    fh, fg = _flat()
    mirror = height_field(1, 4.0, fh, fg, z0=0.0, name="mirror", material=Conductor(**ALUMINIUM))
    light = PointLight(np.array([0.9, -0.5, 1.4]), (2.0, 2.0, 2.0))
    cam = PerspectiveCamera(np.array([0.0, -2.4, 0.7]), np.array([0.0, 0.0, 0.15]), np.array([0.0, 0.0, 1.0]),
                            40.0, width, height)
    return Scene([obj, mirror], [light], cam, "mirror-pair", ("R", "RR")).validate()


BUILTIN = {"plane": make_plane, "pool": make_pool, "slab": make_slab, "ring": make_ring, "ball": make_ball,
           "foil": make_foil, "mirror-pair": make_mirror_pair, "bumps": make_bumps}


def builtin_triangles(name: str) -> int:
    """The specular triangles of the built-in scene `name` by default: its generator's own (2048
    for most; ring 570, ball 2028, foil 16,928, mirror-pair 20,000 and bumps 100,352, their
    reference settings)."""
    return inspect.signature(BUILTIN[name]).parameters["triangles"].default


def builtin(name: str, triangles: Optional[int] = None, width: int = 256, height: int = 256) -> Scene:
    """The built-in scene `name` with about `triangles` specular triangles (None: its own
    default, builtin_triangles) and a width x height film."""
    if name not in BUILTIN:
        raise SceneError(f"unknown built-in scene {name!r}; choose one of: {', '.join(sorted(BUILTIN))}")
    if triangles is None:
        triangles = builtin_triangles(name)
    _check_triangles(triangles)
    check_film(width, height)
    return BUILTIN[name](triangles, width, height)


# --- which chains can find a path: the scene analysis ----------------------------------------
#
# A render gathers, at every diffuse point, each chain it is given, and a chain of two vertices
# costs far more than one of one (triangle pairs instead of triangles), even where it finds
# nothing. The analysis below keeps, of the chains a scene's materials allow, those that can
# find a path; it leaves a chain out only where a geometric argument proves that no path exists.
# The arguments rest on the renderer's path space (render/renderer.hpp): a path runs from a
# light to a diffuse receiver through straight segments that meet no surface except at their
# ends (every segment is a shadow ray), a T vertex has its neighbours on opposite sides of its
# triangle's plane and an R vertex on the same side (METHOD.md, section 2).

CHAINS = ("R", "T", "RR", "RT", "TR", "TT")  # every chain the renderer gathers, in this order

# Why a chain is left out, one short clause per rule (the CLI prints them).
WHY_REFRACTIONS_PAIR = "closed dielectrics, lights and receivers outside: refractions pair up"
WHY_CONVEX = "one convex reflector, lights and receivers outside"
WHY_PLANAR = "all specular triangles in one plane"


def weld(positions, faces):
    """(positions, faces) with the vertices at equal positions (compared exactly, no tolerance)
    merged into one: PLY files split vertices where normals or texture coordinates change,
    which leaves a closed surface looking open."""
    P = np.asarray(positions, float).reshape(-1, 3)
    unique, inverse = np.unique(P, axis=0, return_inverse=True)
    return unique, inverse.reshape(-1)[np.asarray(faces, np.int64)]


def _twins(F):
    """Directed edges (a, b) of the faces (edge j of face f: vertices j and j + 1, at row
    j * len(F) + f) and, for each, the row of its reverse (b, a), or None when the faces do not
    close: an edge repeated in the same direction (a third face, or a neighbour wound the other
    way), or one without a reverse (a boundary), a face with a repeated vertex, or two faces on
    the same three vertices (a triangle doubled back to back encloses nothing, and a path
    through it would cross two faces at one vertex)."""
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    if np.any(E[:, 0] == E[:, 1]) or len(np.unique(np.sort(F, axis=1), axis=0)) < len(F):
        return E, None
    n = int(F.max()) + 1
    key = E[:, 0] * n + E[:, 1]
    order = np.argsort(key, kind="stable")
    sorted_keys = key[order]
    if np.any(sorted_keys[1:] == sorted_keys[:-1]):
        return E, None
    reverse = E[:, 1] * n + E[:, 0]
    at = np.minimum(np.searchsorted(sorted_keys, reverse), len(key) - 1)
    if not np.all(sorted_keys[at] == reverse):
        return E, None
    return E, order[at]


def is_closed(mesh: Mesh) -> bool:
    """Whether the mesh, welded (`weld`), is closed: every undirected edge is shared by exactly
    two faces, which traverse it in opposite directions (consistently wound, no boundary, no
    fins), and no two faces have the same three vertices. A closed mesh separates space into an
    inside and an outside."""
    _, F = weld(mesh.positions, mesh.faces)
    return _twins(F)[1] is not None


def _components(F) -> np.ndarray:
    """A label per vertex, the same for vertices joined through edges (and unique to each
    piece): labels spread to the smallest label of a neighbour, with pointer jumping, until
    nothing changes. Vertices of no face keep labels of their own."""
    label = np.arange(int(F.max()) + 1)
    a, b = np.concatenate([F[:, 0], F[:, 1]]), np.concatenate([F[:, 1], F[:, 2]])
    while True:
        low = np.minimum(label[a], label[b])
        new = label.copy()
        np.minimum.at(new, a, low)
        np.minimum.at(new, b, low)
        new = new[new]
        if np.array_equal(new, label):
            return label
        label = new


def _connected(F) -> bool:
    """Whether the faces form one piece."""
    return len(np.unique(_components(F)[np.unique(F)])) == 1


def is_convex(mesh: Mesh) -> bool:
    """Whether the mesh is the boundary of a convex body: welded, closed, connected, and locally
    convex, which for a connected closed surface means convex (Hadamard; van Heijenoort).
    Locally convex: at every edge the neighbouring face's far vertex lies on or behind the
    face's plane (outside taken from the winding, the sign of the enclosed volume), and at every
    vertex the face angles sum to at most 2 pi (the faces around it close up once, as around a
    convex corner, not twice). The tolerance is 1e-6 of the mesh's size or of its distance from
    the origin, whichever is larger (float32 files round positions to about 1e-7 of it)."""
    P, F = weld(mesh.positions, mesh.faces)
    E, twin = _twins(F)
    if twin is None or not _connected(F):
        return False
    A, B, C = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]
    volume = np.einsum("ij,ij->", A, np.cross(B, C))  # six times the enclosed volume, signed
    if not volume != 0:
        return False  # flat (sheets folded onto each other): no body
    g = np.cross(B - A, C - A) * np.sign(volume)  # outwards
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    tol = 1e-6 * max(np.linalg.norm(P.max(0) - P.min(0)), np.abs(P).max())
    nf = len(F)
    face, other = np.arange(3 * nf) % nf, twin % nf
    # the far vertex of the neighbour across edge j of that face is its vertex j + 2
    far = F[other, (twin // nf + 2) % 3]
    if np.any(np.einsum("ij,ij->i", g[face], P[far] - P[E[:, 0]]) > tol):
        return False
    angles = np.zeros(len(P))
    for k in range(3):
        u, v = P[F[:, (k + 1) % 3]] - P[F[:, k]], P[F[:, (k + 2) % 3]] - P[F[:, k]]
        np.add.at(angles, F[:, k], np.arctan2(np.linalg.norm(np.cross(u, v), axis=1), np.einsum("ij,ij->i", u, v)))
    return bool(np.all(angles <= 2 * np.pi + 1e-9))


def winding_number(mesh: Mesh, points) -> np.ndarray:
    """The generalized winding number (Jacobson, Kavan, Sorkine-Hornung 2013) of the mesh at
    each point (N, 3): the signed solid angle its faces subtend, over 4 pi (each triangle's by
    the formula of Van Oosterom and Strackee). For a closed mesh it is an integer, the number of
    times the surface wraps the point (1 inside an outward-wound mesh, 0 outside), whatever
    edges or vertices lie in the point's line of sight: no ray can slip through a crack or count
    an edge twice. Undefined on the surface itself. Cost: points x faces."""
    P, F = np.asarray(mesh.positions, float), np.asarray(mesh.faces, np.int64)
    X = np.asarray(points, float).reshape(-1, 3)
    out = np.zeros(len(X))
    faces = min(len(F), 1_000_000)
    step = max(1, 1_000_000 // faces)
    for f in range(0, len(F), faces):  # in blocks of at most a million point-face pairs
        A, B, C = (P[F[f:f + faces, k]] for k in range(3))
        for s in range(0, len(X), step):
            x = X[s:s + step, None, :]
            a, b, c = A - x, B - x, C - x
            la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
            num = np.einsum("kfi,kfi->kf", a, np.cross(b, c))
            den = (la * lb * lc + np.einsum("kfi,kfi->kf", a, b) * lc + np.einsum("kfi,kfi->kf", b, c) * la
                   + np.einsum("kfi,kfi->kf", c, a) * lb)
            out[s:s + step] += np.arctan2(num, den).sum(axis=1) / (2 * np.pi)
    return out


def contains(mesh: Mesh, points) -> np.ndarray:
    """Whether each point (N, 3) lies inside the closed mesh: an odd winding number (so either
    winding will do). Points outside the mesh's bounding box are outside without computing it.
    Raises SceneError for a mesh that is not closed (it has no inside)."""
    if not is_closed(mesh):
        raise SceneError(f"mesh {mesh.name!r}: not closed, so it has no inside")
    return _inside(mesh, points)


def _inside(mesh: Mesh, points) -> np.ndarray:
    """`contains` for a mesh known to be closed."""
    P = np.asarray(mesh.positions, float)
    X = np.asarray(points, float).reshape(-1, 3)
    inside = np.zeros(len(X), bool)
    near = np.flatnonzero(np.all((X >= P.min(0)) & (X <= P.max(0)), axis=1))
    if len(near):
        inside[near] = np.rint(winding_number(mesh, X[near])).astype(np.int64) % 2 == 1
    return inside


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def _point_segment_distance(X, A, B):
    d = B - A
    t = np.clip(_dot(X - A, d) / _dot(d, d), 0.0, 1.0)
    return np.linalg.norm(X - (A + t[..., None] * d), axis=-1)


def _point_triangle_distance(X, A, B, C):
    """Distance from points X to triangles ABC (arrays that broadcast, (..., 3)): to the plane
    where the point projects into the triangle, else to the nearest edge."""
    n = np.cross(B - A, C - A)
    nn = _dot(n, n)
    AX = X - A
    u = _dot(np.cross(AX, C - A), n) / nn  # barycentrics of the projection (weights of B, C)
    v = _dot(np.cross(B - A, AX), n) / nn
    plane = np.abs(_dot(AX, n)) / np.sqrt(nn)
    edges = np.minimum(np.minimum(_point_segment_distance(X, A, B), _point_segment_distance(X, B, C)),
                       _point_segment_distance(X, C, A))
    return np.where((u >= 0) & (v >= 0) & (u + v <= 1), plane, edges)


def _segment_segment_distance(P1, Q1, P2, Q2):
    """Distance between segments P1Q1 and P2Q2 (none of zero length), after Ericson, Real-Time
    Collision Detection, 5.1.9: the closest parameters, clamped to the segments in turn."""
    d1, d2, r = Q1 - P1, Q2 - P2, P1 - P2
    a, e, f = _dot(d1, d1), _dot(d2, d2), _dot(d2, r)
    b, c = _dot(d1, d2), _dot(d1, r)
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-12 * a * e, np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
    t = (b * s + f) / e
    s = np.where(t < 0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1, np.clip((b - c) / a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(P1 + s[..., None] * d1 - P2 - t[..., None] * d2, axis=-1)


def _segment_pierces(P0, P1, A, B, C):
    """Whether segments P0P1 cross the planes of triangles ABC strictly between their ends, at
    a point inside the triangle."""
    n = np.cross(B - A, C - A)
    d0, d1 = _dot(P0 - A, n), _dot(P1 - A, n)
    crossing = d0 * d1 < 0
    t = np.where(crossing, d0 / np.where(crossing, d0 - d1, 1.0), 0.0)
    AX = P0 + t[..., None] * (P1 - P0) - A
    nn = _dot(n, n)
    u = _dot(np.cross(AX, C - A), n) / nn
    v = _dot(np.cross(B - A, AX), n) / nn
    return crossing & (u >= 0) & (v >= 0) & (u + v <= 1)


def _pairs_within(S, T, tol):
    """Whether triangles S[i] and T[i] ((K, 3, 3) each) come within `tol` of each other: they
    intersect (an edge of one pierces the other), or the nearest points (a vertex and a face,
    or two edges) are that close."""
    d = np.full(len(S), np.inf)
    hit = np.zeros(len(S), bool)
    for X, Y in ((S, T), (T, S)):
        for k in range(3):
            d = np.minimum(d, _point_triangle_distance(X[:, k], Y[:, 0], Y[:, 1], Y[:, 2]))
            hit |= _segment_pierces(X[:, k], X[:, (k + 1) % 3], Y[:, 0], Y[:, 1], Y[:, 2])
    for i in range(3):
        for j in range(3):
            d = np.minimum(d, _segment_segment_distance(S[:, i], S[:, (i + 1) % 3], T[:, j], T[:, (j + 1) % 3]))
    return hit | (d <= tol)


def _meets(S, T, tol, depth=0) -> bool:
    """Whether any triangle of S (N, 3, 3) comes within `tol` of any of T (M, 3, 3). Each set
    is first cut to the triangles whose boxes (grown by `tol`) reach the other set's box; while
    many pairs remain, space is halved across its longest side and each half searched (a pair
    whose boxes overlap lies wholly on one side of the cut in both sets, or straddles it and
    lands in both halves); the last pairs whose boxes overlap get exact distances."""
    slo, shi = S.min(axis=1) - tol, S.max(axis=1) + tol
    tlo, thi = T.min(axis=1), T.max(axis=1)
    keep = np.all((slo <= thi.max(0)) & (shi >= tlo.min(0)), axis=1)
    S, slo, shi = S[keep], slo[keep], shi[keep]
    if not len(S):
        return False
    keep = np.all((tlo <= shi.max(0)) & (thi >= slo.min(0)), axis=1)
    T, tlo, thi = T[keep], tlo[keep], thi[keep]
    if not len(T):
        return False
    if len(S) * len(T) > 250_000 and depth < 48:
        lo, hi = np.maximum(slo.min(0), tlo.min(0)), np.minimum(shi.max(0), thi.max(0))
        axis = int(np.argmax(hi - lo))
        cut = 0.5 * (lo[axis] + hi[axis])
        halves = [(slo[:, axis] <= cut, tlo[:, axis] <= cut), (shi[:, axis] >= cut, thi[:, axis] >= cut)]
        if all(s.sum() + t.sum() < len(S) + len(T) for s, t in halves):  # each half is smaller
            return any(_meets(S[s], T[t], tol, depth + 1) for s, t in halves if s.any() and t.any())
    step = max(1, 1_000_000 // len(T))
    for s in range(0, len(S), step):
        i, j = np.nonzero(np.all((slo[s:s + step, None] <= thi[None]) & (shi[s:s + step, None] >= tlo[None]), axis=2))
        for c in range(0, len(i), 100_000):
            if np.any(_pairs_within(S[s + i[c:c + 100_000]], T[j[c:c + 100_000]], tol)):
                return True
    return False


def _triangles(mesh: Mesh) -> np.ndarray:
    return np.asarray(mesh.positions, float)[np.asarray(mesh.faces, np.int64)]


def _light_meets(light, T, tol) -> bool:
    """Whether any point of the light comes within `tol` of the triangles T (M, 3, 3)."""
    if isinstance(light, PointLight):
        x = np.asarray(light.position, float)
        return bool(_point_triangle_distance(x, T[:, 0], T[:, 1], T[:, 2]).min() <= tol)
    if isinstance(light, SphereLight):
        x = np.asarray(light.center, float)
        return bool(_point_triangle_distance(x, T[:, 0], T[:, 1], T[:, 2]).min() <= light.radius + tol)
    c, u, v = (np.asarray(x, float) for x in (light.center, light.u, light.v))
    corners = [c - u - v, c + u - v, c + u + v, c - u + v]
    return _meets(np.array([corners[:3], [corners[0], corners[2], corners[3]]]), T, tol)


def _local_lights(scene: Scene) -> list:
    """The lights at finite positions (a constant environment is outside everything)."""
    return [light for light in scene.lights if not isinstance(light, (ConstantLight, EnvironmentMap))]


def _light_point(light) -> np.ndarray:
    return np.asarray(light.position if isinstance(light, PointLight) else light.center, float)


def _all_outside(scene: Scene, mesh: Mesh, tol) -> bool:
    """Whether every light and every diffuse receiver lies strictly outside the closed mesh,
    more than `tol` from its surface. Something connected that keeps clear of the surface lies
    wholly on one side of it, so one point of it decides which side: a light's centre, one
    vertex of each piece of a diffuse mesh (the vertices joined through its faces; welded, so
    that split vertices do not cut it into single faces)."""
    T = _triangles(mesh)
    if any(_light_meets(light, T, tol) for light in _local_lights(scene)):
        return False
    points = [np.array([_light_point(light) for light in _local_lights(scene)]).reshape(-1, 3)]
    for m in scene.meshes:
        if m.specular:
            continue
        if _meets(_triangles(m), T, tol):
            return False
        P, F = weld(m.positions, m.faces)
        points.append(P[np.unique(_components(F)[F])])
    return not np.any(_inside(mesh, np.concatenate(points)))


def _scene_tolerance(scene: Scene) -> float:
    """1e-6 of the scene's size (its meshes and lights): what counts as touching. The renderer's
    shadow rays ignore surfaces within 1e-7 of it from their ends."""
    pts = [np.asarray(m.positions, float).reshape(-1, 3) for m in scene.meshes]
    pts += [_light_point(light)[None] for light in _local_lights(scene)]
    pts = np.concatenate(pts)
    return 1e-6 * float(np.linalg.norm(pts.max(0) - pts.min(0)))


@dataclasses.dataclass
class ChainAnalysis:
    """What `analyse_chains` found: `chains`, the chains that may find a path (in CHAINS
    order); `left_out`, each chain the materials allow but a rule proves pathless, with the
    rule's reason (one of the WHY_ clauses)."""
    chains: tuple
    left_out: dict


def analyse_chains(scene: Scene, max_vertices: int = 2) -> ChainAnalysis:
    """The chains of at most `max_vertices` (0, 1 or 2) specular vertices that can find a path
    in the scene. Of those its materials allow (an R vertex needs a specular triangle, a
    conductor or a dielectric; a T vertex a dielectric one), a chain is left out where one of
    the rules below proves it finds no path; nothing is left out on a guess."""
    if not isinstance(max_vertices, (int, np.integer)) or not 0 <= max_vertices <= 2:
        raise SceneError(f"max_vertices: expected 0, 1 or 2 specular vertices, got {max_vertices!r}")
    scene.validate()
    specular = [m for m in scene.meshes if m.specular]
    dielectric = [m for m in specular if isinstance(m.material, Dielectric)]
    allowed = [c for c in CHAINS if len(c) <= max_vertices and (specular or "R" not in c)
               and (dielectric or "T" not in c)]
    tol = _scene_tolerance(scene)
    left_out = {}
    outside = {}  # id(mesh) -> whether the lights and receivers are all outside it

    def all_outside(m):
        if id(m) not in outside:
            outside[id(m)] = _all_outside(scene, m, tol)
        return outside[id(m)]

    # Every specular triangle in one plane: a path that leaves a vertex on the plane (to the
    # side its side condition names, strictly off the plane) never comes back to it, so no
    # chain has a second vertex.
    if specular:
        T = np.concatenate([_triangles(m) for m in specular])
        n = np.cross(T[0, 1] - T[0, 0], T[0, 2] - T[0, 0])
        n /= np.linalg.norm(n)
        if np.all(np.abs((T - T[0, 0]) @ n) <= tol):
            left_out.update({c: WHY_PLANAR for c in allowed if len(c) == 2})
    # Every dielectric mesh closed, with every light and receiver outside each: a path crosses a
    # closed mesh only at the T vertices it has on it (its segments, shadow rays, meet no
    # surface in between), and it starts and ends outside, so it has an even number of T
    # vertices on each, and in all. Chains with an odd number (T, RT, TR) find no path; TT can.
    if dielectric and all(is_closed(m) and all_outside(m) for m in dielectric):
        left_out.update({c: WHY_REFRACTIONS_PAIR for c in allowed if c.count("T") % 2 == 1 and c not in left_out})
    # One specular mesh, closed and convex, everything outside it: a path of R vertices never
    # enters it (a segment from outside to a face's back would cross the body first), and a
    # ray reflected off the outside of a convex body leaves the half-space the body lies in,
    # so it never meets the body again: RR finds no path.
    if "RR" in allowed and "RR" not in left_out and len(specular) == 1 and is_convex(specular[0]) \
            and all_outside(specular[0]):
        left_out["RR"] = WHY_CONVEX
    return ChainAnalysis(tuple(c for c in allowed if c not in left_out), left_out)


def default_chains(scene: Scene, max_vertices: int = 2) -> tuple:
    """The chains a render of the scene gathers by default: those of `analyse_chains`."""
    return analyse_chains(scene, max_vertices).chains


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


_SUPPORTED_BSDFS = {"SmoothDiffuse": "diffuse", "SmoothConductor": "conductor", "SmoothDielectric": "dielectric",
                    "RoughConductor": "roughconductor", "SmoothPlastic": "plastic", "RoughPlastic": "roughplastic"}


def _object_id(obj) -> str:
    """A Mitsuba object's id, or "" where the file gave it bytes that are not UTF-8 (Mitsuba's
    XML reader accepts them; the id is only a name, so the scene still loads)."""
    try:
        return obj.id()
    except UnicodeDecodeError:
        return ""


def _parsed_nodes(path: str, mi):
    """The scene file's nodes through Mitsuba's own parser (defaults, $parameters and includes
    resolved). The file has already loaded, but the parser is stricter about its text (bytes
    that are not UTF-8), so its failures are SceneErrors too."""
    parser = mi.parser
    try:
        return parser.parse_file(parser.ParserConfig(mi.variant()), path).nodes
    except Exception as exc:  # noqa: BLE001 (RuntimeError or UnicodeDecodeError from the parser)
        raise SceneError(f"{path}: Mitsuba's parser could not read the scene: {' '.join(str(exc).split())[:300]}") \
            from None


def _children(obj, mi) -> dict:
    """A Mitsuba object's child objects by name, as its traverse() reports them."""
    class Callback(mi.TraversalCallback):
        def __init__(self):
            super().__init__()
            self.objects = {}

        def put(self, name, value, *flags):  # (name, value, flags), and a type name where Mitsuba gives one
            if isinstance(value, mi.Object):
                self.objects[name] = value

    cb = Callback()
    obj.traverse(cb)
    return cb.objects


# The plugins the loader reads, by kind (Mitsuba's ObjectType names); a kind not here takes any
# plugin (integrators: only max_depth is read; samplers and reconstruction filters are not used).
# Textures: spectra given by type pass, to be refused by the loader where they are not
# constant; image and procedural textures are refused here, naming the parameter.
SUPPORTED_PLUGINS = {
    "BSDF": ("diffuse", "conductor", "dielectric", "roughconductor", "plastic", "roughplastic", "twosided"),
    "Emitter": ("point", "spot", "area", "constant", "envmap"),
    "Shape": ("obj", "ply", "serialized", "rectangle", "cube") + ("sphere", "disk", "cylinder"),
    "Sensor": ("perspective",),
    "Film": ("hdrfilm",),
    "Medium": (),
    "PhaseFunction": (),
    "Volume": (),
}


# Why some plugins are refused, where the reason is not just that they are not read yet.
_WHY_NOT = {
    "directional": "a light at infinity, where every chain the solver finds ends at a point (a point light far away "
                   "approximates it)",
    "roughdielectric": "a rough caster scatters into a lobe, not along one direction; only smooth conductors and "
                       "dielectrics cast exact caustics (--rough-as-smooth reads it as smooth)",
}
_SPECTRA = ("srgb", "uniform", "d65", "regular", "irregular", "blackbody", "spectrum")


# With rough_as_smooth, the rough BSDFs read as their smooth limits.
_SMOOTH_LIMITS = {"RoughConductor": "conductor", "RoughDielectric": "dielectric", "RoughPlastic": "plastic"}


def _check_plugins(path: str, mi, rough_as_smooth: bool = False) -> None:
    """SceneError naming the first plugin of the file (through Mitsuba's parser, before Mitsuba
    instantiates anything) that the loader does not read. Checked before loading because
    Mitsuba itself crashes on some plugins it does not get what they need (a `blendbsdf` without
    children ends the process with a segmentation fault in Mitsuba 3.9)."""
    nodes = _parsed_nodes(path, mi)
    reference = getattr(mi.Properties, "ResolvedReference", ())  # (a Mitsuba without it: no names)
    where = {}  # a node's index -> (its parent's plugin, the parameter it is given as)
    for node in nodes:
        try:
            for key in node.props.keys():
                ref = node.props[key]
                if reference and isinstance(ref, reference):
                    where[ref.index()] = (node.props.plugin_name(), key)
        except UnicodeDecodeError:  # a name or value that is not UTF-8: checked below, or Mitsuba's to report
            continue
    for i, node in enumerate(nodes):
        kind = str(node.type).split(".")[-1]
        try:
            plugin = node.props.plugin_name()
        except UnicodeDecodeError:  # Mitsuba's parser keeps bytes that are not UTF-8
            raise SceneError(f"{path}: a {kind.lower()} plugin's name is not UTF-8 text") from None
        parent, key = where.get(i, ("", ""))
        if kind == "Texture" and plugin not in _SPECTRA and not (plugin in ("checkerboard", "bitmap") and (
                (parent, key) in (("diffuse", "reflectance"), ("plastic", "diffuse_reflectance"),
                                  ("roughplastic", "diffuse_reflectance")))):
            given = f"{parent} {key} is a {plugin!r} texture" if parent else f"a {plugin!r} texture"
            raise SceneError(f"{path}: {given}: only constant (rgb or spectrum) values, and checkerboard and "
                             "bitmap textures of a diffuse or (rough) plastic's diffuse reflectance, are supported")
        if kind == "Texture" and plugin == "bitmap" and "filename" not in node.props:
            raise SceneError(f"{path}: a bitmap texture without a filename")
        allowed = SUPPORTED_PLUGINS.get(kind)
        if rough_as_smooth and kind == "BSDF":
            allowed = allowed + ("roughdielectric",)
        if allowed is not None and plugin not in allowed:
            what = {"BSDF": "BSDF", "PhaseFunction": "phase function", "Film": "film"}.get(kind, kind.lower())
            listed = f" (supported: {', '.join(allowed)})" if allowed else " (not supported)"
            why = _WHY_NOT.get(plugin, "")
            raise SceneError(f"{path}: unsupported {what} plugin {plugin!r}{listed}{': ' + why if why else ''}")


_TEXTURES = ("Checkerboard", "BitmapTexture")  # class names start so (BitmapTextureImpl[uint8], ...)


def _bitmap_modes(path, mi) -> tuple:
    """(bilinear, wrap_mode) of the file's bitmap textures, read through the parser (the loaded
    texture does not expose them); one pair for the whole file."""
    filters, wraps = set(), set()
    for node in _parsed_nodes(path, mi):
        if node.type == mi.ObjectType.Texture and node.props.plugin_name() == "bitmap":
            filters.add(str(node.props["filter_type"]) if "filter_type" in node.props else "bilinear")
            wraps.add(str(node.props["wrap_mode"]) if "wrap_mode" in node.props else "repeat")
    if len(filters) > 1 or len(wraps) > 1:
        raise SceneError(f"{path}: bitmaps with different filter_type or wrap_mode in one file are not supported")
    flt, wrap = (filters or {"bilinear"}).pop(), (wraps or {"repeat"}).pop()
    if flt not in ("bilinear", "nearest") or wrap not in WRAP_MODES:
        raise SceneError(f"{path}: bitmap filter_type {flt!r} or wrap_mode {wrap!r} is not supported")
    return flt == "bilinear", wrap


def _read_texture(path, name, tex, mi, modes):
    """A Checkerboard or Bitmap from Mitsuba's loaded texture; a bitmap's filter and wrap are
    `modes` (`_bitmap_modes`). A bitmap's texels are converted as Mitsuba converts them:
    integer data to [0, 1], then sRGB to linear unless `raw`; float data (EXR) is linear."""
    tp = mi.traverse(tex)
    to_uv = np.array(tp["to_uv"].matrix, float) if "to_uv" in tp else np.eye(3)
    if tex.class_name() == "Checkerboard":
        colors = []
        for c in ("color0", "color1"):
            if c + ".value" not in tp:
                raise SceneError(f"{path}: shape {name!r}: checkerboard {c} is a texture; only constant (rgb or "
                                 "spectrum) values are supported")
            colors.append(_rgb(tp[c + ".value"]))
        return Checkerboard(colors[0], colors[1], to_uv)
    data = np.array(tp["data"])
    if data.ndim == 2:
        data = data[..., None]
    texels = data.astype(float)
    if np.issubdtype(data.dtype, np.integer):
        texels /= float(np.iinfo(data.dtype).max)
        if not re.search(r"raw = (1|true)", str(tex)):
            texels = np.where(texels <= 0.04045, texels / 12.92, ((texels + 0.055) / 1.055) ** 2.4)
    texels = np.repeat(texels, 3, axis=2) if texels.shape[2] == 1 else texels[..., :3]
    return Bitmap(np.ascontiguousarray(texels), modes[0], modes[1], to_uv)


def _texture_mean(tex) -> tuple:
    """A texture's mean colour (the albedo a textured Diffuse also carries)."""
    if isinstance(tex, Checkerboard):
        return tuple(float(x) for x in 0.5 * (np.asarray(tex.color0) + np.asarray(tex.color1)))
    return tuple(float(x) for x in np.asarray(tex.texels).reshape(-1, 3).mean(0))


def _unwrap_twosided(path, name, bsdf, mi):
    """(the BSDF, twosided): Mitsuba's `twosided` with one child (the same BSDF on both sides)
    unwrapped; a different BSDF on each side is refused."""
    if bsdf.class_name() != "TwoSidedBRDF":
        return bsdf, False
    children = _children(bsdf, mi)
    front, back = children.get("brdf_0"), children.get("brdf_1")
    if front is None or (back is not None and back is not front):
        raise SceneError(f"{path}: shape {name!r}: a twosided BSDF with a different BSDF on each side is not "
                         "supported (give it one child)")
    return front, True


def _camera_mirror(path, m) -> bool:
    """Whether a perspective sensor's to_world matrix `m` (4 x 4) mirrors: its 3 x 3 part must be
    a rotation times a uniform scale (rays are normalized, so the scale does not matter), with or
    without a reflection; shears and non-uniform scales are refused."""
    a = m[:3, :3]
    gram = a.T @ a
    s = np.trace(gram) / 3
    if not s > 0 or not np.all(np.isfinite(a)) or np.abs(gram - s * np.eye(3)).max() > 1e-6 * s:
        raise SceneError(f"{path}: the sensor's to_world shears or scales unevenly (only rotations, "
                         "translations, uniform scales and reflections are supported)")
    return bool(np.linalg.det(a) < 0)


def load_mitsuba(path: str, segments: int = tessellate.DEFAULT_SEGMENTS, rough_as_smooth: bool = False) -> Scene:
    """A scene from a Mitsuba 3 XML file, meaning what Mitsuba means: meshes in world space with
    their normals (flat-shaded meshes, face_normals or a file without normals, with each face's
    normal; flip_normals flips them, and with them the outside), diffuse / conductor /
    dielectric BSDFs (smooth; diffuse and conductor one-sided unless wrapped in twosided;
    others are refused by name), point lights, the first perspective sensor (a mirroring
    to_world mirrors the image); area emitters on spheres and rectangles. The analytic sphere,
    disk and cylinder become triangles with exact normals, `segments` around a full circle
    (tessellate.py). `rough_as_smooth`: roughconductor, roughdielectric and roughplastic read as
    their smooth limits (conductor, dielectric, plastic: casters of exact caustics where
    smooth), where otherwise a rough conductor is a glossy receiver only and the other two are
    refused. Its default chains are those `analyse_chains` keeps with as many
    specular vertices as the integrator's max_depth allows (`integrator_max_depth`). Raises
    SceneError with one line for a missing or malformed file, unsupported plugins, bad meshes
    and a missing camera."""
    if not os.path.isfile(path):
        raise SceneError(f"{path}: no such file")
    if isinstance(segments, bool) or not isinstance(segments, (int, np.integer)) or not 3 <= segments <= 4096:
        raise ValueError(f"segments: expected an integer in 3..4096, got {segments!r}")
    mi = _mitsuba()
    # the PLY files, found once: their headers are checked before Mitsuba reads them, their
    # indices after (a scene file the parser cannot read is left to Mitsuba's loader to report)
    try:
        plys = list(_ply_files(path, mi))
    except SceneError:
        plys = None
    if plys is not None:
        _check_plugins(path, mi, rough_as_smooth)
        _check_ply_headers(path, plys)
    try:
        ms = mi.load_file(path)
    except Exception as exc:  # Mitsuba reports XML, plugin and mesh errors as RuntimeError
        msg = " ".join(str(exc).split())
        raise SceneError(f"{path}: Mitsuba could not load the scene: {msg[:300]}") from None
    _check_ply_indices(path, plys if plys is not None else list(_ply_files(path, mi)))
    meshes, lights = [], []
    bitmap_modes = []  # the file's bitmap filter and wrap, read once where a bitmap is met
    for shape in ms.shapes():
        name = _object_id(shape) or f"shape{len(meshes)}"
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
                # to_world is translate(center) scale(radius): a negative radius flips it
                if not np.linalg.det(m[:3, :3]) > 0:
                    raise SceneError(f"{path}: shape {name!r}: a sphere light needs a radius > 0 (its to_world "
                                     f"scales by {m[0, 0]:g})")
                lights.append(SphereLight(m[:3, 3].copy(), float(np.linalg.norm(m[:3, 0])), radiance))
            else:
                u, v = m[:3, 0].copy(), m[:3, 1].copy()
                # Mitsuba's normal is to_world's inverse transpose applied to +z: along u x v for
                # an orientation-preserving transform, against it otherwise
                if np.linalg.det(m[:3, :3]) < 0:
                    u, v = v, u
                lights.append(RectangleLight(m[:3, 3].copy(), u, v, radiance))
            continue
        if not shape.is_mesh() and shape.class_name() not in tessellate.SHAPES:
            raise SceneError(f"{path}: shape {name!r}: unsupported shape plugin {shape.class_name()} "
                             "(supported: triangle meshes, sphere, disk, cylinder)")
        bsdf, twosided = _unwrap_twosided(path, name, shape.bsdf(), mi)
        kind = (_SMOOTH_LIMITS.get(bsdf.class_name()) if rough_as_smooth else None) or \
            _SUPPORTED_BSDFS.get(bsdf.class_name())
        if kind is None:
            raise SceneError(f"{path}: shape {name!r}: unsupported BSDF plugin {bsdf.class_name()} "
                             "(supported: diffuse, conductor, dielectric, roughconductor, plastic, roughplastic, "
                             "twosided around those but dielectric)")
        bp = mi.traverse(bsdf)

        def constant(param):  # a constant (rgb or spectrum) BSDF parameter; textures are refused
            if param + ".value" not in bp:
                raise SceneError(f"{path}: shape {name!r}: BSDF {bsdf.class_name()}: {param} is a texture; "
                                 "only constant (rgb or spectrum) values are supported")
            return _rgb(bp[param + ".value"])

        def specular():  # specular_reflectance, 1 where the file gives none (traverse() then lists none)
            return constant("specular_reflectance") if any(k.startswith("specular_reflectance") for k in bp.keys()) \
                else (1.0, 1.0, 1.0)

        def distribution():  # a microfacet BSDF's distribution, as its description names it
            dist = re.search(r"distribution = (\w+)", str(bsdf))
            return dist.group(1) if dist else "beckmann"

        def texture(param):  # a checkerboard or bitmap reflectance, or None
            tex = _children(bsdf, mi).get(param)
            if tex is None or not tex.class_name().startswith(_TEXTURES):
                return None
            if not shape.is_mesh():
                raise SceneError(f"{path}: shape {name!r}: a texture on an analytic {shape.class_name().lower()} "
                                 "is not supported (give the shape as a mesh)")
            if not bitmap_modes:
                bitmap_modes.append(_bitmap_modes(path, mi))
            return _read_texture(path, name, tex, mi, bitmap_modes[0])

        if kind == "diffuse":
            tex = texture("reflectance")
            mat = Diffuse(constant("reflectance"), twosided) if tex is None else Diffuse(_texture_mean(tex), twosided, tex)
        elif kind == "conductor":
            mat = Conductor(constant("eta"), constant("k"), specular(), twosided)
        elif kind in ("plastic", "roughplastic"):
            tex = texture("diffuse_reflectance")
            base = (_texture_mean(tex) if tex is not None else constant("diffuse_reflectance"), specular(),
                    float(np.ravel(bp["eta"])[0]))
            nonlinear = bool(re.search(r"nonlinear = (1|true)", str(bsdf)))
            if kind == "plastic":
                mat = Plastic(*base, nonlinear, twosided, tex)
            else:  # isotropic by Mitsuba's own check; alpha is a float, not a texture
                mat = RoughPlastic(*base, float(np.ravel(bp["alpha"])[0]), distribution(), nonlinear, twosided, tex)
        elif kind == "roughconductor":
            if "alpha.value" not in bp:
                raise SceneError(f"{path}: shape {name!r}: an anisotropic or textured roughconductor alpha is not "
                                 "supported (give one alpha)")
            mat = RoughConductor(constant("eta"), constant("k"), specular(), float(np.ravel(bp["alpha.value"])[0]),
                                 distribution(), twosided)
        else:
            for param in ("specular_reflectance", "specular_transmittance"):
                if any(k.startswith(param + ".") for k in bp.keys()) and param + ".value" not in bp:
                    constant(param)
            mat = Dielectric(float(np.ravel(bp["eta"])[0]))
        if not shape.is_mesh():
            P, N, F = tessellate.tessellate(shape, mi, segments)
            meshes.append(Mesh(P, N, F, mat, name))
            continue
        P = np.array(shape.vertex_positions_buffer(), float).reshape(-1, 3)
        F = np.array(shape.faces_buffer(), np.int64).reshape(-1, 3)
        UV = np.array(shape.vertex_texcoords_buffer(), float).reshape(-1, 2) if shape.has_vertex_texcoords() else None
        if shape.has_vertex_normals():
            N = np.array(shape.vertex_normals_buffer(), float).reshape(-1, 3)
        else:
            # Mitsuba shades a mesh without vertex normals (face_normals="true", or a file
            # without them) flat, with the normal of each face's winding: each face gets vertices
            # of its own carrying that normal
            fn = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
            if UV is not None:
                UV = UV[F].reshape(-1, 2)
            P, N, F = P[F].reshape(-1, 3), np.repeat(fn, 3, axis=0), np.arange(3 * len(F)).reshape(-1, 3)
        lengths = np.linalg.norm(N, axis=1, keepdims=True)
        N = np.divide(N, lengths, out=np.zeros_like(N), where=lengths > 0)
        if shape.has_flipped_normals():  # Mitsuba negates the geometric and shading normals
            N = -N
        meshes.append(Mesh(P, N, F, mat, name, UV if getattr(mat, "texture", None) is not None else None))
    for em in ms.emitters():
        cls = em.class_name()
        if cls == "PointLight":
            ep = mi.traverse(em)
            lights.append(PointLight(np.array(ep["position"], float).ravel()[:3], _rgb(ep["intensity.value"])))
        elif cls == "SpotLight":
            ep = mi.traverse(em)
            if "intensity.value" not in ep or ("texture.value" in ep and np.any(np.ravel(ep["texture.value"]) != 1)) \
                    or any(k.startswith("texture.") and k != "texture.value" for k in ep.keys()):
                raise SceneError(f"{path}: a spot light with a texture or a non-constant intensity is not supported")
            m = np.array(ep["to_world"].matrix, float)
            lights.append(SpotLight(m[:3, 3].copy(), _rgb(ep["intensity.value"]), m[:3, 2] / np.linalg.norm(m[:3, 2]),
                                    float(ep["cutoff_angle"]), float(ep["beam_width"])))
        elif cls == "ConstantBackgroundEmitter":
            ep = mi.traverse(em)
            if "radiance.value" not in ep:
                raise SceneError(f"{path}: only a constant (rgb or spectrum) constant-emitter radiance is supported")
            lights.append(ConstantLight(_rgb(ep["radiance.value"])))
        elif cls == "EnvironmentMapEmitter":
            ep = mi.traverse(em)
            data = np.array(ep["data"], float)  # Mitsuba's texels, a wrap column added at each side
            m = np.array(ep["to_world"].matrix, float)[:3, :3]
            # a rotation only: Mitsuba's XML rotates about an axis as given, and one that is not of
            # unit length makes a matrix that is no rotation, which its envmap then does not invert
            if np.abs(m.T @ m - np.eye(3)).max() > 1e-5:
                raise SceneError(f"{path}: an envmap's to_world must be a rotation (a rotate axis of unit length)")
            lights.append(EnvironmentMap(np.ascontiguousarray(data[:, 1:-1, :3]), float(np.ravel(ep["scale"])[0]), m))
        elif cls == "AreaLight":
            continue  # attached to a shape, handled above
        else:
            raise SceneError(f"{path}: unsupported emitter plugin {cls} (supported: point, spot, constant, envmap, area on a sphere or rectangle)")
    sensors = ms.sensors()
    if not sensors:
        raise SceneError(f"{path}: the scene has no sensor (camera)")
    sensor = sensors[0]
    if sensor.class_name() != "PerspectiveCamera":
        raise SceneError(f"{path}: unsupported sensor plugin {sensor.class_name()} (supported: perspective)")
    sp = mi.traverse(sensor)
    m = np.array(sp["to_world"].matrix, float)
    origin, mirror = m[:3, 3].copy(), _camera_mirror(path, m)
    forward, up = m[:3, 2].copy(), m[:3, 1].copy()
    w, h = (int(x) for x in sensor.film().size())
    cam = PerspectiveCamera(origin, origin + forward, up, float(sp["x_fov"]), w, h, mirror)
    scene = Scene(meshes, lights, cam, os.path.splitext(os.path.basename(path))[0]).validate()
    analysis = analyse_chains(scene, specular_vertices(integrator_max_depth(path, ms)))
    scene.chains, scene.left_out = analysis.chains, analysis.left_out
    return scene


_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def ply_bad_index(ply: str):
    """(face, index, vertices) for the first face of a PLY file with a vertex index outside
    0..vertices-1, or None. Mitsuba reads a negative index as 0 (a face that then looks
    degenerate or wrong), so the file itself is read: its header, the elements before the faces
    (skipped by size) and the faces' index lists. Files this reader does not follow (a list
    property before the faces, faces of mixed sizes) return None and are left to Mitsuba, and
    so do headers and index lists it cannot parse (Mitsuba, which loaded the file, is more
    lenient: it reads "element vertex 4``" as 4 vertices)."""
    try:
        return _ply_bad_index(ply)
    except (ValueError, IndexError, TypeError, OverflowError, MemoryError):
        return None


def _ply_bad_index(ply: str):
    with open(ply, "rb") as fh:
        if fh.readline().strip() != b"ply":
            return None
        fmt, elements = None, []
        for line in fh:
            words = line.decode("ascii", "replace").split()
            if not words:
                continue
            if words[0] == "format":
                fmt = words[1]
            elif words[0] == "element":
                elements.append((words[1], int(words[2]), []))
            elif words[0] == "property" and elements:
                elements[-1][2].append(words[1:])
            elif words[0] == "end_header":
                break
        data = fh.read()
    sizes = {name: n for name, n, _ in elements}
    if "vertex" not in sizes or "face" not in sizes:
        return None
    nv, offset, lines = sizes["vertex"], 0, 0
    for name, n, props in elements:
        if name == "face":
            break
        if any(p[0] == "list" or p[0] not in _PLY_TYPES for p in props):
            return None
        offset += n * sum(np.dtype(_PLY_TYPES[p[0]]).itemsize for p in props)
        lines += n
    face_props = next(props for name, _, props in elements if name == "face")
    lists = [i for i, p in enumerate(face_props) if p[0] == "list" and p[-1] in ("vertex_indices", "vertex_index")]
    if not lists or any(p[0] == "list" and i != lists[0] for i, p in enumerate(face_props)):
        return None
    if fmt == "ascii":
        if len(face_props) != 1:
            return None
        rows = data.decode("ascii", "replace").splitlines()[lines:lines + sizes["face"]]
        faces = [np.array(r.split()[1:], np.int64) for r in rows]
    elif fmt in ("binary_little_endian", "binary_big_endian"):
        end = "<" if fmt == "binary_little_endian" else ">"
        prop = face_props[lists[0]]
        if prop[1] not in _PLY_TYPES or prop[2] not in _PLY_TYPES:
            return None
        count_t = np.dtype(end + _PLY_TYPES[prop[1]])
        before = sum(np.dtype(_PLY_TYPES[p[0]]).itemsize for p in face_props[:lists[0]] if p[0] in _PLY_TYPES)
        if offset + before + count_t.itemsize > len(data):
            return None
        c = int(np.frombuffer(data, count_t, 1, offset + before)[0])
        fields = []
        for i, p in enumerate(face_props):
            if i == lists[0]:
                fields += [("n", count_t), ("i", end + _PLY_TYPES[prop[2]], (c,))]
            elif p[0] in _PLY_TYPES:
                fields.append((f"p{i}", end + _PLY_TYPES[p[0]]))
            else:
                return None
        dt = np.dtype(fields)
        if offset + dt.itemsize * sizes["face"] > len(data):
            return None
        rec = np.frombuffer(data, dt, sizes["face"], offset)
        if np.any(rec["n"] != c):
            return None
        faces = rec["i"].astype(np.int64).reshape(len(rec), c)
    else:
        return None
    for f, idx in enumerate(faces):
        bad = (idx < 0) | (idx >= nv)
        if np.any(bad):
            return f, int(idx[np.argmax(bad)]), nv
    return None


def _ply_files(path: str, mi):
    """The PLY files the scene file's shapes name (that exist), through Mitsuba's parser, which
    resolves defaults and includes; none without `mitsuba.parser`. A name that is not UTF-8 is
    passed over (Mitsuba's loader reports what it makes of it)."""
    if getattr(mi, "parser", None) is None:
        return
    for node in _parsed_nodes(path, mi):
        try:
            if node.type != mi.ObjectType.Shape or node.props.plugin_name() != "ply" or "filename" not in node.props:
                continue
            ply = str(node.props["filename"])
        except UnicodeDecodeError:
            continue
        if not os.path.isabs(ply):
            ply = os.path.join(os.path.dirname(os.path.abspath(path)), ply)
        if os.path.isfile(ply):
            yield ply


# Bytes a PLY header may hold: printable ASCII, tab, line feed and carriage return.
_PLY_HEADER_BYTES = frozenset(range(0x20, 0x7F)) | {0x09, 0x0A, 0x0D}


def _check_ply_headers(path: str, plys) -> None:
    """SceneError naming the PLY file whose header holds a byte that is not printable ASCII.
    Mitsuba's PLY reader, warning about a property or element name with such bytes, crashes the
    process (a segmentation fault, measured with Mitsuba 3.9.1; found by the long fuzz run), so
    such files are refused before Mitsuba reads them."""
    for ply in plys:
        with open(ply, "rb") as fh:
            head = fh.read(1 << 20)
        end = head.find(b"end_header")
        head = head[:end] if end >= 0 else head
        bad = next((i for i, c in enumerate(head) if c not in _PLY_HEADER_BYTES), None)
        if bad is not None:
            raise SceneError(f"{path}: {os.path.basename(ply)}: the PLY header has byte 0x{head[bad]:02x} at offset "
                             f"{bad}, which is not printable ASCII")


def _check_ply_indices(path: str, plys) -> None:
    """SceneError naming the PLY file (of `plys`, the scene file's), face and index where a mesh
    has a vertex index out of range."""
    for ply in plys:
        found = ply_bad_index(ply)
        if found is not None:
            f, idx, nv = found
            raise SceneError(f"{path}: {os.path.basename(ply)}: face {f} has vertex index {idx}, out of range "
                             f"for {nv} vertices")


# Integrators that wrap another one (whose max_depth is the one that counts), and those that
# render direct light only, without a max_depth of their own.
WRAPPING_INTEGRATORS = ("aov", "moment", "stokes")
DIRECT_INTEGRATORS = ("direct", "direct_projective")


def integrator_plugin(path: str) -> tuple:
    """(plugin name, max_depth) of the scene file's integrator as Mitsuba 3 reads it: "path"
    (Mitsuba's default) where the file gives none; max_depth as `integrator_max_depth` reads it.
    Without the `mitsuba.parser` module (an older Mitsuba) the name is the loaded integrator's
    class name."""
    mi = _mitsuba()
    depth = integrator_max_depth(path)
    if getattr(mi, "parser", None) is not None:
        for node in _parsed_nodes(path, mi):
            if node.type == mi.ObjectType.Integrator:
                return node.props.plugin_name(), depth
        return "path", depth
    integrator = mi.load_file(path).integrator()
    return (integrator.class_name() if integrator is not None else "path"), depth


def integrator_max_depth(path: str, ms=None) -> int:
    """The max_depth of the scene file's integrator, as Mitsuba 3 reads it: -1 (unlimited)
    where the file gives none, which is every path-tracing integrator's default (path, volpath,
    volpathmis, ptracer, prb, ...; a scene without an integrator means the same), and 2 for
    the direct-light integrators, which take none. traverse() does not expose max_depth, so it
    is read from the file with Mitsuba's own parser (defaults, $parameters and includes
    resolved), skipping integrators that wrap another; an older Mitsuba, without the
    `mitsuba.parser` module, prints it in the description of the loaded scene `ms`'s
    integrator instead."""
    mi = _mitsuba()
    if getattr(mi, "parser", None) is not None:
        for node in _parsed_nodes(path, mi):
            if node.type != mi.ObjectType.Integrator or node.props.plugin_name() in WRAPPING_INTEGRATORS:
                continue
            if node.props.plugin_name() in DIRECT_INTEGRATORS:
                return 2
            return int(node.props["max_depth"]) if "max_depth" in node.props else -1
        return -1
    integrator = (ms if ms is not None else mi.load_file(path)).integrator()
    if integrator is None:
        return -1
    if integrator.class_name().startswith("Direct"):
        return 2
    found = re.search(r"max_depth = (-?\d+)", str(integrator))
    # Monte Carlo integrators print the unsigned depth: -1 reads 4294967295
    return -1 if found is None or int(found.group(1)) in (-1, 2**32 - 1) else int(found.group(1))


def specular_vertices(max_depth: int) -> int:
    """How many specular vertices (at most the renderer's two) a Mitsuba max_depth allows
    between the light and the diffuse point. max_depth counts a path's segments: 2 is direct
    light (camera to diffuse point to light), each specular vertex adds one; -1 is unlimited.
    (Mitsuba counts delta bounces between the camera and the diffuse point too; the renderer
    bounds those by its own max_delta.)"""
    return 2 if max_depth < 0 else min(2, max(0, max_depth - 2))


def _write_ply(path, P, N, F, UV=None):
    """A binary little-endian PLY with float positions, normals and texture coordinates (u, v)
    if given (what Mitsuba reads)."""
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(P)}\n"
              "property float x\nproperty float y\nproperty float z\n"
              "property float nx\nproperty float ny\nproperty float nz\n" +
              ("property float u\nproperty float v\n" if UV is not None else "") +
              f"element face {len(F)}\nproperty list uchar int vertex_indices\nend_header\n")
    verts = np.hstack([P, N] + ([UV] if UV is not None else [])).astype("<f4")
    faces = np.zeros(len(F), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    faces["n"] = 3
    faces["i"] = F
    _atomic_write(path, header.encode("ascii") + verts.tobytes() + faces.tobytes())


def _atomic_write(path, data):
    """Writes `data` (bytes, or text as UTF-8) to `path` atomically (imageio.atomic_write)."""
    from .imageio import atomic_write

    def write(tmp):
        with open(tmp, "wb") as fh:
            fh.write(data if isinstance(data, bytes) else data.encode("utf-8"))

    atomic_write(path, write)


def _texture_xml(tex, exr, vec, name="reflectance") -> str:
    """A Checkerboard or Bitmap as Mitsuba's reflectance texture; a bitmap's texels go to the
    float EXR `exr` (linear, as Mitsuba reads float images)."""
    to_uv = f'<transform name="to_uv"><matrix value="{vec(np.asarray(tex.to_uv, float).ravel())}"/></transform>'
    if isinstance(tex, Checkerboard):
        return (f'<texture type="checkerboard" name="{name}"><rgb name="color0" value="{vec(tex.color0)}"/>'
                f'<rgb name="color1" value="{vec(tex.color1)}"/>{to_uv}</texture>')
    from .imageio import write_exr

    write_exr(exr, np.asarray(tex.texels, float))
    return (f'<texture type="bitmap" name="{name}"><string name="filename" value="{os.path.basename(exr)}"/>'
            f'<string name="filter_type" value="{"bilinear" if tex.bilinear else "nearest"}"/>'
            f'<string name="wrap_mode" value="{tex.wrap}"/>{to_uv}</texture>')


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
    mirror = '<scale x="-1"/>' if cam.mirror else ""  # applied before the lookat
    lines += ['  <sensor type="perspective">',
              f'    <float name="fov" value="{cam.fov:.17g}"/><string name="fov_axis" value="x"/>',
              f'    <transform name="to_world">{mirror}'
              f'<lookat origin="{vec(cam.origin)}" target="{vec(cam.target)}" up="{vec(cam.up)}"/></transform>',
              f'    <sampler type="independent"><integer name="sample_count" value="{spp}"/></sampler>',
              f'    <film type="hdrfilm"><integer name="width" value="{cam.width}"/>'
              f'<integer name="height" value="{cam.height}"/><rfilter type="box"/></film>',
              '  </sensor>']
    for i, m in enumerate(scene.meshes):
        ply = f"{base}.mesh{i}.ply"
        mat = m.material
        textured = getattr(mat, "texture", None) is not None
        P, N, F = np.asarray(m.positions, float), np.asarray(m.normals, float), np.asarray(m.faces)
        UV = None
        if textured:
            if m.texcoords is None:  # barycentrics: each face's corners get vertices of their own
                P, N, F = P[F].reshape(-1, 3), N[F].reshape(-1, 3), np.arange(3 * len(F)).reshape(-1, 3)
                UV = np.tile([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], (len(F), 1))
            else:
                UV = np.asarray(m.texcoords, float)
        _write_ply(ply, P, N, F, UV)
        if isinstance(mat, (Plastic, RoughPlastic)):
            reflectance = (_texture_xml(mat.texture, f"{base}.texture{i}.exr", vec, "diffuse_reflectance") if textured
                           else f'<rgb name="diffuse_reflectance" value="{rgb(mat.diffuse_reflectance)}"/>')
            rough = (f'<string name="distribution" value="{mat.distribution}"/>'
                     f'<float name="alpha" value="{float(mat.alpha):.17g}"/>') if isinstance(mat, RoughPlastic) else ""
            bsdf = (f'<bsdf type="{"roughplastic" if rough else "plastic"}">{reflectance}{rough}'
                    f'<float name="int_ior" value="{mat.eta:.17g}"/><float name="ext_ior" value="1"/>'
                    f'<rgb name="specular_reflectance" value="{rgb(mat.specular_reflectance)}"/>'
                    f'<boolean name="nonlinear" value="{str(bool(mat.nonlinear)).lower()}"/></bsdf>')
        elif textured:
            bsdf = f'<bsdf type="diffuse">{_texture_xml(mat.texture, f"{base}.texture{i}.exr", vec)}</bsdf>'
        elif isinstance(mat, Diffuse):
            bsdf = f'<bsdf type="diffuse"><rgb name="reflectance" value="{rgb(mat.albedo)}"/></bsdf>'
        elif isinstance(mat, Conductor):
            bsdf = (f'<bsdf type="conductor"><rgb name="eta" value="{rgb(mat.eta)}"/><rgb name="k" value="{rgb(mat.k)}"/>'
                    f'<rgb name="specular_reflectance" value="{rgb(mat.specular_reflectance)}"/></bsdf>')
        elif isinstance(mat, RoughConductor):
            bsdf = (f'<bsdf type="roughconductor"><string name="distribution" value="{mat.distribution}"/>'
                    f'<float name="alpha" value="{float(mat.alpha):.17g}"/><rgb name="eta" value="{rgb(mat.eta)}"/>'
                    f'<rgb name="k" value="{rgb(mat.k)}"/>'
                    f'<rgb name="specular_reflectance" value="{rgb(mat.specular_reflectance)}"/></bsdf>')
        else:
            bsdf = (f'<bsdf type="dielectric"><float name="int_ior" value="{mat.eta:.17g}"/>'
                    '<float name="ext_ior" value="1"/></bsdf>')
        if not isinstance(mat, Dielectric) and mat.twosided:
            bsdf = f'<bsdf type="twosided">{bsdf}</bsdf>'
        ident = re.sub(r"[^A-Za-z0-9_]", "_", m.name) or f"mesh{i}"
        lines.append(f'  <shape type="ply" id="{ident}"><string name="filename" value="{os.path.basename(ply)}"/>'
                     f'<boolean name="face_normals" value="false"/>{bsdf}</shape>')
    for light in scene.lights:
        if isinstance(light, ConstantLight):
            lines.append(f'  <emitter type="constant"><rgb name="radiance" value="{rgb(light.radiance)}"/></emitter>')
        elif isinstance(light, EnvironmentMap):
            from .imageio import write_exr

            exr = f"{base}.envmap{len(lines)}.exr"
            write_exr(exr, np.asarray(light.texels, float))
            M = np.eye(4)
            M[:3, :3] = light.to_world
            lines.append(f'  <emitter type="envmap"><string name="filename" value="{os.path.basename(exr)}"/>'
                         f'<float name="scale" value="{float(light.scale):.17g}"/>'
                         f'<transform name="to_world"><matrix value="{vec(M.ravel())}"/></transform></emitter>')
        elif isinstance(light, SpotLight):
            p, d = np.asarray(light.position, float), np.asarray(light.direction, float)
            up = np.eye(3)[int(np.argmin(np.abs(d)))]  # any direction not along d
            lines.append(f'  <emitter type="spot"><transform name="to_world"><lookat origin="{vec(p)}" '
                         f'target="{vec(p + d)}" up="{vec(up)}"/></transform>'
                         f'<float name="cutoff_angle" value="{light.cutoff_angle:.17g}"/>'
                         f'<float name="beam_width" value="{light.beam:.17g}"/>'
                         f'<rgb name="intensity" value="{rgb(light.intensity)}"/></emitter>')
        elif isinstance(light, PointLight):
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
