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


def resolve_scene_files(root, folders, *, scene):
    """A copy of the scene XML ``root`` whose file names (``<string name="filename">``,
    ``<spectrum filename=…>``) are absolute: each relative name is looked up in ``folders`` in
    order (the scene file's real folder, symlinks followed, then the bundled textures' folder)
    and must resolve, symlinks included, to a regular file inside the folder it was found in.

    Mitsuba is then given only those paths: without them it would look a missing file up in the
    working directory, and beside a symlinked scene rather than where it was checked. A name
    found nowhere, an absolute one and one leading outside are one-line errors naming ``scene``.
    """
    import copy
    import os

    from vlcsim.errors import ParameterError

    folders = [Path(f).resolve() for f in folders]
    root = copy.deepcopy(root)

    def resolve(name: str) -> str:
        if not name or Path(name).is_absolute():
            raise ParameterError("scene", str(scene), f"files inside the scene's folder "
                                 f"{folders[0]}, not {name!r}")
        for folder in folders:
            candidate = folder / name
            if os.path.lexists(candidate):
                real = candidate.resolve()
                if not real.is_relative_to(folder) or not real.is_file():
                    raise ParameterError("scene", str(scene), f"files inside the scene's folder "
                                         f"{folder}, not {name!r} (it leads to {real})")
                return str(real)
        raise ParameterError("scene", str(scene), f"files inside the scene's folder {folders[0]} "
                             f"(no file {name!r} there)")

    for el in root.iter():
        if el.tag == "string" and el.get("name") == "filename":
            el.set("value", resolve(el.get("value") or ""))
        elif el.tag == "spectrum" and el.get("filename") is not None:
            el.set("filename", resolve(el.get("filename")))
    return root


# --- textured bright surfaces of the populations (backlit signs, lightboxes, lit posters) ---------

#: Texels along each side of a surface's pattern (fixed: the texture's size is then no part of
#: the compiled kernels, and rooms of the same structure share them).
SURFACE_TEXELS = 512
#: The pattern's period spans at least this many texels (a drawn period is raised to it).
MIN_TEXELS_PER_PERIOD = 4
SURFACE_PATTERNS = ("stripes", "checker", "text")
#: Text: the glyphs' height, width and pitch as fractions of the line pitch; glyph cells.
TEXT_HEIGHT, GLYPH_WIDTH, GLYPH_PITCH, GLYPH_CELLS = 0.6, 0.42, 0.55, (5, 3)


def min_period_m(width_m: float, height_m: float) -> float:
    """The finest period (m) a ``width_m`` × ``height_m`` surface's pattern resolves."""
    return MIN_TEXELS_PER_PERIOD * max(width_m, height_m) / SURFACE_TEXELS


def _directions(angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """The stripes' direction ``d`` at ``angle_deg`` from the surface's horizontal and the
    normal to them ``n`` (the direction the pattern varies along)."""
    a = np.radians(angle_deg)
    return np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])


def pattern_waves(texture: str, *, period_m: float, angle_deg: float) -> list[np.ndarray]:
    """The fundamental wave vectors (cycles/m, in the surface's (horizontal, vertical) axes) of a
    pattern of :func:`surface_pattern`: stripes and text lines one (normal to the stripes or lines,
    1/period), a checker two (its diagonals, √2/period)."""
    d, n = _directions(angle_deg)
    if texture == "checker":
        return [(d + n) / period_m, (n - d) / period_m]
    return [n / period_m]


def surface_pattern(texture: str, *, width_m: float, height_m: float, period_m: float,
                    angle_deg: float, dark: float, seed: int, texels: int = SURFACE_TEXELS
                    ) -> np.ndarray:
    """Relative radiance (texels × texels, in [dark, 1]) of a textured bright surface: row ``i``,
    column ``j`` is the point ``((j + ½)/N − ½)·width_m`` along the surface's horizontal and
    ``((i + ½)/N − ½)·height_m`` up it (Mitsuba's uv of a rectangle: row 0 at its −y edge).

    ``stripes``: bright and dark bands of equal width, one period ``period_m`` apart, running at
    ``angle_deg`` from the horizontal (0: horizontal stripes); ``checker``: squares of half the
    period on axes at ``angle_deg``; ``text``: lines of block glyphs (5×3 random cells, 60% of
    the line pitch high, 20% of them blank: word gaps) one ``period_m`` apart, dark on bright or
    bright on dark. Phases and glyphs are drawn from ``default_rng(seed)``; each texel is the mean
    of 2×2 samples (a box filter against aliasing).
    """
    rng = np.random.default_rng(seed)
    phase = rng.random(2)
    invert = bool(rng.random() < 0.5)
    glyphs = rng.random((64, 256, *GLYPH_CELLS)) < 0.5
    glyphs &= (rng.random((64, 256)) >= 0.2)[..., None, None]
    sub = (np.arange(2 * texels) + 0.5) / (2 * texels) - 0.5
    s, t = np.meshgrid(sub * width_m, sub * height_m)       # (2N, 2N): rows along t
    d, n = _directions(angle_deg)
    along = (s * d[0] + t * d[1]) / period_m + phase[0]
    across = (s * n[0] + t * n[1]) / period_m + phase[1]
    if texture == "stripes":
        bright = (across % 1.0) < 0.5
    elif texture == "checker":
        bright = (np.floor(2 * along) + np.floor(2 * across)) % 2 == 0
    elif texture == "text":
        line, y = np.floor(across).astype(np.int64), across % 1.0
        char, x = np.floor(along / GLYPH_PITCH).astype(np.int64), (along / GLYPH_PITCH) % 1.0
        rows, cols = GLYPH_CELLS
        in_glyph = (y < TEXT_HEIGHT) & (x < GLYPH_WIDTH / GLYPH_PITCH)
        r = np.clip((y / TEXT_HEIGHT * rows).astype(np.int64), 0, rows - 1)
        c = np.clip((x * GLYPH_PITCH / GLYPH_WIDTH * cols).astype(np.int64), 0, cols - 1)
        ink = in_glyph & glyphs[line % 64, char % 256, rows - 1 - r, c]
        bright = ink if invert else ~ink
    else:
        raise ValueError(f"texture {texture!r}: expected one of " + ", ".join(SURFACE_PATTERNS))
    level = np.where(bright, 1.0, float(dark))
    return level.reshape(texels, 2, texels, 2).mean(axis=(1, 3))
