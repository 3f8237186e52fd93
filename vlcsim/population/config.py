"""Population configs: the distributions rooms, luminaires, tags, foreign lights, textured bright
surfaces and cameras are drawn from (TOML, a ``[generator]`` table), validated before any draw.

Every drawn quantity is a *distribution* written in TOML as one of::

    x = 3.0                                  # fixed
    x = [2.4, 3.2]                           # uniform in [low, high]
    x = {log = [5e-5, 1e-3]}                 # log-uniform
    x = {int = [2, 6]}                       # integer, uniform in [low, high] (inclusive)
    x = {choice = ["grid", "rows"], weights = [2, 1]}   # categorical (weights default equal)
    x = "grid"                               # fixed choice

and each value is checked against the quantity's range (metres, seconds, Hz, degrees: the unit
is in the name). Room kinds (:data:`ROOM_KINDS`: office, corridor, shop, hall, atrium) give the
defaults of the ``room`` and ``luminaires`` tables; ``[generator.kinds.<kind>]`` overrides them
per kind. See ``docs/population.md`` for every key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vlcsim.errors import ParameterError, check_choice
from vlcsim.render.limits import MAX_SPP
from vlcsim.render.strategies import BASIS_METHODS
from vlcsim.sweep.config import known_keys
from vlcsim.sweep.parameters import strict_bool, strict_int


@dataclass(frozen=True)
class Dist:
    """A distribution of one quantity: ``kind`` in fixed/uniform/log/int/choice."""

    kind: str
    values: tuple
    weights: tuple = ()

    def draw(self, rng: np.random.Generator):
        """One value (float, int or str), from ``rng`` (one call of it, whatever the kind)."""
        u = float(rng.random())
        if self.kind == "fixed":
            return self.values[0]
        lo, hi = self.values[0], self.values[-1]
        if self.kind == "uniform":
            return lo + (hi - lo) * u
        if self.kind == "log":
            return float(math.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * u))
        if self.kind == "int":
            return int(min(lo + math.floor((hi - lo + 1) * u), hi))
        cum = np.cumsum(self.weights) / np.sum(self.weights)
        return self.values[int(min(np.searchsorted(cum, u, side="right"), len(self.values) - 1))]

    @property
    def support(self) -> tuple:
        """``(low, high)`` of a numeric distribution, the choices of a categorical one."""
        return self.values if self.kind in ("choice", "fixed") else (self.values[0], self.values[-1])

    def to_dict(self):
        if self.kind == "fixed":
            return self.values[0]
        if self.kind == "choice":
            return {"choice": list(self.values), "weights": list(self.weights)}
        return {self.kind: list(self.values)}


def _number(name, v, low, high) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
            or not low <= v <= high:
        raise ParameterError(name, v, f"a number in [{low:g}, {high:g}]")
    return float(v)


def parse_dist(name: str, spec, *, low: float = -math.inf, high: float = math.inf,
               choices: tuple | None = None, integer: bool = False) -> Dist:
    """A :class:`Dist` from its TOML form, its values checked against ``[low, high]`` (numbers)
    or ``choices`` (strings); one-line errors name ``name``."""
    if choices is not None:
        if isinstance(spec, str):
            spec = {"choice": [spec]}
        if not isinstance(spec, dict) or set(spec) - {"choice", "weights"} or "choice" not in spec:
            raise ParameterError(name, spec, "one of " + ", ".join(choices)
                                 + " or {choice = [...], weights = [...]}")
        values = spec["choice"]
        if not isinstance(values, list) or not values or any(v not in choices for v in values):
            raise ParameterError(f"{name}.choice", values, "a non-empty list of " + ", ".join(choices))
        return Dist("choice", tuple(values), _weights(name, spec.get("weights"), len(values)))
    if isinstance(spec, list):
        spec = {"int" if integer else "uniform": spec}
    if not isinstance(spec, dict):
        x = _number(name, spec, low, high)
        if integer and x != int(x):
            raise ParameterError(name, spec, "an integer")
        return Dist("fixed", (int(x) if integer else x,))
    kinds = [k for k in ("uniform", "log", "int", "choice") if k in spec]
    if len(kinds) != 1 or set(spec) - {kinds[0], "weights"}:
        raise ParameterError(name, spec, "a number, [low, high], {log = [low, high]}, "
                             "{int = [low, high]} or {choice = [...], weights = [...]}")
    kind = kinds[0]
    values = spec[kind]
    if not isinstance(values, list) or not values:
        raise ParameterError(f"{name}.{kind}", values, "a non-empty list")
    values = tuple(_number(f"{name}.{kind}", v, low, high) for v in values)
    if kind == "choice":
        if integer:
            values = tuple(int(v) for v in values)
        return Dist("choice", values, _weights(name, spec.get("weights"), len(values)))
    if len(values) != 2 or not values[0] <= values[1]:
        raise ParameterError(f"{name}.{kind}", list(values), "[low, high] with low <= high")
    if kind == "log" and values[0] <= 0:
        raise ParameterError(f"{name}.log", list(values), "[low, high] with 0 < low")
    if kind == "int" or integer:
        if any(v != int(v) for v in values):
            raise ParameterError(f"{name}.{kind}", list(values), "integer bounds")
        return Dist("int", tuple(int(v) for v in values))
    return Dist(kind, values)


def _weights(name, weights, n) -> tuple:
    if weights is None:
        return (1.0,) * n
    if not isinstance(weights, list) or len(weights) != n or any(
            isinstance(w, bool) or not isinstance(w, (int, float)) or not w >= 0 for w in weights) \
            or not sum(weights) > 0:
        raise ParameterError(f"{name}.weights", weights, f"{n} weights >= 0, not all 0")
    return tuple(float(w) for w in weights)


LAYOUTS = ("grid", "rows", "random", "clusters", "pendants")
LUMINAIRE_TYPES = ("downlight", "panel", "dome", "bare")
TAG_WAVEFORMS = ("square", "ook", "fsk")
FOREIGN_KINDS = ("mains", "fluorescent", "triac", "pwm", "display")
OPENINGS = ("window", "doorway")
#: Textured bright surfaces (backlit signs, lightboxes, lit posters): their patterns.
TEXTURES = ("stripes", "checker", "text")
SURFACE_MOUNTS = ("wall", "ceiling")
FLOORS = ("diffuse", "glossy", "checker")
#: How rectangle emitters are built (vlcsim.population.rooms.scene_dict): meshes share kernels.
RECTANGLES = ("mesh", "analytic")

#: Each room quantity: (TOML key, low, high, choices, integer).
ROOM_KEYS = {
    "length_m": (3.0, 40.0, None, False), "width_m": (2.0, 40.0, None, False),
    "ceiling_m": (2.4, 12.0, None, False), "wall_reflectance": (0.02, 0.95, None, False),
    "ceiling_reflectance": (0.02, 0.95, None, False), "floor_reflectance": (0.02, 0.95, None, False),
    "floor": (None, None, FLOORS, False), "floor_roughness": (0.01, 1.0, None, False),
    "boxes": (0, 40, None, True), "box_height_m": (0.2, 6.0, None, False),
    "box_size_m": (0.2, 6.0, None, False), "openings": (0, 6, None, True),
    "opening": (None, None, OPENINGS, False),
    "opening_radiance": (0.0, 1e4, None, False),    # W·sr⁻¹·m⁻² (a lit doorway, daylight)
    "daylight": (0.0, 1.0, None, False),             # share of openings that are daylit windows
}
LUMINAIRE_KEYS = {
    "layout": (None, None, LAYOUTS, False), "type": (None, None, LUMINAIRE_TYPES, False),
    "spacing_m": (0.5, 20.0, None, False), "count": (1, 200, None, True),
    "intensity_cd": (1.0, 1e5, None, False), "flux_lm": (1.0, 1e6, None, False),
    "beam_n": (1.0, 50.0, None, False),
    "size_m": (0.001, 2.0, None, False), "drop_m": (0.0, 8.0, None, False),
    # the diffuser's radiance profile (default: the type's, rooms.TYPES); values that vary from
    # room to room are compiled into new kernels
    "edge": (0.01, 1.0, None, False), "skirt_level": (0.0, 1.0, None, False),
    "skirt_length": (0.001, 10.0, None, False),
}

#: Defaults per room kind (TOML forms; ``[generator.kinds.<kind>]`` overrides any key).
ROOM_KINDS = {
    "office": {"length_m": [4.0, 12.0], "width_m": [4.0, 10.0], "ceiling_m": [2.4, 3.2],
               "floor": {"choice": ["diffuse", "glossy", "checker"]}, "boxes": {"int": [0, 4]},
               "box_height_m": [0.7, 1.8], "box_size_m": [0.6, 1.6], "openings": {"int": [1, 3]},
               "layout": {"choice": ["grid", "rows"]}, "type": {"choice": ["panel", "downlight"]},
               "spacing_m": [1.2, 2.4], "intensity_cd": {"log": [300.0, 1500.0]},
               "size_m": [0.15, 0.6], "drop_m": 0.0},
    "corridor": {"length_m": [10.0, 40.0], "width_m": [2.0, 3.5], "ceiling_m": [2.4, 3.5],
                 "floor": {"choice": ["diffuse", "glossy"]}, "boxes": {"int": [0, 2]},
                 "box_height_m": [0.8, 2.0], "box_size_m": [0.4, 1.0], "openings": {"int": [1, 4]},
                 "layout": "rows", "type": {"choice": ["downlight", "panel"]},
                 "spacing_m": [2.0, 4.0], "intensity_cd": {"log": [200.0, 1000.0]},
                 "size_m": [0.12, 0.4], "drop_m": 0.0},
    "shop": {"length_m": [8.0, 25.0], "width_m": [8.0, 20.0], "ceiling_m": [3.0, 5.0],
             "floor": {"choice": ["glossy", "checker"]}, "boxes": {"int": [2, 8]},
             "box_height_m": [1.0, 2.2], "box_size_m": [0.8, 3.0], "openings": {"int": [1, 3]},
             "layout": {"choice": ["rows", "clusters", "pendants"]},
             "type": {"choice": ["downlight", "bare", "dome"]}, "spacing_m": [1.5, 3.5],
             "intensity_cd": {"log": [300.0, 3000.0]}, "size_m": [0.05, 0.3], "drop_m": [0.0, 1.0]},
    "hall": {"length_m": [15.0, 40.0], "width_m": [15.0, 40.0], "ceiling_m": [6.0, 12.0],
             "floor": {"choice": ["diffuse", "glossy"]}, "boxes": {"int": [0, 6]},
             "box_height_m": [1.0, 3.0], "box_size_m": [1.0, 4.0], "openings": {"int": [2, 4]},
             "layout": {"choice": ["grid", "pendants"]}, "type": {"choice": ["downlight", "dome", "panel"]},
             "spacing_m": [4.0, 8.0], "intensity_cd": {"log": [2000.0, 20000.0]},
             "size_m": [0.3, 0.8], "drop_m": [0.0, 3.0]},
    "atrium": {"length_m": [10.0, 30.0], "width_m": [10.0, 30.0], "ceiling_m": [8.0, 12.0],
               "floor": {"choice": ["glossy", "checker"]}, "boxes": {"int": [0, 4]},
               "box_height_m": [0.5, 2.0], "box_size_m": [0.5, 2.0], "openings": {"int": [2, 5]},
               "layout": {"choice": ["random", "clusters", "pendants"]},
               "type": {"choice": ["dome", "bare", "downlight"]}, "spacing_m": [3.0, 6.0],
               "intensity_cd": {"log": [1000.0, 10000.0]}, "size_m": [0.1, 0.5], "drop_m": [0.0, 5.0]},
}
COMMON_DEFAULTS = {"wall_reflectance": [0.3, 0.8], "ceiling_reflectance": [0.6, 0.9],
                   "floor_reflectance": [0.1, 0.5], "floor_roughness": [0.05, 0.3],
                   "opening": {"choice": ["window", "doorway"]}, "opening_radiance": {"log": [2.0, 60.0]},
                   "daylight": 0.5, "count": {"int": [4, 12]}, "beam_n": [1.0, 3.0]}

TAG_KEYS = {
    "share": (0.0, 1.0, None, False), "channels": (1, 32, None, True),
    "waveform": (None, None, TAG_WAVEFORMS, False),
    "duty": (0.1, 0.9, None, False), "frequency_error": (-0.02, 0.02, None, False),
    "jitter_s": (0.0, 50e-6, None, False), "f_min_hz": (100.0, 1e5, None, False),
    "unsafe_share": (0.0, 1.0, None, False), "plan_rows": (8, 100000, None, True),
}
TAG_DEFAULTS = {"share": 1.0, "channels": {"int": [3, 6]}, "waveform": {"choice": ["square", "ook", "fsk"],
                                                        "weights": [0.9, 0.05, 0.05]},
                "duty": [0.4, 0.6], "frequency_error": [-0.02, 0.02], "jitter_s": [0.0, 12e-6],
                "f_min_hz": [800.0, 1200.0], "unsafe_share": 0.0, "plan_rows": 64}
FOREIGN_KEYS = {"count": (0, 16, None, True), "kind": (None, None, FOREIGN_KINDS, False),
                "radiance": (0.0, 1e4, None, False)}
FOREIGN_DEFAULTS = {"count": {"int": [1, 4]}, "kind": {"choice": list(FOREIGN_KINDS)},
                    "radiance": {"log": [5.0, 200.0]}}
#: Textured bright surfaces (constant, in the ambient image): count per room, pattern, mount,
#: size, the bright parts' radiance (W·sr⁻¹·m⁻², mean raw channel) and the dark parts' share of
#: it, the pattern's period on the surface and its stripes' angle from the surface's horizontal
#: (signs hang level: text lines and stripes mostly horizontal, some vertical or diagonal) plus a
#: mounting error.
SURFACE_KEYS = {"count": (0, 16, None, True), "texture": (None, None, TEXTURES, False),
                "mount": (None, None, SURFACE_MOUNTS, False),
                "width_m": (0.05, 6.0, None, False), "height_m": (0.05, 4.0, None, False),
                "radiance": (0.0, 1e4, None, False), "dark": (0.0, 1.0, None, False),
                "period_m": (0.002, 2.0, None, False), "angle_deg": (-180.0, 180.0, None, False),
                "angle_jitter_deg": (-45.0, 45.0, None, False)}
SURFACE_DEFAULTS = {"count": {"int": [1, 3]}, "texture": {"choice": list(TEXTURES)},
                    "mount": {"choice": list(SURFACE_MOUNTS), "weights": [2, 1]},
                    "width_m": [0.4, 2.0], "height_m": [0.3, 1.2], "radiance": {"log": [3.0, 100.0]},
                    "dark": [0.02, 0.3], "period_m": {"log": [0.01, 0.3]},
                    "angle_deg": {"choice": [0.0, 90.0, 45.0, 135.0], "weights": [4, 2, 1, 1]},
                    "angle_jitter_deg": [-2.0, 2.0]}
#: Where a view looks: up (tilted from the zenith), at the tags, or across the room (a phone held
#: upright, as for a photo: walls, windows, doorways, signs and far ceiling lights in view).
AIMS = ("up", "tags", "across")
CAMERA_KEYS = {
    "preset": None,                                   # names or camera files (choice)
    "width_px": (16, 16384, None, True), "scale": (0.001, 1.0, None, False),
    "height_m": (0.05, 3.0, None, False),
    "tilt_deg": (0.0, 60.0, None, False), "roll_deg": (-45.0, 45.0, None, False),
    "portrait": (0.0, 1.0, None, False), "exposure_s": (1e-6, 0.1, None, False),
    "iso": (1.0, 1e6, None, False), "isp": None, "jpeg_quality": (1, 100, None, True),
    "png_share": (0.0, 1.0, None, False), "auto_exposure": (0.0, 1.0, None, False),
    "motion_share": (0.0, 1.0, None, False), "speed_m_per_s": (0.0, 5.0, None, False),
    "spin_deg_per_s": (0.0, 360.0, None, False),
    "aim": (None, None, AIMS, False), "aim_offset_m": (0.0, 50.0, None, False),
    "aim_jitter_deg": (0.0, 45.0, None, False), "across_tilt_deg": (30.0, 120.0, None, False),
}
CAMERA_DEFAULTS = {"preset": {"choice": ["iphone6", "pixel4", "lumia1020"]}, "scale": 0.1,
                   "height_m": [0.9, 1.7], "tilt_deg": [0.0, 45.0], "roll_deg": [-5.0, 5.0],
                   "portrait": 0.25, "exposure_s": {"log": [3e-5, 5e-4]}, "iso": [100.0, 800.0],
                   "isp": {"choice": ["gamma", "lumia1020"]}, "jpeg_quality": {"int": [70, 98]},
                   "png_share": 0.2, "auto_exposure": 0.3,
                   "aim": {"choice": ["up", "across"], "weights": [0.65, 0.35]},
                   "across_tilt_deg": [60.0, 90.0], "aim_offset_m": [0.0, 1.0],
                   "aim_jitter_deg": [0.0, 10.0], "motion_share": 0.0, "speed_m_per_s": [0.2, 1.5],
                   "spin_deg_per_s": [0.0, 30.0]}

GENERATOR_KEYS = {"name", "seed", "rooms", "views_per_room", "images_per_view", "spp", "max_depth",
                  "kinds", "splits", "room", "luminaires", "tags", "foreign", "surfaces", "camera",
                  "max_emitters", "rectangles", "basis_method", "sensor_engine"}
#: Most images and emitters a population may have (bounded before any work).
MAX_IMAGES = 1_000_000
MAX_EMITTERS = 64


@dataclass(frozen=True)
class PopulationConfig:
    """A validated ``[generator]`` table (see the module docstring and docs/population.md)."""

    raw: dict
    name: str
    seed: int
    rooms: int
    views_per_room: int
    images_per_view: int
    spp: int
    max_depth: int
    max_emitters: int
    kinds: Dist
    kind_tables: dict            # kind → {key: Dist} (room and luminaire quantities)
    tags: dict
    foreign: dict
    surfaces: dict
    camera: dict
    splits: dict
    plan_hz: tuple | None = None          # a fixed tag plan (Hz), checked, instead of a drawn one
    rectangles: str = "mesh"              # rectangle emitters: "mesh" or "analytic" (rooms.scene_dict)
    positions_m: tuple | None = None      # explicit luminaire centres (m), instead of a layout
    basis_method: str | None = None       # "one-pass" / "separate" (None: render_basis's default)
    sensor_engine: str = "numpy"          # the sensor: "numpy" or the "drjit" kernel

    @property
    def images(self) -> int:
        return self.rooms * self.views_per_room * self.images_per_view


def _table(prefix: str, given: dict, keys: dict, defaults: dict) -> dict:
    if not isinstance(given, dict):
        raise ParameterError(prefix, given, "a table")
    known_keys(prefix, given, set(keys))
    out = {}
    for key, bounds in keys.items():
        spec = given.get(key, defaults.get(key))
        if spec is None:
            continue
        name = f"{prefix}.{key}"
        if bounds is None:       # a free categorical (names)
            if isinstance(spec, str):
                spec = {"choice": [spec]}
            if not isinstance(spec, dict) or "choice" not in spec or not isinstance(
                    spec["choice"], list) or not all(isinstance(v, str) and v for v in spec["choice"]):
                raise ParameterError(name, spec, "a name or {choice = [names], weights = [...]}")
            out[key] = parse_dist(name, spec, choices=tuple(spec["choice"]))
        else:
            low, high, choices, integer = bounds
            out[key] = parse_dist(name, spec, low=low, high=high, choices=choices, integer=integer)
    return out


def population_config_from_dict(raw: dict) -> PopulationConfig:
    """Validate a population config (the whole TOML document, with its ``[generator]`` table)."""
    known_keys("config", raw, {"generator"})
    g = raw.get("generator")
    if not isinstance(g, dict):
        raise ParameterError("generator", g, "a [generator] table")
    known_keys("generator", g, GENERATOR_KEYS)
    name = g.get("name", "population")
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise ParameterError("generator.name", name, "a non-empty name without '/' or a leading '.'")
    rooms = strict_int("generator.rooms", g.get("rooms", 10), 1, MAX_IMAGES)
    views = strict_int("generator.views_per_room", g.get("views_per_room", 2), 1, MAX_IMAGES)
    per_view = strict_int("generator.images_per_view", g.get("images_per_view", 2), 1, MAX_IMAGES)
    if rooms * views * per_view > MAX_IMAGES:
        raise ParameterError("generator.images_per_view", per_view, f"at most {MAX_IMAGES} images "
                             f"in all (rooms × views × images = {rooms * views * per_view})")
    given_kinds = g.get("kinds", {})
    if isinstance(given_kinds, str):
        given_kinds = {"choice": [given_kinds]}
    if not isinstance(given_kinds, dict):
        raise ParameterError("generator.kinds", given_kinds, "a kind, or a table with choice, "
                             "weights and per-kind tables")
    known_keys("generator.kinds", given_kinds, {"choice", "weights"} | set(ROOM_KINDS))
    kinds = parse_dist("generator.kinds", {k: v for k, v in given_kinds.items()
                                           if k in ("choice", "weights")}
                       if "choice" in given_kinds else {"choice": list(ROOM_KINDS)},
                       choices=tuple(ROOM_KINDS))
    overrides = {k: v for k, v in given_kinds.items() if k in ROOM_KINDS}
    room_given, lum_given = g.get("room", {}), g.get("luminaires", {})
    kind_tables = {}
    for kind in ROOM_KINDS:
        own = overrides.get(kind, {}) if isinstance(overrides, dict) else {}
        if not isinstance(own, dict):
            raise ParameterError(f"generator.kinds.{kind}", own, "a table of room/luminaire keys")
        known_keys(f"generator.kinds.{kind}", own, set(ROOM_KEYS) | set(LUMINAIRE_KEYS))
        base = COMMON_DEFAULTS | ROOM_KINDS[kind]
        if not isinstance(room_given, dict) or not isinstance(lum_given, dict):
            raise ParameterError("generator.room", room_given, "a table")
        merged = base | room_given | {k: v for k, v in lum_given.items() if k != "positions_m"} | own
        kind_tables[kind] = (
            _table(f"generator.kinds.{kind}", {k: v for k, v in merged.items() if k in ROOM_KEYS},
                   ROOM_KEYS, {})
            | _table(f"generator.kinds.{kind}", {k: v for k, v in merged.items()
                                                  if k in LUMINAIRE_KEYS}, LUMINAIRE_KEYS, {}))
    for table, keys in (("room", ROOM_KEYS), ("luminaires", LUMINAIRE_KEYS)):
        given = g.get(table, {})
        if isinstance(given, dict):
            known_keys(f"generator.{table}", given, set(keys) | ({"positions_m"}
                                                                  if table == "luminaires" else set()))
    splits = g.get("splits", {"train": 0.7, "val": 0.15, "test": 0.15})
    if not isinstance(splits, dict) or not splits or any(
            isinstance(v, bool) or not isinstance(v, (int, float)) or v < 0 for v in splits.values()) \
            or not abs(sum(splits.values()) - 1) < 1e-9:
        raise ParameterError("generator.splits", splits, "a table of fractions >= 0 summing to 1")
    tags_given = dict(g.get("tags", {})) if isinstance(g.get("tags", {}), dict) else g.get("tags")
    plan = tags_given.pop("plan_hz", None) if isinstance(tags_given, dict) else None
    if plan is not None and (not isinstance(plan, list) or not plan or any(
            isinstance(f, bool) or not isinstance(f, (int, float)) or not 0 < f < 1e6 for f in plan)):
        raise ParameterError("generator.tags.plan_hz", plan, "a non-empty list of frequencies in Hz")
    from vlcsim.sensor import ENGINES  # (deferred: the sensor's imports are not needed to parse)

    camera = _table("generator.camera", g.get("camera", {}), CAMERA_KEYS,
                    CAMERA_DEFAULTS if "width_px" not in g.get("camera", {}) else
                    {k: v for k, v in CAMERA_DEFAULTS.items() if k != "scale"})
    _check_names(camera)
    return PopulationConfig(
        raw=raw, name=name, seed=strict_int("generator.seed", g.get("seed", 0), 0, 2**31 - 1),
        rooms=rooms, views_per_room=views, images_per_view=per_view,
        spp=strict_int("generator.spp", g.get("spp", 4), 1, MAX_SPP),
        max_depth=strict_int("generator.max_depth", g.get("max_depth", 3), 1, 64),
        max_emitters=strict_int("generator.max_emitters", g.get("max_emitters", 16), 1, MAX_EMITTERS),
        rectangles=check_choice("generator.rectangles", g.get("rectangles", "mesh"), RECTANGLES),
        kinds=kinds, kind_tables=kind_tables,
        tags=_table("generator.tags", tags_given, TAG_KEYS, TAG_DEFAULTS),
        plan_hz=tuple(float(f) for f in plan) if plan is not None else None,
        foreign=_table("generator.foreign", g.get("foreign", {}), FOREIGN_KEYS, FOREIGN_DEFAULTS),
        surfaces=_table("generator.surfaces", g.get("surfaces", {}), SURFACE_KEYS, SURFACE_DEFAULTS),
        camera=camera,
        splits=dict(splits), positions_m=_positions(g.get("luminaires", {})),
        basis_method=None if g.get("basis_method") is None else check_choice(
            "generator.basis_method", g["basis_method"], sorted(BASIS_METHODS)),
        sensor_engine=check_choice("generator.sensor_engine", g.get("sensor_engine", "numpy"),
                                   ENGINES))


def _check_names(camera: dict) -> None:
    """Every camera (preset or file) and ISP preset the config names exists (now, not mid-run)."""
    from vlcsim.camera import get_preset
    from vlcsim.isp import get_isp

    for preset in camera["preset"].support:
        try:
            get_preset(preset)
        except ParameterError as err:
            raise ParameterError("generator.camera.preset", preset, str(err).split("expected ")[-1]) \
                from None
    for isp in camera["isp"].support:
        try:
            get_isp(isp)
        except ParameterError as err:
            raise ParameterError("generator.camera.isp", isp, str(err).split("expected ")[-1]) \
                from None


def _positions(luminaires) -> tuple | None:
    """``luminaires.positions_m``: explicit centres ``[[x, y, z], …]`` (m), or None."""
    given = luminaires.get("positions_m") if isinstance(luminaires, dict) else None
    if given is None:
        return None
    if not isinstance(given, list) or not given or len(given) > MAX_EMITTERS or any(
            not isinstance(p, list) or len(p) != 3 or any(
                isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                for v in p) for p in given):
        raise ParameterError("generator.luminaires.positions_m", given,
                             f"a list of 1 to {MAX_EMITTERS} [x, y, z] positions in m")
    return tuple(tuple(float(v) for v in p) for p in given)


def load_population_config(path) -> PopulationConfig:
    """Read and validate a population TOML file."""
    from vlcsim.sweep.config import read_config

    return population_config_from_dict(read_config(path))


def is_population_config(raw: dict) -> bool:
    """Whether a parsed TOML document is a population config (has a ``[generator]`` table)."""
    return isinstance(raw, dict) and "generator" in raw


__all__ = ["Dist", "parse_dist", "PopulationConfig", "population_config_from_dict",
           "load_population_config", "is_population_config", "strict_bool"]
