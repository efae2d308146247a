"""Ray casting against triangle meshes: a BVH (binned SAH, C++) for camera and shadow rays."""

from __future__ import annotations

import numpy as np

from . import _core


class Bvh:
    """A BVH over triangles. `positions`: (V, 3) finite; `faces`: (F, 3) vertex indices."""

    def __init__(self, positions, faces):
        p = np.ascontiguousarray(positions, dtype=np.float64)
        f = np.ascontiguousarray(faces, dtype=np.int64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"positions: expected shape (V, 3), got {p.shape}")
        if f.ndim != 2 or f.shape[1] != 3:
            raise ValueError(f"faces: expected shape (F, 3), got {f.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError("positions: values must be finite (found NaN or inf)")
        if f.size and (f.min() < 0 or f.max() >= len(p)):
            raise ValueError(f"faces: indices must be in [0, {len(p)}), got {int(f.min())}..{int(f.max())}")
        self._bvh = _core.render.Bvh(p, f)
        self.face_count = len(f)

    def intersect(self, origins, dirs, t_min=0.0, t_max=np.inf, any_hit=False):
        """Nearest hit per ray with t in (t_min, t_max) (t in units of |dir|): returns t (N,),
        face (N,) (-1: miss, t = inf) and uv (N, 2), the barycentrics of vertices 1 and 2.
        `any_hit`: some hit in the interval (shadow rays), not necessarily the nearest."""
        o = np.ascontiguousarray(origins, dtype=np.float64).reshape(-1, 3)
        d = np.ascontiguousarray(dirs, dtype=np.float64).reshape(-1, 3)
        if o.shape != d.shape:
            raise ValueError(f"origins, dirs: shapes differ ({o.shape} vs {d.shape})")
        if not (np.all(np.isfinite(o)) and np.all(np.isfinite(d))):
            raise ValueError("origins, dirs: values must be finite (found NaN or inf)")
        return self._bvh.intersect(o, d, float(t_min), float(t_max), bool(any_hit))
