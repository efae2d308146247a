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


def scatter(wa, nn, letter, eta_a, eta_b):
    """Direction w_b (unit, from the vertex toward the next point) given w_a (unit, from the vertex
    toward the previous point), the unit shading normal and the indices on both sides: the exact
    mirror or Snell direction. None for total internal reflection."""
    if letter == "R":
        return 2 * (wa @ nn) * nn - wa
    r = eta_a / eta_b
    cos_i = wa @ nn
    sin2_t = r * r * (1 - cos_i**2)
    if sin2_t >= 1:
        return None
    return -r * (wa - cos_i * nn) - np.sign(cos_i) * np.sqrt(1 - sin2_t) * nn


def interp(p, n, uv):
    u, v = uv
    x = (1 - u - v) * p[0] + u * p[1] + v * p[2]
    nn = (1 - u - v) * n[0] + u * n[1] + v * n[2]
    return x, nn / np.linalg.norm(nn)


def side(p, n, q):
    g = geometric_normal(p, n)
    return np.sign((q - p[0]) @ g)


def ray_triangle(o, d, p):
    """Barycentrics (u, v) and distance t where the ray o + t d meets the plane of p (Cramer)."""
    e1, e2 = p[1] - p[0], p[2] - p[0]
    m = np.column_stack([-d, e1, e2])
    t, u, v = np.linalg.solve(m, o - p[0])
    return t, np.array([u, v])


def _indices(letter, side_prev, eta):
    """Indices on the previous and next side of a vertex whose previous neighbour lies on
    side_prev (+1 outside): R keeps one medium, T crosses to the other side."""
    if letter == "R":
        return 1.0, 1.0
    return (1.0, eta) if side_prev > 0 else (eta, 1.0)


def forward_chain(rng, P, N, chain, eta, dist=(0.5, 5.0), cos_range=(0.1, 1.0)):
    """A two-vertex path built forward (x1 on triangle 1, a direction, the exact scattered ray to
    triangle 2, the exact scattered ray from there). Returns (start, end, uv (2, 2)) or None."""
    uv1 = rng.dirichlet([1, 1, 1])[1:]
    x1, n1 = interp(P[0], N[0], uv1)
    s = 1 if chain[0] == "R" else rng.choice([-1, 1])
    c = rng.uniform(*cos_range)
    t = rng.normal(size=3)
    t -= (t @ n1) * n1
    t /= np.linalg.norm(t)
    wa = s * c * n1 + np.sqrt(1 - c * c) * t
    a = x1 + rng.uniform(*dist) * wa
    sa = side(P[0], N[0], a)
    w1 = scatter(wa, n1, chain[0], *_indices(chain[0], sa, eta[0]))
    if w1 is None:
        return None
    tt, uv2 = ray_triangle(x1, w1, P[1])
    if tt <= 1e-9 or uv2.min() < 0 or uv2.sum() > 1:
        return None
    x2, n2 = interp(P[1], N[1], uv2)
    # sides at vertex 1: x2 must be on the required side of triangle 1
    if side(P[0], N[0], x2) != (sa if chain[0] == "R" else -sa):
        return None
    wa2 = -w1
    s1 = side(P[1], N[1], x1)
    w2 = scatter(wa2, n2, chain[1], *_indices(chain[1], s1, eta[1]))
    if w2 is None:
        return None
    b = x2 + rng.uniform(*dist) * w2
    if side(P[1], N[1], b) != (s1 if chain[1] == "R" else -s1):
        return None
    return a, b, np.array([uv1, uv2])



def _rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q


def neighbour_chain(rng, chain, eta, eps, shared):
    """A two-vertex path between neighbouring triangles whose first vertex lies eps (barycentric)
    from the shared edge (shared=2) or vertex (shared=1) and whose middle segment grazes triangle
    2: x1 then lies near a base point of the solver's mapping (x1 in triangle 2's plane, the ray
    parallel to it). Triangle 2 folds by 3 to 70 degrees either way; normals tilted, shared
    vertices sharing them 60% of the time (a mesh). x2 anywhere in triangle 2; the endpoints
    are placed along the exact scattered directions. Returns (P, N, a, b, uv) or None."""
    size = 10.0 ** rng.uniform(-2, 1)
    phi = rng.choice([-1, 1]) * rng.uniform(np.radians(3), np.radians(70))
    A, B = np.zeros(3), np.array([1.0, 0, 0])
    C1 = np.array([rng.uniform(0.2, 0.8), -rng.uniform(0.5, 1.2), 0])
    C2 = np.array([rng.uniform(0.2, 0.8), rng.uniform(0.5, 1.2) * np.cos(phi), rng.uniform(0.5, 1.2) * np.sin(phi)])
    if shared == 2:
        T1, T2 = np.array([A, B, C1]), np.array([B, A, C2])
    else:  # one shared vertex, A: triangle 2 turned about it, off the edge
        D2 = np.array([-rng.uniform(0.3, 1.0), rng.uniform(0.2, 0.8) * np.cos(phi), rng.uniform(0.2, 0.8) * np.sin(phi)])
        T1, T2 = np.array([A, B, C1]), np.array([A, C2, D2])
    R, t = _rotation(rng), rng.normal(size=3) * 3 * size
    T1, T2 = T1 @ R.T * size + t, T2 @ R.T * size + t

    def normals(T):
        g = np.cross(T[1] - T[0], T[2] - T[0])
        return g / np.linalg.norm(g) + rng.choice([0.05, 0.3]) * rng.normal(size=(3, 3))

    N1, N2 = normals(T1), normals(T2)
    if rng.uniform() < 0.6:  # a mesh: triangle 2's winding keeps the orientation, shared normals
        if shared == 2:
            N2[0], N2[1] = N1[1], N1[0]
        else:
            N2[0] = N1[0]
    for T, N in ((T1, N1), (T2, N2)):
        if (N @ np.cross(T[1] - T[0], T[2] - T[0])).min() <= 0:
            return None
    if shared == 2:
        uv1 = np.array([rng.uniform(0.05, 0.95) * (1 - eps), eps])  # eps from the edge A-B
    else:
        uv1 = eps * rng.uniform(0.2, 1.0, size=2)  # near A
    uv2 = rng.dirichlet([1, 1, 1])[1:]
    x1, n1 = interp(T1, N1, uv1)
    x2, n2 = interp(T2, N2, uv2)
    # the solver's side rule (METHOD.md section 2) wants x1 beyond 1e-10 of the longest edge from
    # triangle 2's plane: keep a hundredfold margin
    g2 = geometric_normal(T2, N2)
    edge = max(np.linalg.norm(T[i] - T[j]) for T in (T1, T2) for i, j in ((0, 1), (1, 2), (2, 0)))
    if abs((x1 - T2[0]) @ g2) < 1e-8 * edge * np.linalg.norm(g2):
        return None
    w1 = (x2 - x1) / np.linalg.norm(x2 - x1)
    s2 = side(T1, N1, x2)
    if chain[0] == "R":
        wa = scatter(w1, n1, "R", 1.0, 1.0)
    else:  # the law is reciprocal: the incoming direction from the outgoing one, indices swapped
        wa = scatter(w1, n1, "T", *((1.0, eta) if s2 > 0 else (eta, 1.0)))
    if wa is None:
        return None
    a = x1 + size * rng.uniform(0.5, 5) * wa
    if side(T1, N1, a) != (s2 if chain[0] == "R" else -s2):
        return None
    s1 = side(T2, N2, x1)
    w2 = scatter(-w1, n2, chain[1], *_indices(chain[1], s1, eta))
    if w2 is None:
        return None
    b = x2 + size * rng.uniform(0.5, 5) * w2
    if side(T2, N2, b) != (s1 if chain[1] == "R" else -s1):
        return None
    return np.array([T1, T2]), np.array([N1, N2]), a, b, np.array([uv1, uv2])

def chain_residual(P, N, eta, chain, a, b, uv):
    """Largest |normalize(h) x normalize(n)| of a chain (numpy, independent of the solver)."""
    xs = [a] + [interp(P[i], N[i], uv[i])[0] for i in range(len(chain))] + [b]
    worst = 0.0
    for i, letter in enumerate(chain):
        x, nn = interp(P[i], N[i], uv[i])
        sp, sn = side(P[i], N[i], xs[i]), side(P[i], N[i], xs[i + 2])
        ep = 1.0 if (letter == "R" or sp > 0) else eta[i]
        en = 1.0 if (letter == "R" or sn > 0) else eta[i]
        wp = (xs[i] - x) / np.linalg.norm(xs[i] - x)
        wn = (xs[i + 2] - x) / np.linalg.norm(xs[i + 2] - x)
        h = ep * wp + en * wn
        worst = max(worst, np.linalg.norm(np.cross(h / np.linalg.norm(h), nn)))
    return worst


def sigint_as_python_expects():
    """preexec_fn for a child that is sent Ctrl-C: SIGINT back to its default disposition. A
    shell starts background jobs with SIGINT ignored, the ignore is inherited, and Python then
    installs no KeyboardInterrupt handler, so a suite run in the background (nohup, `&`, some CI
    runners) would see the child ignore the signal."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
