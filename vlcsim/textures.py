"""Procedural textures for the bundled scenes, generated here (nothing is downloaded).

``wallpaper.png`` has horizontal stripes whose spatial frequency, seen by the ``wall`` scene's
camera, lands near the LED tag in the row spectrum: the thesis's case of an 800 Hz tag against a
~290 Hz background pattern (§3.5, Fig. 3.4). With the iPhone 6 camera (τ_row = 12.65 µs,
2448 rows, 47.7° vertical FoV) 1.0 m from the wall, 290 Hz is 290·τ_row = 3.67·10⁻³ cycles per
row, i.e. 8.98 periods over the 0.885 m of wall in view: a stripe period of 0.0986 m.
"""

from __future__ import annotations

import numpy as np

from vlcsim.io import write_png

WALL_SIZE_M = 3.0
STRIPE_PERIOD_M = 0.0986
TEXTURE_PX = 1024


def wallpaper_albedo(*, size_px: int = TEXTURE_PX, seed: int = 7) -> np.ndarray:
    """Linear albedo (size×size, in [0, 1]) of the striped wallpaper; rows run down the wall."""
    rng = np.random.default_rng(seed)
    v = (np.arange(size_px) + 0.5) / size_px * WALL_SIZE_M
    phase = 2 * np.pi * v / STRIPE_PERIOD_M
    stripes = 0.45 + 0.2 * np.sin(phase) + 0.05 * np.sin(2 * phase + 1.0)
    paper = 0.02 * rng.standard_normal((size_px, size_px))
    return np.clip(stripes[:, None] + paper, 0.0, 1.0)


def ensure_textures(directory=None) -> None:
    """Write the scenes' textures into ``scenes/textures/`` if they are missing."""
    import colour

    from vlcsim.scene import SCENES_DIR

    directory = SCENES_DIR / "textures" if directory is None else directory
    target = directory / "wallpaper.png"
    if not target.exists():
        encoded = colour.cctf_encoding(wallpaper_albedo(), function="sRGB")
        write_png(target, np.round(encoded * 65535).astype(np.uint16))
