"""Rolling-shutter rendering: every sensor row integrates light over its own exposure window.

Light transport is linear in the LEDs' radiance and an LED's modulation does not depend on
position, so row ``r`` of frame ``K`` sees ``Σ_k B_k·M_k(r) + B_ambient`` where ``M_k(r)`` is the
exact mean of LED k's waveform over ``[t_K + r·τ_row, t_K + r·τ_row + τ_exp]``, ``t_K = t0 +
K·τ_frame`` (computed on the host in float64). Three strategies (:data:`STRATEGIES`, a mapping
name → function in :mod:`vlcsim.render.strategies`) compute it and agree within Monte Carlo noise:

``single-pass`` (default)
    One Mitsuba render; the ``vlc_rolling_shutter`` sensor tags each ray with its row and the
    ``vlc_led`` texture scales the LED by ``M_k(row)``. Supports a camera moving during readout.
``basis``
    Each LED's image and the ambient light's (one trace of the ``vlc_light_groups``
    integrator, or K+1 renders with ``method="separate"``), frames composed on the host: the
    fast path for sweeps over frequency, phase, duty, exposure, τ_row on a static camera.
``row-by-row``
    The reference: one render per row with that row's LED scales and camera pose.

Every strategy renders the whole sensor or one window of it (``roi=``), with the native row
timing: row ``r`` of a window starting at sensor row ``y0`` is exposed as sensor row ``y0 + r``.
``rois=`` pastes several windows into a full-size frame, zero elsewhere. A reduced-size preset's
rows average their native sub-rows' staggered windows (:mod:`~vlcsim.render.binning`).

Rendered radiance is in the scene's units, W·sr⁻¹·m⁻² per RGB channel (raw camera RGB in a
spectral variant). Modules: :mod:`~vlcsim.render.frames` (Frame, Basis, compose),
:mod:`~vlcsim.render.launch` (Mitsuba launches, windows), :mod:`~vlcsim.render.strategies`,
:mod:`~vlcsim.render.binning` (rows of reduced-size presets), :mod:`~vlcsim.render.limits`
(memory and time bounds checked before any work).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from vlcsim import __version__
from vlcsim.camera import CameraPreset, get_preset
from vlcsim.errors import ParameterError, check_choice, check_int
from vlcsim.render.binning import DEFAULT_ROW_BINNING, ROW_BINNING, binned_means, sub_rows
from vlcsim.render.frames import RADIANCE_UNIT, Basis, Composition, Frame, basis_stack, compose
from vlcsim.render.launch import Window, block_seed, channels
from vlcsim.render.launch import progress as progress_bar
from vlcsim.render.limits import MAX_SPP, check_frame_start, check_memory
from vlcsim.render.strategies import BASIS_METHODS, STATIC_ONLY, STRATEGIES, basis_images
from vlcsim.scene import Scene, load_scene, parse_leds, scene_path
from vlcsim.timing import RollingShutter
from vlcsim.variant import mitsuba
from vlcsim.waveforms import Waveform

__all__ = ["render", "render_basis", "compose", "basis_stack", "row_means", "row_poses",
           "resolve_camera", "resolve_waveforms", "timing_for", "frame_metadata", "Frame",
           "Basis", "Composition", "Window", "STRATEGIES", "ROW_BINNING", "RADIANCE_UNIT",
           "DEFAULT_CAMERA", "MAX_SPP", "roi_seed"]

DEFAULT_CAMERA = "iphone6"
DEFAULT_SPP = 16
DEFAULT_MAX_DEPTH = 4
ROI_SEED_BLOCK = 1 << 16  # launch-seed block of ROI 0 of ``rois=`` (see :func:`roi_seed`)

Pose = Callable[[float], np.ndarray]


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


def row_means(scene: Scene, timing: RollingShutter, waveforms: dict | None = None,
              frame_index: int = 0, *, row_binning: str = DEFAULT_ROW_BINNING) -> dict:
    """``{led_id: M_k(r)}``: each LED's exact mean over every row's window of frame
    ``frame_index`` (float64, (rows,)).

    For a reduced-size preset (``scene.camera`` scaled from a registry preset) ``row_binning=
    "sub-rows"`` averages each row's native sub-rows' staggered windows and ``"video"`` takes one
    window per binned row (:mod:`vlcsim.render.binning`).
    """
    check_choice("row_binning", row_binning, ROW_BINNING)
    chosen = resolve_waveforms(scene, waveforms)
    for led_id, w in chosen.items():
        for name, f in w.rates_hz:
            timing.check_frequency(f, name=f"{led_id}.{name}")
    bins = sub_rows(scene.camera) if row_binning == "sub-rows" else 1.0
    return {k: binned_means(w, timing, bins, frame_index) for k, w in chosen.items()}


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
           frame_index: int = 0, spp: int | None = None, seed: int = 0,
           strategy: str = "single-pass", waveforms: dict | None = None,
           camera_pose: Pose | None = None, max_depth: int | None = None, spectral=None,
           roi=None, rois=None, row_binning: str = DEFAULT_ROW_BINNING,
           pose_samples: int = 1, progress: bool = False) -> Frame:
    """Render frame ``frame_index`` of a rolling-shutter video.

    Parameters
    ----------
    scene : str, path or :class:`vlcsim.scene.Scene`
        Bundled scene name, XML path, or a scene already loaded: then ``camera``, ``width``,
        ``height``, ``spp``, ``max_depth`` and ``spectral`` default to what it was loaded with,
        and a different value is refused.
    camera, width, height
        Camera preset (default ``iphone6``) and the size to scale it to.
    exposure_s, row_time_s, blanking_s, t0_s
        Timing overrides (s); ``t0_s`` is the exposure start of row 0 of frame 0.
    frame_index : int
        K ≥ 0: the frame starts at ``t0_s + K·τ_frame``, ``τ_frame = rows·τ_row + blanking_s``.
    spp, seed : int
        Samples per pixel (default 16) and the Mitsuba sampler seed.
    strategy : {"single-pass", "basis", "row-by-row"}
        A key of :data:`STRATEGIES`.
    waveforms : dict, optional
        ``led_id → Waveform`` overriding the scene's declared waveforms.
    camera_pose : callable, optional
        ``t_s → world_from_camera`` (4×4, OpenCV camera frame) for a camera moving during readout,
        evaluated at each row's mid-exposure time. Not allowed with ``basis``.
    pose_samples : int
        Motion blur in one pass: ``camera_pose`` at the centres of this many equal slices of each
        row's exposure, each ray taking one at random (the scene opens its shutter for it,
        ``load_scene(motion_blur=True)``; a scene already loaded without it is refused).
    max_depth : int, optional
        Longest light path (default 4).
    spectral : vlcsim.spectral.SpectralCamera, optional
        Spectral rendering to raw camera RGB (spectral variants; see :func:`load_scene`).
    roi : (x0, y0, x1, y1) or "x0,y0,x1,y1", optional
        Render only pixels ``[x0, x1) × [y0, y1)`` of the full frame, each row with its own sensor
        row's window and pose; the Frame holds the window ((y1−y0, x1−x0, C)).
    rois : list of windows, optional
        Render each window (ROI ``i`` with sampler seed :func:`roi_seed` ``(seed, i)``) and paste
        it into a full-size frame that is zero elsewhere; overlapping windows: the later one wins.
    row_binning : {"sub-rows", "video"}
        How a row of a reduced-size preset integrates (:data:`ROW_BINNING`).
    """
    check_choice("strategy", strategy, STRATEGIES)
    check_choice("row_binning", row_binning, ROW_BINNING)
    if roi is not None and rois is not None:
        raise ParameterError("rois", rois, "either roi or rois, not both")
    if strategy in STATIC_ONLY and camera_pose is not None:
        raise ParameterError("camera_pose", "a moving camera",
                             f"a static camera for strategy '{strategy}' (use single-pass or "
                             "row-by-row)")
    seed = check_int("seed", seed, 0, 2**31 - 1)
    frame_index = check_int("frame_index", frame_index, 0)
    pose_samples = check_int("pose_samples", pose_samples, 1, 64)
    blur = pose_samples > 1 and camera_pose is not None
    if blur and isinstance(scene, Scene) and not scene.motion_blur:
        raise ParameterError("pose_samples", pose_samples, "1 for a scene loaded without "
                             "motion_blur=True (its shutter is closed)")
    # Timing first: bad times are refused before the scene is loaded.
    cam = scene.camera if isinstance(scene, Scene) else resolve_camera(camera, width, height)
    timing = timing_for(cam, exposure_s=exposure_s, row_time_s=row_time_s,
                        blanking_s=blanking_s, t0_s=t0_s)
    check_frame_start(timing.t0_s + frame_index * timing.frame_period_s, timing.row_time_s)
    windows = [Window.parse(roi, cam.width, cam.height)] if roi is not None else None
    if rois is not None:
        if isinstance(rois, str) or len(rois) == 0:
            raise ParameterError("rois", rois, "a non-empty list of windows x0,y0,x1,y1")
        windows = [Window.parse(w, cam.width, cam.height, f"rois[{i}]") for i, w in enumerate(rois)]
    scene = _as_scene(scene, camera, width, height, spp, max_depth, spectral,
                      images=2 * len(_declared_leds(scene)) + 2 if strategy == "basis" else 1,
                      windows=windows, pasted=rois is not None,
                      camera_position_m=None if camera_pose is None
                      else np.asarray(camera_pose(float(t0_s)), dtype=np.float64)[:3, 3],
                      motion_blur=blur)
    means = row_means(scene, timing, waveforms, frame_index, row_binning=row_binning)
    poses = row_poses(scene, timing, camera_pose, frame_index, samples=pose_samples if blur else 1)
    run = STRATEGIES[strategy]
    row_windows = timing.row_windows(frame=frame_index)
    if rois is not None:
        radiance = np.zeros((cam.height, cam.width, channels()), np.float32)
        for i, win in enumerate(progress_bar(windows, progress and len(windows) > 1, "rois",
                                                  "roi")):
            radiance[win.slices] = run(scene, means, timing, poses, seed=roi_seed(seed, i),
                                       spp=scene.spp, window=win)
    else:
        window = windows[0] if windows else None
        radiance = run(scene, means, timing, poses, seed=seed, spp=scene.spp, show=progress,
                       window=window)
        if window is not None:
            row_windows = row_windows[window.slices[0]]
    meta = frame_metadata(scene, timing, strategy=strategy, spp=scene.spp, seed=seed,
                          waveforms=resolve_waveforms(scene, waveforms),
                          moving=camera_pose is not None, frame_index=frame_index,
                          poses=poses if poses.ndim == 3 else row_poses(scene, timing, camera_pose,
                                                                        frame_index))
    meta["pose_samples_per_row"] = pose_samples if blur else 1
    meta["row_binning"] = {"mode": row_binning, "sub_rows": sub_rows(scene.camera)
                           if row_binning == "sub-rows" else 1.0}
    meta["roi"] = windows[0].to_list() if roi is not None else None
    meta["rois"] = [w.to_list() for w in windows] if rois is not None else None
    return Frame(radiance=radiance, row_windows_s=row_windows, metadata=meta)


def roi_seed(seed: int, index: int) -> int:
    """Sampler seed of ROI ``index`` of ``render(rois=…)``: distinct windows draw distinct streams
    (a window's launches then derive their seeds from it as a frame's do)."""
    return block_seed(seed, ROI_SEED_BLOCK + index)


def render_basis(scene, *, camera=None, width=None, height=None, spp: int | None = None,
                 seed: int = 0, max_depth: int | None = None,
                 world_from_camera: np.ndarray | None = None, progress: bool = False,
                 method: str | None = None) -> Basis:
    """Each LED's image (at m = 1) and the ambient light's image, from a static camera.

    ``world_from_camera`` (4×4, OpenCV camera frame) renders from another static pose than the
    scene's own. ``method``: ``"one-pass"`` (default in RGB and mono variants) traces once with
    the light-group integrator; ``"separate"`` (default in spectral variants) renders each LED
    alone, then the ambient light (K + 1 renders). Both give the same images to float32 rounding
    for the same seed (:data:`vlcsim.render.strategies.BASIS_METHODS`).
    """
    seed = check_int("seed", seed, 0, 2**31 - 1)
    if method is not None:
        check_choice("method", method, BASIS_METHODS)
    scene = _as_scene(scene, camera, width, height, spp, max_depth,
                      images=2 * len(_declared_leds(scene)) + 2,
                      camera_position_m=None if world_from_camera is None
                      else np.asarray(world_from_camera, dtype=np.float64)[:3, 3])
    pose = scene.world_from_camera if world_from_camera is None else np.asarray(
        world_from_camera, dtype=np.float64)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise ParameterError("world_from_camera", f"array of shape {pose.shape}",
                             "a finite 4x4 matrix")
    return basis_images(scene, pose, seed=seed, spp=scene.spp, show=progress, method=method)


def row_poses(scene: Scene, timing: RollingShutter, camera_pose: Pose | None,
              frame_index: int = 0, samples: int = 1) -> np.ndarray:
    """``(rows, 4, 4)`` world_from_camera per row at its mid-exposure (``(1, 4, 4)`` for a static
    camera), or ``(rows, samples, 4, 4)`` at the centres of ``samples`` equal slices of each row's
    exposure (motion blur)."""
    if camera_pose is None:
        return scene.world_from_camera[None]
    slices = (np.arange(samples) + 0.5) / samples if samples > 1 else np.array([0.5])
    times = timing.row_start_s(frame=frame_index)[:, None] + timing.exposure_s * slices
    poses = np.stack([np.asarray(camera_pose(float(t)), dtype=np.float64) for t in times.ravel()])
    if poses.shape[1:] != (4, 4) or not np.all(np.isfinite(poses)):
        raise ParameterError("camera_pose", f"returned shape {poses.shape[1:]}",
                             "a finite 4x4 world_from_camera matrix for every time")
    return poses.reshape(times.shape + (4, 4)) if samples > 1 else poses


def frame_metadata(scene: Scene, timing: RollingShutter, *, strategy: str, spp: int, seed: int,
                   waveforms: dict, moving: bool, poses: np.ndarray, frame_index: int = 0) -> dict:
    """Metadata kept with a frame (JSON-serialisable)."""
    mi = mitsuba()
    return {
        "vlcsim_version": __version__, "mitsuba_version": mi.__version__,
        "variant": mi.variant(), "scene": scene.name, "scene_path": str(scene.path),
        "strategy": strategy, "spp": spp, "seed": seed, "radiance_unit": RADIANCE_UNIT,
        "camera": scene.camera.to_dict(), "timing": timing.to_dict(), "frame_index": frame_index,
        "frame_start_s": timing.t0_s + frame_index * timing.frame_period_s,
        "leds": [{**led.to_dict(), "waveform": waveforms[led.led_id].to_dict()}
                 for led in scene.leds],
        "camera_moving": moving,
        "world_from_camera": poses[0].tolist() if not moving else None,
        "world_from_camera_first_last_row": [poses[0].tolist(), poses[-1].tolist()],
    }


def _declared_leds(scene) -> list:
    if isinstance(scene, Scene):
        return scene.leds
    return parse_leds(scene_path(scene))


def _as_scene(scene, camera, width, height, spp, max_depth, spectral=None, *,
              images: int = 1, windows: list | None = None, pasted: bool = False,
              camera_position_m=None, motion_blur: bool = False) -> Scene:
    """A loaded scene (LEDs that face the camera facing ``camera_position_m``, see
    :func:`load_scene`); for one already loaded, refuse settings that differ from its own."""
    if not isinstance(scene, Scene):
        cam = resolve_camera(camera, width, height)
        spp = check_int("spp", DEFAULT_SPP if spp is None else spp, 1, MAX_SPP)
        check_memory(cam, spp, images, windows=windows, pasted=pasted)
        return load_scene(scene, camera=cam, spp=spp,
                          max_depth=DEFAULT_MAX_DEPTH if max_depth is None else max_depth,
                          spectral=spectral, camera_position_m=camera_position_m,
                          motion_blur=motion_blur)
    loaded = scene.camera
    wanted = {
        "camera": camera if camera is None or (isinstance(camera, CameraPreset) and width is None
                                               and height is None)
        else resolve_camera(camera, loaded.width if width is None and height is None else width,
                            height),
        "width": width, "height": height, "spp": spp, "max_depth": max_depth, "spectral": spectral}
    have = {"camera": loaded, "width": loaded.width, "height": loaded.height, "spp": scene.spp,
            "max_depth": scene.max_depth, "spectral": scene.spectral}
    for name, value in wanted.items():
        if value is not None and value != have[name]:
            shown = value.name if name == "camera" else value
            raise ParameterError(name, shown, f"{have[name].name if name == 'camera' else have[name]} "
                                 f"(what scene '{scene.name}' was loaded with; load it again to "
                                 "change it)")
    return scene
