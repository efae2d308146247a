"""Image files: linear EXR (OpenEXR) and tone-mapped PNG (Pillow), both written atomically
(a temporary file in the same directory, then os.replace; see `atomic_write`)."""

from __future__ import annotations

import os
import stat
import tempfile

import numpy as np


def atomic_write(path, write):
    """Calls write(tmp) on a temporary file beside the destination, then renames it over the
    destination, so that a reader sees the old file or the new one, never a part. A symlink is
    written through (its target is replaced, the link stays); an existing file keeps its mode,
    a new one gets 0666 less the umask (mkstemp's 0600 would hide it from other users)."""
    target = os.path.realpath(path) if os.path.islink(path) else path
    d = os.path.dirname(os.path.abspath(target))
    try:
        mode = stat.S_IMODE(os.stat(target).st_mode)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=os.path.splitext(target)[1])
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def check_writable(path) -> None:
    """Raises OSError (with the reason) unless `path` can be written by atomic_write: its directory
    (the symlink target's, for a link) exists and takes new files, and an existing destination is
    a regular file. Nothing is left behind."""
    target = os.path.realpath(path) if os.path.islink(path) else path
    d = os.path.dirname(os.path.abspath(target))
    if not os.path.isdir(d):
        raise OSError(f"directory {d} does not exist")
    if os.path.exists(target) and not os.path.isfile(target):
        raise OSError("exists and is not a regular file")
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-")  # raises PermissionError where it cannot
    os.close(fd)
    os.remove(tmp)


_atomic = atomic_write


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


def write_png(path: str, image: np.ndarray, exposure: float | None = None, text: dict | None = None) -> None:
    """Tone-mapped 8-bit sRGB (NaN pixels black); `text`: PNG text chunks (key: value)."""
    from PIL import Image, PngImagePlugin

    info = PngImagePlugin.PngInfo()
    for key, value in (text or {}).items():
        info.add_text(key, str(value))
    _atomic(path, lambda tmp: Image.fromarray(tonemap(image, exposure)).save(tmp, format="PNG", pnginfo=info))
