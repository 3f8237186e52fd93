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

Every parameter lives in :data:`PARAMETERS` with its unit, range and the stage it affects
(``render``: needs new basis images; ``compose``: a new frame from the same basis; ``sensor``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vlcsim.errors import ParameterError, check_choice, check_int
from vlcsim.io import read_toml

#: Stages a parameter can affect, in pipeline order.
LEVELS = ("render", "compose", "sensor")


@dataclass(frozen=True)
class Parameter:
    """A sweepable parameter: unit, the stage it affects, kind and allowed range."""

    unit: str
    level: str
    description: str
    kind: str = "float"            # float | int | str | bool
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def check(self, name: str, value):
        """The validated value (float/int/str) or a ParameterError naming ``name``."""
        if self.kind == "str":
            if not isinstance(value, str) or not value:
                raise ParameterError(name, value, "a non-empty string")
            return value
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise ParameterError(name, value, "true or false")
            return value
        if self.kind == "int":
            return check_int(name, value, int(self.low or 0),
                             None if self.high is None else int(self.high))
        if isinstance(value, (bool, str)) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            unit = f" in {self.unit}" if self.unit not in ("", "1") else ""
            raise ParameterError(name, value, f"a finite number{unit}")
        v = float(value)
        lo_ok = self.low is None or (v > self.low if self.low_open else v >= self.low)
        hi_ok = self.high is None or (v < self.high if self.high_open else v <= self.high)
        if not (lo_ok and hi_ok):
            lb = "(" if self.low_open else "["
            hb = ")" if self.high_open else "]"
            lo = "-inf" if self.low is None else f"{self.low:g}"
            hi = "inf" if self.high is None else f"{self.high:g}"
            raise ParameterError(name, value, f"a value in {lb}{lo}, {hi}{hb} {self.unit}".rstrip())
        return v


PARAMETERS: dict[str, Parameter] = {
    "scene": Parameter("", "render", "scene name or XML path", kind="str"),
    "spp": Parameter("1", "render", "samples per pixel of the basis renders", kind="int", low=1),
    "render_seed": Parameter("1", "render", "Mitsuba sampler seed", kind="int", low=0,
                             high=2**31 - 1),
    "camera_dx_m": Parameter("m", "render", "camera shift along world x from the scene pose"),
    "camera_dy_m": Parameter("m", "render", "camera shift along world y from the scene pose"),
    "camera_dz_m": Parameter("m", "render", "camera shift along world z from the scene pose"),
    "exposure_s": Parameter("s", "compose", "exposure time τ_exp", low=0.0, low_open=True),
    "row_time_s": Parameter("s", "compose", "row readout time τ_row", low=0.0, low_open=True),
    "t0_s": Parameter("s", "compose", "exposure start of row 0"),
    "frequency_hz": Parameter("Hz", "compose", "square-wave frequency of the swept LED", low=0.0,
                              low_open=True),
    "duty": Parameter("1", "compose", "square-wave duty cycle of the swept LED", low=0.0,
                      high=1.0, low_open=True, high_open=True),
    "phase_rad": Parameter("rad", "compose", "square-wave phase of the swept LED"),
    "ambient_scale": Parameter("1", "compose", "factor on the scene's ambient (non-LED) light",
                               low=0.0),
    "iso": Parameter("1", "sensor", "ISO speed (gain K = K_base·iso/base_iso)", low=0.0,
                     low_open=True),
    "seed": Parameter("1", "sensor", "sensor-noise seed (trials)", kind="int", low=0),
    "bayer": Parameter("1", "sensor", "one colour per pixel through the camera's Bayer pattern, "
                       "demosaiced (else every pixel sees R, G and B)", kind="bool"),
}

#: Parameters that replace fields of the swept LED's square waveform.
WAVEFORM_PARAMETERS = ("frequency_hz", "duty", "phase_rad")
POSE_PARAMETERS = ("camera_dx_m", "camera_dy_m", "camera_dz_m")
#: Values a point has when a parameter is neither fixed nor swept (None: from scene/camera).
DEFAULTS = {"spp": 16, "render_seed": None, "camera_dx_m": 0.0, "camera_dy_m": 0.0,
            "camera_dz_m": 0.0, "exposure_s": None, "row_time_s": None, "t0_s": 0.0,
            "frequency_hz": None, "duty": None, "phase_rad": None, "ambient_scale": 1.0,
            "iso": None, "seed": None, "bayer": False}

SWEEP_KEYS = {"name", "scene", "camera", "width", "height", "led", "seed", "metrics", "max_depth"}
DETECT_KEYS = {"roi": ("blobs", "frame"), "window": ("rect", "hann", "hamming", "blackman"),
               "snr_threshold_db": None, "background_method": ("none", "highpass"),
               "detrend_degree": None, "threshold_fraction": None, "min_area_px": None,
               "max_aspect": None}
TABLES = {"sweep", "fixed", "axes", "detect"}
RANGE_KEYS = {"start", "stop", "num", "step", "log"}
MAX_POINTS = 10_000_000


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

    @property
    def shape(self) -> tuple:
        """Number of values of each axis, in axis order."""
        return tuple(len(v) for v in self.axes.values())

    @property
    def size(self) -> int:
        """Number of points."""
        return int(np.prod(self.shape, dtype=np.int64)) if self.axes else 1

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
                          "max_depth": self.max_depth},
                "fixed": dict(self.fixed), "axes": {k: list(v) for k, v in self.axes.items()},
                "detect": dict(self.detect)}


def load_config(path) -> SweepConfig:
    """Read and validate a sweep TOML file (ParameterError on any problem)."""
    path = Path(path)
    raw = read_toml(path)
    return config_from_dict(raw, base_dir=path.parent)


def config_from_dict(raw: dict, *, base_dir=None) -> SweepConfig:
    """Validate a config given as nested dicts (the parsed TOML)."""
    from vlcsim.scene import bundled_scenes, parse_leds
    from vlcsim.sweep.metrics import METRICS, default_metrics

    _known("config", raw, TABLES)
    sweep = raw.get("sweep")
    if not isinstance(sweep, dict):
        raise ParameterError("sweep", sweep, "a [sweep] table with at least 'scene'")
    _known("sweep", sweep, SWEEP_KEYS)
    fixed_raw, axes_raw = raw.get("fixed", {}), raw.get("axes", {})
    for table, value in (("fixed", fixed_raw), ("axes", axes_raw), ("detect", raw.get("detect", {}))):
        if not isinstance(value, dict):
            raise ParameterError(table, value, f"a [{table}] table")
    fixed = {k: _parameter(k).check(f"fixed.{k}", v) for k, v in fixed_raw.items()}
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

    from vlcsim.camera import get_preset

    camera = sweep.get("camera", "iphone6")
    preset = get_preset(camera)
    width = sweep.get("width")
    height = sweep.get("height")
    width = None if width is None else check_int("sweep.width", width, 8, 20000)
    height = None if height is None else check_int("sweep.height", height, 8, 20000)
    if width is not None or height is not None:
        from vlcsim.render import resolve_camera

        preset = resolve_camera(preset, width, height)
    seed = check_int("sweep.seed", sweep.get("seed", 0), 0, 2**31 - 1)
    max_depth = check_int("sweep.max_depth", sweep.get("max_depth", 4), 1, 64)

    led = sweep.get("led", leds_per_scene[0][0].led_id if leds_per_scene[0] else None)
    for s, leds in zip(resolved, leds_per_scene, strict=True):
        ids = [x.led_id for x in leds]
        if led not in ids:
            raise ParameterError("sweep.led", led, f"an LED id of scene '{s}': " + ", ".join(ids))
        waveform = leds[ids.index(led)].waveform
        changed = [p for p in WAVEFORM_PARAMETERS if p in fixed or p in axes]
        if changed and waveform.kind != "square":
            raise ParameterError(changed[0], f"set for LED '{led}' ({waveform.kind})",
                                 "an LED with a square waveform")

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
    _known("detect", detect, set(DETECT_KEYS))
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
        detect["detrend_degree"] = check_int("detect.detrend_degree", detect["detrend_degree"], 0, 9)

    cfg = SweepConfig(name=str(sweep.get("name", "sweep")), scene=scene, camera=camera,
                      width=width, height=height, led=led, seed=seed, metrics=tuple(metrics),
                      fixed=fixed, axes=axes, detect=detect, max_depth=max_depth)
    if cfg.size > MAX_POINTS:
        raise ParameterError("axes", f"{cfg.size} points", f"at most {MAX_POINTS} points")
    _check_timing(cfg, preset, leds_per_scene)
    return cfg


def _known(table: str, d: dict, allowed: set) -> None:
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


def _axis(name: str, spec) -> list:
    """An axis's values from a list or a {start, stop, num|step, log} table."""
    param = _parameter(name)
    label = f"axes.{name}"
    if isinstance(spec, dict):
        _known(label, spec, RANGE_KEYS)
        if "start" not in spec or "stop" not in spec or ("num" in spec) == ("step" in spec):
            raise ParameterError(label, spec, "{start, stop, num} or {start, stop, step}")
        if param.kind in ("str", "bool"):
            raise ParameterError(label, spec, "a list of strings" if param.kind == "str"
                                 else "a list of true/false values")
        start = param.check(f"{label}.start", spec["start"])
        stop = float(spec["stop"]) if isinstance(spec["stop"], (int, float)) else spec["stop"]
        if not isinstance(stop, float) or not math.isfinite(stop):
            raise ParameterError(f"{label}.stop", spec["stop"], f"a finite number in {param.unit}")
        if "num" in spec:
            num = check_int(f"{label}.num", spec["num"], 1, MAX_POINTS)
            if spec.get("log", False):
                if start <= 0 or stop <= 0:
                    raise ParameterError(f"{label}.start", start, "> 0 with log = true")
                values = np.geomspace(start, stop, num)
            else:
                values = np.linspace(start, stop, num)
        else:
            step = spec["step"]
            if isinstance(step, bool) or not isinstance(step, (int, float)) or not step > 0:
                raise ParameterError(f"{label}.step", step, f"a number > 0 {param.unit}".rstrip())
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
    from vlcsim.render import timing_for

    def values(name, default):
        if name in cfg.axes:
            return cfg.axes[name]
        return [cfg.fixed.get(name, default)]

    row_times = values("row_time_s", camera.row_time_s)
    exposures = values("exposure_s", camera.exposure_s)
    for rt in row_times:
        timing = timing_for(camera, row_time_s=rt, exposure_s=min(exposures))
        try:
            timing_for(camera, row_time_s=rt, exposure_s=max(exposures))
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
