"""The three rendering strategies, as a mapping name → function (:data:`STRATEGIES`).

Each takes a loaded scene, the LEDs' per-row window means ``{led_id: (rows,)}``, the timing, the
per-row camera poses and the sampler settings, and returns the float32 (H, W, C) radiance.
"""

from __future__ import annotations

import numpy as np

from vlcsim.render.frames import Basis, compose
from vlcsim.render.launch import channels, progress, render_blocks, render_rows
from vlcsim.scene import Scene
from vlcsim.timing import RollingShutter


def single_pass(scene: Scene, means: dict, timing: RollingShutter, poses: np.ndarray, *,
                seed: int, spp: int, show: bool = False) -> np.ndarray:
    """One render: each ray's row picks ``M_k(row)`` from the LED texture's table."""
    for led_id, tex in scene.textures.items():
        tex.set_rows(table=means[led_id], scale=1.0, row_time_s=timing.row_time_s)
    return render_blocks(scene, timing.row_time_s, poses, seed, spp, show)


def basis_images(scene: Scene, pose: np.ndarray, *, seed: int, spp: int,
                 show: bool = False) -> Basis:
    """Each LED alone at m = 1, then the ambient light alone: K+1 renders from one static pose.

    Without emitters other than the LEDs the ambient image is exactly zero and is not rendered.
    """
    ids = list(scene.textures)
    has_ambient = len(scene.mi_scene.emitters()) > len(ids)
    shape = (scene.camera.height, scene.camera.width, channels())
    images = {} if has_ambient else {None: np.zeros(shape, np.float32)}
    for target in progress(ids + ([None] if has_ambient else []), show, "basis", "render"):
        for led_id, tex in scene.textures.items():
            tex.set_rows(table=np.ones(1), scale=float(led_id == target),
                         row_time_s=scene.camera.row_time_s)
        images[target] = render_blocks(scene, scene.camera.row_time_s, pose[None], seed, spp,
                                       False)
    ambient = images.pop(None)
    return Basis(leds=images, ambient=ambient,
                 metadata={"scene": scene.name, "spp": spp, "seed": seed,
                           "camera": scene.camera.to_dict(), "world_from_camera": pose.tolist()})


def basis(scene: Scene, means: dict, timing: RollingShutter, poses: np.ndarray, *, seed: int,
          spp: int, show: bool = False) -> np.ndarray:
    """K+1 renders composed on the host (static camera: ``poses`` holds one pose)."""
    return compose(basis_images(scene, poses[0], seed=seed, spp=spp, show=show), means)


def row_by_row(scene: Scene, means: dict, timing: RollingShutter, poses: np.ndarray, *,
               seed: int, spp: int, show: bool = False) -> np.ndarray:
    """The reference: one render per row, LED scales ``M_k(r)`` as scalars, the row's own pose."""
    scales = np.stack([np.asarray(means[k], np.float64) for k in scene.textures], axis=1) \
        if scene.textures else np.zeros((timing.rows, 0))
    return render_rows(scene, scales, timing.row_time_s, poses, seed, spp, show)


#: Strategy name → function; ``render(strategy=name)`` picks one.
STRATEGIES = {"single-pass": single_pass, "basis": basis, "row-by-row": row_by_row}
#: Strategies that need a static camera.
STATIC_ONLY = frozenset({"basis"})
