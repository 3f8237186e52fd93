"""Room draws: a seeded record of one room (geometry, materials, luminaires, tags, foreign lights,
its camera) and of the views of it, and the Mitsuba scene dict built from a record.

Sample first, build second, label from the same record (Kubric's and BlenderProc's lesson): a
:class:`Room` is plain data (:meth:`Room.to_dict` is JSON), :func:`draw_room` is a pure function
of the config and a seed, and :func:`scene_dict` / :func:`load_room` of a room and a view, so the
same seed gives the same scene and the same bytes. Scenes are built with ``mi.load_dict`` (no XML
templating). Emitters whose light is modulated (tags, data tags, foreign lights) are ``vlc_led``
emitters, one basis image each; plain luminaires, openings (windows, lit doorways) and textured
bright surfaces (signs, lightboxes: a bitmap of their pattern) are constant area emitters, part of
the ambient image. :func:`objects_in_view` says which foreign lights, openings and surfaces a view
has in its frame (geometry only: the labels' ``foreign_objects``).

Kernel reuse: the luminaires' diffuser profiles are fixed per type (:data:`TYPES`; their numbers
are compiled into the texture's kernel), while sizes, positions, levels (an opaque gain) and beams
(a table) are data, so rooms with the same counts of shapes and emitters of each type hit Dr.Jit's
kernel cache.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from vlcsim.camera import CameraPreset, get_preset
from vlcsim.errors import ParameterError
from vlcsim.population.config import PopulationConfig

#: Luminaire types: Mitsuba shape, beam, fixed diffuser profile (edge, skirt level, length).
TYPES = {
    "downlight": {"shape": "disk", "beam": "cosn", "edge": 0.92, "skirt_level": 0.06,
                  "skirt_length": 0.04},
    "panel": {"shape": "rectangle", "beam": "lambertian", "edge": 0.97, "skirt_level": 0.04,
              "skirt_length": 0.02},
    "dome": {"shape": "sphere", "beam": "cosn", "edge": 1.0, "skirt_level": 0.0,
             "skirt_length": 0.1},
    "bare": {"shape": "disk", "beam": "cosn", "edge": 0.6, "skirt_level": 0.15,
             "skirt_length": 0.15},
}
#: Foreign lights: where they hang, their shape and half-size (m).
FOREIGN = {"fluorescent": ("ceiling", "rectangle", (0.6, 0.08)),
           "pwm": ("ceiling", "disk", (0.1, 0.1)),
           "mains": ("wall", "disk", (0.05, 0.05)),
           "triac": ("wall", "disk", (0.08, 0.08)),
           "display": ("wall", "rectangle", (0.3, 0.18))}
DAYLIGHT_RGB = (0.92, 1.0, 1.12)     # daylight through a window, relative channel levels
LAMPLIGHT_RGB = (1.1, 1.0, 0.8)      # a lit doorway (warm interior light)
MARGIN_M = 0.3                       # the camera stays this far from walls and boxes
FLIP = np.diag([-1.0, -1.0, 1.0, 1.0])   # OpenCV camera ↔ Mitsuba camera axes


@dataclass(frozen=True)
class Emitter:
    """A light of the room: ``role`` tag (a tone in the plan), data (OOK/FSK), foreign
    (mains/fluorescent/triac/PWM/display) or plain (a constant luminaire). ``half_size_m`` is a
    disc's radius (both entries) or a rectangle's half-sides; ``normal`` points into the room
    (a dome's beam axis). ``waveform`` is a :func:`vlcsim.waveforms.waveform_from_dict` spec
    (phase and jitter seed drawn per image)."""

    led_id: str
    role: str
    type: str
    centre_m: tuple
    normal: tuple
    half_size_m: tuple
    intensity_cd: float | None = None      # on-axis (cd), or
    flux_lm: float | None = None           # the whole luminaire's flux (lm)
    radiance: float | None = None          # W·sr⁻¹·m⁻² (foreign lights)
    beam_n: float = 1.0
    waveform: dict = field(default_factory=dict)
    channel: str | None = None             # a tag's channel: its key in the room's plan
    profile: tuple | None = None           # (edge, skirt_level, skirt_length); None: the type's

    @property
    def modulated(self) -> bool:
        return self.role != "plain"


@dataclass(frozen=True)
class Box:
    centre_m: tuple
    half_size_m: tuple
    reflectance: float


@dataclass(frozen=True)
class Opening:
    """A window (daylight) or doorway (lit room beyond) on wall ``wall`` (x0, x1, y0, y1)."""

    kind: str
    wall: str
    centre_m: tuple
    half_size_m: tuple
    radiance_rgb: tuple


@dataclass(frozen=True)
class Surface:
    """A textured bright surface (a backlit sign, a lightbox, a lit poster): a constant area
    emitter whose radiance is its pattern (:func:`vlcsim.textures.surface_pattern`) times
    ``radiance`` (the bright parts', W·sr⁻¹·m⁻², mean raw channel) and ``rgb`` (relative channel
    levels, mean 1). ``u``/``v`` are its horizontal and vertical axes (unit vectors), ``normal``
    points into the room, ``half_size_m`` are the half-sides along them."""

    surface_id: str
    texture: str
    mount: str                       # "wall" (a wall's name in ``wall``) or "ceiling"
    wall: str | None
    centre_m: tuple
    u: tuple
    v: tuple
    normal: tuple
    half_size_m: tuple
    radiance: float
    dark: float                      # the dark parts' share of the bright parts' radiance
    period_m: float
    angle_deg: float                 # the stripes' angle from ``u`` (0: stripes along u)
    rgb: tuple
    seed: int                        # the pattern's phases and glyphs


@dataclass(frozen=True)
class Room:
    """One drawn room (metres; the floor spans [0, length] × [0, width] at z = 0)."""

    index: int
    name: str
    kind: str
    length_m: float
    width_m: float
    ceiling_m: float
    wall_reflectance: float
    ceiling_reflectance: float
    floor: dict
    boxes: tuple
    openings: tuple
    emitters: tuple
    camera: str                      # preset name or camera file
    width_px: int                    # the image width the camera is scaled to
    plan_hz: dict                    # channel id → frequency (Hz): what a detector is told
    plan_safe: bool
    plan_conflicts: tuple
    channel_hz: dict                 # channel id → (low, high) Hz: a prediction in it names it
    seed: int
    surfaces: tuple = ()             # textured bright surfaces (constant, in the ambient image)

    def to_dict(self) -> dict:
        return asdict(self)

    @property
    def structure(self) -> str:
        """What the compiled kernels depend on: the counts of shapes and of modulated emitters of
        each kind (type, role, waveform kind, profile), the floor's material and the camera's image
        size. Rooms with equal structures hit the kernel cache."""
        parts = [f"floor:{self.floor['kind']}", f"boxes:{len(self.boxes)}",
                 f"openings:{len(self.openings)}", f"surfaces:{len(self.surfaces)}",
                 f"plain:{sum(not e.modulated for e in self.emitters)}",
                 f"camera:{self.camera_preset().width}x{self.camera_preset().height}"]
        kinds = sorted(f"{e.type}/{e.role}/{e.waveform.get('kind')}/{e.profile}"
                       for e in self.emitters if e.modulated)
        return ";".join(parts + [f"{k}:{kinds.count(k)}" for k in sorted(set(kinds))])

    def camera_preset(self) -> CameraPreset:
        """The room's camera at the image size."""
        native = get_preset(self.camera)
        return native.scaled(min(self.width_px, native.width))


@dataclass(frozen=True)
class Image:
    """One image of a view: exposure (``None``: auto-exposure), ISO, frame start, per-emitter
    phase (rad) and jitter seed, sensor seed, ISP and JPEG quality (``None``: PNG)."""

    exposure_s: float | None
    iso: float
    t0_s: float
    phases_rad: dict
    jitter_seeds: dict
    seed: int
    isp: str
    jpeg_quality: int | None


@dataclass(frozen=True)
class View:
    """A camera pose in a room (world_from_camera 4×4, OpenCV camera axes) and its images."""

    room: int
    index: int
    world_from_camera: tuple
    portrait: bool
    tilt_deg: float
    images: tuple
    render_seed: int
    velocity_m_per_s: tuple = (0.0, 0.0, 0.0)   # a hand-held phone moving during the frame
    spin_deg_per_s: tuple = (0.0, 0.0, 0.0)     # its angular velocity (world axes)
    aim: str = "up"                             # up, tags or across (generator.camera.aim)

    def to_dict(self) -> dict:
        return asdict(self)

    @property
    def moving(self) -> bool:
        return any(self.velocity_m_per_s) or any(self.spin_deg_per_s)

    def pose_at(self, t_s, t_mid_s: float) -> np.ndarray:
        """world_from_camera (4×4) at time ``t_s`` of a view moving at constant velocity and
        spin, at ``world_from_camera`` at ``t_mid_s`` (the frame's middle)."""
        from scipy.spatial.transform import Rotation

        dt = float(t_s) - t_mid_s
        pose = np.array(self.world_from_camera, np.float64)
        spin = Rotation.from_rotvec(np.radians(self.spin_deg_per_s) * dt).as_matrix()
        pose[:3, :3] = spin @ pose[:3, :3]
        pose[:3, 3] += np.asarray(self.velocity_m_per_s) * dt
        return pose


def _draw(cfg_table: dict, key: str, rng, default=None):
    d = cfg_table.get(key)
    return default if d is None else d.draw(rng)


def _layout(kind: str, table: dict, rng, length: float, width: float, cap: int) -> list:
    """Luminaire centres (x, y, drop) for a layout."""
    spacing = _draw(table, "spacing_m", rng)
    margin = min(spacing / 2, length / 4, width / 4)
    pts = []
    if kind in ("grid", "pendants"):
        nx, ny = max(1, int(length // spacing)), max(1, int(width // spacing))
        xs = (np.arange(nx) + 0.5) * length / nx
        ys = (np.arange(ny) + 0.5) * width / ny
        pts = [(x, y) for x in xs for y in ys]
    elif kind == "rows":
        rows = 1 if width < 4 else 2
        n = max(1, int(length // spacing))
        xs = (np.arange(n) + 0.5) * length / n
        ys = [(r + 0.5) * width / rows for r in range(rows)]
        pts = [(x, y) for y in ys for x in xs]
    elif kind == "random":
        n = _draw(table, "count", rng)
        pts = [(rng.uniform(margin, length - margin), rng.uniform(margin, width - margin))
               for _ in range(n)]
    elif kind == "clusters":
        n = _draw(table, "count", rng)
        centres = [(rng.uniform(margin, length - margin), rng.uniform(margin, width - margin))
                   for _ in range(max(1, n // 3))]
        for i in range(n):
            cx, cy = centres[i % len(centres)]
            pts.append((float(np.clip(cx + rng.normal(0, 0.5), 0.2, length - 0.2)),
                        float(np.clip(cy + rng.normal(0, 0.5), 0.2, width - 0.2))))
    if len(pts) > cap:   # keep a random subset (the emitter budget)
        keep = np.sort(rng.choice(len(pts), cap, replace=False))
        pts = [pts[i] for i in keep]
    drops = [(_draw(table, "drop_m", rng, 0.0) if kind == "pendants" else 0.0) for _ in pts]
    return [(float(x), float(y), float(d)) for (x, y), d in zip(pts, drops, strict=True)]


def _plan(config: PopulationConfig, camera: CameraPreset, count: int, foreign_hz, rng):
    """``(frequencies, safe, conflicts, spacing_hz)``: a plan of ``count`` tones that
    :func:`vlcsim.detect.plans.check_plan` calls safe for ``camera`` over the exposure range (or
    the config's fixed plan, checked); an unsafe share gets one conflicting tone."""
    from vlcsim.detect.plans import check_plan, suggest_plan

    exposures = sorted(set(config.camera["exposure_s"].support))
    rows = min(_draw(config.tags, "plan_rows", rng), camera.height)
    kw = {"window": "hann", "samples": max(rows, 8), "foreign_hz": tuple(foreign_hz)}
    if config.plan_hz is not None:
        freqs = list(config.plan_hz)
    else:
        freqs = None
        # no lower than ~3 frames' worth of bands, no higher than a quarter of the row Nyquist
        f_min = float(np.clip(_draw(config.tags, "f_min_hz", rng), 3 / camera.frame_period_s,
                              0.125 / camera.row_time_s))
        while count > 0 and freqs is None:
            try:
                freqs = suggest_plan(camera, count, f_min_hz=f_min, exposure_s=exposures[0], **kw)
                if not all(check_plan(camera, freqs, exposure_s=e, **kw).safe for e in exposures):
                    freqs = None
                    count -= 1
            except ParameterError:
                count -= 1
        if not freqs:
            return [], True, (), 0.0
        if float(rng.random()) < _draw(config.tags, "unsafe_share", rng, 0.0):
            nyquist = 0.5 / camera.row_time_s
            bad = 3 * freqs[0] if 3 * freqs[0] < nyquist * 0.95 else freqs[0] * 1.03
            freqs[-1] = float(bad)
        order = rng.permutation(len(freqs))
        freqs = [float(freqs[i]) for i in order]
    checks = [check_plan(camera, freqs, exposure_s=e, **kw) for e in exposures]
    conflicts = tuple(sorted({c.describe() for ch in checks for c in ch.conflicts}))
    return freqs, not conflicts, conflicts, checks[0].spacing_hz


def _tag_waveform(kind: str, frequency_hz: float, tags: dict, rng) -> tuple[str, dict]:
    """``(role, waveform spec)`` of a tag luminaire (phase and jitter seed set per image)."""
    if kind == "ook":
        bits = "".join(str(int(b)) for b in rng.integers(0, 2, 8))
        return "data", {"kind": "ook", "bits": bits, "symbol_rate_hz": frequency_hz / 2}
    if kind == "fsk":
        return "data", {"kind": "fsk", "symbols": "0,1,1,0", "symbol_rate_hz": frequency_hz / 8,
                        "frequencies_hz": f"{frequency_hz:.6g},{1.5 * frequency_hz:.6g}"}
    spec = {"kind": "square", "frequency_hz": frequency_hz, "duty": _draw(tags, "duty", rng, 0.5),
            "frequency_error": _draw(tags, "frequency_error", rng, 0.0)}
    jitter = _draw(tags, "jitter_s", rng, 0.0)
    if jitter > 0:
        spec["jitter_s"] = jitter
    return "tag", spec


def _foreign_waveform(kind: str, rng) -> dict:
    mains = float(rng.choice([50.0, 60.0]))
    if kind == "fluorescent":
        return {"kind": "fluorescent", "mains_hz": mains}
    if kind == "mains":
        return {"kind": "mains", "mains_hz": mains, "persistence_s": float(rng.uniform(2e-3, 2e-2))}
    if kind == "triac":
        return {"kind": "triac", "mains_hz": mains, "cut_deg": float(rng.uniform(45, 135))}
    if kind == "pwm":
        return {"kind": "pwm", "pwm_hz": float(np.exp(rng.uniform(np.log(200), np.log(2e4)))),
                "duty": float(rng.uniform(0.2, 0.8))}
    return {"kind": "display", "refresh_hz": mains, "backlight_hz": float(rng.uniform(200, 2500)),
            "backlight_duty": float(rng.uniform(0.3, 0.8))}


def _foreign_lines(waveform: dict) -> list[float]:
    """The lines (Hz) a foreign light puts in the row spectrum (their harmonics are checked)."""
    kind = waveform["kind"]
    if kind in ("fluorescent", "mains", "triac"):
        return [2 * waveform["mains_hz"]]
    if kind == "pwm":
        return [waveform["pwm_hz"]]
    return [waveform["refresh_hz"], waveform["backlight_hz"]]


def _wall_point(rng, length, width, height_m, half_w):
    """A point on a random wall at ``height_m``: (wall, centre, inward normal)."""
    wall = str(rng.choice(["x0", "x1", "y0", "y1"]))
    return _wall_point_on(rng, wall, length, width, height_m, half_w)


def _wall_point_on(rng, wall, length, width, height_m, half_w):
    """A point on ``wall`` at ``height_m``, ``half_w`` from its ends: (wall, centre, normal)."""
    along = length if wall[0] == "y" else width
    s = rng.uniform(min(half_w + 0.1, along / 2), max(along - half_w - 0.1, along / 2))
    eps = 0.01
    if wall == "x0":
        return wall, (eps, s, height_m), (1.0, 0.0, 0.0)
    if wall == "x1":
        return wall, (length - eps, s, height_m), (-1.0, 0.0, 0.0)
    if wall == "y0":
        return wall, (s, eps, height_m), (0.0, 1.0, 0.0)
    return wall, (s, width - eps, height_m), (0.0, -1.0, 0.0)


def draw_room(config: PopulationConfig, index: int) -> Room:
    """Room ``index`` of the population: drawn from ``default_rng([seed, index])`` alone, so a
    room does not depend on how many were drawn before it."""
    rng = np.random.default_rng([config.seed, index, 0])
    kind = config.kinds.draw(rng)
    t = config.kind_tables[kind]
    length, width = _draw(t, "length_m", rng), _draw(t, "width_m", rng)
    ceiling = _draw(t, "ceiling_m", rng)
    floor_kind = _draw(t, "floor", rng)
    floor = {"kind": floor_kind, "reflectance": _draw(t, "floor_reflectance", rng),
             "roughness": _draw(t, "floor_roughness", rng),
             "tiles": int(rng.integers(4, 20))}
    camera_name = config.camera["preset"].draw(rng)
    native = get_preset(camera_name)
    width_px = _draw(config.camera, "width_px", rng) if "width_px" in config.camera else \
        max(16, round(native.width * _draw(config.camera, "scale", rng)))
    camera = native.scaled(min(width_px, native.width))

    boxes = []
    for _ in range(_draw(t, "boxes", rng, 0)):
        hs = (_draw(t, "box_size_m", rng) / 2, _draw(t, "box_size_m", rng) / 2)
        h = min(_draw(t, "box_height_m", rng), ceiling - 0.3)
        hs = (min(hs[0], length / 4), min(hs[1], width / 4))
        c = (rng.uniform(hs[0], length - hs[0]), rng.uniform(hs[1], width - hs[1]))
        boxes.append(Box(centre_m=(float(c[0]), float(c[1]), h / 2),
                         half_size_m=(float(hs[0]), float(hs[1]), h / 2),
                         reflectance=float(rng.uniform(0.15, 0.7))))
    openings = []
    for _ in range(_draw(t, "openings", rng, 0)):
        kind_o = _draw(t, "opening", rng)
        daylight = kind_o == "window" and float(rng.random()) < _draw(t, "daylight", rng, 0.5)
        hw, hh = (float(rng.uniform(0.5, 1.25)), float(rng.uniform(0.5, 0.75))) if kind_o == "window" \
            else (float(rng.uniform(0.45, 0.9)), 1.05)
        hh = min(hh, (ceiling - 0.2) / 2)
        z = min(0.9 + hh, ceiling - hh - 0.05) if kind_o == "window" else hh
        wall, centre, _ = _wall_point(rng, length, width, z, hw)
        level = _draw(t, "opening_radiance", rng)
        rgb = DAYLIGHT_RGB if daylight else LAMPLIGHT_RGB
        openings.append(Opening(kind=("window (daylight)" if daylight else kind_o), wall=wall,
                                centre_m=tuple(float(v) for v in centre), half_size_m=(hw, hh),
                                radiance_rgb=tuple(level * c for c in rgb)))

    n_foreign = _draw(config.foreign, "count", rng, 0)
    layout = _draw(t, "layout", rng)
    budget = max(config.max_emitters - n_foreign, 1)
    if config.positions_m is not None:
        spots = [(x, y, ceiling - 0.01 - z) for x, y, z in config.positions_m]
    else:
        spots = _layout(layout, t, rng, length, width, 4 * budget)
    foreign = []
    for i in range(n_foreign):
        fk = config.foreign["kind"].draw(rng)
        where, shape, half = FOREIGN[fk]
        if where == "ceiling":   # away from the luminaires (no two lights in one place)
            for _ in range(50):
                centre = (float(rng.uniform(0.5, length - 0.5)),
                          float(rng.uniform(0.5, width - 0.5)), ceiling - 0.015)
                if all(math.hypot(centre[0] - x, centre[1] - y) > max(half) + 0.5
                       for x, y, _ in spots):
                    break
            normal = (0.0, 0.0, -1.0)
        else:
            _, centre, normal = _wall_point(rng, length, width, min(float(rng.uniform(1.2, 2.2)),
                                                                    ceiling - 0.3), half[0])
        foreign.append(Emitter(led_id=f"F{i}", role="foreign", type=fk, centre_m=centre,
                               normal=normal, half_size_m=half,
                               radiance=_draw(config.foreign, "radiance", rng),
                               waveform=_foreign_waveform(fk, rng)))
    n_tags = min(round(_draw(config.tags, "share", rng, 1.0) * len(spots)), budget)
    n_channels = min(_draw(config.tags, "channels", rng), n_tags) if n_tags else 0
    lines = [f for e in foreign for f in _foreign_lines(e.waveform)]
    freqs, safe, conflicts, spacing = _plan(config, camera, n_channels, lines, rng)
    n_tags = min(n_tags, len(spots)) if freqs else 0
    # tags on a random subset of the spots; channels round-robin in the layout's order, so that
    # neighbours differ (frequencies are reused when there are more tags than channels)
    tag_spots = sorted(rng.choice(len(spots), n_tags, replace=False).tolist()) if n_tags else []
    channel_of = {s: f"C{k % len(freqs)}" for k, s in enumerate(tag_spots)}
    plan = {f"C{k}": float(f) for k, f in enumerate(freqs)}
    emitters = []
    lum_kind = _draw(t, "type", rng)
    for i, (x, y, drop) in enumerate(spots):
        lt = lum_kind if float(rng.random()) < 0.8 else _draw(t, "type", rng)
        size = _draw(t, "size_m", rng) / 2
        if lt == "bare":
            size = min(size, 0.02)
        z = max(ceiling - 0.01 - drop, 1.8)
        flux = _draw(t, "flux_lm", rng)     # a flux, where the kind gives one, instead of cd
        cd = None if flux is not None else _draw(t, "intensity_cd", rng)
        beam_n = _draw(t, "beam_n", rng)
        channel = channel_of.get(i)
        own = [_draw(t, k, rng) for k in ("edge", "skirt_level", "skirt_length")]
        style = dict(TYPES[lt]) | {k: v for k, v in zip(("edge", "skirt_level", "skirt_length"),
                                                        own, strict=True) if v is not None}
        profile = (style["edge"], style["skirt_level"], style["skirt_length"]) \
            if any(v is not None for v in own) else None
        if channel is not None:
            role, wave = _tag_waveform(config.tags["waveform"].draw(rng), plan[channel],
                                       config.tags, rng)
            led_id = f"T{i}" if role == "tag" else f"D{i}"
        else:
            role, wave, led_id = "plain", {"kind": "constant"}, f"L{i}"
        emitters.append(Emitter(led_id=led_id, role=role, type=lt, centre_m=(x, y, z),
                                normal=(0.0, 0.0, -1.0), half_size_m=(size, size), intensity_cd=cd,
                                flux_lm=flux,
                                beam_n=beam_n if TYPES[lt]["beam"] == "cosn" else 1.0,
                                waveform=wave, channel=channel if role == "tag" else None,
                                profile=profile))
    modulated = [e for e in emitters if e.modulated] + foreign
    if len(modulated) > config.max_emitters:
        raise ParameterError("generator.max_emitters", config.max_emitters,
                             f"at least {len(modulated)} (room {index} has that many modulated lights)")
    values = sorted(plan.values())
    channel_hz = {}
    for k, f in plan.items():
        others = [abs(f - g) for g in values if g != f]
        half = min(others) / 2 if others else max(spacing, 0.05 * f)
        channel_hz[k] = (f - half, f + half)
    surfaces = _draw_surfaces(config, index, length, width, ceiling, spots, openings, foreign)
    return Room(index=index, name=f"room{index:04d}", kind=kind, length_m=float(length),
                width_m=float(width), ceiling_m=float(ceiling),
                wall_reflectance=_draw(t, "wall_reflectance", rng),
                ceiling_reflectance=_draw(t, "ceiling_reflectance", rng), floor=floor,
                boxes=tuple(boxes), openings=tuple(openings),
                emitters=tuple(emitters) + tuple(foreign), camera=camera_name, width_px=width_px,
                plan_hz=plan, plan_safe=bool(safe), plan_conflicts=conflicts, channel_hz=channel_hz,
                seed=int(rng.integers(0, 2**31 - 1)), surfaces=surfaces)


def _wall_rect(wall: str, centre, half_w: float, half_h: float) -> tuple:
    """``(wall, low, high, bottom, top)`` of a rectangle on a wall (along it and up)."""
    along = centre[0] if wall[0] == "y" else centre[1]
    return wall, along - half_w, along + half_w, centre[2] - half_h, centre[2] + half_h


def _draw_surfaces(config: PopulationConfig, index: int, length: float, width: float,
                   ceiling: float, spots, openings, foreign) -> tuple:
    """The room's textured bright surfaces, from ``default_rng([seed, index, 2])`` (their own
    stream: the rest of the room's draws do not depend on them). Wall surfaces (signs, lit
    posters) hang 2 cm off a wall, their bottom 0.8 m up or higher, clear of its openings and
    wall lights; ceiling ones (lightboxes) 2 cm below it, away from the luminaires."""
    from vlcsim.textures import min_period_m

    table = config.surfaces
    rng = np.random.default_rng([config.seed, index, 2])
    taken = [_wall_rect(o.wall, o.centre_m, *o.half_size_m) for o in openings]
    for e in foreign:
        if FOREIGN[e.type][0] == "wall":
            wall = "x0" if e.normal[0] > 0.5 else "x1" if e.normal[0] < -0.5 else \
                "y0" if e.normal[1] > 0.5 else "y1"
            taken.append(_wall_rect(wall, e.centre_m, e.half_size_m[0], e.half_size_m[1]))
    out = []
    for i in range(_draw(table, "count", rng, 0)):
        texture, mount = table["texture"].draw(rng), table["mount"].draw(rng)
        w, h = _draw(table, "width_m", rng), _draw(table, "height_m", rng)
        radiance, dark = _draw(table, "radiance", rng), _draw(table, "dark", rng)
        period = _draw(table, "period_m", rng)
        angle = _draw(table, "angle_deg", rng) + _draw(table, "angle_jitter_deg", rng, 0.0)
        rgb = rng.uniform(0.6, 1.0, 3)
        seed = int(rng.integers(0, 2**31 - 1))
        ez = np.array([0.0, 0.0, 1.0])
        if mount == "ceiling":
            hw, hh = min(w, length - 1.0) / 2, min(h, width - 1.0) / 2
            for _ in range(50):
                centre = (float(rng.uniform(hw + 0.1, max(length - hw - 0.1, hw + 0.1))),
                          float(rng.uniform(hh + 0.1, max(width - hh - 0.1, hh + 0.1))),
                          ceiling - 0.02)
                if all(math.hypot(centre[0] - x, centre[1] - y) > math.hypot(hw, hh) + 0.3
                       for x, y, _ in spots):
                    break
            wall, u, v, n = None, (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0)
        else:
            hh = min(h, ceiling - 1.2) / 2
            for _ in range(50):
                z = float(rng.uniform(0.8 + hh, max(ceiling - 0.1 - hh, 0.8 + hh)))
                wall = str(rng.choice(["x0", "x1", "y0", "y1"]))
                along = length if wall[0] == "y" else width
                hw = min(w, along - 0.4) / 2
                wall, centre, n = _wall_point_on(rng, wall, length, width, z, hw)
                rect = _wall_rect(wall, centre, hw, hh)
                if not any(r[0] == rect[0] and r[1] < rect[2] and rect[1] < r[2]
                           and r[3] < rect[4] and rect[3] < r[4] for r in taken):
                    break
            taken.append(rect)
            centre = tuple(float(c + 0.01 * k) for c, k in zip(centre, n, strict=True))
            u = tuple(float(c) for c in np.cross(ez, n))
            v = (0.0, 0.0, 1.0)
        out.append(Surface(surface_id=f"S{i}", texture=texture, mount=mount, wall=wall,
                           centre_m=tuple(float(c) for c in centre), u=tuple(u), v=tuple(v),
                           normal=tuple(float(c) for c in n), half_size_m=(float(hw), float(hh)),
                           radiance=float(radiance), dark=float(dark),
                           period_m=float(max(period, min_period_m(2 * hw, 2 * hh))),
                           angle_deg=float(angle), rgb=tuple(float(c) for c in rgb / rgb.mean()),
                           seed=seed))
    return tuple(out)


def look_up_pose(position_m, *, tilt_deg: float, azimuth_deg: float, yaw_deg: float,
                 roll_deg: float = 0.0) -> np.ndarray:
    """world_from_camera (4×4, OpenCV axes) of a phone whose back camera looks up, its optical
    axis tilted ``tilt_deg`` from the zenith towards ``azimuth_deg``, the image's x axis turned
    ``yaw_deg`` about the axis and then ``roll_deg`` more."""
    t, a = math.radians(tilt_deg), math.radians(azimuth_deg)
    z = np.array([math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), math.cos(t)])
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x0 = np.cross(ref, z)
    x0 /= np.linalg.norm(x0)
    y0 = np.cross(z, x0)
    psi = math.radians(yaw_deg + roll_deg)
    x = math.cos(psi) * x0 + math.sin(psi) * y0
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, y, z, position_m
    return pose


def upright_pose(position_m, *, tilt_deg: float, azimuth_deg: float, roll_deg: float = 0.0,
                 portrait: bool = False) -> np.ndarray:
    """world_from_camera (4×4, OpenCV axes) of a phone held upright, as for a photo: its optical
    axis ``tilt_deg`` from the zenith (90: level) towards ``azimuth_deg``, the sensor's rows level
    (landscape: the readout runs down the world) or, ``portrait``, turned so that the saved image
    (the sensor's turned 90° clockwise) is upright (the readout runs level); then ``roll_deg``
    about the axis."""
    t, a = math.radians(tilt_deg), math.radians(azimuth_deg)
    z = np.array([math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), math.cos(t)])
    x0 = np.cross(z, [0.0, 0.0, 1.0])
    x0 /= np.linalg.norm(x0)
    y0 = np.cross(z, x0)
    if portrait:
        x0, y0 = y0, -x0
    psi = math.radians(roll_deg)
    x = math.cos(psi) * x0 + math.sin(psi) * y0
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, np.cross(z, x), z, position_m
    return pose


def _across_azimuth(room: Room, p, rng) -> float:
    """Azimuth (deg) from ``p`` towards a point drawn uniformly along the walls, at least
    min(2 m, half the room's smaller side) away (a view across the room, not into the wall
    beside it)."""
    L, W = room.length_m, room.width_m
    near = min(2.0, 0.5 * min(L, W))
    for _ in range(20):
        s = float(rng.uniform(0, 2 * (L + W)))
        q = (s, 0.0) if s < L else (L, s - L) if s < L + W else \
            (L - (s - L - W), W) if s < 2 * L + W else (0.0, W - (s - 2 * L - W))
        if math.hypot(q[0] - p[0], q[1] - p[1]) >= near:
            break
    return math.degrees(math.atan2(q[1] - p[1], q[0] - p[0]))


def draw_views(config: PopulationConfig, room: Room) -> list[View]:
    """The room's views and their images, from ``default_rng([seed, room, 1])``."""
    rng = np.random.default_rng([config.seed, room.index, 1])
    cam = config.camera
    camera = room.camera_preset()
    tags = np.array([e.centre_m for e in room.emitters if e.role == "tag"]).reshape(-1, 3)
    views = []
    for v in range(config.views_per_room):
        mode = _draw(cam, "aim", rng, "up")
        aim = mode == "tags" and len(tags) > 0
        for _ in range(50):      # a position inside the room, outside every box
            if aim:
                r, phi = _draw(cam, "aim_offset_m", rng), float(rng.uniform(0, 2 * np.pi))
                p = (float(tags[:, 0].mean() + r * np.cos(phi)),
                     float(tags[:, 1].mean() + r * np.sin(phi)))
            else:
                p = (float(rng.uniform(MARGIN_M, room.length_m - MARGIN_M)),
                     float(rng.uniform(MARGIN_M, room.width_m - MARGIN_M)))
            inside = MARGIN_M <= p[0] <= room.length_m - MARGIN_M and \
                MARGIN_M <= p[1] <= room.width_m - MARGIN_M
            if inside and not any(abs(p[0] - b.centre_m[0]) < b.half_size_m[0] + MARGIN_M and
                                  abs(p[1] - b.centre_m[1]) < b.half_size_m[1] + MARGIN_M
                                  for b in room.boxes):
                break
        height = min(_draw(cam, "height_m", rng), room.ceiling_m - 0.5)
        if aim:   # the optical axis at the tags' centroid, off by up to aim_jitter_deg
            d = tags.mean(axis=0) - np.array([p[0], p[1], height])
            tilt = math.degrees(math.atan2(math.hypot(d[0], d[1]), d[2]))
            azimuth = math.degrees(math.atan2(d[1], d[0]))
            jitter, towards = _draw(cam, "aim_jitter_deg", rng, 0.0), float(rng.uniform(0, 360))
            tilt = min(abs(tilt + jitter * math.cos(math.radians(towards))), 89.0)
            azimuth += jitter * math.sin(math.radians(towards))
        elif mode == "across":   # held upright towards a point on the walls
            tilt, azimuth = _draw(cam, "across_tilt_deg", rng), _across_azimuth(room, p, rng)
        else:
            tilt, azimuth = _draw(cam, "tilt_deg", rng), float(rng.uniform(0, 360))
        if mode == "across":
            roll = _draw(cam, "roll_deg", rng, 0.0)
            portrait = float(rng.random()) < _draw(cam, "portrait", rng, 0.0)
            pose = upright_pose((p[0], p[1], height), tilt_deg=tilt, azimuth_deg=azimuth,
                                roll_deg=roll, portrait=portrait)
        else:
            pose = look_up_pose((p[0], p[1], height), tilt_deg=tilt, azimuth_deg=azimuth,
                                yaw_deg=float(rng.uniform(0, 360)),
                                roll_deg=_draw(cam, "roll_deg", rng))
            portrait = float(rng.random()) < _draw(cam, "portrait", rng, 0.0)
        images = []
        for _ in range(config.images_per_view):
            auto = float(rng.random()) < _draw(cam, "auto_exposure", rng, 0.0)
            exposure = _draw(cam, "exposure_s", rng)
            iso = float(np.clip(_draw(cam, "iso", rng), camera.base_iso, camera.max_iso))
            png = float(rng.random()) < _draw(cam, "png_share", rng, 0.0)
            quality = _draw(cam, "jpeg_quality", rng)
            images.append(Image(
                exposure_s=None if auto else float(exposure), iso=iso,
                t0_s=float(rng.uniform(0, 0.05)),
                phases_rad={e.led_id: float(rng.uniform(0, 2 * np.pi)) for e in room.emitters
                            if e.modulated},
                jitter_seeds={e.led_id: int(rng.integers(0, 2**31 - 1)) for e in room.emitters
                              if e.role == "tag"},
                seed=int(rng.integers(0, 2**31 - 1)), isp=cam["isp"].draw(rng),
                jpeg_quality=None if png else int(quality)))
        velocity, spin = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        if float(rng.random()) < _draw(cam, "motion_share", rng, 0.0):
            heading = float(rng.uniform(0, 2 * np.pi))
            speed = _draw(cam, "speed_m_per_s", rng)
            velocity = (speed * math.cos(heading), speed * math.sin(heading), 0.0)
            axis = rng.normal(size=3)
            spin = tuple(float(c) for c in axis / np.linalg.norm(axis) * _draw(cam, "spin_deg_per_s", rng))
        views.append(View(room=room.index, index=v, world_from_camera=tuple(map(tuple, pose)),
                          portrait=bool(portrait), tilt_deg=float(tilt), images=tuple(images),
                          render_seed=int(rng.integers(0, 2**31 - 1)),
                          velocity_m_per_s=tuple(float(c) for c in velocity), spin_deg_per_s=spin,
                          aim="tags" if aim else "across" if mode == "across" else "up"))
    return views


# --- building the Mitsuba scene -------------------------------------------------------------

def _transform(matrix: np.ndarray):
    from vlcsim.variant import mitsuba

    return mitsuba().ScalarTransform4f(np.asarray(matrix, dtype=np.float64).tolist())


def _frame(centre, normal, half) -> np.ndarray:
    """to_world of a unit rectangle/disc (normal +z) at ``centre`` facing ``normal``."""
    n = np.asarray(normal, np.float64)
    n /= np.linalg.norm(n)
    ref = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(ref, n)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = u * half[0], v * half[1], n, centre
    return m


def _quad(name: str, to_world: np.ndarray, *, emitter: dict, bsdf: dict) -> dict:
    """An emitting rectangle as a two-triangle PLY mesh: the unit square [−1, 1]² (normal +z)
    through ``to_world``, texture coordinates as the ``rectangle`` plugin's, faces wound so
    that the normal is ``to_world``'s z axis. The file (a few hundred bytes, named by its
    content) goes to a folder of this process's.

    Why not the ``rectangle`` plugin: Mitsuba 3.9's emitter sampling compiles an analytic
    rectangle's transform into the kernel as literals, so every room with windows, doorways or
    panels elsewhere compiled a kernel of its own (~130 ms, measured); a mesh's vertices are
    data, and rooms of the same structure share one kernel."""
    import hashlib

    local = np.array([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)])
    verts = (np.c_[local, np.zeros(4), np.ones(4)] @ np.asarray(to_world, np.float64).T)[:, :3]
    faces = [(0, 1, 2), (0, 2, 3)]
    if np.dot(np.cross(verts[1] - verts[0], verts[2] - verts[0]), to_world[:3, 2]) < 0:
        faces = [f[::-1] for f in faces]
    uv = [(0, 0), (1, 0), (1, 1), (0, 1)]
    text = ("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
            "property float z\nproperty float u\nproperty float v\nelement face 2\n"
            "property list uchar int vertex_indices\nend_header\n"
            + "".join(f"{x:.9g} {y:.9g} {z:.9g} {a} {b}\n"
                      for (x, y, z), (a, b) in zip(verts, uv, strict=True))
            + "".join(f"3 {i} {j} {k}\n" for i, j, k in faces))
    path = _mesh_folder() / f"{hashlib.sha256(text.encode()).hexdigest()[:24]}.ply"
    if not path.exists():
        from vlcsim.io import atomic_path

        with atomic_path(path) as tmp:
            tmp.write_text(text)
    return {"type": "ply", "filename": str(path), "face_normals": True, "bsdf": bsdf,
            "emitter": emitter}


@functools.cache
def _mesh_folder():
    """A temporary folder of this process for the rooms' PLY quads (removed at exit)."""
    import atexit
    import shutil
    import tempfile
    from pathlib import Path

    folder = Path(tempfile.mkdtemp(prefix="vlcsim-quads-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return folder


def _rectangle(name: str, to_world: np.ndarray, rectangles: str, *, emitter: dict, bsdf: dict) -> dict:
    """An emitting rectangle: a two-triangle mesh (:func:`_quad`) or the analytic plugin."""
    if rectangles == "mesh":
        return _quad(name, to_world, emitter=emitter, bsdf=bsdf)
    return {"type": "rectangle", "to_world": _transform(to_world), "bsdf": bsdf, "emitter": emitter}


def _axes(centre, u, v, n) -> np.ndarray:
    """to_world with the unit shape's x, y, z axes mapped to ``u``, ``v``, ``n`` at ``centre``."""
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = u, v, n, centre
    return m


def _diffuse(value) -> dict:
    return {"type": "diffuse", "reflectance": {"type": "rgb", "value": _rgb(value)}}


def _rgb(value) -> list:
    return [float(v) for v in np.broadcast_to(np.asarray(value, np.float64), (3,))]


def _floor_bsdf(floor: dict) -> dict:
    if floor["kind"] == "glossy":
        return {"type": "roughplastic", "distribution": "ggx", "alpha": floor["roughness"],
                "diffuse_reflectance": {"type": "rgb", "value": _rgb(floor["reflectance"])}}
    if floor["kind"] == "checker":
        r = floor["reflectance"]
        return {"type": "diffuse", "reflectance": {
            "type": "checkerboard", "color0": {"type": "rgb", "value": _rgb(r)},
            "color1": {"type": "rgb", "value": _rgb(r * 0.4)},
            "to_uv": _transform(np.diag([floor["tiles"], floor["tiles"], 1.0, 1.0]))}}
    return _diffuse(floor["reflectance"])


def _style(e: Emitter) -> dict:
    """The emitter's luminaire style: its type's (:data:`TYPES`), with its own profile where
    drawn."""
    style = dict(TYPES[e.type])
    if e.profile is not None:
        style.update(zip(("edge", "skirt_level", "skirt_length"), e.profile, strict=True))
    return style


def led_texture(e: Emitter) -> dict:
    """The ``vlc_led`` texture dict of a modulated emitter (its declared waveform: phase 0)."""
    tex = {"type": "vlc_led", "led_id": e.led_id}
    for k, v in e.waveform.items():
        tex["waveform" if k == "kind" else k] = v
    if e.role == "foreign":
        tex["radiance"] = {"type": "rgb", "value": [float(e.radiance)] * 3}
        return tex
    style = _style(e)
    level = {"flux_lm": float(e.flux_lm)} if e.flux_lm is not None else \
        {"intensity_cd": float(e.intensity_cd)}
    tex |= {"radiance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}, **level,
            "beam": style["beam"], "luminaire_shape": style["shape"]}
    if style["beam"] == "cosn":
        tex["beam_n"] = float(e.beam_n)
    if style["skirt_level"] > 0:
        tex |= {"edge": style["edge"], "skirt_level": style["skirt_level"],
                "skirt_length": style["skirt_length"]}
    return tex


def emitter_shape(e: Emitter, camera_position_m) -> tuple[str, np.ndarray]:
    """Mitsuba shape type and to_world of an emitter (a dome's disc faces the camera; a glowing
    diffuser's shape is larger than its core by 1/edge)."""
    if e.role == "foreign":
        return FOREIGN[e.type][1], _frame(e.centre_m, e.normal, e.half_size_m)
    style = _style(e)
    grow = 1.0 / style["edge"] if style["skirt_level"] > 0 else 1.0
    half = (e.half_size_m[0] * grow, e.half_size_m[1] * grow)
    if style["shape"] == "sphere":
        towards = np.asarray(camera_position_m, np.float64) - np.asarray(e.centre_m)
        return "disk", _frame(e.centre_m, towards, half)
    return style["shape"], _frame(e.centre_m, e.normal, half)


@functools.cache
def _luminance_per_radiance() -> float:
    """cd/m² per W·sr⁻¹·m⁻² of mean raw channel of the default LED and camera (colour-science
    integrals, computed once)."""
    from vlcsim.luminaire import luminance_per_channel_radiance
    from vlcsim.spectral import DEFAULT_CAMERA, DEFAULT_LED

    return luminance_per_channel_radiance(DEFAULT_LED, DEFAULT_CAMERA)


def plain_radiance(e: Emitter) -> float:
    """Core radiance (W·sr⁻¹·m⁻², mean raw channel) of a constant luminaire of ``intensity_cd``
    (its luminaire's photometry, as the scene loader sets a tag's)."""
    from vlcsim.luminaire import from_properties

    tex = led_texture(e)
    lum = from_properties({k: v for k, v in tex.items() if k in (
        "beam", "beam_n", "edge", "skirt_level", "skirt_length", "luminaire_shape", "intensity_cd",
        "flux_lm")})
    shape, m = emitter_shape(e, (0.0, 0.0, 0.0))
    a, b = np.linalg.norm(m[:3, 0]), np.linalg.norm(m[:3, 1])
    area = math.pi * a * b if shape == "disk" else 4 * a * b
    return lum.luminance_cd_m2(area) / _luminance_per_radiance()


def surface_frame(sf: Surface) -> np.ndarray:
    """to_world of a surface's unit rectangle: local x along ``u``, y along ``v`` (its pattern's
    columns and rows), z its normal."""
    return _axes(sf.centre_m, np.asarray(sf.u) * sf.half_size_m[0],
                 np.asarray(sf.v) * sf.half_size_m[1], np.asarray(sf.normal))


def surface_radiance(sf: Surface) -> np.ndarray:
    """The surface's radiance texels (N × N × 3, W·sr⁻¹·m⁻²): its pattern times its level and
    colour."""
    from vlcsim.textures import surface_pattern

    pattern = surface_pattern(sf.texture, width_m=2 * sf.half_size_m[0],
                              height_m=2 * sf.half_size_m[1], period_m=sf.period_m,
                              angle_deg=sf.angle_deg, dark=sf.dark, seed=sf.seed)
    return (pattern[..., None] * sf.radiance * np.asarray(sf.rgb)).astype(np.float32)


def surface_texture(sf: Surface) -> dict:
    """The ``bitmap`` texture dict of a surface's radiance (linear, bilinear, clamped)."""
    from vlcsim.variant import mitsuba

    return {"type": "bitmap", "bitmap": mitsuba().Bitmap(surface_radiance(sf)), "raw": True,
            "filter_type": "bilinear", "wrap_mode": "clamp"}


def scene_dict(room: Room, view: View, camera: CameraPreset, *, spp: int, max_depth: int,
               rectangles: str = "mesh") -> dict:
    """The Mitsuba scene dict of ``room`` seen from ``view`` by ``camera`` (its image size).

    ``rectangles``: rectangle emitters as two-triangle meshes (``"mesh"``: rooms of the same
    structure share their kernels, renders ~25% slower where most emitters are rectangles) or
    Mitsuba's analytic ``rectangle`` (``"analytic"``: one kernel compiled per room, ~130 ms)."""
    pose = np.asarray(view.world_from_camera, np.float64)
    d = {"type": "scene",
         "integrator": {"type": "path", "max_depth": int(max_depth)},
         "sensor": {"type": "vlc_rolling_shutter", "fx": camera.fx_px, "fy": camera.fy_px,
                    "cx": camera.cx_px, "cy": camera.cy_px, "to_world": _transform(pose @ FLIP),
                    "sampler": {"type": "independent", "sample_count": int(spp)},
                    "film": {"type": "hdrfilm", "width": camera.width, "height": camera.height,
                             "rfilter": {"type": "box"}, "pixel_format": "rgb",
                             "component_format": "float32"}}}
    L, W, H = room.length_m, room.width_m, room.ceiling_m
    ex, ey, ez = np.eye(3)
    walls = {"floor": ((L / 2, W / 2, 0.0), ex * L / 2, ey * W / 2, ez),
             "ceiling": ((L / 2, W / 2, H), ex * L / 2, ey * W / 2, -ez),
             "wall_x0": ((0.0, W / 2, H / 2), ey * W / 2, ez * H / 2, ex),
             "wall_x1": ((L, W / 2, H / 2), ey * W / 2, ez * H / 2, -ex),
             "wall_y0": ((L / 2, 0.0, H / 2), ex * L / 2, ez * H / 2, ey),
             "wall_y1": ((L / 2, W, H / 2), ex * L / 2, ez * H / 2, -ey)}
    for name, (c, u, v, n) in walls.items():
        bsdf = _floor_bsdf(room.floor) if name == "floor" else _diffuse(
            room.ceiling_reflectance if name == "ceiling" else room.wall_reflectance)
        d[name] = {"type": "rectangle", "to_world": _transform(_axes(c, u, v, n)), "bsdf": bsdf}
    for i, b in enumerate(room.boxes):
        m = np.diag([*b.half_size_m, 1.0])
        m[:3, 3] = b.centre_m
        d[f"box{i}"] = {"type": "cube", "to_world": _transform(m), "bsdf": _diffuse(b.reflectance)}
    for i, o in enumerate(room.openings):
        n = {"x0": ex, "x1": -ex, "y0": ey, "y1": -ey}[o.wall]
        along = ey if o.wall[0] == "x" else ex
        m = _axes(o.centre_m, along * o.half_size_m[0], ez * o.half_size_m[1], n)
        d[f"opening{i}"] = _rectangle(f"opening{i}", m, rectangles, bsdf=_diffuse(0.0), emitter={
            "type": "area", "radiance": {"type": "rgb", "value": list(o.radiance_rgb)}})
    for sf in room.surfaces:
        d[f"surface_{sf.surface_id}"] = _rectangle(
            f"surface_{sf.surface_id}", surface_frame(sf), rectangles, bsdf=_diffuse(0.0),
            emitter={"type": "area", "radiance": surface_texture(sf)})
    position = pose[:3, 3]
    for e in room.emitters:
        shape, m = emitter_shape(e, position)
        radiance = led_texture(e) if e.modulated else {"type": "rgb", "value": [plain_radiance(e)] * 3}
        emitter = {"type": "area", "radiance": radiance}
        d[f"led_{e.led_id}"] = _rectangle(f"led_{e.led_id}", m, rectangles, bsdf=_diffuse(0.8),
                                          emitter=emitter) if shape == "rectangle" else \
            {"type": shape, "to_world": _transform(m), "bsdf": _diffuse(0.8), "emitter": emitter}
    return d


# --- foreign objects in view (labels; geometry only, no render) --------------------------------

#: Closest distance (m) in front of the camera an outline is kept to (the near plane).
NEAR_M = 1e-3
DISC_SIDES = 24


def _outline(centre, u, v, half, disc: bool) -> np.ndarray:
    """Outline (k × 3, world) of a rectangle or an ellipse spanned by unit ``u``, ``v``."""
    if disc:
        a = 2 * np.pi * np.arange(DISC_SIDES) / DISC_SIDES
        local = np.c_[np.cos(a), np.sin(a)]
    else:
        local = np.array([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)])
    return (np.asarray(centre, np.float64) + local[:, :1] * half[0] * np.asarray(u)
            + local[:, 1:] * half[1] * np.asarray(v))


def room_objects(room: Room) -> list[dict]:
    """The room's bright non-tag objects: foreign lights (class ``light``), openings
    (``opening``: windows and lit doorways) and textured surfaces (``surface``), each with its
    id, kind, centre, in-plane axes ``u``/``v`` (unit), half-sizes and outline (world, m)."""
    out = []
    for e in room.emitters:
        if e.role != "foreign":
            continue
        m = _frame(e.centre_m, e.normal, e.half_size_m)
        u, v = m[:3, 0] / e.half_size_m[0], m[:3, 1] / e.half_size_m[1]
        out.append({"object_id": e.led_id, "class": "light", "kind": e.type, "centre_m": e.centre_m,
                    "u": u, "v": v, "half_size_m": e.half_size_m,
                    "outline": _outline(e.centre_m, u, v, e.half_size_m, FOREIGN[e.type][1] == "disk")})
    ez = np.array([0.0, 0.0, 1.0])
    for i, o in enumerate(room.openings):
        u = np.array([0.0, 1.0, 0.0]) if o.wall[0] == "x" else np.array([1.0, 0.0, 0.0])
        out.append({"object_id": f"O{i}", "class": "opening", "kind": o.kind, "centre_m": o.centre_m,
                    "u": u, "v": ez, "half_size_m": o.half_size_m,
                    "outline": _outline(o.centre_m, u, ez, o.half_size_m, False)})
    for sf in room.surfaces:
        out.append({"object_id": sf.surface_id, "class": "surface", "kind": sf.texture,
                    "centre_m": sf.centre_m, "u": np.asarray(sf.u), "v": np.asarray(sf.v),
                    "half_size_m": sf.half_size_m, "surface": sf,
                    "outline": _outline(sf.centre_m, sf.u, sf.v, sf.half_size_m, False)})
    return out


def _clip(poly: np.ndarray, inside, cross) -> np.ndarray:
    """Sutherland–Hodgman: ``poly`` (k × d) cut to where ``inside(p)`` holds; ``cross(a, b)``
    is the point where edge a→b leaves or enters."""
    out = []
    for k in range(len(poly)):
        a, b = poly[k - 1], poly[k]
        if inside(b):
            if not inside(a):
                out.append(cross(a, b))
            out.append(b)
        elif inside(a):
            out.append(cross(a, b))
    return np.array(out).reshape(-1, poly.shape[1])


def _hidden_by_box(room: Room, origin, target) -> bool:
    """Whether a box cuts the segment origin → target (slab test), short of the target."""
    o, d = np.asarray(origin, np.float64), np.asarray(target, np.float64) - origin
    for b in room.boxes:
        c, h = np.asarray(b.centre_m), np.asarray(b.half_size_m)
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (c - h - o) / d, (c + h - o) / d
        lo = np.where(d == 0, np.where(np.abs(o - c) <= h, -np.inf, np.inf), np.minimum(t1, t2))
        hi = np.where(d == 0, np.where(np.abs(o - c) <= h, np.inf, -np.inf), np.maximum(t1, t2))
        near, far = float(np.max(lo)), float(np.min(hi))
        if near <= far and far > 1e-9 and near < 1 - 1e-6:
            return True
    return False


def objects_in_view(room: Room, world_from_camera, camera: CameraPreset) -> list[dict]:
    """The room's bright non-tag objects (:func:`room_objects`) a pinhole ``camera`` at
    ``world_from_camera`` (OpenCV axes) has in its frame, in the sensor's frame: those whose
    outline, cut at the near plane, reaches into the frame. Each has ``centre_px`` (the projected
    centre; None behind the camera), ``bbox_px`` ``[x0, y0, x1, y1)`` and ``area_px`` of the
    outline's part in the frame, ``distance_m``, ``hidden`` (a box cuts the line of sight to its
    centre) and ``in_view``: its centre in front of the camera, inside the frame and not hidden.
    A surface adds its pattern and ``waves``: each fundamental wave vector of its pattern
    (:func:`vlcsim.textures.pattern_waves`) mapped to the image at its centre (the projection's
    Jacobian), as cycles per pixel along the readout (``readout_cycles_per_px`` ≥ 0: down the
    sensor's rows) and along a row (``row_cycles_per_px``), and the line it puts in a row profile,
    ``hz`` = readout cycles per row, folded to the row Nyquist, / τ_row (the fundamental; a
    square pattern's odd harmonics lie at 3, 5, … times it). Occlusion is tested for boxes only
    (the walls of the box room hide nothing on them)."""
    from vlcsim.textures import pattern_waves

    pose = np.asarray(world_from_camera, np.float64)
    cam_from_world = np.linalg.inv(pose)
    r, t = cam_from_world[:3, :3], cam_from_world[:3, 3]
    fx, fy, cx, cy = camera.fx_px, camera.fy_px, camera.cx_px, camera.cy_px
    w, h = camera.width, camera.height
    frame = [(0, -0.5, 1), (0, w - 0.5, -1), (1, -0.5, 1), (1, h - 0.5, -1)]
    out = []
    for obj in room_objects(room):
        p = obj["outline"] @ r.T + t
        p = _clip(p, lambda q: q[2] >= NEAR_M,
                  lambda a, b: a + (NEAR_M - a[2]) / (b[2] - a[2]) * (b - a))
        uv = np.c_[fx * p[:, 0] / p[:, 2] + cx, fy * p[:, 1] / p[:, 2] + cy] if len(p) else p[:, :2]
        for axis, edge, sign in frame:
            if len(uv):
                uv = _clip(uv, lambda q, a=axis, e=edge, s=sign: s * (q[a] - e) >= 0,
                           lambda a_, b_, a=axis, e=edge: a_ + (e - a_[a]) / (b_[a] - a_[a]) * (b_ - a_))
        c = r @ np.asarray(obj["centre_m"], np.float64) + t
        front = bool(c[2] > NEAR_M)
        centre = [float(fx * c[0] / c[2] + cx), float(fy * c[1] / c[2] + cy)] if front else None
        inside = front and -0.5 <= centre[0] < w - 0.5 and -0.5 <= centre[1] < h - 0.5
        if len(uv) < 3 and not inside:
            continue
        hidden = _hidden_by_box(room, pose[:3, 3], obj["centre_m"])
        area = 0.5 * abs(float(np.dot(uv[:, 0], np.roll(uv[:, 1], -1))
                               - np.dot(uv[:, 1], np.roll(uv[:, 0], -1)))) if len(uv) >= 3 else 0.0
        # the pixels the outline's part in the frame reaches (a pixel's centre at integers)
        bbox = [int(np.floor(uv[:, 0].min() + 0.5)), int(np.floor(uv[:, 1].min() + 0.5)),
                min(int(np.floor(uv[:, 0].max() + 0.5)) + 1, w),
                min(int(np.floor(uv[:, 1].max() + 0.5)) + 1, h)] if len(uv) >= 3 else None
        rec = {"object_id": obj["object_id"], "class": obj["class"], "kind": obj["kind"],
               "centre_m": [float(v) for v in obj["centre_m"]],
               "distance_m": float(np.linalg.norm(np.asarray(obj["centre_m"]) - pose[:3, 3])),
               "centre_px": centre, "bbox_px": bbox, "area_px": area, "hidden": hidden,
               "in_view": bool(inside and not hidden)}
        sf = obj.get("surface")
        if sf is not None:
            rec |= {"period_m": sf.period_m, "angle_deg": sf.angle_deg, "radiance": sf.radiance,
                    "dark": sf.dark, "waves": []}
            if front:   # the Jacobian d(x, y)/d(s, t) of the projection at the centre
                jac = np.empty((2, 2))
                for k, axis in enumerate((obj["u"], obj["v"])):
                    dp = r @ np.asarray(axis, np.float64)
                    jac[0, k] = fx * (dp[0] * c[2] - c[0] * dp[2]) / c[2] ** 2
                    jac[1, k] = fy * (dp[1] * c[2] - c[1] * dp[2]) / c[2] ** 2
                inv_t = np.linalg.inv(jac).T if abs(np.linalg.det(jac)) > 1e-12 else None
                for wave in pattern_waves(sf.texture, period_m=sf.period_m, angle_deg=sf.angle_deg):
                    if inv_t is None:
                        continue
                    k_row, k_readout = inv_t @ wave
                    if k_readout < 0:   # k and −k are the same wave: readout component ≥ 0
                        k_row, k_readout = -k_row, -k_readout
                    folded = abs(k_readout - round(k_readout))
                    rec["waves"].append({"readout_cycles_per_px": float(k_readout),
                                         "row_cycles_per_px": float(k_row),
                                         "hz": float(folded / camera.row_time_s)})
        out.append(rec)
    return out


def led_infos(room: Room) -> list:
    """The room's modulated emitters as :class:`vlcsim.scene.LedInfo` (ids, waveforms,
    luminaires; geometry comes from the loaded scene)."""
    from vlcsim.luminaire import KEYS, from_properties
    from vlcsim.plugins.textures.vlc_led import waveform_spec_from_properties
    from vlcsim.scene import LedInfo
    from vlcsim.waveforms import waveform_from_dict

    out = []
    for e in room.emitters:
        if not e.modulated:
            continue
        tex = {k: v for k, v in led_texture(e).items() if k not in ("type", "led_id", "radiance")}
        lum = from_properties({k: v for k, v in tex.items() if k in KEYS})
        spec = waveform_spec_from_properties({k: v for k, v in tex.items() if k not in KEYS})
        out.append(LedInfo(led_id=e.led_id, shape_id=f"led_{e.led_id}",
                           waveform=waveform_from_dict(spec), luminaire=lum))
    return out


def load_room(room: Room, view: View, *, spp: int, max_depth: int, rectangles: str = "mesh"):
    """The :class:`vlcsim.scene.Scene` of a room from one view (``mi.load_dict``)."""
    from vlcsim.scene import load_scene_dict

    camera = room.camera_preset()
    return load_scene_dict(scene_dict(room, view, camera, spp=spp, max_depth=max_depth,
                                      rectangles=rectangles),
                           name=room.name, leds=led_infos(room), camera=camera, spp=spp,
                           max_depth=max_depth, motion_blur=view.moving)
