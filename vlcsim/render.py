"""Rolling-shutter rendering: every sensor row integrates light over its own exposure window.

Light transport is linear in the LEDs' radiance and an LED's modulation does not depend on
position, so row ``r`` sees ``Σ_k B_k·M_k(r) + B_ambient`` where ``M_k(r)`` is the exact mean of
LED k's waveform over ``[t0 + r·τ_row, t0 + r·τ_row + τ_exp]`` (computed on the host in float64).
Three strategies compute it and agree within Monte Carlo noise (DESIGN.md §2):

``single-pass`` (default)
    One Mitsuba render; the ``vlc_rolling_shutter`` sensor tags each ray with its row and the
    ``vlc_led`` texture scales the LED by ``M_k(row)``. Supports a camera moving during readout.
``basis``
    K+1 renders (each LED alone, then the ambient light), frames composed on the host: the fast
    path for sweeps over frequency, phase, duty, exposure, τ_row on a static camera.
``row-by-row``
    The reference: one render per row with that row's LED scales and camera pose.

Rendered radiance is in the scene's units, W·sr⁻¹·m⁻² per RGB channel.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vlcsim import __version__
from vlcsim.camera import CameraPreset, get_preset
from vlcsim.errors import ParameterError, check_choice, check_int
from vlcsim.scene import Scene, load_scene
from vlcsim.timing import RollingShutter
from vlcsim.waveforms import Waveform

STRATEGIES = ("single-pass", "basis", "row-by-row")
DEFAULT_CAMERA = "iphone6"
SAMPLES_PER_BLOCK = 1 << 24  # bounds the wavefront (memory) of one Mitsuba launch
MAX_SPP = 1 << 16
RADIANCE_UNIT = "W sr^-1 m^-2 per RGB channel"

Pose = Callable[[float], np.ndarray]


@dataclass(frozen=True)
class Frame:
    """One rendered frame: float32 linear radiance (H, W, C), row windows (H, 2) s, metadata."""

    radiance: np.ndarray
    row_windows_s: np.ndarray
    metadata: dict

    def write_exr(self, path) -> Path:
        """Write the radiance as float32 OpenEXR with the metadata in a header attribute."""
        from vlcsim.io import write_exr

        return write_exr(path, self.radiance, self.metadata)


@dataclass(frozen=True)
class Basis:
    """Per-LED and ambient images of a static camera (float32 (H, W, C) each)."""

    leds: dict
    ambient: np.ndarray
    metadata: dict


def resolve_camera(camera: CameraPreset | str | None = None, width: int | None = None,
                   height: int | None = None) -> CameraPreset:
    """The camera preset scaled to ``width``×``height`` (either may be omitted)."""
    cam = get_preset(camera or DEFAULT_CAMERA) if not isinstance(camera, CameraPreset) else camera
    if width is None and height is None:
        return cam
    if width is None:
        width = max(1, round(check_int("height", height, 1) * cam.width / cam.height))
    return cam.scaled(width, height)


def timing_for(camera: CameraPreset, *, exposure_s=None, row_time_s=None, blanking_s=None,
               t0_s: float = 0.0) -> RollingShutter:
    """Rolling-shutter timing of ``camera`` with optional overrides (:meth:`CameraPreset.rolling_shutter`)."""
    return camera.rolling_shutter(exposure_s=exposure_s, row_time_s=row_time_s,
                                  blanking_s=blanking_s, t0_s=t0_s)


def row_means(scene: Scene, timing: RollingShutter, waveforms: dict | None = None) -> dict:
    """``{led_id: M_k(r)}``: each LED's exact mean over every row's window (float64, (rows,))."""
    chosen = resolve_waveforms(scene, waveforms)
    windows = timing.row_windows()
    for led_id, w in chosen.items():
        for name in ("frequency_hz", "symbol_rate_hz"):
            if hasattr(w, name):
                timing.check_frequency(getattr(w, name), name=f"{led_id}.{name}")
        for f in getattr(w, "frequencies_hz", ()):
            timing.check_frequency(f, name=f"{led_id}.frequencies_hz")
    return {k: w.mean(windows[:, 0], windows[:, 1]) for k, w in chosen.items()}


def resolve_waveforms(scene: Scene, waveforms: dict | None) -> dict[str, Waveform]:
    """The scene's LED waveforms with ``waveforms`` (led_id → Waveform) overriding them."""
    chosen = {led.led_id: led.waveform for led in scene.leds}
    for led_id, w in (waveforms or {}).items():
        if led_id not in chosen:
            raise ParameterError("waveforms", led_id, "an LED id of scene '" + scene.name + "': "
                                 + ", ".join(chosen))
        if not isinstance(w, Waveform):
            raise ParameterError(f"waveforms[{led_id}]", w, "a vlcsim.waveforms.Waveform")
        chosen[led_id] = w
    return chosen


def render(scene, *, camera: CameraPreset | str | None = None, width: int | None = None,
           height: int | None = None, exposure_s: float | None = None,
           row_time_s: float | None = None, blanking_s: float | None = None, t0_s: float = 0.0,
           spp: int = 16, seed: int = 0, strategy: str = "single-pass",
           waveforms: dict | None = None, camera_pose: Pose | None = None, max_depth: int = 4,
           spectral=None, progress: bool = False) -> Frame:
    """Render one rolling-shutter frame.

    Parameters
    ----------
    scene : str, path or :class:`vlcsim.scene.Scene`
        Bundled scene name, XML path, or a scene already loaded (then its camera and spp are used).
    camera, width, height
        Camera preset (default ``iphone6``) and the size to scale it to.
    exposure_s, row_time_s, blanking_s, t0_s
        Timing overrides (s); ``t0_s`` is the exposure start of row 0.
    spp, seed : int
        Samples per pixel and the Mitsuba sampler seed.
    strategy : {"single-pass", "basis", "row-by-row"}
    waveforms : dict, optional
        ``led_id → Waveform`` overriding the scene's declared waveforms.
    camera_pose : callable, optional
        ``t_s → world_from_camera`` (4×4, OpenCV camera frame) for a camera moving during readout,
        evaluated at each row's mid-exposure time. Not allowed with ``basis``.
    spectral : vlcsim.spectral.SpectralCamera, optional
        Spectral rendering to raw camera RGB (spectral variants; see :func:`load_scene`).
    """
    check_choice("strategy", strategy, STRATEGIES)
    if strategy == "basis" and camera_pose is not None:
        raise ParameterError("camera_pose", "a moving camera",
                             "a static camera for strategy 'basis' (use single-pass or row-by-row)")
    spp = check_int("spp", spp, 1, MAX_SPP)
    seed = check_int("seed", seed, 0, 2**31 - 1)
    scene = _as_scene(scene, camera, width, height, spp, max_depth, spectral)
    timing = timing_for(scene.camera, exposure_s=exposure_s, row_time_s=row_time_s,
                        blanking_s=blanking_s, t0_s=t0_s)
    means = row_means(scene, timing, waveforms)
    poses = row_poses(scene, timing, camera_pose)
    if strategy == "basis":
        radiance = compose(render_basis(scene, seed=seed, spp=spp, progress=progress), means)
    elif strategy == "row-by-row":
        radiance = _render_row_by_row(scene, means, timing, poses, seed, spp, progress)
    else:
        for led_id, tex in scene.textures.items():
            tex.set_rows(table=means[led_id], scale=1.0, row_time_s=timing.row_time_s)
        radiance = _render_blocks(scene, timing.row_time_s, poses, seed, spp, progress)
    meta = frame_metadata(scene, timing, strategy=strategy, spp=spp, seed=seed,
                          waveforms=resolve_waveforms(scene, waveforms),
                          moving=camera_pose is not None, poses=poses)
    return Frame(radiance=radiance, row_windows_s=timing.row_windows(), metadata=meta)


def render_basis(scene, *, camera=None, width=None, height=None, spp: int = 16, seed: int = 0,
                 max_depth: int = 4, world_from_camera: np.ndarray | None = None,
                 progress: bool = False) -> Basis:
    """Render each LED alone (at m = 1) and the ambient light alone: K+1 renders, static camera.

    ``world_from_camera`` (4×4, OpenCV camera frame) renders from another static pose than the
    scene's own.
    """
    scene = _as_scene(scene, camera, width, height, check_int("spp", spp, 1, MAX_SPP), max_depth)
    seed = check_int("seed", seed, 0, 2**31 - 1)
    pose = scene.world_from_camera if world_from_camera is None else np.asarray(
        world_from_camera, dtype=np.float64)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise ParameterError("world_from_camera", f"array of shape {pose.shape}",
                             "a finite 4x4 matrix")
    ids = list(scene.textures)
    # Without emitters other than the LEDs the ambient image is exactly zero: no render needed.
    has_ambient = len(scene.mi_scene.emitters()) > len(ids)
    images = {} if has_ambient else {None: np.zeros((scene.camera.height, scene.camera.width,
                                                     _channels(scene)), np.float32)}
    for target in _progress(ids + ([None] if has_ambient else []), progress, "basis", "render"):
        for led_id, tex in scene.textures.items():
            tex.set_rows(table=np.ones(1), scale=float(led_id == target),
                         row_time_s=scene.camera.row_time_s)
        images[target] = _render_blocks(scene, scene.camera.row_time_s, pose[None], seed, spp,
                                        False)
    ambient = images.pop(None)
    return Basis(leds=images, ambient=ambient,
                 metadata={"scene": scene.name, "spp": spp, "seed": seed,
                           "camera": scene.camera.to_dict(), "world_from_camera": pose.tolist()})


def compose(basis: Basis, means: dict) -> np.ndarray:
    """Frame from basis images and per-row LED means: ``ambient + Σ_k M_k(r)·B_k`` (float32).

    One batched matrix product over rows (float32 accumulation; its relative error, ~1e-7, is far
    below the Monte Carlo noise of the basis images).
    """
    ids = list(basis.leds)
    missing = set(means) ^ set(ids)
    if missing:
        raise ParameterError("means", sorted(missing), "one entry per basis LED: " + ", ".join(ids))
    stack = basis_stack(basis)
    rows = stack.shape[0]
    weights = np.stack([np.asarray(means[k], np.float32) for k in ids], axis=1)  # (H, K)
    out = np.matmul(weights[:, None, :], stack).reshape(rows, *basis.ambient.shape[1:])
    out += basis.ambient
    return out


def basis_stack(basis: Basis) -> np.ndarray:
    """``(H, K, W·C)`` float32 array of the LED images, laid out for :func:`compose` (cached)."""
    cached = basis.metadata.get("_stack")
    if cached is None:
        h = basis.ambient.shape[0]
        cached = np.ascontiguousarray(
            np.stack([basis.leds[k].reshape(h, -1) for k in basis.leds], axis=1), np.float32)
        basis.metadata["_stack"] = cached
    return cached


def row_poses(scene: Scene, timing: RollingShutter, camera_pose: Pose | None) -> np.ndarray:
    """``(rows, 4, 4)`` world_from_camera per row (or ``(1, 4, 4)`` for a static camera)."""
    if camera_pose is None:
        return scene.world_from_camera[None]
    times = timing.row_start_s() + timing.exposure_s / 2
    poses = np.stack([np.asarray(camera_pose(float(t)), dtype=np.float64) for t in times])
    if poses.shape[1:] != (4, 4) or not np.all(np.isfinite(poses)):
        raise ParameterError("camera_pose", f"returned shape {poses.shape[1:]}",
                             "a finite 4x4 world_from_camera matrix for every time")
    return poses


def frame_metadata(scene: Scene, timing: RollingShutter, *, strategy: str, spp: int, seed: int,
                   waveforms: dict, moving: bool, poses: np.ndarray) -> dict:
    """Metadata kept with a frame (JSON-serialisable)."""
    from vlcsim.variant import mitsuba

    mi = mitsuba()
    return {
        "vlcsim_version": __version__, "mitsuba_version": mi.__version__,
        "variant": mi.variant(), "scene": scene.name, "scene_path": str(scene.path),
        "strategy": strategy, "spp": spp, "seed": seed, "radiance_unit": RADIANCE_UNIT,
        "camera": scene.camera.to_dict(), "timing": timing.to_dict(),
        "leds": [{**led.to_dict(), "waveform": waveforms[led.led_id].to_dict()}
                 for led in scene.leds],
        "camera_moving": moving,
        "world_from_camera": poses[0].tolist() if not moving else None,
        "world_from_camera_first_last_row": [poses[0].tolist(), poses[-1].tolist()],
    }


def _as_scene(scene, camera, width, height, spp, max_depth, spectral=None) -> Scene:
    if isinstance(scene, Scene):
        if scene.spp != spp:
            raise ParameterError("spp", spp, f"{scene.spp} (the spp the scene was loaded with)")
        return scene
    return load_scene(scene, camera=resolve_camera(camera, width, height), spp=spp,
                      max_depth=max_depth, spectral=spectral)


def _channels(scene: Scene) -> int:
    """Channels of the scene's film output (3 for RGB, 1 in a mono variant)."""
    from vlcsim.variant import mitsuba

    return 1 if mitsuba().is_monochromatic else 3


def _progress(items, enabled: bool, desc: str, unit: str):
    if not enabled:
        return items
    from tqdm import tqdm

    return tqdm(items, desc=desc, unit=unit, leave=False)


def _set_crop_rows(scene: Scene, rows: int) -> None:
    """Crop the film to its first ``rows`` rows (offset fixed at 0: no kernel recompilation)."""
    from vlcsim.variant import mitsuba

    mi = mitsuba()
    params = mi.traverse(scene.sensor.film())
    params["crop_size"] = mi.ScalarVector2u(scene.camera.width, rows)
    params["crop_offset"] = mi.ScalarPoint2u(0, 0)
    params.update()


def _render_blocks(scene: Scene, row_time_s: float, poses, seed: int, spp: int,
                   progress: bool) -> np.ndarray:
    """Render the whole frame in blocks of rows (one launch each), returning float32 (H, W, C)."""
    from vlcsim.variant import mitsuba

    mi = mitsuba()
    h, w = scene.camera.height, scene.camera.width
    n_blocks = max(1, math.ceil(h * w * spp / SAMPLES_PER_BLOCK))
    block = math.ceil(h / n_blocks)
    sensor = scene.sensor
    sensor.set_row_time(row_time_s)
    sensor.set_row_poses(poses if poses is not None else scene.world_from_camera[None])
    parts = []
    starts = list(range(0, h, block))
    try:
        for b, start in enumerate(_progress(starts, progress and len(starts) > 1, "render", "block")):
            rows = min(block, h - start)
            _set_crop_rows(scene, rows)
            sensor.set_row_offset(start)
            img = mi.render(scene.mi_scene, seed=_block_seed(seed, b), spp=spp)
            parts.append(np.array(img, dtype=np.float32))
    finally:
        _set_crop_rows(scene, h)
        sensor.set_row_offset(0)
    return np.concatenate(parts, axis=0)


def _block_seed(seed: int, block: int) -> int:
    return (seed * 65_537 + block) % 2**32


def _row_renderer(scene: Scene, spp: int, pose_rows: int):
    """A function rendering one row of ``scene``, frozen with ``dr.freeze`` where it works.

    Everything that changes from row to row (row offset, LED scales, seed, poses, τ_row) is an
    argument, so the frozen recording replays without re-tracing the path tracer each row. Dr.Jit
    cannot freeze spectral variants: there the plain function is used.
    """
    import drjit as dr

    from vlcsim.variant import mitsuba

    mi = mitsuba()
    key = ("row", spp, pose_rows)
    if key not in scene.cache:
        sensor, textures = scene.sensor, list(scene.textures.values())

        def render_row(mi_scene, row, scales, seed, pose_table, row_time_s, ones):
            sensor.row_offset, sensor.pose_table = row, pose_table
            sensor.row_time_s = row_time_s
            for i, tex in enumerate(textures):
                tex.scale = dr.gather(mi.Float, scales, i)
                tex.row_time_s, tex.table = row_time_s, ones
            return mi.render(mi_scene, seed=seed, spp=spp)

        scene.cache[key] = render_row if mi.is_spectral else dr.freeze(render_row)
    return scene.cache[key]


def _render_row_by_row(scene: Scene, means: dict, timing: RollingShutter, poses, seed: int,
                       spp: int, progress: bool) -> np.ndarray:
    """The reference: one render per row, LED scales M_k(r) as scalars, the row's own pose."""
    from vlcsim.variant import mitsuba

    mi = mitsuba()
    sensor = scene.sensor
    sensor.set_row_poses(poses)
    render_row = _row_renderer(scene, spp, sensor.pose_rows)
    scales = np.stack([np.asarray(means[k], np.float32) for k in scene.textures], axis=1) \
        if scene.textures else np.zeros((timing.rows, 1), np.float32)
    pose_table, row_time, ones = sensor.pose_table, mi.Float(timing.row_time_s), mi.Float(1.0)
    rows = []
    try:
        _set_crop_rows(scene, 1)
        for r in _progress(range(timing.rows), progress, "row-by-row", "row"):
            rows.append(render_row(scene.mi_scene, mi.UInt32(r), mi.Float(scales[r]),
                                   mi.UInt32(_block_seed(seed, r)), pose_table, row_time, ones))
    finally:
        _set_crop_rows(scene, timing.rows)
        sensor.set_row_offset(0)
    return np.concatenate([np.array(img, dtype=np.float32) for img in rows], axis=0)
