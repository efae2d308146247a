"""Closed dielectric bodies (src/specpoly/render/closed_bodies.hpp): which faces make one, the
media of points against the generalized winding number (an independent inside test), and that
skipping the candidates whose paths would cross a body's surface changes no image while the
solver gets far fewer of them."""

import dataclasses
import os

import numpy as np
import pytest

from specpoly import scene as S
from specpoly.render import Renderer

from real_meshes import DATA, area_weighted_normals, read_obj, spot


def _bodies(sc):
    return np.asarray(Renderer(sc)._r.closed_bodies())


def _with_spot(sc, **changes):
    return dataclasses.replace(sc, meshes=[dataclasses.replace(sc.meshes[0], **changes)] + sc.meshes[1:])


def test_closed_meshes_are_bodies_and_others_are_not():
    sc = spot(S.Dielectric(1.5), 2, 2)
    m = sc.meshes[0]
    nf = len(m.faces)
    b = _bodies(sc)
    assert (b[:nf] == 0).all() and (b[nf:] == -1).all()  # Spot is one body, the floor none
    # every face its own three vertices, as PLY files split them at seams: welded back
    P = m.positions[m.faces].reshape(-1, 3)
    N = m.normals[m.faces].reshape(-1, 3)
    assert (_bodies(_with_spot(sc, positions=P, normals=N, faces=np.arange(3 * nf).reshape(-1, 3)))[:nf] == 0).all()
    # the winding reversed, the normals kept: the oriented normals (METHOD.md section 2) still point out
    assert (_bodies(_with_spot(sc, faces=m.faces[:, ::-1].copy()))[:nf] == 0).all()
    # open (one face removed), normals turned inwards (the bounded side would be index 1), a conductor
    assert (_bodies(_with_spot(sc, faces=m.faces[1:].copy())) == -1).all()
    assert (_bodies(_with_spot(sc, normals=-m.normals)) == -1).all()
    assert (_bodies(_with_spot(sc, material=S.Conductor())) == -1).all()
    # two bodies: Spot and a copy beside it
    twin = dataclasses.replace(m, positions=m.positions + [1.5, 0, 0], name="spot2")
    b2 = _bodies(dataclasses.replace(sc, meshes=[m, twin] + sc.meshes[1:]))
    assert (b2[:nf] == 0).all() and (b2[nf:2 * nf] == 1).all() and (b2[2 * nf:] == -1).all()


def test_media_of_points_match_the_winding_number():
    """Inside or outside Spot, against its generalized winding number (Jacobson et al. 2013: the
    solid angles of its faces, no rays), at seeded points of its box, at points 1e-4 off the
    centroids of its faces on either side, and unknown on the surface itself."""
    sc = spot(S.Dielectric(1.5), 2, 2)
    m = sc.meshes[0]
    r = Renderer(sc)._r
    rng = np.random.default_rng(7)
    lo, hi = m.positions.min(0), m.positions.max(0)
    box = lo - 0.1 * (hi - lo) + rng.random((300, 3)) * 1.2 * (hi - lo)
    c = m.positions[m.faces].mean(1)
    g = np.cross(*(m.positions[m.faces[:, k]] - m.positions[m.faces[:, 0]] for k in (1, 2)))
    g *= np.sign(np.einsum("ij,ij->i", g, m.normals[m.faces].sum(1)))[:, None]
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    pick = rng.choice(len(c), 100, replace=False)
    near = np.concatenate([c[pick] + 1e-4 * g[pick], c[pick] - 1e-4 * g[pick]])
    pts = np.concatenate([box, near])
    media = np.asarray(r.body_media(pts))[:, 0]
    inside = S.winding_number(m, pts) > 0.5
    known = media >= 0
    assert known.mean() > 0.99, f"{(~known).sum()} of {len(pts)} unknown"
    assert np.array_equal(media[known] == 1, inside[known])
    assert inside[len(box):len(box) + 100].sum() == 0 and inside[len(box) + 100:].all()  # the oracle's own check
    assert (np.asarray(r.body_media(c[pick]))[:, 0] == -1).all()
    with pytest.raises(ValueError, match="points"):
        r.body_media(np.array([[0.0, np.nan, 0.0]]))


def _uv_sphere_glass(width, height, inside_receiver=False):
    """tests/data/uv_sphere.obj as glass resting on a floor (as ../shared/meshes/make_scenes.py
    sets it up) under a point light, optionally with a diffuse square inside it."""
    v, f = read_obj(os.path.join(DATA, "uv_sphere.obj"))
    v = v * 0.45
    v[:, 1] += 0.452
    n = area_weighted_normals(v, f)
    floor = S.Mesh(np.array([[-3, 0, -3], [3, 0, -3], [3, 0, 3], [-3, 0, 3.0]]), np.tile([0, 1.0, 0], (4, 1)),
                   np.array([[0, 2, 1], [0, 3, 2]]), S.Diffuse(), "floor")
    meshes = [S.Mesh(v, n, f, S.Dielectric(1.5), "sphere"), floor]
    if inside_receiver:
        q = np.array([[-0.2, 0.25, -0.2], [0.2, 0.25, -0.2], [0.2, 0.25, 0.2], [-0.2, 0.25, 0.2]])
        meshes.append(S.Mesh(q, np.tile([0, 1.0, 0], (4, 1)), np.array([[0, 2, 1], [0, 3, 2]]), S.Diffuse(), "inner"))
    cam = S.PerspectiveCamera(np.array([1.1, 1.3, -1.9]), np.array([0.2, 0.1, -0.2]), np.array([0, 1.0, 0]), 40.0,
                              width, height)
    light = S.PointLight(np.array([-1.0, 2.6, 0.8]), (12.0,) * 3)
    return S.Scene(meshes, [light], cam, "uv_sphere").validate()


@pytest.mark.parametrize("inside_receiver", [False, True])
def test_skipping_body_occluded_candidates_keeps_the_image(inside_receiver):
    """The UV sphere as glass, R,TT (and T, which reaches a receiver inside the body through one
    refraction): the same image, bit for bit, with and without the closed-body rule, which
    leaves the solver fewer candidates and the beams fewer pairs. With a receiver inside the
    body its points are inside, and their paths arrive at the surface from within."""
    sc = _uv_sphere_glass(16, 16, inside_receiver)
    chains = ("R", "T", "TT") if inside_receiver else ("R", "TT")
    img_on, on = Renderer(sc).render(chains=chains, glints=False)
    img_off, off = Renderer(sc).render(chains=chains, glints=False, closed_bodies=False)
    assert np.array_equal(img_on, img_off, equal_nan=True)
    assert on["chain_paths"] == off["chain_paths"] and on["chain_paths"]["TT"] > 0
    if inside_receiver:
        assert on["chain_paths"]["T"] > 0
    assert on["candidates"] + on["body_occluded"] < off["candidates"] and on["beams"] < off["beams"]
    assert off["body_occluded"] == 0
    print(f"\ncandidates {off['candidates']} -> {on['candidates']} (+{on['body_occluded']} skipped at the points), "
          f"beams {off['beams']} -> {on['beams']}, paths {on['chain_paths']}")


def test_closed_bodies_option_is_checked():
    sc = _uv_sphere_glass(2, 2)
    with pytest.raises(ValueError, match="closed_bodies"):
        Renderer(sc).render(chains=("R",), closed_bodies="yes")


@pytest.mark.heavy
def test_spot_as_glass_leaves_no_query_truncated():
    """Spot as glass (R,TT, 8x8, defaults): every solver query certified complete. Without the
    closed-body rule 12 queries of this render ran to the solver's budget, all of them on
    candidates whose paths the body occludes (RESULTS.md, Issue 25, second round)."""
    _, st = Renderer(spot(S.Dielectric(1.5), 8, 8)).render(chains=("R", "TT"), glints=False)
    assert st["chain_paths"]["TT"] > 0
    assert st["solver_truncated"] == 0
    print(f"\ncandidates {st['candidates']} (+{st['body_occluded']} skipped), paths {st['chain_paths']}, "
          f"solve {st['solve_seconds']:.1f} s")
