"""Shared test utilities: forward construction of specular paths (independent of the solver)."""

import numpy as np


def geometric_normal(p, n):
    g = np.cross(p[1] - p[0], p[2] - p[0])
    return g if g @ n.sum(axis=0) > 0 else -g


def random_triangle(rng, size=1.0, tilt=0.3, center=None):
    """A random triangle of edge ~size with vertex normals tilted ~tilt rad from its plane normal."""
    center = np.zeros(3) if center is None else center
    while True:
        p = center + size * rng.normal(size=(3, 3))
        g = np.cross(p[1] - p[0], p[2] - p[0])
        if np.linalg.norm(g) > 0.2 * size**2:
            break
    g = g / np.linalg.norm(g)
    n = g + tilt * rng.normal(size=(3, 3))
    n = n * rng.uniform(0.5, 2.0, size=(3, 1))  # normals need not be unit
    if (n @ g).min() <= 0:
        return random_triangle(rng, size, tilt, center)
    return p, n


def forward_path(rng, p, n, chain, eta=1.5, dist=(0.5, 5.0), uv=None, cos_range=(0.05, 1.0), side=None):
    """Builds a path forward: a point in the triangle, an incoming direction, the exact reflected or
    refracted direction, endpoints placed along both. Returns (a, b, uv) or None (TIR or wrong side)."""
    if uv is None:
        while True:
            uv = rng.uniform(0, 1, size=2)
            if uv.sum() <= 1:
                break
    u, v = uv
    x = (1 - u - v) * p[0] + u * p[1] + v * p[2]
    nn = (1 - u - v) * n[0] + u * n[1] + v * n[2]
    nn = nn / np.linalg.norm(nn)
    g = geometric_normal(p, n)
    g = g / np.linalg.norm(g)
    if side is None:
        side = 1 if chain == "R" else rng.choice([-1, 1])
    # incoming direction w_a (from x toward a) on the chosen side of the shading normal
    c = rng.uniform(*cos_range)
    t = rng.normal(size=3)
    t -= (t @ nn) * nn
    t /= np.linalg.norm(t)
    wa = side * c * nn + np.sqrt(1 - c * c) * t
    if chain == "R":
        wb = 2 * (wa @ nn) * nn - wa
        eta_a = eta_b = 1.0
    else:
        eta_a, eta_b = (1.0, eta) if side > 0 else (eta, 1.0)
        # Snell: eta_a (wa x n) = -eta_b (wb x n) with wb on the other side
        r = eta_a / eta_b
        cos_i = wa @ nn  # signed
        sin2_t = r * r * (1 - cos_i**2)
        if sin2_t >= 1:
            return None
        cos_t = np.sqrt(1 - sin2_t)
        wt = -r * (wa - cos_i * nn)  # tangential part of wb
        wb = wt - np.sign(cos_i) * cos_t * nn
    la, lb = rng.uniform(*dist, size=2)
    a, b = x + la * wa, x + lb * wb
    sa, sb = np.sign((a - p[0]) @ g), np.sign((b - p[0]) @ g)
    if chain == "R" and sa != sb:
        return None
    if chain == "T" and (sa == sb or sa != (1 if eta_a == 1.0 else -1)):
        return None
    return a, b, np.array([u, v])


def law_residual(p, n, eta, chain, a, b, uv):
    u, v = uv
    x = (1 - u - v) * p[0] + u * p[1] + v * p[2]
    nn = (1 - u - v) * n[0] + u * n[1] + v * n[2]
    g = geometric_normal(p, n)
    sa, sb = (a - p[0]) @ g > 0, (b - p[0]) @ g > 0
    ea = 1.0 if (chain == "R" or sa) else eta
    eb = 1.0 if (chain == "R" or sb) else eta
    wa = (a - x) / np.linalg.norm(a - x)
    wb = (b - x) / np.linalg.norm(b - x)
    h = ea * wa + eb * wb
    return np.linalg.norm(np.cross(h / np.linalg.norm(h), nn / np.linalg.norm(nn)))
