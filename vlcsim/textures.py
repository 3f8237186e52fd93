"""Procedural textures for the bundled scenes, generated here (nothing is downloaded).

``wallpaper-v3.png`` has horizontal stripes whose row-spectrum content, seen by the ``wall``
scene's camera, lands in the band of the LED tag: the thesis's case of an 800 Hz tag against a
~290 Hz background pattern (§3.5, Fig. 3.4). The camera (iPhone 6, 47.7° vertical FoV, 1.0 m from
the wall) sees 0.885 m of wall in one frame period (30.97 ms), so a spatial period P appears at
0.885/(P·30.97 ms); the stripes' widths vary at random (0.5–1.5× half the mean period 0.125 m),
which puts the spectral peak at about 290–300 Hz (measured by the background-removal
experiment) and spreads the sharp edges' power over the tag's band. The file name carries a
version, bumped whenever the generator changes, so an old texture is never reused.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vlcsim.io import write_png

WALL_SIZE_M = 3.0
STRIPE_PERIOD_M = 0.125
TEXTURE_PX = 1024
WALLPAPER_FILE = "wallpaper-v3.png"  # bump the version when the generator changes


def wallpaper_albedo(*, size_px: int = TEXTURE_PX, seed: int = 7) -> np.ndarray:
    """Linear albedo (size×size, in [0, 1]) of the striped wallpaper; rows run down the wall.

    Alternating light (0.75) and dark (0.25) stripes with sharp edges whose widths vary at random
    around half the mean period (uniform 0.5–1.5×): the pattern's fundamental sits at the mean
    period and its edges and irregularity spread power over the band of the tag, as a real
    wallpaper does. A faint paper grain (2%) is added.
    """
    rng = np.random.default_rng(seed)
    half_px = STRIPE_PERIOD_M / WALL_SIZE_M * size_px / 2
    widths = half_px * rng.uniform(0.5, 1.5, int(3 * size_px / half_px) + 8)
    edges = np.cumsum(widths) - rng.uniform(0, widths[0])
    rows = np.arange(size_px) + 0.5
    stripe = np.searchsorted(edges, rows) % 2
    albedo = np.where(stripe == 0, 0.75, 0.25)
    paper = 0.02 * rng.standard_normal((size_px, size_px))
    return np.clip(albedo[:, None] + paper, 0.0, 1.0)


def ensure_textures(directory) -> None:
    """Write the scenes' textures into ``directory`` (the scenes' ``textures/``) if missing.

    colour-science (about 1 s to import) is imported only when a texture must be written.
    """
    target = Path(directory) / WALLPAPER_FILE
    if target.exists():
        return
    import colour

    encoded = colour.cctf_encoding(wallpaper_albedo(), function="sRGB")
    write_png(target, np.round(encoded * 65535).astype(np.uint16))
