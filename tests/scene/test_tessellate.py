"""Mitsuba's analytic shapes as triangles (specpoly/tessellate.py): vertices on the true surface,
normals the true surface's (the implicit function's gradient), outside as Mitsuba has it."""

import numpy as np
import pytest

from specpoly import scene as S
from specpoly import tessellate

pytest.importorskip("mitsuba")
mi = S._mitsuba()

# an ellipsoid's to_world: scale unevenly, rotate, translate
_T = mi.ScalarTransform4f().translate([0.3, -0.2, 1.0]) @ mi.ScalarTransform4f().rotate([1, 1, 0], 35) @ \
    mi.ScalarTransform4f().scale([0.5, 1.5, 0.8])


def _affine():
    M = np.array(_T.matrix, float)
    return M[:3, :3], M[:3, 3]


@pytest.mark.parametrize("flip", [False, True])
def test_sphere_vertices_and_normals_are_exact(flip):
    shape = mi.load_dict({"type": "sphere", "to_world": _T, "flip_normals": flip})
    P, N, F = tessellate.tessellate(shape, mi, 32)
    A, b = _affine()
    q = (P - b) @ np.linalg.inv(A).T  # object space: on the unit sphere
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    grad = q @ np.linalg.inv(A)  # the gradient of |A^-1 (x - b)|^2, up to a factor 2
    grad /= np.linalg.norm(grad, axis=1, keepdims=True)
    np.testing.assert_allclose(N, -grad if flip else grad, atol=1e-12)
    assert len(F) == 12 * 8 ** 2 and S.is_closed(S.Mesh(P, N, F, S.Diffuse()))


@pytest.mark.parametrize("flip", [False, True])
def test_disk_and_cylinder_normals_face_where_mitsuba_says(flip):
    for kind in ("disk", "cylinder"):
        shape = mi.load_dict({"type": kind, "to_world": _T, "flip_normals": flip})
        P, N, F = tessellate.tessellate(shape, mi, 24)
        A, b = _affine()
        q = (P - b) @ np.linalg.inv(A).T
        if kind == "disk":
            np.testing.assert_allclose(q[:, 2], 0.0, atol=1e-12)
            n_obj = np.tile([0.0, 0.0, 1.0], (len(q), 1))
        else:
            np.testing.assert_allclose(np.hypot(q[:, 0], q[:, 1]), 1.0, atol=1e-12)
            n_obj = q * [1.0, 1.0, 0.0]
        grad = n_obj @ np.linalg.inv(A)
        grad /= np.linalg.norm(grad, axis=1, keepdims=True)
        np.testing.assert_allclose(N, -grad if flip else grad, atol=1e-12)
        # Mitsuba's own normal, met by a ray from outside at a face's centre, agrees in sign
        # with ours there
        scene = mi.load_dict({"type": "scene", "s": shape})
        c, out = P[F[0]].mean(0), grad[F[0]].mean(0)
        si = scene.ray_intersect(mi.Ray3f(mi.Point3f(*(c + 3 * out)), mi.Vector3f(*(-out))))
        assert si.is_valid() and np.dot(np.asarray(si.n, float), N[F[0]].mean(0)) > 0


def test_segments_are_checked(tmp_path):
    (tmp_path / "s.xml").write_text('<scene version="3.0.0"><shape type="sphere"/></scene>')
    for bad in (2, 5000, 3.5, True):
        with pytest.raises(ValueError, match="segments"):
            S.load_mitsuba(str(tmp_path / "s.xml"), segments=bad)
