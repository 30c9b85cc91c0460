"""Shared checks of the figure tests (imported by test files of this folder)."""

from __future__ import annotations

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def assert_png(path) -> None:
    """A PNG file that is not blank: its pixels vary."""
    import matplotlib.image as mpimg
    import numpy as np

    assert path.read_bytes()[:8] == PNG_SIGNATURE, path
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 200
    assert float(np.var(img[..., :3])) > 1e-3, f"{path} looks blank"
