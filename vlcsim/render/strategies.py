"""The three rendering strategies, as a mapping name → function (:data:`STRATEGIES`).

Each takes a loaded scene, the LEDs' per-row window means ``{led_id: (rows,)}`` over the whole
sensor, the timing, the per-row camera poses, the sampler settings and the window of the sensor to
render (default: all of it), and returns the float32 (h, w, C) radiance of that window.
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np

from vlcsim.render.frames import Basis, compose
from vlcsim.render.launch import Window, channels, progress, render_blocks, render_rows
from vlcsim.scene import Scene
from vlcsim.timing import RollingShutter
from vlcsim.variant import mitsuba

#: Emitter parameters that carry emitted power (zeroed to switch a non-LED emitter off).
POWER_KEYS = frozenset({"radiance", "irradiance", "intensity", "data", "scale"})


def single_pass(scene: Scene, means: dict, timing: RollingShutter, poses: np.ndarray, *,
                seed: int, spp: int, show: bool = False, window: Window | None = None) -> np.ndarray:
    """One render: each ray's row picks ``M_k(row)`` from the LED texture's table."""
    for led_id, tex in scene.textures.items():
        tex.set_rows(table=means[led_id], scale=1.0, row_time_s=timing.row_time_s)
    return render_blocks(scene, timing.row_time_s, poses, seed, spp, show, window)


def basis_images(scene: Scene, pose: np.ndarray, *, seed: int, spp: int,
                 show: bool = False, window: Window | None = None) -> Basis:
    """Each LED alone at m = 1, then the ambient light alone: K+1 renders from one static pose.

    The other emitters are off while an LED renders (:func:`ambient_off`). Without emitters other
    than the LEDs the ambient image is exactly zero and is not rendered.
    """
    win = window or Window.full(scene.camera.width, scene.camera.height)
    ids = list(scene.textures)
    has_ambient = len(scene.mi_scene.emitters()) > len(ids)
    shape = (win.height, win.width, channels())
    images = {} if has_ambient else {None: np.zeros(shape, np.float32)}
    for target in progress(ids + ([None] if has_ambient else []), show, "basis", "render"):
        for led_id, tex in scene.textures.items():
            tex.set_rows(table=np.ones(1), scale=float(led_id == target),
                         row_time_s=scene.camera.row_time_s)
        with ambient_off(scene, target is not None):
            images[target] = render_blocks(scene, scene.camera.row_time_s, pose[None], seed, spp,
                                           False, win)
    ambient = images.pop(None)
    return Basis(leds=images, ambient=ambient,
                 metadata={"scene": scene.name, "spp": spp, "seed": seed,
                           "camera": scene.camera.to_dict(), "world_from_camera": pose.tolist(),
                           "window": win.to_list()})


@contextmanager
def ambient_off(scene: Scene, enabled: bool = True):
    """Within the block, every emitter that is not an LED emits nothing (its power parameters,
    :data:`POWER_KEYS`, are zeroed through ``mi.traverse`` and restored afterwards)."""
    import drjit as dr

    mi = mitsuba()
    leds = {id(tex) for tex in scene.textures.values()}
    saved = []
    for emitter in scene.mi_scene.emitters() if enabled else ():
        params = mi.traverse(emitter)
        if any(id(node) in leds for _, _, node, _ in params.properties.values()):
            continue
        for key in list(params.keys()):
            # (a texture's uv transform, e.g. a bitmap radiance's ``radiance.to_uv``, is no power)
            if key.split(".")[0] in POWER_KEYS and not key.endswith(("wavelengths", "to_uv")):
                value = dr.copy(params[key])  # ``params[key] = …`` writes in place
                dr.eval(value)
                saved.append((params, key, value))
                params[key] = value * 0
        params.update()
    try:
        yield
    finally:
        for params, key, value in saved:
            params[key] = value
            params.update()


def basis(scene: Scene, means: dict, timing: RollingShutter, poses: np.ndarray, *, seed: int,
          spp: int, show: bool = False, window: Window | None = None) -> np.ndarray:
    """K+1 renders composed on the host (static camera: ``poses`` holds one pose)."""
    win = window or Window.full(scene.camera.width, scene.camera.height)
    rows = win.slices[0]
    return compose(basis_images(scene, poses[0], seed=seed, spp=spp, show=show, window=win),
                   {k: np.asarray(m)[rows] for k, m in means.items()})


def row_by_row(scene: Scene, means: dict, timing: RollingShutter, poses: np.ndarray, *,
               seed: int, spp: int, show: bool = False, window: Window | None = None) -> np.ndarray:
    """The reference: one render per row, LED scales ``M_k(r)`` as scalars, the row's own pose."""
    win = window or Window.full(scene.camera.width, scene.camera.height)
    scales = np.stack([np.asarray(means[k], np.float64)[win.slices[0]] for k in scene.textures],
                      axis=1) if scene.textures else np.zeros((win.height, 0))
    return render_rows(scene, scales, timing.row_time_s, poses, seed, spp, show, win)


#: Strategy name → function; ``render(strategy=name)`` picks one.
STRATEGIES = {"single-pass": single_pass, "basis": basis, "row-by-row": row_by_row}
#: Strategies that need a static camera.
STATIC_ONLY = frozenset({"basis"})
