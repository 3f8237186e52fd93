"""Mitsuba launches over a loaded scene: blocks of rows, single rows, one static pose, any window.

A :class:`Window` is a rectangle of the scene's full film. Columns are reached through the film's
crop offset and rows through the sensor's row offset (the crop's own rows start at 0), so the
sensor maps every sample to its absolute sensor row and that row's exposure window and pose. The
crop offset and size are compiled into the kernel as constants: each new window geometry compiles
once (≈ 0.5 s for ``office``; Dr.Jit's kernel cache keeps it for later runs), rows of one window
reuse its kernel through the opaque row offset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vlcsim.errors import ParameterError
from vlcsim.scene import Scene
from vlcsim.variant import mitsuba

SAMPLES_PER_BLOCK = 1 << 24  # bounds the wavefront (memory) of one Mitsuba launch
#: Film values (pixels × channels, float32) of one light-group launch: its film holds
#: ``C·(groups + 1) + 1`` channels, so a basis of many LEDs is rendered in more, shorter blocks.
VALUES_PER_BLOCK = 1 << 25


@dataclass(frozen=True)
class Window:
    """Pixels ``[x0, x1) × [y0, y1)`` of the full sensor (NumPy's slice convention)."""

    x0: int
    y0: int
    x1: int
    y1: int

    @classmethod
    def full(cls, width: int, height: int) -> Window:
        """The whole ``width``×``height`` frame."""
        return cls(0, 0, width, height)

    @classmethod
    def parse(cls, value, width: int, height: int, name: str = "roi") -> Window:
        """A window from ``(x0, y0, x1, y1)`` or ``"x0,y0,x1,y1"``, checked inside the frame."""
        expected = (f"x0,y0,x1,y1: integers with 0 <= x0 < x1 <= {width} and 0 <= y0 < y1 <= "
                    f"{height} (pixels of the full frame, x1 and y1 excluded)")
        try:
            parts = value.split(",") if isinstance(value, str) else \
                value.to_list() if isinstance(value, Window) else list(value)
            numbers = [float(v) for v in parts]
        except (TypeError, ValueError):
            raise ParameterError(name, value, expected) from None
        if len(numbers) != 4 or not all(np.isfinite(numbers)) \
                or any(v != int(v) for v in numbers):
            raise ParameterError(name, value, expected)
        x0, y0, x1, y1 = (int(v) for v in numbers)
        if not (0 <= x0 < x1 <= width and 0 <= y0 < y1 <= height):
            raise ParameterError(name, value, expected)
        return cls(x0, y0, x1, y1)

    @property
    def width(self) -> int:
        return self.x1 - self.x0

    @property
    def height(self) -> int:
        return self.y1 - self.y0

    @property
    def slices(self) -> tuple:
        """``(rows, columns)`` slices selecting the window in a full-frame array."""
        return slice(self.y0, self.y1), slice(self.x0, self.x1)

    def to_list(self) -> list:
        return [self.x0, self.y0, self.x1, self.y1]


def channels() -> int:
    """Channels of the film output (3 for RGB and spectral's raw RGB, 1 in a mono variant)."""
    return 1 if mitsuba().is_monochromatic else 3


def progress(items, enabled: bool, desc: str, unit: str):
    """``items`` wrapped in a tqdm bar (on stderr) when ``enabled``."""
    if not enabled:
        return items
    from tqdm import tqdm

    return tqdm(items, desc=desc, unit=unit, leave=False)


def block_seed(seed: int, block: int) -> int:
    """Sampler seed of launch ``block`` of a frame rendered with ``seed``."""
    return (seed * 65_537 + block) % 2**32


def set_crop_rows(scene: Scene, rows: int, x0: int = 0, width: int | None = None) -> None:
    """Crop the film to ``rows`` rows from its top, columns ``[x0, x0 + width)`` (default: all).

    The row offset stays 0 (rows are chosen by the sensor's row offset), so the row blocks of one
    window share one kernel.
    """
    mi = mitsuba()
    params = mi.traverse(scene.sensor.film())
    params["crop_size"] = mi.ScalarVector2u(scene.camera.width if width is None else width, rows)
    params["crop_offset"] = mi.ScalarPoint2u(x0, 0)
    params.update()


def render_blocks(scene: Scene, row_time_s: float, poses, seed: int, spp: int,
                  show: bool, window: Window | None = None, *, integrator=None,
                  groups: int = 0) -> np.ndarray:
    """Render ``window`` (default: the whole frame) in blocks of rows, one launch each.

    Returns float32 ``(window.height, window.width, C)``; row ``r`` is sensor row ``y0 + r``.
    With a light-group ``integrator`` (:mod:`vlcsim.plugins.integrators.light_groups`) of
    ``groups`` groups, returns its groups, float32 ``(groups, window.height, window.width, C)``,
    in blocks of at most :data:`VALUES_PER_BLOCK` film values.
    """
    mi = mitsuba()
    win = window or Window.full(scene.camera.width, scene.camera.height)
    h, w = win.height, win.width
    n_blocks = max(1, math.ceil(h * w * spp / SAMPLES_PER_BLOCK))
    if integrator is not None:
        film_values = h * w * (channels() * (groups + 1) + 1)
        n_blocks = min(h, max(n_blocks, math.ceil(film_values / VALUES_PER_BLOCK)))
    block = math.ceil(h / n_blocks)
    sensor = scene.sensor
    sensor.set_row_time(row_time_s)
    sensor.set_row_poses(poses)
    c = channels()
    parts = [] if integrator is None else np.empty((groups, h, w, c), np.float32)
    starts = list(range(0, h, block))
    try:
        for b, start in enumerate(progress(starts, show and len(starts) > 1, "render", "block")):
            rows = min(block, h - start)
            _set_rows(scene, rows, win.y0 + start, win.x0, w)
            img = mi.render(scene.mi_scene, integrator=integrator, seed=block_seed(seed, b),
                            spp=spp)
            if integrator is None:
                parts.append(np.array(img, dtype=np.float32))
                continue
            img = np.asarray(img, dtype=np.float32)
            aovs = img[..., img.shape[-1] - groups * c:].reshape(rows, w, groups, c)
            parts[:, start:start + rows] = np.moveaxis(aovs, 2, 0)
            del img, aovs
    finally:
        _set_rows(scene, scene.camera.height, 0)
    return np.concatenate(parts, axis=0) if integrator is None else parts


def render_rows(scene: Scene, scales: np.ndarray, row_time_s: float, poses, seed: int, spp: int,
                show: bool, window: Window | None = None) -> np.ndarray:
    """One launch per row of ``window`` (default: the frame), the LEDs at the scalar scales
    ``scales[r]`` ((window.height, K)) in row ``r``; float32 ``(window.height, window.width, C)``.

    Not frozen with ``dr.freeze``: in Dr.Jit 1.5 a frozen row renderer replays a multi-emitter
    scene (``office``) with results that change from one process to the next (115 of 120 rows
    differed from the unfrozen render); every value here is opaque, so rows reuse the compiled
    kernel and only re-trace.
    """
    mi = mitsuba()
    sensor, textures = scene.sensor, list(scene.textures.values())
    sensor.set_row_time(row_time_s)
    sensor.set_row_poses(poses)
    win = window or Window.full(scene.camera.width, scene.camera.height)
    rows = []
    try:
        set_crop_rows(scene, 1, win.x0, win.width)
        for r in progress(range(win.height), show, "row-by-row", "row"):
            sensor.set_row_offset(win.y0 + r)
            for k, tex in enumerate(textures):
                tex.set_rows(table=np.ones(1), scale=float(scales[r, k]), row_time_s=row_time_s)
            img = mi.render(scene.mi_scene, seed=block_seed(seed, win.y0 + r), spp=spp)
            rows.append(np.array(img, dtype=np.float32))
    finally:
        _set_rows(scene, scene.camera.height, 0)
    return np.concatenate(rows, axis=0)


def _set_rows(scene: Scene, rows: int, first: int, x0: int = 0, width: int | None = None) -> None:
    set_crop_rows(scene, rows, x0, width)
    scene.sensor.set_row_offset(first)
