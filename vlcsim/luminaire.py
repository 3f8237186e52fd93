"""LED luminaires, photometric: beam pattern, diffuser radiance profile, colour and level.

A luminaire is the emissive shape of an LED (``disk``: a disc; ``rectangle``: a square or
rectangular panel) whose radiance, at modulation m = 1, is

    L(x, θ) = L₀ · p(x) · b(cos θ)       (W·sr⁻¹·m⁻² per camera channel)

with ``x`` the point on the shape in its local coordinates (the unit disc or square [−1, 1]²),
``θ`` the angle from the shape's normal, ``p`` the diffuser's **radiance profile** (1 in the
core) and ``b`` the **beam**'s radiance factor (``b(1) = 1``). The luminous intensity at θ is the
integral of radiance over the projected area::

    I(θ) = L₀ · b(cos θ) · cos θ · A_eff,      A_eff = ∫ p dA

so a beam is declared by its relative intensity ``I(θ)/I(0) = b(cos θ)·cos θ``:

* ``lambertian``: ``b = 1``, ``I = I₀·cos θ``;
* ``cosn``: ``I = I₀·cosⁿθ``, ``b = cos^(n−1) θ`` (n = 1 is Lambertian);
* ``dome``: a hemispherical diffuser of uniform radiance, whose projected area is
  ``πR²(1 + cos θ)/2``: ``I = I₀·(1 + cos θ)/2``, emitted by the flat disc under it;
* ``table``: measured relative intensities at angles (θ in degrees), e.g. from an IES LM-63 or
  EULUMDAT file (:func:`read_beam_file`, rotationally averaged over the C-planes).

A flat emitter cannot give intensity at 90°: ``b`` is held at its value at
``cos θ = MIN_COS`` (88.9°) beyond that.

The **flux** is ``Φ = L₀·A_eff·∫ b cos θ dω = L₀·A_eff·F`` with ``F = π`` (Lambertian: the
textbook ``Φ = π·L·A``), ``2π/(n+1)`` (cosⁿ), ``3π/2`` (dome), or the table's numerical integral.

A **dome** (``sphere``: a spherical or domed diffuser, as the Luxapose rig's LEDs, whose images
are round from every side) is imaged as its silhouette: a disc of the dome's radius facing the
viewer, whose radial coordinate is the apparent radius ``ρ = sin`` (angle between the surface
normal and the view direction). The scene orients a ``disk`` shape towards the camera (a
``lookat`` transform) and declares ``luminaire_shape="sphere"`` with the beam's world axis
``beam_axis`` (default straight down). θ is then the angle between the view direction and that
axis, the projected area ``A_eff`` is the same from every side, so ``I(θ) = L₀·b·A_eff`` and
``b = I(θ)/I(0)`` itself (:meth:`Beam.factor_table` with ``flat=False``); hot spots must be
centred (only ρ is defined).

**Radiance profile** (:class:`Profile`): the core (``r ≤ edge``, r the radius on a disc or the
Chebyshev distance ``max(|x|, |y|)`` on a panel, both as fractions of the shape's half-size) has
``p = 1`` plus optional Gaussian **hot spots**; the **glow skirt** beyond the physical edge is
``p = skirt_level · exp(−(r − edge)/skirt_length)`` (exponential) or
``skirt_level · exp(−½((r − edge)/skirt_length)²)`` (Gaussian), emitted by a shape larger than
the diffuser (``edge < 1``). The skirt reaches a fraction ``q`` of the core at
``r_q = edge + ℓ·ln(skirt_level/q)`` (exponential) or ``edge + ℓ·√(2·ln(skirt_level/q))``.

**Photometric units** (:class:`Luminaire`): the scene gives the on-axis luminous intensity
``intensity_cd`` (cd) or the flux ``flux_lm`` (lm) of the whole emitting shape, and the LED's
spectrum ``spd`` (a colour-science light source) with its raw-camera ``colour`` (channel ratios,
normalized to mean 1). The core luminance is ``L_v = I/A_eff`` (cd/m²) or ``Φ/(A_eff·F)``, and

    L₀ (mean raw channel) = L_v / κ,     κ = K_m·∫S(λ)V(λ)dλ / mean_c ∫S(λ)·(λ/λ_c)·s_c(λ)/max s_c dλ

with ``K_m`` = 683 lm/W and ``V(λ)`` the CIE 1924 photopic luminous efficiency (colour-science):
``κ`` is the luminance (cd/m²) of the LED whose raw-camera channels average 1 W·sr⁻¹·m⁻²
(:func:`luminance_per_channel_radiance`, the channels of :class:`vlcsim.spectral.SpectralCamera`).
An RGB render gives channel c the radiance ``colour_c·L₀``; a spectral render gives the LED its
SPD scaled so its channels average ``L₀``: both render the same luminance.

The formulas are written once (:func:`profile_value`, :func:`beam_factor`) over an array
namespace, so the ``vlc_led`` texture evaluates exactly what the tests check here in numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from vlcsim.errors import ParameterError, check_choice, check_non_negative, check_positive

BEAMS = ("lambertian", "cosn", "dome", "table")
SKIRTS = ("exponential", "gaussian")
SHAPES = ("disk", "rectangle", "sphere")
#: Beam radiance factors are held constant below this cos θ (a flat emitter at grazing angles).
MIN_COS = 0.02
#: Samples of the beam table uploaded to the texture (uniform in cos θ, linear interpolation).
TABLE_SIZE = 257
#: Texture properties that describe the luminaire (everything else is the waveform).
KEYS = frozenset({"beam", "beam_n", "beam_table", "beam_file", "edge", "skirt", "skirt_level",
                  "skirt_length", "hot_spots", "intensity_cd", "flux_lm", "spd",
                  "luminaire_shape", "beam_axis"})
#: Luminous efficacy constant K_m (lm/W).
K_M = 683.0

#: The array operations of :func:`profile_value` and :func:`beam_factor` in numpy (the texture
#: passes Dr.Jit's).
NUMPY = SimpleNamespace(exp=np.exp, sqrt=np.sqrt, maximum=np.maximum, minimum=np.minimum,
                        abs=np.abs, select=np.where, floor=np.floor, size=len,
                        index=lambda f: np.asarray(f).astype(np.int64),
                        gather=lambda table, i: np.asarray(table)[i])


@dataclass(frozen=True)
class Beam:
    """Angular pattern: ``kind`` in :data:`BEAMS`, ``n`` for cosⁿ, ``angles_deg``/``relative``
    (I(θ)/I(0), θ from the normal) for a table."""

    kind: str = "lambertian"
    n: float = 1.0
    angles_deg: tuple = ()
    relative: tuple = ()

    def __post_init__(self):
        check_choice("beam", self.kind, BEAMS)
        check_positive("beam_n", self.n)
        if self.kind == "table":
            a = np.asarray(self.angles_deg, np.float64)
            v = np.asarray(self.relative, np.float64)
            if a.ndim != 1 or a.size < 2 or a.shape != v.shape or a[0] != 0 or \
                    np.any(np.diff(a) <= 0) or a[-1] > 90 or np.any(v < 0) or v[0] <= 0 or \
                    not np.all(np.isfinite(v)):
                raise ParameterError("beam_table", f"angles {a.tolist()}, values {v.tolist()}",
                                     "pairs θ:I with θ increasing from 0 to ≤ 90 degrees and "
                                     "I ≥ 0, I(0) > 0")
            object.__setattr__(self, "angles_deg", tuple(a.tolist()))
            object.__setattr__(self, "relative", tuple((v / v[0]).tolist()))

    def intensity(self, theta_rad) -> np.ndarray:
        """Relative luminous intensity ``I(θ)/I(0)`` (0 beyond 90°)."""
        t = np.asarray(theta_rad, np.float64)
        c = np.cos(t)
        if self.kind == "table":
            out = np.interp(np.degrees(t), self.angles_deg, self.relative, right=0.0)
        elif self.kind == "dome":
            out = (1 + c) / 2
        else:
            out = np.clip(c, 0, None) ** (1.0 if self.kind == "lambertian" else self.n)
        return np.where(c >= 0, out, 0.0)

    def factor_table(self, size: int = TABLE_SIZE, *, flat: bool = True) -> np.ndarray:
        """``b(cos θ) = I(θ)/(I(0)·cos θ)`` on ``cos θ = i/(size − 1)``, held below MIN_COS, for a
        flat emitter; ``I(θ)/I(0)`` for a dome (``flat=False``: constant projected area)."""
        if not flat:
            return self.intensity(np.arccos(np.linspace(0, 1, size)))
        c = np.maximum(np.linspace(0, 1, size), MIN_COS)
        return self.intensity(np.arccos(c)) / c

    def flux_factor(self) -> float:
        """``F = ∫ I(θ)/I(0) dω`` over the hemisphere (sr): Φ = I(0)·F."""
        if self.kind == "lambertian":
            return math.pi
        if self.kind == "cosn":
            return 2 * math.pi / (self.n + 1)
        if self.kind == "dome":
            return 1.5 * math.pi
        t = np.radians(np.linspace(0, 90, 9001))
        return float(2 * math.pi * np.trapezoid(self.intensity(t) * np.sin(t), t))

    def to_dict(self) -> dict:
        d = {"kind": self.kind}
        if self.kind == "cosn":
            d["n"] = self.n
        if self.kind == "table":
            d.update(angles_deg=list(self.angles_deg), relative=list(self.relative))
        return d


def beam_factor(cos_theta, table, ops=NUMPY):
    """Linear interpolation of a :meth:`Beam.factor_table` at ``cos θ`` (clipped to [0, 1])."""
    n = ops.size(table)
    x = ops.minimum(ops.maximum(cos_theta, 0.0), 1.0) * (n - 1)
    f0 = ops.minimum(ops.floor(x), n - 2)
    w = x - f0
    i0 = ops.index(f0)
    return ops.gather(table, i0) * (1 - w) + ops.gather(table, i0 + 1) * w


@dataclass(frozen=True)
class Profile:
    """Diffuser radiance profile on the shape (lengths as fractions of its half-size)."""

    edge: float = 1.0
    skirt: str = "exponential"
    skirt_level: float = 0.0
    skirt_length: float = 0.1
    hot_spots: tuple = ()  # ((x, y, sigma, amplitude), …)

    def __post_init__(self):
        if not 0 < self.edge <= 1:
            raise ParameterError("edge", self.edge, "a fraction in (0, 1] of the shape's size")
        check_choice("skirt", self.skirt, SKIRTS)
        check_non_negative("skirt_level", self.skirt_level)
        check_positive("skirt_length", self.skirt_length)
        spots = tuple(tuple(float(v) for v in s) for s in self.hot_spots)
        if any(len(s) != 4 or s[2] <= 0 or not all(map(math.isfinite, s)) for s in spots):
            raise ParameterError("hot_spots", self.hot_spots,
                                 "'x,y,sigma,amplitude; …' with sigma > 0 (shape-local units)")
        object.__setattr__(self, "hot_spots", spots)

    @property
    def uniform(self) -> bool:
        """True when ``p ≡ 1`` on the whole shape."""
        return self.edge == 1 and not self.hot_spots

    def extent(self, level: float) -> float:
        """Radius (fraction of the half-size) where the skirt falls to ``level`` of the core
        (the edge itself when ``level ≥ skirt_level``)."""
        if level >= self.skirt_level:
            return self.edge
        lg = math.log(self.skirt_level / level)
        return self.edge + self.skirt_length * (lg if self.skirt == "exponential" else math.sqrt(2 * lg))

    def mean(self, shape: str, samples: int = 2000) -> float:
        """``∫ p dA / A`` over the shape: midpoint rule with the edge on a cell boundary (the
        profile's jump there costs no accuracy), ``samples`` cells per axis (a disc in polar
        coordinates, radius × angle; a dome: its silhouette disc)."""
        check_choice("luminaire_shape", shape, SHAPES)
        if shape in ("disk", "sphere"):
            r, wr = _midpoints((0.0, self.edge, 1.0), samples)
            phi, wp = _midpoints((0.0, 2 * np.pi), 1 if not self.hot_spots else samples // 4)
            x, y = r[:, None] * np.cos(phi), r[:, None] * np.sin(phi)
            p = profile_value(x, y, self, disk=True)
            return float(np.sum(p * (r * wr)[:, None] * wp[None, :]) / np.pi)
        g, w = _midpoints((-1.0, -self.edge, self.edge, 1.0), samples)
        return float(np.sum(profile_value(g[:, None], g[None, :], self, disk=False)
                            * w[:, None] * w[None, :]) / 4)

    def to_dict(self) -> dict:
        return {"edge": self.edge, "skirt": self.skirt, "skirt_level": self.skirt_level,
                "skirt_length": self.skirt_length, "hot_spots": [list(s) for s in self.hot_spots]}


def _midpoints(breaks, samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Midpoints and widths of ``samples`` cells spread over the segments between ``breaks``."""
    pts, wts = [], []
    total = breaks[-1] - breaks[0]
    for a, b in zip(breaks[:-1], breaks[1:], strict=True):
        if b <= a:
            continue
        n = max(1, int(round(samples * (b - a) / total)))
        h = (b - a) / n
        pts.append(a + h * (np.arange(n) + 0.5))
        wts.append(np.full(n, h))
    return np.concatenate(pts), np.concatenate(wts)


def profile_value(x, y, profile: Profile, *, disk: bool, ops=NUMPY):
    """``p(x, y)`` at shape-local coordinates (unit disc / square), see :class:`Profile`."""
    r = ops.sqrt(x * x + y * y) if disk else ops.maximum(ops.abs(x), ops.abs(y))
    d = ops.maximum(r - profile.edge, 0.0) / profile.skirt_length
    tail = ops.exp(-d) if profile.skirt == "exponential" else ops.exp(-0.5 * d * d)
    p = ops.select(r <= profile.edge, 1.0, profile.skirt_level * tail)
    for sx, sy, sigma, amplitude in profile.hot_spots:
        dx, dy = x - sx, y - sy
        p = p + amplitude * ops.exp(-0.5 * (dx * dx + dy * dy) / (sigma * sigma))
    return p


def luminance_per_channel_radiance(spd_name: str, camera_sensitivities: str) -> float:
    """κ (cd·m⁻² per W·sr⁻¹·m⁻² of mean raw-camera channel) of an LED spectrum on a camera.

    ``K_m·∫S·V dλ`` (colour-science's ``luminous_flux`` with the CIE 1924 photopic observer)
    over the mean of :class:`vlcsim.spectral.SpectralCamera`'s channels for the same SPD.
    """
    import colour

    from vlcsim.spectral import SpectralCamera

    cam = SpectralCamera(camera_sensitivities=camera_sensitivities, led_spd=spd_name)
    spd = cam.spd()
    lef = colour.colorimetry.SDS_LEFS_PHOTOPIC["CIE 1924 Photopic Standard Observer"]
    luminance = colour.luminous_flux(spd, lef, K_m=K_M)
    return float(luminance / cam.unit_response().mean())


@dataclass(frozen=True)
class Luminaire:
    """One LED's luminaire: shape, beam, profile and (optionally) photometric level.

    ``intensity_cd`` or ``flux_lm`` (at most one) set the level; without them the texture's
    declared ``radiance`` is the core's (W·sr⁻¹·m⁻², :mod:`vlcsim.plugins.textures.vlc_led`).
    """

    shape: str = "disk"
    beam: Beam = field(default_factory=Beam)
    profile: Profile = field(default_factory=Profile)
    intensity_cd: float | None = None
    flux_lm: float | None = None
    spd: str | None = None
    beam_axis: tuple = (0.0, 0.0, -1.0)  # world direction of a dome's beam (unit vector)

    def __post_init__(self):
        check_choice("luminaire_shape", self.shape, SHAPES)
        axis = np.asarray(self.beam_axis, np.float64)
        if axis.shape != (3,) or not np.all(np.isfinite(axis)) or not np.linalg.norm(axis) > 0:
            raise ParameterError("beam_axis", self.beam_axis, "'x, y, z': a non-zero world direction")
        object.__setattr__(self, "beam_axis", tuple((axis / np.linalg.norm(axis)).tolist()))
        if self.shape == "sphere" and any(s[0] or s[1] for s in self.profile.hot_spots):
            raise ParameterError("hot_spots", self.profile.hot_spots,
                                 "centred hot spots (x = y = 0) on a sphere: only ρ is defined")
        if self.intensity_cd is not None and self.flux_lm is not None:
            raise ParameterError("intensity_cd", self.intensity_cd, "either intensity_cd or flux_lm")
        for name in ("intensity_cd", "flux_lm"):
            if getattr(self, name) is not None:
                check_positive(name, getattr(self, name))

    @property
    def photometric(self) -> bool:
        return self.intensity_cd is not None or self.flux_lm is not None

    @property
    def trivial(self) -> bool:
        """A uniform Lambertian flat emitter (the texture needs no per-ray work)."""
        return self.shape != "sphere" and self.beam.kind == "lambertian" and self.profile.uniform

    def effective_area_m2(self, area_m2: float) -> float:
        """``A_eff = ∫ p dA`` for a shape of ``area_m2``."""
        return float(area_m2) * self.profile.mean(self.shape)

    def luminance_cd_m2(self, area_m2: float) -> float:
        """Core luminance L_v (cd/m²) from the declared intensity or flux."""
        a = self.effective_area_m2(area_m2)
        if self.intensity_cd is not None:
            return self.intensity_cd / a
        if self.flux_lm is not None:
            return self.flux_lm / (a * self.beam.flux_factor())
        raise ParameterError("luminaire", "radiance", "intensity_cd or flux_lm for a luminance")

    def core_radiance(self, area_m2: float, camera_sensitivities: str) -> float:
        """L₀: the core's mean raw-camera channel radiance (W·sr⁻¹·m⁻²)."""
        from vlcsim.spectral import DEFAULT_LED

        return self.luminance_cd_m2(area_m2) / luminance_per_channel_radiance(
            self.spd or DEFAULT_LED, camera_sensitivities)

    def intensity_at(self, theta_rad, *, core_luminance_cd_m2: float, area_m2: float):
        """Luminous intensity (cd) at θ: ``L_v·b(cos θ)·cos θ·A_eff``."""
        return core_luminance_cd_m2 * self.effective_area_m2(area_m2) * self.beam.intensity(theta_rad)

    def to_dict(self) -> dict:
        d = {"shape": self.shape, "beam": self.beam.to_dict(), "profile": self.profile.to_dict(),
             "intensity_cd": self.intensity_cd, "flux_lm": self.flux_lm, "spd": self.spd}
        if self.shape == "sphere":
            d["beam_axis"] = list(self.beam_axis)
        return d


def parse_pairs(text: str, name: str) -> tuple[tuple, tuple]:
    """``"θ:I, θ:I, …"`` → (angles, values)."""
    try:
        pairs = [tuple(float(v) for v in item.split(":")) for item in str(text).split(",") if item.strip()]
    except ValueError:
        pairs = [()]
    if not pairs or any(len(p) != 2 for p in pairs):
        raise ParameterError(name, text, "'angle_deg:relative_intensity, …' pairs")
    return tuple(p[0] for p in pairs), tuple(p[1] for p in pairs)


def parse_hot_spots(text: str) -> tuple:
    """``"x,y,sigma,amplitude; …"`` → tuple of 4-tuples."""
    try:
        return tuple(tuple(float(v) for v in s.split(",")) for s in str(text).split(";") if s.strip())
    except ValueError:
        raise ParameterError("hot_spots", text, "'x,y,sigma,amplitude; …' numbers") from None


def from_properties(props: dict) -> Luminaire:
    """A :class:`Luminaire` from ``vlc_led`` texture properties (:data:`KEYS`; ``beam_file`` must
    already be read into ``beam_table``)."""
    if "beam_file" in props:
        raise ParameterError("beam_file", props["beam_file"], "a file read by the scene loader")
    beam_kind = props.get("beam", "table" if "beam_table" in props else "lambertian")
    table = parse_pairs(props["beam_table"], "beam_table") if "beam_table" in props else ((), ())
    beam = Beam(kind=beam_kind, n=float(props.get("beam_n", 1.0)), angles_deg=table[0],
                relative=table[1])
    profile = Profile(edge=float(props.get("edge", 1.0)), skirt=props.get("skirt", "exponential"),
                      skirt_level=float(props.get("skirt_level", 0.0)),
                      skirt_length=float(props.get("skirt_length", 0.1)),
                      hot_spots=parse_hot_spots(props.get("hot_spots", "")))
    level = {k: float(props[k]) for k in ("intensity_cd", "flux_lm") if k in props}
    try:
        axis = tuple(float(v) for v in str(props.get("beam_axis", "0, 0, -1")).split(","))
    except ValueError:
        raise ParameterError("beam_axis", props["beam_axis"], "'x, y, z' numbers") from None
    return Luminaire(shape=props.get("luminaire_shape", "disk"), beam=beam, profile=profile,
                     spd=props.get("spd"), beam_axis=axis, **level)


def read_beam_file(path) -> Beam:
    """A ``table`` beam from an IES LM-63 (``.ies``) or EULUMDAT (``.ldt``) file.

    Parsed by photompy (a maintained reader of both formats); the candela values are averaged
    over the C-planes (an axially symmetric beam) and normalized at θ = 0 (the vertical angle
    from the luminaire's axis); angles beyond 90° (upward light) are dropped.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".ies", ".ldt"):
        raise ParameterError("beam_file", str(path), "an IES LM-63 .ies or EULUMDAT .ldt file")
    try:
        import photompy
    except ImportError:
        raise ParameterError("beam_file", str(path), "the photompy package installed (pip install "
                             "photompy) to read photometric files") from None
    from vlcsim.io import read_input

    data = read_input(path, kind="beam", name="beam_file")  # never /dev/zero, a FIFO or 1 GB
    try:
        reader = photompy.IESFile if suffix == ".ies" else photompy.LDTFile
        phot = reader.read(data).photometry
    except Exception as err:  # noqa: BLE001 — photompy raises its own exception types
        raise ParameterError("beam_file", str(path), f"a readable photometric file ({err})") from None
    thetas = np.asarray(phot.thetas, np.float64)
    values = np.atleast_2d(np.asarray(phot.values, np.float64)).mean(axis=0)
    keep = thetas <= 90
    return Beam(kind="table", angles_deg=tuple(thetas[keep]), relative=tuple(values[keep]))
