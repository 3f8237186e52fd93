"""Sweepable parameters: name → unit, pipeline stage, kind and range (the one registry).

Every parameter lives in :data:`PARAMETERS`; its ``level`` is the stage it affects (``render``:
needs new basis images; ``compose``: a new frame from the same basis; ``sensor``), which decides
the render groups of a sweep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vlcsim.errors import ParameterError, check_int
from vlcsim.render.limits import MAX_SPP


def strict_int(name: str, value, low: int, high: int | None = None) -> int:
    """``check_int`` that also refuses strings and booleans (TOML ``width = "80"``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(name, value, f"an integer >= {low}"
                             + (f" and <= {high}" if high is not None else ""))
    return check_int(name, value, low, high)


def strict_bool(name: str, value) -> bool:
    """``value`` if it is a TOML boolean (``"no"`` is refused, not read as true)."""
    if not isinstance(value, bool):
        raise ParameterError(name, value, "true or false")
    return value


#: Upper bounds that keep every stage finite and its work bounded (float32 radiance, render time);
#: spp's is the renderer's :data:`~vlcsim.render.limits.MAX_SPP`.
MAX_AMBIENT_SCALE = 1e6
MAX_ISO = 1e6
MAX_SHIFT_M = 1e3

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
            return strict_int(name, value, int(self.low or 0),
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
            unit = self.unit if self.unit not in ("", "1") else ""
            raise ParameterError(name, value, f"a value in {lb}{lo}, {hi}{hb} {unit}".rstrip())
        return v


PARAMETERS: dict[str, Parameter] = {
    "scene": Parameter("", "render", "scene name or XML path", kind="str"),
    "spp": Parameter("1", "render", "samples per pixel of the basis renders", kind="int", low=1,
                     high=MAX_SPP),
    "render_seed": Parameter("1", "render", "Mitsuba sampler seed", kind="int", low=0,
                             high=2**31 - 1),
    "camera_dx_m": Parameter("m", "render", "camera shift along world x from the scene pose",
                             low=-MAX_SHIFT_M, high=MAX_SHIFT_M),
    "camera_dy_m": Parameter("m", "render", "camera shift along world y from the scene pose",
                             low=-MAX_SHIFT_M, high=MAX_SHIFT_M),
    "camera_dz_m": Parameter("m", "render", "camera shift along world z from the scene pose",
                             low=-MAX_SHIFT_M, high=MAX_SHIFT_M),
    "exposure_s": Parameter("s", "compose", "exposure time τ_exp", low=0.0, low_open=True),
    "row_time_s": Parameter("s", "compose", "row readout time τ_row", low=0.0, low_open=True),
    "t0_s": Parameter("s", "compose", "exposure start of row 0"),
    "frequency_hz": Parameter("Hz", "compose", "square-wave frequency of the swept LED", low=0.0,
                              low_open=True),
    "duty": Parameter("1", "compose", "square-wave duty cycle of the swept LED", low=0.0,
                      high=1.0, low_open=True, high_open=True),
    "phase_rad": Parameter("rad", "compose", "square-wave phase of the swept LED"),
    "ambient_scale": Parameter("1", "compose", "factor on the scene's ambient (non-LED) light",
                               low=0.0, high=MAX_AMBIENT_SCALE),
    "iso": Parameter("1", "sensor", "ISO speed (gain K = K_base·iso/base_iso)", low=0.0,
                     high=MAX_ISO, low_open=True),
    "seed": Parameter("1", "sensor", "sensor-noise seed (trials)", kind="int", low=0,
                      high=2**31 - 1),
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
