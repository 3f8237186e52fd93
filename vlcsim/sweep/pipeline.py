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
from vlcsim.detect.spectrum import SNR_THRESHOLD_DB
from vlcsim.sweep.config import sweep_camera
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
    """Metrics of one point: compose → :func:`vlcsim.chain.process_frame` (sensor, detector with
    every candidate's SNR, no pose) → every configured metric (floats)."""
    from vlcsim.chain import process_frame

    on_device = config.sensor_engine == "drjit" and "contrast_radiance" not in config.metrics
    camera, timing, waveforms, radiance = compose_point(config, setup, point,
                                                        on_host=not on_device)
    seed = noise_seed(config, point)
    options = {k: v for k, v in config.detect.items() if k != "snr_threshold_db"}
    result = process_frame(radiance, camera=camera, exposure_s=timing.exposure_s,
                           waveforms=waveforms, iso=point.get("iso"), seed=seed,
                           bayer=bool(point.get("bayer", False)),
                           detect_options={"readout_axis": 0, "decision": SWEEP_DECISION,
                                           **options},
                           snr_threshold_db=REPORT_ALL_DB, solve_pose=False,
                           sensor_engine=config.sensor_engine)
    ctx = PointContext(config=config, point=point, setup=setup, camera=camera, timing=timing,
                       waveforms=waveforms, radiance=radiance, sensor=result.sensor,
                       detections=result.detections, seed=seed,
                       threshold_db=float(config.detect.get("snr_threshold_db", SNR_THRESHOLD_DB)))
    return {name: float(METRICS[name](ctx)) for name in config.metrics}
