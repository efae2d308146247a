"""Image files: linear EXR (OpenEXR) and tone-mapped PNG (Pillow), both written atomically
(a temporary file in the same directory, then os.replace)."""

from __future__ import annotations

import os
import tempfile

import numpy as np


def _atomic(path, write):
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=os.path.splitext(path)[1])
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def write_exr(path: str, image: np.ndarray) -> None:
    """(H, W, 3) linear RGB as a float32 EXR."""
    import OpenEXR

    rgb = np.ascontiguousarray(np.asarray(image, np.float32))
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}

    def write(tmp):
        with OpenEXR.File(header, {"RGB": rgb}) as f:
            f.write(tmp)

    _atomic(path, write)


def read_exr(path: str) -> np.ndarray:
    import OpenEXR

    with OpenEXR.File(path) as f:
        ch = f.channels()
        if "RGB" in ch:
            return np.array(ch["RGB"].pixels, float)
        return np.stack([np.array(ch[c].pixels, float) for c in ("R", "G", "B")], -1)


def tonemap(image: np.ndarray, exposure: float | None = None) -> np.ndarray:
    """8-bit sRGB: exposure (default: the 99th percentile maps to 0.9), clip, sRGB curve."""
    img = np.nan_to_num(np.asarray(image, float), nan=0.0, posinf=0.0)
    if exposure is None:
        hi = np.percentile(img.max(-1), 99) if img.size else 1.0
        exposure = 0.9 / hi if hi > 0 else 1.0
    x = np.clip(img * exposure, 0.0, 1.0)
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return (srgb * 255 + 0.5).astype(np.uint8)


def write_png(path: str, image: np.ndarray, exposure: float | None = None) -> None:
    from PIL import Image

    _atomic(path, lambda tmp: Image.fromarray(tonemap(image, exposure)).save(tmp, format="PNG"))
