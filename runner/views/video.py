"""Frames to a file: an animated GIF written by Pillow, an MP4 by the ffmpeg that the
``imageio-ffmpeg`` package ships (``pip install 'lcsim[video]'``). Used by ``lcsim animate``
(:mod:`runner.views.animate`, which draws the frames).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from runner.config import ConfigError

FORMATS = (".gif", ".mp4")

#: ``(out, frames, fps, (width, height) [px])``: writes the frames (PIL images) to ``out``
Writer = Callable[[Path, Iterable[Any], float, tuple[int, int]], None]


def writer(kind: str, colours: Sequence[tuple[int, ...]]) -> Writer:
    """The writer of the file suffix ``kind`` (``.gif``, ``.mp4``); a GIF's frames share one
    palette of ``colours`` and grey ramps for text edges (so a colour is the same in every
    frame). A one-line ConfigError for another suffix, or for an MP4 without the video extra."""
    if kind == ".gif":

        def write_gif(out: Path, frames: Iterable[Any], fps: float, size: tuple[int, int]) -> None:
            _write_gif(out, frames, fps, colours)

        return write_gif
    if kind == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise ConfigError(
                "--out *.mp4 needs the video extra: pip install 'lcsim[video]' (imageio-ffmpeg)",
                key="--out",
            ) from None
        return _write_mp4
    raise ConfigError(f"--out: the file must end in {' or '.join(FORMATS)}", key="--out")


def _write_gif(
    out: Path, frames: Iterable[Any], fps: float, colours: Sequence[tuple[int, ...]]
) -> None:
    from PIL import Image

    palette = _palette(colours)
    it = iter(frames)
    first = next(it).quantize(palette=palette, dither=Image.Dither.NONE)
    rest = (f.quantize(palette=palette, dither=Image.Dither.NONE) for f in it)
    tmp = out.with_name(f".{out.name}.tmp")
    try:
        first.save(
            tmp, format="GIF", save_all=True, append_images=rest, duration=round(1000.0 / fps),
            loop=0, optimize=False, disposal=1,
        )  # fmt: skip
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)


def _palette(colours: Sequence[tuple[int, ...]]) -> Any:
    """One fixed palette: the colours, then grey ramps for text edges (256 at most)."""
    from PIL import Image

    ramp = [(g, g, g) for g in range(0, 256, 8)]
    kept = list(dict.fromkeys([*colours, *ramp]))[:256]
    flat = [c for col in kept for c in col]
    flat += [0] * (768 - len(flat))
    pal = Image.new("P", (1, 1))
    pal.putpalette(flat)
    return pal


def _write_mp4(out: Path, frames: Iterable[Any], fps: float, size: tuple[int, int]) -> None:
    import imageio_ffmpeg

    tmp = out.with_name(f".{out.name}.tmp.mp4")
    try:
        w = imageio_ffmpeg.write_frames(
            str(tmp), size, fps=fps, codec="libx264", pix_fmt_out="yuv420p", quality=7,
            macro_block_size=16, ffmpeg_log_level="error",
        )  # fmt: skip
        w.send(None)
        for f in frames:
            w.send(np.asarray(f, dtype=np.uint8).tobytes())
        w.close()
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
