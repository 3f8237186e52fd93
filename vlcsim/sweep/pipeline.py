"""The per-point pipeline: basis images per render group, then compose → chain → metrics.

A *render group* is the set of points that share every ``render``-level parameter (scene, pose,
spp, render seed): its basis images (each LED alone plus the ambient light,
docs/architecture.md) are rendered once by :func:`prepare_group`, and every point of the group is
a host-side composition (:func:`compose_point`) passed through the one sensor → detector chain
(:func:`vlcsim.chain.process_frame`) in :func:`evaluate_point`, so only the groups ever touch
Mitsuba.
"""

from __future__ import annotations

import dataclasses
import zlib
from dataclasses import dataclass

import numpy as np

from vlcsim.camera import CameraPreset
from vlcsim.sweep.config import sweep_camera
from vlcsim.sweep.geometry import project_leds
from vlcsim.sweep.metrics import METRICS
from vlcsim.sweep.parameters import DEFAULTS, PARAMETERS, POSE_PARAMETERS, WAVEFORM_PARAMETERS
from vlcsim.waveforms import tag_frequencies

#: Detection threshold used when asking the detector for every candidate's SNR; the decision at
#: the configured threshold (SNR_THRESHOLD_DB by default) is taken afterwards.
REPORT_ALL_DB = -300.0

#: A sweep's detector runs the thesis's SNR rule: its metrics are SNR curves and decisions at
#: ``snr_threshold_db``, taken after every candidate's SNR is reported (``detect.decision``
#: ``"cfar"`` runs the CFAR rule instead, whose decisions do not depend on the threshold).
SWEEP_DECISION = "snr"
#: Margin of a point's window around each tag LED's projected box (pixels = "leds"), in units
#: of the box's size, and at least WINDOW_MARGIN_PX. With one box size on each side the blob
#: search's image statistics are those of the frame: the office's detections equal the full
#: frame's to the digit (half a box size moved centroids by up to 50 px).
WINDOW_MARGIN = 1.0
WINDOW_MARGIN_PX = 8


@dataclass(frozen=True)
class GroupSetup:
    """Everything the points of one render group need: basis images, LEDs, camera and pose."""

    key: tuple
    basis: object
    leds: tuple
    camera: CameraPreset
    world_from_camera: np.ndarray
    variant: str


def render_params(config, point: dict) -> dict:
    """The render-level values of a point (the key of its group), defaults filled."""
    out = {}
    for name, p in PARAMETERS.items():
        if p.level == "render":
            out[name] = point.get(name, config.scene if name == "scene" else DEFAULTS[name])
    if out["render_seed"] is None:
        out["render_seed"] = config.seed
    return out


def group_key(params: dict) -> tuple:
    """Hashable key of a render group."""
    return tuple(sorted(params.items()))


def shifted_pose(world_from_camera: np.ndarray, params: dict) -> np.ndarray:
    """The scene pose translated by ``camera_d{x,y,z}_m`` (world frame, m)."""
    pose = np.array(world_from_camera, dtype=np.float64)
    pose[:3, 3] += [float(params.get(p, 0.0)) for p in POSE_PARAMETERS]
    return pose


_SCENES: dict = {}


def load_cached_scene(scene: str, camera: CameraPreset, spp: int, max_depth: int):
    """Load a scene once per process for a camera/spp (kernel compilation is cached too)."""
    from vlcsim.scene import load_scene

    key = (scene, camera, spp, max_depth)
    if key not in _SCENES:
        _SCENES[key] = load_scene(scene, camera=camera, spp=spp, max_depth=max_depth)
    return _SCENES[key]


def prepare_group(config, params: dict) -> GroupSetup:
    """Render the basis images of one render group (runs on a worker; imports Mitsuba)."""
    from vlcsim.render import render_basis
    from vlcsim.variant import mitsuba

    camera = sweep_camera(config)
    scene = load_cached_scene(params["scene"], camera, params["spp"], config.max_depth)
    pose = shifted_pose(scene.world_from_camera, params)
    basis = render_basis(scene, spp=params["spp"], seed=params["render_seed"],
                         world_from_camera=pose)
    return GroupSetup(key=group_key(params), basis=basis, leds=tuple(scene.leds), camera=camera,
                      world_from_camera=pose, variant=mitsuba().variant())


def noise_seed(config, point: dict) -> int:
    """Sensor-noise seed of a point: the ``seed`` parameter if given, else derived from the base
    seed and the point's parameter values (independent of the order points run in)."""
    if point.get("seed") is not None:
        return int(point["seed"])
    text = repr(sorted((k, v) for k, v in point.items() if k != "seed"))
    state = np.random.SeedSequence([config.seed, zlib.crc32(text.encode())]).generate_state(1)
    return int(state[0] & 0x7FFFFFFF)


@dataclass(frozen=True)
class PointContext:
    """What a metric sees: the point's parameters and every stage's output."""

    config: object
    point: dict
    setup: GroupSetup
    camera: CameraPreset
    timing: object
    waveforms: dict
    radiance: np.ndarray
    sensor: object
    detections: list
    threshold_db: float
    seed: int
    window: object = None  # the swept LED's Window (pixels = "leds"), None for the whole frame

    @property
    def origin_px(self) -> tuple:
        """(row, column) of the processed image's first pixel in the full frame."""
        return (0, 0) if self.window is None else (self.window.y0, self.window.x0)

    def full_frame_detections(self) -> list:
        """The detections of the point's full frame (the window's own draws where they overlap:
        the drjit sensor's noise is counter-based); the frame's own when there is no window."""
        from vlcsim.render import Composition

        if self.window is None:
            return self.detections
        _, _, _, full = compose_point(self.config, self.setup, self.point, on_host=False)
        radiance = full if isinstance(self.radiance, Composition) else full.radiance()
        return chain_point(self.config, self.point, self.camera, self.timing, self.waveforms,
                           radiance, self.seed).detections

    @property
    def led(self) -> str:
        return self.config.led

    @property
    def candidates_hz(self) -> dict:
        return tag_frequencies(self.waveforms)


def point_waveforms(config, setup: GroupSetup, point: dict) -> dict:
    """The LEDs' waveforms at a point: the scene's, with the swept LED's square-wave fields set."""
    waveforms = {led.led_id: led.waveform for led in setup.leds}
    changes = {p: float(point[p]) for p in WAVEFORM_PARAMETERS if point.get(p) is not None}
    if changes:
        waveforms[config.led] = dataclasses.replace(waveforms[config.led], **changes)
    return waveforms


def point_camera(setup: GroupSetup, point: dict) -> CameraPreset:
    """The group's camera with the point's row time (the exposure travels separately, so the
    sensor's per-camera caches of fixed-pattern maps stay valid across exposures)."""
    if point.get("row_time_s") is None:
        return setup.camera
    return dataclasses.replace(setup.camera, row_time_s=float(point["row_time_s"]))


def compose_point(config, setup: GroupSetup, point: dict, *, on_host: bool = True):
    """(camera, timing, waveforms, radiance) of a point: the composed frame, float32 (H, W, 3),
    or with ``on_host=False`` its :class:`~vlcsim.render.Composition` (the Dr.Jit sensor
    composes it inside its kernel).

    The LED weights are :func:`vlcsim.render.binning.binned_means`, as in ``vlcsim.render``:
    each row's window mean, or for a reduced-size preset the mean over its native sub-rows'
    staggered windows, so a point equals the render of the same frame.
    """
    from vlcsim.render import Composition
    from vlcsim.render.binning import binned_means, sub_rows

    camera = point_camera(setup, point)
    timing = camera.rolling_shutter(exposure_s=point.get("exposure_s"),
                                    t0_s=float(point.get("t0_s") or 0.0))
    waveforms = point_waveforms(config, setup, point)
    for led_id, f in tag_frequencies(waveforms).items():
        timing.check_frequency(f, name=f"{led_id}.frequency_hz")
    bins = sub_rows(camera)
    means = {k: binned_means(w, timing, bins) for k, w in waveforms.items()}
    scale = point.get("ambient_scale")
    composition = Composition(setup.basis, means, 1.0 if scale is None else float(scale))
    return camera, timing, waveforms, composition.radiance() if on_host else composition


def evaluate_point(config, setup: GroupSetup, point: dict) -> dict:
    """Metrics of one point: every configured metric (floats) of :func:`run_point`."""
    ctx = run_point(config, setup, point)
    return {name: float(METRICS[name](ctx)) for name in config.metrics}


def run_point(config, setup: GroupSetup, point: dict) -> PointContext:
    """One point: compose → :func:`vlcsim.chain.process_frame` (sensor, detector with every
    candidate's SNR, no pose); with ``pixels = "leds"`` on the tag LEDs' windows only
    (:func:`led_windows`): the detections of every window, the sensor output and radiance of
    the swept LED's."""
    from vlcsim.render import Composition

    on_device = config.sensor_engine == "drjit" and "contrast_radiance" not in config.metrics
    camera, timing, waveforms, full = compose_point(config, setup, point, on_host=False)
    seed = noise_seed(config, point)
    windows = led_windows(config, setup, camera)
    detections, swept = [], None
    for window in dict.fromkeys(windows.values()) or [None]:  # each distinct window once
        composition = full
        if window is not None:
            rows = window.slices[0]
            composition = Composition(window_basis(setup.basis, window),
                                      {k: np.asarray(m)[rows] for k, m in full.means.items()},
                                      full.ambient_scale)
        radiance = composition if on_device else composition.radiance()
        result = chain_point(config, point, camera, timing, waveforms, radiance, seed, window)
        detections += result.detections
        if swept is None or window == windows.get(config.led):
            swept = (window, radiance, result.sensor)
    window, radiance, sensor = swept
    from vlcsim.detect.spectrum import SNR_THRESHOLD_DB  # (the detector: point tasks only)

    return PointContext(config=config, point=point, setup=setup, camera=camera, timing=timing,
                        waveforms=waveforms, radiance=radiance, sensor=sensor,
                        detections=detections, seed=seed, window=window,
                        threshold_db=float(config.detect.get("snr_threshold_db",
                                                             SNR_THRESHOLD_DB)))


def chain_point(config, point: dict, camera, timing, waveforms, radiance, seed: int,
                window=None):
    """:func:`vlcsim.chain.process_frame` as a sweep point runs it (every candidate's SNR, no
    pose), on the frame or on ``window`` of it."""
    from vlcsim.chain import process_frame

    options = {k: v for k, v in config.detect.items() if k != "snr_threshold_db"}
    return process_frame(radiance, camera=camera, exposure_s=timing.exposure_s,
                         waveforms=waveforms, iso=point.get("iso"), seed=seed,
                         bayer=bool(point.get("bayer", False)),
                         detect_options={"readout_axis": 0, "decision": SWEEP_DECISION,
                                         **options},
                         snr_threshold_db=REPORT_ALL_DB, solve_pose=False,
                         sensor_engine=config.sensor_engine,
                         origin_px=None if window is None else (window.y0, window.x0))


def led_windows(config, setup: GroupSetup, camera: CameraPreset) -> dict:
    """The windows a point processes with ``pixels = "leds"``: ``{led_id: Window}`` of each tag
    LED in view, its projected box grown by :data:`WINDOW_MARGIN` box sizes (at least
    :data:`WINDOW_MARGIN_PX`) on every side with an even origin (the Bayer phase);
    overlapping windows are merged (their LEDs share one). Empty for ``pixels = "frame"`` or
    no tag LED in view (its light is then only on surfaces: the whole frame is processed)."""
    from vlcsim.render import Window

    if config.pixels == "frame":
        return {}
    tags = tag_frequencies({led.led_id: led.waveform for led in setup.leds})
    boxes = {}
    for led_id, (_, box, front) in project_leds(
            [led for led in setup.leds if led.led_id in tags and led.centre_m is not None],
            setup.world_from_camera, camera).items():
        if front and box is not None:
            x0, y0, x1, y1 = box
            mx, my = (max(WINDOW_MARGIN_PX, WINDOW_MARGIN * s) for s in (x1 - x0, y1 - y0))
            boxes[led_id] = [max(0, int(np.floor(x0 - mx)) // 2 * 2),
                             max(0, int(np.floor(y0 - my)) // 2 * 2),
                             min(camera.width, int(np.ceil(x1 + mx))),
                             min(camera.height, int(np.ceil(y1 + my)))]
    groups = [([k], b) for k, b in boxes.items()]
    merged = True
    while merged:  # merge overlapping windows until none overlap
        merged = False
        for i in range(len(groups)):
            for j in range(i + 1, len(groups)):
                a, b = groups[i][1], groups[j][1]
                if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                    box = [min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])]
                    groups[i] = (groups[i][0] + groups[j][0], box)
                    del groups[j]
                    merged = True
                    break
            if merged:
                break
    return {k: Window(*box) for ids, box in groups for k in ids}


def window_basis(basis, window):
    """``basis`` cut to ``window`` (made once per basis and window, kept in its metadata)."""
    from vlcsim.render import Basis

    key = ("_window", tuple(window.to_list()))
    cached = basis.metadata.get(key)
    if cached is None:
        rows, cols = window.slices
        cached = Basis(leds={k: np.ascontiguousarray(v[rows, cols]) for k, v in basis.leds.items()},
                       ambient=np.ascontiguousarray(basis.ambient[rows, cols]),
                       metadata={"window": window.to_list()})
        basis.metadata[key] = cached
    return cached
