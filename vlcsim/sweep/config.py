"""Sweep configs (TOML): parameters, axes and metrics, validated before any work starts.

A config has four tables::

    [sweep]                       # what to render and record
    name = "example"
    scene = "wall_plain"          # bundled scene or .xml path
    camera = "generic640"         # camera preset
    width = 80                    # optional: scale the preset (keeps FoV and frame period)
    height = 60
    led = "tag"                   # the LED whose waveform frequency_hz/duty/phase_rad change
    seed = 0                      # base seed: render seed and per-point sensor-noise seeds
    sensor_engine = "numpy"       # optional: "drjit" runs the sensor as one Dr.Jit kernel
    pixels = "frame"              # optional: "leds" processes the tag LEDs' windows only
    background_every = 16         # with pixels = "leds": 1 point in 16 also gets a full frame
    metrics = ["detected", "snr_db", "contrast"]

    [fixed]                       # parameters held constant (SI units in the names)
    iso = 100
    bayer = true                  # optional: one colour per pixel (default: RGB at every pixel)

    [axes]                        # swept parameters: a list or a range table
    frequency_hz = {start = 300, stop = 700, num = 5}          # linspace (inclusive)
    exposure_s = {start = 1e-4, stop = 1e-3, num = 4, log = true}
    seed = {start = 0, stop = 3, step = 1}                     # arange (stop exclusive)

    [detect]                      # detector options (vlcsim.detect.detect)
    roi = "frame"

Every parameter lives in :data:`vlcsim.sweep.parameters.PARAMETERS` with its unit, range and the
stage it affects. Sizes are bounded before any work: the number of points by :data:`MAX_POINTS`,
each range axis before it is allocated,
and the frame by the basis images' memory (:data:`MAX_BASIS_BYTES`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vlcsim.camera import CameraPreset
from vlcsim.errors import ParameterError, check_choice
from vlcsim.io import read_toml
from vlcsim.sweep.metrics import METRICS, default_metrics
from vlcsim.sweep.parameters import (
    PARAMETERS,
    WAVEFORM_PARAMETERS,
    Parameter,
    strict_bool,
    strict_int,
)
from vlcsim.waveforms import tag_frequencies

SWEEP_KEYS = {"name", "scene", "camera", "width", "height", "led", "seed", "metrics", "max_depth",
              "chunk_points", "sensor_engine", "pixels", "background_every"}
#: What a point processes: the whole frame, or the windows of the tag LEDs (docs/sweep.md).
PIXELS = ("frame", "leds")
#: Default points per full-frame background check with ``pixels = "leds"``.
BACKGROUND_EVERY = 16
DETECT_KEYS = {"roi": ("blobs", "frame"), "window": ("rect", "hann", "hamming", "blackman"),
               "snr_threshold_db": None, "background_method": ("none", "highpass"),
               "detrend_degree": None, "threshold_fraction": None, "min_area_px": None,
               "max_aspect": None, "decision": ("snr", "cfar")}
TABLES = {"sweep", "fixed", "axes", "detect"}
RANGE_KEYS = {"start", "stop", "num", "step", "log"}
#: Most points a sweep may have (the store keeps ≈ 64 bytes per point and metric in memory-sized
#: chunks; the engine's per-point state is a few bytes).
MAX_POINTS = 10_000_000
#: Points per store chunk, by default (one file per chunk and variable).
CHUNK_POINTS = 2**16
#: Memory the basis images of one render group may take (float32, each LED + ambient).
MAX_BASIS_BYTES = 2 * 2**30


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep: scene/camera, fixed values, axes (name → values) and metrics."""

    name: str
    scene: str
    camera: str
    width: int | None
    height: int | None
    led: str
    seed: int
    metrics: tuple
    fixed: dict
    axes: dict
    detect: dict = field(default_factory=dict)
    max_depth: int = 4
    chunk_points: int = CHUNK_POINTS
    sensor_engine: str = "numpy"
    pixels: str = "frame"
    background_every: int = BACKGROUND_EVERY

    @property
    def shape(self) -> tuple:
        """Number of values of each axis, in axis order."""
        return tuple(len(v) for v in self.axes.values())

    @property
    def size(self) -> int:
        """Number of points."""
        return math.prod(self.shape)

    @property
    def render_axes(self) -> tuple:
        """Names of the swept parameters that need new basis images (they define the groups)."""
        return tuple(k for k in self.axes if PARAMETERS[k].level == "render")

    @property
    def group_count(self) -> int:
        """Number of render groups: the product of the render-level axes' lengths."""
        return math.prod(len(self.axes[k]) for k in self.render_axes)

    def point(self, index: tuple) -> dict:
        """Parameter values of the point at ``index`` (one entry per axis, plus fixed values)."""
        values = dict(self.fixed)
        for (name, axis), i in zip(self.axes.items(), index, strict=True):
            values[name] = axis[i]
        return values

    def to_dict(self) -> dict:
        """Plain, JSON-ready form (axes as explicit lists); :func:`config_from_dict` inverts it."""
        return {"sweep": {"name": self.name, "scene": self.scene, "camera": self.camera,
                          **({"width": self.width} if self.width is not None else {}),
                          **({"height": self.height} if self.height is not None else {}),
                          "led": self.led, "seed": self.seed, "metrics": list(self.metrics),
                          "max_depth": self.max_depth,
                          **({"chunk_points": self.chunk_points}
                             if self.chunk_points != CHUNK_POINTS else {}),
                          **({"sensor_engine": self.sensor_engine}
                             if self.sensor_engine != "numpy" else {}),
                          **({"pixels": self.pixels, "background_every": self.background_every}
                             if self.pixels != "frame" else {})},
                "fixed": dict(self.fixed), "axes": {k: list(v) for k, v in self.axes.items()},
                "detect": dict(self.detect)}


def read_config(path) -> dict:
    """Parse a TOML config file: a missing file, bad UTF-8 or bad TOML is a one-line error."""
    try:
        return read_toml(path)
    except UnicodeDecodeError as err:
        raise ParameterError("config", str(path), f"a UTF-8 text file (byte {err.start} is "
                             "not UTF-8)") from None


def load_config(path) -> SweepConfig:
    """Read and validate a sweep TOML file (ParameterError on any problem)."""
    path = Path(path)
    return config_from_dict(read_config(path), base_dir=path.parent)


def config_from_dict(raw: dict, *, base_dir=None) -> SweepConfig:
    """Validate a config given as nested dicts (the parsed TOML)."""
    from vlcsim.scene import bundled_scenes, parse_leds

    known_keys("config", raw, TABLES)
    sweep = raw.get("sweep")
    if not isinstance(sweep, dict):
        raise ParameterError("sweep", sweep, "a [sweep] table with at least 'scene'")
    known_keys("sweep", sweep, SWEEP_KEYS)
    fixed_raw, axes_raw = raw.get("fixed", {}), raw.get("axes", {})
    for table, value in (("fixed", fixed_raw), ("axes", axes_raw), ("detect", raw.get("detect", {}))):
        if not isinstance(value, dict):
            raise ParameterError(table, value, f"a [{table}] table")
    fixed = {k: _parameter(k).check(f"fixed.{k}", v) for k, v in fixed_raw.items()}
    points = math.prod(_axis_count(v) for v in axes_raw.values())
    if points > MAX_POINTS:  # before the axes' values are built and checked one by one
        raise ParameterError("axes", f"{points} points", f"at most {MAX_POINTS} points (split the sweep)")
    axes = {k: _axis(k, v) for k, v in axes_raw.items()}
    both = sorted(set(fixed) & set(axes))
    if both:
        raise ParameterError(both[0], "both fixed and swept", "each parameter in one table only")

    scene = sweep.get("scene", fixed.get("scene"))
    if "scene" in sweep and ("scene" in fixed or "scene" in axes):
        raise ParameterError("scene", "given twice", "scene in [sweep] or in [fixed]/[axes]")
    scenes = axes.get("scene", [scene])
    resolved = []
    for s in scenes:
        if not isinstance(s, str):
            raise ParameterError("sweep.scene", s, "a bundled scene name or .xml path")
        p = Path(s)
        if s not in bundled_scenes() and base_dir is not None and not p.is_absolute() \
                and (Path(base_dir) / p).is_file():
            s = str(Path(base_dir) / p)
        resolved.append(s)
    if "scene" in axes:
        axes["scene"] = resolved
    scene = resolved[0]
    leds_per_scene = [parse_leds(s) for s in resolved]

    from vlcsim.camera import PRESETS

    camera = sweep.get("camera", "iphone6")
    check_choice("sweep.camera", camera if isinstance(camera, str) else repr(camera),
                 sorted(PRESETS))
    width = sweep.get("width")
    height = sweep.get("height")
    width = None if width is None else strict_int("sweep.width", width, 8, 20000)
    height = None if height is None else strict_int("sweep.height", height, 8, 20000)
    preset = camera_preset(camera, width, height)
    seed = strict_int("sweep.seed", sweep.get("seed", 0), 0, 2**31 - 1)
    max_depth = strict_int("sweep.max_depth", sweep.get("max_depth", 4), 1, 64)
    chunk_points = strict_int("sweep.chunk_points", sweep.get("chunk_points", CHUNK_POINTS), 1,
                              2**24)
    from vlcsim.sensor import ENGINES  # (deferred: the sensor's imports are not needed to parse)

    sensor_engine = sweep.get("sensor_engine", "numpy")
    check_choice("sweep.sensor_engine", sensor_engine, ENGINES)
    pixels = sweep.get("pixels", "frame")
    check_choice("sweep.pixels", pixels, PIXELS)
    if pixels == "leds" and sensor_engine != "drjit":
        raise ParameterError("sweep.pixels", pixels, "'frame' with sensor_engine = 'numpy' (only "
                             "the drjit sensor draws a window exactly as in the full frame)")
    background_every = strict_int("sweep.background_every",
                                  sweep.get("background_every", BACKGROUND_EVERY), 1, 2**31 - 1)

    led = sweep.get("led", leds_per_scene[0][0].led_id if leds_per_scene[0] else None)
    for s, leds in zip(resolved, leds_per_scene, strict=True):
        ids = [x.led_id for x in leds]
        if led not in ids:
            raise ParameterError("sweep.led", led, f"an LED id of scene '{s}': " + ", ".join(ids))
        if not tag_frequencies({x.led_id: x.waveform for x in leds}):
            raise ParameterError("sweep.scene", s, "a scene with at least one modulated LED "
                                 "(square or sine waveform)")
        waveform = leds[ids.index(led)].waveform
        changed = [p for p in WAVEFORM_PARAMETERS if (p in fixed or p in axes)
                   and p not in waveform.tone_parameters]
        if changed:
            raise ParameterError(changed[0], f"set for LED '{led}' ({waveform.kind})",
                                 "an LED whose waveform has it (a square wave's frequency_hz, "
                                 "duty, phase_rad)")

    metrics = sweep.get("metrics")
    if metrics is None:
        metrics = default_metrics(axes)
    if not isinstance(metrics, list) or not metrics:
        raise ParameterError("sweep.metrics", metrics, "a non-empty list of " + ", ".join(METRICS))
    for m in metrics:
        check_choice("sweep.metrics", m, list(METRICS))
    if len(set(metrics)) != len(metrics):
        raise ParameterError("sweep.metrics", metrics, "each metric once")

    detect = dict(raw.get("detect", {}))
    known_keys("detect", detect, set(DETECT_KEYS))
    for k, choices in DETECT_KEYS.items():
        if k in detect and choices is not None:
            check_choice(f"detect.{k}", detect[k], choices)
    if "snr_threshold_db" in detect:
        detect["snr_threshold_db"] = Parameter("dB", "sensor", "").check(
            "detect.snr_threshold_db", detect["snr_threshold_db"])
    for k in ("threshold_fraction", "min_area_px", "max_aspect"):
        if k in detect:
            detect[k] = Parameter("1", "sensor", "", low=0.0, low_open=True).check(f"detect.{k}",
                                                                                 detect[k])
    if "detrend_degree" in detect:
        detect["detrend_degree"] = strict_int("detect.detrend_degree", detect["detrend_degree"], 0, 9)

    name = sweep.get("name", "sweep")
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise ParameterError("sweep.name", name, "a non-empty name without '/' or a leading '.'")
    cfg = SweepConfig(name=name, scene=scene, camera=camera,
                      width=width, height=height, led=led, seed=seed, metrics=tuple(metrics),
                      fixed=fixed, axes=axes, detect=detect, max_depth=max_depth,
                      chunk_points=chunk_points, sensor_engine=sensor_engine, pixels=pixels,
                      background_every=background_every)
    _check_size(cfg, preset, max(len(x) for x in leds_per_scene))
    _check_timing(cfg, preset, leds_per_scene)
    if "iso" in axes or "iso" in fixed:
        check_iso_values(preset, axes.get("iso", [fixed.get("iso")]),
                         "axes.iso" if "iso" in axes else "fixed.iso")
    return cfg


def check_iso_values(camera: CameraPreset, values, name: str) -> None:
    """Every ISO in ``values`` within the camera's ``[base_iso, max_iso]``
    (:meth:`CameraPreset.check_iso`), else a one-line error naming ``name``."""
    for v in values:
        try:
            camera.check_iso(v)
        except ParameterError as err:
            raise ParameterError(name, v, f"{err.expected} (camera '{camera.name}')") from None


def camera_preset(camera: str, width: int | None, height: int | None) -> CameraPreset:
    """The named preset scaled to ``width``×``height`` (either may be omitted)."""
    from vlcsim.render import resolve_camera

    return resolve_camera(camera, width, height)


def sweep_camera(config: SweepConfig) -> CameraPreset:
    """The config's camera preset at the config's size."""
    return camera_preset(config.camera, config.width, config.height)


def _check_size(cfg: SweepConfig, camera: CameraPreset, leds: int) -> None:
    if cfg.size > MAX_POINTS:
        raise ParameterError("axes", f"{cfg.size} points", f"at most {MAX_POINTS} points "
                             "(split the sweep)")
    basis = (leds + 1) * camera.width * camera.height * 3 * 4
    if basis > MAX_BASIS_BYTES:
        raise ParameterError("sweep.width", camera.width, f"a frame whose basis images fit in "
                             f"{MAX_BASIS_BYTES / 2**30:g} GiB ({camera.width}x{camera.height} "
                             f"with {leds} LED(s) needs {basis / 2**30:.3g} GiB)")


def known_keys(table: str, d: dict, allowed: set) -> None:
    """Refuse keys of ``d`` outside ``allowed`` (one-line error naming ``table.key``)."""
    for k in d:
        if k not in allowed:
            raise ParameterError(f"{table}.{k}", d[k], "one of the keys " + ", ".join(sorted(allowed)))


def _parameter(name: str) -> Parameter:
    if name in PARAMETERS:
        return PARAMETERS[name]
    stem = name.rsplit("_", 1)[0]
    hint = [p for p in PARAMETERS if p.rsplit("_", 1)[0] == stem or p == stem]
    expected = (f"'{hint[0]}' (SI units: {PARAMETERS[hint[0]].unit})" if hint else
                "a known parameter: " + ", ".join(PARAMETERS))
    raise ParameterError(name, "unknown parameter", expected)


def _range_count(start: float, stop: float, step: float) -> int:
    """Values of ``numpy.arange(start, stop, step)`` (``step`` > 0)."""
    return math.ceil((stop - start) / step) if stop > start else 0


def _axis_count(spec) -> int:
    """How many values an axis spec gives, without building them (1 where the spec is malformed
    or gives more than :data:`MAX_POINTS` values by itself: :func:`_axis` then names the fault)."""
    if isinstance(spec, list):
        return max(1, len(spec))
    if not isinstance(spec, dict):
        return 1
    num, step, start, stop = (spec.get(k) for k in ("num", "step", "start", "stop"))
    count = 1
    if isinstance(num, int) and not isinstance(num, bool):
        count = num
    numbers = [v for v in (step, start, stop) if isinstance(v, (int, float)) and not isinstance(v, bool)]
    if num is None and len(numbers) == 3 and all(map(math.isfinite, numbers)) and step > 0:
        count = _range_count(start, stop, step)
    return count if 1 <= count <= MAX_POINTS else 1


def _axis(name: str, spec) -> list:
    """An axis's values from a list or a {start, stop, num|step, log} table."""
    param = _parameter(name)
    label = f"axes.{name}"
    if isinstance(spec, dict):
        known_keys(label, spec, RANGE_KEYS)
        if "start" not in spec or "stop" not in spec or ("num" in spec) == ("step" in spec):
            raise ParameterError(label, spec, "{start, stop, num} or {start, stop, step}")
        if param.kind in ("str", "bool"):
            raise ParameterError(label, spec, "a list of strings" if param.kind == "str"
                                 else "a list of true/false values")
        start = param.check(f"{label}.start", spec["start"])
        stop = float(spec["stop"]) if isinstance(spec["stop"], (int, float)) else spec["stop"]
        if not isinstance(stop, float) or not math.isfinite(stop):
            raise ParameterError(f"{label}.stop", spec["stop"], f"a finite number in {param.unit}")
        log = strict_bool(f"{label}.log", spec.get("log", False))
        if "num" in spec:
            num = strict_int(f"{label}.num", spec["num"], 1, MAX_POINTS)
            if log:
                if start <= 0 or stop <= 0:
                    raise ParameterError(f"{label}.start", start, "> 0 with log = true")
                values = np.geomspace(start, stop, num)
            else:
                values = np.linspace(start, stop, num)
        else:
            step = spec["step"]
            if isinstance(step, bool) or not isinstance(step, (int, float)) or not step > 0 \
                    or not math.isfinite(step):
                raise ParameterError(f"{label}.step", step, f"a number > 0 {param.unit}".rstrip())
            if log:
                raise ParameterError(f"{label}.log", True, "log = true only with num")
            count = _range_count(start, stop, step)
            if count > MAX_POINTS:
                raise ParameterError(f"{label}.step", step, f"a step giving at most "
                                     f"{MAX_POINTS} values ({count} from start to stop)")
            values = np.arange(start, stop, step)
        values = [v.item() for v in values]
    elif isinstance(spec, list):
        values = list(spec)
    else:
        raise ParameterError(label, spec, "a list or a {start, stop, num|step} table")
    if not values:
        raise ParameterError(label, spec, "a non-empty axis")
    checked = [param.check(label, v) for v in values]
    if param.kind == "int":
        checked = [int(v) for v in checked]
    if len(set(checked)) != len(checked):
        raise ParameterError(label, values, "distinct values")
    return checked


def _check_timing(cfg: SweepConfig, camera, leds_per_scene) -> None:
    """Exposure within the frame period and frequencies below the row Nyquist, for every point."""

    def values(name, default):
        if name in cfg.axes:
            return cfg.axes[name]
        return [cfg.fixed.get(name, default)]

    row_times = values("row_time_s", camera.row_time_s)
    exposures = values("exposure_s", camera.exposure_s)
    for rt in row_times:
        timing = camera.rolling_shutter(row_time_s=rt, exposure_s=min(exposures))
        try:
            camera.rolling_shutter(row_time_s=rt, exposure_s=max(exposures))
        except ParameterError as err:
            raise ParameterError("exposure_s", err.value, err.expected) from None
        for leds in leds_per_scene:
            for led in leds:
                freqs = [getattr(led.waveform, "frequency_hz", None)]
                if led.led_id == cfg.led:
                    freqs = values("frequency_hz", freqs[0])
                for f in freqs:
                    if f is not None:
                        timing.check_frequency(f, name="frequency_hz" if led.led_id == cfg.led
                                               else f"{led.led_id}.frequency_hz")
