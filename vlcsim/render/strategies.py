"""The three rendering strategies, as a mapping name → function (:data:`STRATEGIES`).

Each takes a loaded scene, the LEDs' per-row window means ``{led_id: (rows,)}`` over the whole
sensor, the timing, the per-row camera poses, the sampler settings and the window of the sensor to
render (default: all of it), and returns the float32 (h, w, C) radiance of that window.

The basis images come from one of :data:`BASIS_METHODS`: ``one-pass`` (one trace of the
``vlc_light_groups`` integrator, :mod:`vlcsim.plugins.integrators.light_groups`) or ``separate``
(K + 1 renders, the other emitters off).
"""

from __future__ import annotations

import re
from contextlib import contextmanager

import numpy as np

from vlcsim.errors import ParameterError, check_choice
from vlcsim.plugins.integrators import light_groups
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
                 show: bool = False, window: Window | None = None,
                 method: str | None = None) -> Basis:
    """The K LED images (each at m = 1) and the ambient image of one static pose.

    ``method`` (a key of :data:`BASIS_METHODS`; default ``"one-pass"`` in RGB and mono variants,
    ``"separate"`` in spectral ones): ``"one-pass"`` traces the paths once with the light-group
    integrator, each emitted contribution going to its emitter's image; ``"separate"`` renders
    each LED alone and then the ambient light, K + 1 renders. With the same seed both sample the
    same paths, so their images agree to float32 rounding.
    """
    mi = mitsuba()
    if method is None:
        method = "separate" if mi.is_spectral or mi.is_polarized else "one-pass"
    check_choice("method", method, BASIS_METHODS)
    win = window or Window.full(scene.camera.width, scene.camera.height)
    images = BASIS_METHODS[method](scene, pose, seed=seed, spp=spp, show=show, window=win)
    ambient = images.pop(None)
    return Basis(leds=images, ambient=ambient,
                 metadata={"scene": scene.name, "spp": spp, "seed": seed, "method": method,
                           "camera": scene.camera.to_dict(), "world_from_camera": pose.tolist(),
                           "window": win.to_list()})


def basis_separate(scene: Scene, pose: np.ndarray, *, seed: int, spp: int, show: bool,
                   window: Window) -> dict:
    """``{led_id: image, None: ambient}`` from K + 1 renders: each LED alone at m = 1, then the
    ambient light alone.

    The other emitters are off while an LED renders (:func:`ambient_off`). Without emitters other
    than the LEDs the ambient image is exactly zero and is not rendered.
    """
    ids = list(scene.textures)
    has_ambient = len(scene.mi_scene.emitters()) > len(ids)
    shape = (window.height, window.width, channels())
    images = {} if has_ambient else {None: np.zeros(shape, np.float32)}
    for target in progress(ids + ([None] if has_ambient else []), show, "basis", "render"):
        for led_id, tex in scene.textures.items():
            tex.set_rows(table=np.ones(1), scale=float(led_id == target),
                         row_time_s=scene.camera.row_time_s)
        with ambient_off(scene, target is not None):
            images[target] = render_blocks(scene, scene.camera.row_time_s, pose[None], seed, spp,
                                           False, window)
    return images


def basis_one_pass(scene: Scene, pose: np.ndarray, *, seed: int, spp: int, show: bool,
                   window: Window) -> dict:
    """``{led_id: image, None: ambient}`` from one trace of the light-group integrator
    (:mod:`vlcsim.plugins.integrators.light_groups`): K + 1 groups, every LED at m = 1."""
    integrator = light_group_integrator(scene)
    for tex in scene.textures.values():
        tex.set_rows(table=np.ones(1), scale=1.0, row_time_s=scene.camera.row_time_s)
    ids = list(scene.textures)
    groups = render_blocks(scene, scene.camera.row_time_s, pose[None], seed, spp, show, window,
                           integrator=integrator, groups=len(ids) + 1)
    return dict(zip(ids + [None], groups, strict=True))


def light_group_integrator(scene: Scene):
    """The scene's ``vlc_light_groups`` integrator (cached in ``scene.cache``): one group per LED
    in ``scene.textures`` order, then the ambient group, and the scene's ``path`` integrator's
    ``max_depth`` and ``rr_depth``."""
    cached = scene.cache.get("light_groups")
    if cached is not None:
        return cached
    mi = mitsuba()
    light_groups.register(mi)
    described = str(scene.mi_scene.integrator())
    depths = dict(re.findall(r"(max_depth|rr_depth) = (\d+)", described))
    if not described.startswith("PathIntegrator[") or len(depths) != 2:
        raise ParameterError("method", "one-pass", "a scene rendered by Mitsuba's 'path' "
                             "integrator (use method='separate' for '"
                             + described.split("[")[0] + "')")
    integrator = mi.load_dict({"type": light_groups.PLUGIN_NAME,
                               "max_depth": min(int(depths["max_depth"]), 2**31 - 1),
                               "rr_depth": int(depths["rr_depth"]),
                               "groups": len(scene.textures) + 1})
    integrator.set_groups(led_emitters(scene))
    scene.cache["light_groups"] = integrator
    return integrator


def led_emitters(scene: Scene) -> list:
    """The area emitter of each LED, in ``scene.textures`` order (found through ``mi.traverse``:
    the emitter whose parameters hold the LED's ``vlc_led`` texture)."""
    mi = mitsuba()
    owner = {id(tex): led_id for led_id, tex in scene.textures.items()}
    found = {}
    for emitter in scene.mi_scene.emitters():
        for _, _, node, _ in mi.traverse(emitter).properties.values():
            if id(node) in owner:
                found[owner[id(node)]] = emitter
    missing = [k for k in scene.textures if k not in found]
    if missing:
        raise ParameterError("scene", scene.name, "an area emitter for every LED (none for "
                             + ", ".join(missing) + ")")
    return [found[k] for k in scene.textures]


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
#: Basis method name → function ``{led_id: image, None: ambient}``; ``basis_images(method=name)``.
BASIS_METHODS = {"one-pass": basis_one_pass, "separate": basis_separate}
#: Strategies that need a static camera.
STATIC_ONLY = frozenset({"basis"})
