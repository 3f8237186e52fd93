"""Mitsuba launches over a loaded scene: blocks of rows, single rows, one static pose."""

from __future__ import annotations

import math

import numpy as np

from vlcsim.scene import Scene
from vlcsim.variant import mitsuba

SAMPLES_PER_BLOCK = 1 << 24  # bounds the wavefront (memory) of one Mitsuba launch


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


def set_crop_rows(scene: Scene, rows: int) -> None:
    """Crop the film to its first ``rows`` rows (offset fixed at 0: no kernel recompilation)."""
    mi = mitsuba()
    params = mi.traverse(scene.sensor.film())
    params["crop_size"] = mi.ScalarVector2u(scene.camera.width, rows)
    params["crop_offset"] = mi.ScalarPoint2u(0, 0)
    params.update()


def render_blocks(scene: Scene, row_time_s: float, poses, seed: int, spp: int,
                  show: bool) -> np.ndarray:
    """Render the whole frame in blocks of rows (one launch each), returning float32 (H, W, C)."""
    mi = mitsuba()
    h, w = scene.camera.height, scene.camera.width
    n_blocks = max(1, math.ceil(h * w * spp / SAMPLES_PER_BLOCK))
    block = math.ceil(h / n_blocks)
    sensor = scene.sensor
    sensor.set_row_time(row_time_s)
    sensor.set_row_poses(poses)
    parts = []
    starts = list(range(0, h, block))
    try:
        for b, start in enumerate(progress(starts, show and len(starts) > 1, "render", "block")):
            _set_rows(scene, min(block, h - start), start)
            img = mi.render(scene.mi_scene, seed=block_seed(seed, b), spp=spp)
            parts.append(np.array(img, dtype=np.float32))
    finally:
        _set_rows(scene, h, 0)
    return np.concatenate(parts, axis=0)


def render_rows(scene: Scene, scales: np.ndarray, row_time_s: float, poses, seed: int, spp: int,
                show: bool) -> np.ndarray:
    """One launch per row, the LEDs at the scalar scales ``scales[row]`` ((H, K)), float32 (H, W, C).

    Not frozen with ``dr.freeze``: in Dr.Jit 1.5 a frozen row renderer replays a multi-emitter
    scene (``office``) with results that change from one process to the next (115 of 120 rows
    differed from the unfrozen render); every value here is opaque, so rows reuse the compiled
    kernel and only re-trace.
    """
    mi = mitsuba()
    sensor, textures = scene.sensor, list(scene.textures.values())
    sensor.set_row_time(row_time_s)
    sensor.set_row_poses(poses)
    rows = []
    try:
        set_crop_rows(scene, 1)
        for r in progress(range(scene.camera.height), show, "row-by-row", "row"):
            sensor.set_row_offset(r)
            for k, tex in enumerate(textures):
                tex.set_rows(table=np.ones(1), scale=float(scales[r, k]), row_time_s=row_time_s)
            img = mi.render(scene.mi_scene, seed=block_seed(seed, r), spp=spp)
            rows.append(np.array(img, dtype=np.float32))
    finally:
        _set_rows(scene, scene.camera.height, 0)
    return np.concatenate(rows, axis=0)


def _set_rows(scene: Scene, rows: int, first: int) -> None:
    set_crop_rows(scene, rows)
    scene.sensor.set_row_offset(first)
