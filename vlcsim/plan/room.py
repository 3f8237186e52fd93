"""The planned room and its layout: a box ``[0, length] × [0, width] × [0, ceiling]`` (m, z up) and
the LEDs on its ceiling.

``ROOM`` (:func:`parse_room`) is one of

* a size ``LxWxH`` in metres (``10x8x3``): an empty room, no layout;
* a bundled scene (``office``, :func:`vlcsim.scene.bundled_scenes`): loaded through Mitsuba, its
  bounding box is the room and its LEDs the layout;
* a room-generator config of :mod:`vlcsim.population` (a ``.toml`` with ``[generator]``): room 0
  of the population (:func:`vlcsim.population.rooms.draw_room`), its luminaires the layout.

A layout file (``--layout``, :func:`read_layout`) is JSON: ``{"leds": [{"position_m": [x, y, z]},
…]}``, or a previous ``plan.json`` (its ``plan.leds``). Frequencies in it are not kept: the
planner plans the channels (:mod:`vlcsim.plan.channels`).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vlcsim.errors import ParameterError

#: Sizes accepted for a ``LxWxH`` room (m): length and width, and the ceiling height.
SIDE_RANGE_M = (1.0, 100.0)
CEILING_RANGE_M = (2.0, 20.0)
#: LEDs hang this far below the ceiling plane (m): their emitting face, as the population's.
DROP_M = 0.01
#: The phone stays this far from the walls (m), as the population's views.
WALL_MARGIN_M = 0.3
_SIZE = re.compile(r"^\s*([0-9]*\.?[0-9]+)\s*[xX×]\s*([0-9]*\.?[0-9]+)\s*[xX×]\s*([0-9]*\.?[0-9]+)\s*$")


@dataclass(frozen=True)
class Room:
    """A planned room (m). ``layout_m`` (N, 3) is the LED layout it came with (empty for a size);
    reflectances are the diffuse ones the rendered check uses."""

    name: str
    source: str
    length_m: float
    width_m: float
    ceiling_m: float
    layout_m: tuple = ()
    wall_reflectance: float = 0.6
    ceiling_reflectance: float = 0.8
    floor_reflectance: float = 0.3
    notes: dict = field(default_factory=dict, compare=False)

    @property
    def mount_z_m(self) -> float:
        """Height of an LED's emitting face (m)."""
        return self.ceiling_m - DROP_M

    def to_dict(self) -> dict:
        return {"name": self.name, "source": self.source, "length_m": self.length_m,
                "width_m": self.width_m, "ceiling_m": self.ceiling_m,
                "layout_m": [list(map(float, p)) for p in self.layout_m]}


def parse_room(text: str) -> Room:
    """The :class:`Room` named by ``ROOM`` (see the module doc); a one-line error otherwise."""
    text = str(text)
    m = _SIZE.match(text)
    if m:
        length, width, ceiling = (float(v) for v in m.groups())
        for name, v, (lo, hi) in (("length", length, SIDE_RANGE_M), ("width", width, SIDE_RANGE_M),
                                  ("height", ceiling, CEILING_RANGE_M)):
            if not lo <= v <= hi:
                raise ParameterError("room", text, f"a size LxWxH with the {name} in "
                                     f"[{lo:g}, {hi:g}] m")
        return Room(name=f"{length:g}x{width:g}x{ceiling:g}", source="size", length_m=length,
                    width_m=width, ceiling_m=ceiling)
    from vlcsim.scene import bundled_scenes

    if text in bundled_scenes():
        return _scene_room(text)
    if text.lower().endswith(".toml") and Path(text).is_file():
        return _config_room(text)
    raise ParameterError("room", text, "a size LxWxH in m (e.g. 10x8x3), a bundled scene ("
                         + ", ".join(sorted(bundled_scenes())) + ") or a population config (.toml)")


def _scene_room(name: str) -> Room:
    """A bundled scene: its bounding box (from the origin) and its LEDs."""
    from vlcsim.camera import get_preset
    from vlcsim.scene import load_scene

    scene = load_scene(name, camera=get_preset("generic640").scaled(32), spp=1)
    box = scene.mi_scene.bbox()
    lo, hi = np.array(box.min, dtype=float), np.array(box.max, dtype=float)
    leds = [tuple(float(v) for v in led.centre_m) for led in scene.leds if led.centre_m is not None]
    if np.any(np.abs(lo) > 1e-3) or not leds:
        raise ParameterError("room", name, "a bundled scene that is a room from the origin with "
                             "LEDs on its ceiling")
    return Room(name=name, source="scene", length_m=float(hi[0]), width_m=float(hi[1]),
                ceiling_m=float(hi[2]), layout_m=tuple(leds))


def _config_room(path: str) -> Room:
    """Room 0 of a population config: its size and its luminaires (tags and plain ones)."""
    from vlcsim.population.config import load_population_config
    from vlcsim.population.rooms import draw_room

    config = load_population_config(path)
    drawn = draw_room(config, 0)
    leds = [tuple(float(v) for v in e.centre_m) for e in drawn.emitters if e.role != "foreign"]
    return Room(name=f"{config.name}/{drawn.name}", source="config", length_m=drawn.length_m,
                width_m=drawn.width_m, ceiling_m=drawn.ceiling_m, layout_m=tuple(leds),
                wall_reflectance=float(drawn.wall_reflectance),
                ceiling_reflectance=float(drawn.ceiling_reflectance),
                floor_reflectance=float(drawn.floor["reflectance"]), notes={"kind": drawn.kind})


def read_layout(path, room: Room) -> np.ndarray:
    """``(N, 3)`` LED positions (m) of a layout file, each inside the room below its ceiling."""
    from vlcsim.io import read_input_text

    try:
        raw = json.loads(read_input_text(path, kind="json", name="layout"))
    except json.JSONDecodeError as err:
        raise ParameterError("layout", str(path), f"a JSON layout file ({err.msg})") from None
    leds = raw.get("plan", raw).get("leds") if isinstance(raw, dict) else None
    try:
        positions = np.array([led["position_m"] for led in leds], dtype=float)
    except (TypeError, KeyError, ValueError):
        raise ParameterError("layout", str(path), 'JSON {"leds": [{"position_m": [x, y, z]}, …]}'
                             ) from None
    return check_layout(positions, room, name="layout")


def check_layout(positions_m, room: Room, *, name: str = "layout") -> np.ndarray:
    """``positions_m`` as an ``(N ≥ 1, 3)`` float array inside the room's box (a ParameterError)."""
    pos = np.asarray(positions_m, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 3 or len(pos) == 0 or not np.all(np.isfinite(pos)):
        raise ParameterError(name, f"shape {pos.shape}", "one or more (x, y, z) LED positions in m")
    inside = ((pos[:, 0] >= 0) & (pos[:, 0] <= room.length_m) & (pos[:, 1] >= 0)
              & (pos[:, 1] <= room.width_m) & (pos[:, 2] > 0) & (pos[:, 2] <= room.ceiling_m))
    if not inside.all():
        bad = pos[np.flatnonzero(~inside)[0]].tolist()
        raise ParameterError(name, bad, f"LED positions inside the room [0, {room.length_m:g}] × "
                             f"[0, {room.width_m:g}] × (0, {room.ceiling_m:g}] m")
    return pos


def floor_grid(room: Room, step_m: float) -> np.ndarray:
    """``(P, 2)`` floor points (m): the centres of a ``step_m`` grid over the floor less
    :data:`WALL_MARGIN_M` from the walls."""
    axes = []
    for side in (room.length_m, room.width_m):
        usable = max(side - 2 * WALL_MARGIN_M, 0.0)
        n = max(1, int(np.ceil(usable / step_m - 1e-9)))
        axes.append(WALL_MARGIN_M + (np.arange(n) + 0.5) * usable / n if usable > 0
                    else np.array([side / 2]))
    gx, gy = np.meshgrid(*axes, indexing="ij")
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


def regular_grid(room: Room, count: int) -> np.ndarray:
    """``(count, 3)`` LED positions of the regular grid of ``count`` LEDs: ``nx × ny`` cells with
    ``nx·ny = count`` closest to the room's aspect ratio, one LED at each cell's centre."""
    best = None
    for nx in range(1, count + 1):
        if count % nx:
            continue
        ny = count // nx
        score = abs(np.log((room.length_m / nx) / (room.width_m / ny)))
        if best is None or score < best[0]:
            best = (score, nx, ny)
    _, nx, ny = best
    xs = (np.arange(nx) + 0.5) * room.length_m / nx
    ys = (np.arange(ny) + 0.5) * room.width_m / ny
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), np.full(count, room.mount_z_m)], axis=1)
