"""The planner's predictive model: per floor point and hand-held phone pose, per camera, the tags
in view, the decodable ones, and the predicted position error.

**Phones** (:class:`CameraSetup`): a preset (or camera file) binned to the planner's image width
(:meth:`vlcsim.camera.CameraPreset.scaled`, as the population's cameras: same field of view and
frame period), an exposure range, and the exposure the phone meters inside it (highlight
priority, :func:`vlcsim.population.dataset.auto_exposure`'s rule on the LEDs' core radiance: the
core at :data:`~vlcsim.population.dataset.AUTO_EXPOSURE_FILL` of the full well), at an ISO.

**Hand-held poses** (:class:`HandHeld`, drawn from one seeded ``numpy.random.Generator``): the
phone lies face up in the hand, its camera looking at the ceiling
(:func:`vlcsim.population.rooms.look_up_pose`); camera height ``N(1.25, 0.12²)`` m clipped to
[0.9, 1.6]; the optical axis tilted from the zenith by a Rayleigh draw of σ 12° (the tilt of a
phone held for reading), clipped at 40°, towards a uniform azimuth; the image turned about the
axis by a uniform angle (the walker's heading). The same draws serve every camera and every
layout (common random numbers: layouts are compared on the same poses).

**Tags** (:class:`LedModel`): Lambertian discs of ``diameter_m`` facing down (the population's
``downlight`` without a diffuser skirt, beam ``cosⁿ`` with n = 1), ``intensity_cd`` on axis; the
core radiance is the population's (:func:`vlcsim.population.rooms.plain_radiance`), the same the
rendered check renders. A Lambertian disc's radiance does not depend on the viewing angle.

**In view and decodable** (:meth:`Model.predict`): the disc's outline (16 points) is projected
with the pinhole (:func:`vlcsim.positioning.geometry.project_points`); in view = in front of the
camera with some of it inside the frame; *whole* = all of it inside (2 px from the edge). The
receiver uses whole blobs only (a blob cut by the frame's edge has a biased centroid). A whole tag
is decodable when, as the detector's measured limits say (``docs/detect.md``, *Limits on a
benchmark population*: no tag found below 12 rows; the found share rises from 2–2.5 periods; the
14 dB rule):

* its blob spans at least ``max(plan_rows, 12)`` rows along the readout axis (image y): the
  channel plan resolves its channels there (:mod:`vlcsim.plan.channels`);
* it shows at least :data:`MIN_PERIODS` band periods (``rows·f·τ_row``);
* the SNR the sampled tone model predicts for its row profile is at least 14 dB
  (:func:`snr_db`: :func:`vlcsim.population.dataset.predicted_snr_db` on the ellipse the disc
  projects to, at the metered exposure — exact window means, every harmonic and alias, shot/read/
  dark/row/ADC/8-bit noise, clipping at the full well);
* no other LED on its channel is in view with a blob the detector finds and names (the part of it
  in the frame, cut or not, has ≥ 12 rows, ≥ 2.5 band periods and a predicted SNR ≥ 14 dB): two
  blobs with one id make the fix ambiguous, so neither counts.

Channels are reused (a plan holds few), so a detected channel names an LED only with a position
prior: the receiver takes the LED of that channel nearest its prior (a tracking phone's last fix;
the rendered check uses the true pose, which picks the same LED whenever the prior is within the
reuse distance, since co-visible LEDs get distinct channels where the plan allows).

**Position error** (the predicted RMS 3-D error, m): with ≥ 3 decodable tags, PnP's first-order
covariance (:func:`vlcsim.positioning.uncertainty.position_covariance`: the sandwich form of the
least-squares pose) with each centroid's σ from the centroid σ model
(:func:`~vlcsim.positioning.uncertainty.centroid_sigma_px` of the blob: its floor
``√(0.35² + (0.003·D)²)`` px; no hidden-edge term: the detector fits an ellipse to a disc's lit
rows' edges, and the chain places a mask's hidden edges from the mapped LED's size), plus the
perspective bias of each blob's centroid (a disc's image centroid is not the image of its
centre: :func:`polygon_centroid` of the projected outline), propagated through the solver's
gain (:func:`fix_error_m`): error ``√(tr Σ + |b|²)``. With 1–2 decodable tags (or collinear
ones), the one-LED + IMU EKF's steady-state RMS error (:func:`ekf_error_m`: the thesis EKF's
Monte Carlo, :func:`vlcsim.positioning.montecarlo.run_monte_carlo`, with one LED at the ceiling
height and the centroid σ floor of a tag at that distance). With none: no fix (``inf``). Beside
it, the single frame's error that a rendered frame can check (``frame_error_m``): the position
from those 1–2 tags with the orientation (and, for one, the height) held known, as the IMU gives
them (``position_covariance`` with no rotation free and the position's ``xy`` or ``xyz``), with
the same bias term.

**Coverage** at a target error: the share of sampled poses whose predicted error is at most
``target_error_m``; the p90 error counts the poses without a fix as ``inf``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from vlcsim.camera import CameraPreset, get_preset
from vlcsim.detect.spectrum import SNR_THRESHOLD_DB
from vlcsim.errors import ParameterError, check_int, check_positive, check_range
from vlcsim.plan.room import Room, floor_grid
from vlcsim.positioning.geometry import project_points
from vlcsim.positioning.uncertainty import (
    centroid_sigma_px,
    pose_jacobian,
    position_covariance,
)

#: The detector's measured floor (rows): no tag was found below 12 rows (docs/detect.md).
MEASURED_MIN_ROWS = 12
#: Fewest band periods over the blob for a decodable tag (the benchmark's strong-tag stratum).
MIN_PERIODS = 2.5
#: Default rows of the smallest decodable blob, whose main lobes the channel plan is checked at.
DEFAULT_PLAN_ROWS = 96
#: Pixels an LED's outline keeps from the frame's edge to be in view.
EDGE_MARGIN_PX = 2.0
#: Points on a disc's outline.
OUTLINE_POINTS = 16
#: Relative bin of the blob sizes the SNR is cached at (rows and columns, log scale).
SNR_SIZE_BIN = 0.03
#: The one-LED EKF's Monte Carlo: trials, seconds; the error is the RMS over its second half.
EKF_TRIALS, EKF_DURATION_S = 8, 30.0
#: Fix methods, by their index in :attr:`CameraMap.method`.
METHODS = ("none", "ekf", "pnp")
#: Camera height of the EKF's walk (m): :func:`vlcsim.positioning.imu.handheld_walk`'s.
EKF_WALK_HEIGHT_M = 1.2


@dataclass(frozen=True)
class HandHeld:
    """The hand-held pose distribution (see the module doc): heights in m, angles in degrees."""

    height_mean_m: float = 1.25
    height_sigma_m: float = 0.12
    height_range_m: tuple = (0.9, 1.6)
    tilt_sigma_deg: float = 12.0
    tilt_max_deg: float = 40.0

    def draw(self, rng: np.random.Generator, shape) -> dict:
        """``{height_m, tilt_deg, azimuth_deg, yaw_deg}``, arrays of ``shape``, drawn in that order."""
        h = np.clip(rng.normal(self.height_mean_m, self.height_sigma_m, shape),
                    *self.height_range_m)
        tilt = np.minimum(rng.rayleigh(self.tilt_sigma_deg, shape), self.tilt_max_deg)
        return {"height_m": h, "tilt_deg": tilt, "azimuth_deg": rng.uniform(0, 360, shape),
                "yaw_deg": rng.uniform(0, 360, shape)}

    def to_dict(self) -> dict:
        return {"height_m": f"N({self.height_mean_m}, {self.height_sigma_m}^2) clipped to "
                f"{list(self.height_range_m)}", "tilt_deg": f"Rayleigh(sigma {self.tilt_sigma_deg})"
                f" clipped at {self.tilt_max_deg}", "azimuth_deg": "uniform [0, 360)",
                "yaw_deg": "uniform [0, 360)", "camera": "looking up (look_up_pose)"}


@dataclass(frozen=True)
class LedModel:
    """A tag luminaire: a Lambertian disc of ``diameter_m`` facing down (default a 60 cm round
    panel: blobs of ≥ 96 rows, which a plan of 3 channels for two phones needs, reach ~3 m at
    640 px), ``intensity_cd`` on axis (default about 2·10⁴ cd/m², the bundled office's panels),
    50% duty square wave."""

    diameter_m: float = 0.6
    intensity_cd: float = 5600.0
    duty: float = 0.5

    def __post_init__(self):
        check_range("led_diameter_m", self.diameter_m, 0.02, 2.0, unit="m")
        check_range("intensity_cd", self.intensity_cd, 1.0, 1e6, unit="cd")

    def emitter(self, led_id: str, centre_m, frequency_hz: float):
        """The population's :class:`~vlcsim.population.rooms.Emitter` of this tag."""
        from vlcsim.population.rooms import Emitter

        r = self.diameter_m / 2
        return Emitter(led_id=led_id, role="tag", type="downlight",
                       centre_m=tuple(float(v) for v in centre_m), normal=(0.0, 0.0, -1.0),
                       half_size_m=(r, r), intensity_cd=float(self.intensity_cd), beam_n=1.0,
                       waveform={"kind": "square", "frequency_hz": float(frequency_hz),
                                 "duty": float(self.duty)},
                       channel=led_id, profile=(1.0, 0.0, 0.04))

    @functools.cached_property
    def radiance(self) -> float:
        """Core radiance (W·sr⁻¹·m⁻², mean raw channel) of the fully-on disc."""
        from vlcsim.population.rooms import plain_radiance

        return float(plain_radiance(self.emitter("T", (0.0, 0.0, 3.0), 1000.0)))


@dataclass(frozen=True)
class CameraSetup:
    """A phone: ``camera`` (scaled to the planner's width), its exposure range (s), the metered
    exposure (s) and the ISO."""

    name: str
    camera: CameraPreset
    exposure_range_s: tuple
    exposure_s: float
    iso: float

    def to_dict(self) -> dict:
        c = self.camera
        return {"name": self.name, "width_px": c.width, "height_px": c.height,
                "row_time_s": c.row_time_s, "fov_x_deg": c.fov_x_deg, "fov_y_deg": c.fov_y_deg,
                "exposure_range_s": list(self.exposure_range_s), "exposure_s": self.exposure_s,
                "iso": self.iso}


def camera_setup(name: str, *, width_px: int, exposure_range_s, led: LedModel,
                 iso: float | None = None) -> CameraSetup:
    """The :class:`CameraSetup` of preset ``name`` at ``width_px``: the exposure metered on the
    LEDs' core radiance within ``exposure_range_s``, at ``iso`` (default the base ISO)."""
    from vlcsim.population.dataset import AUTO_EXPOSURE_FILL
    from vlcsim.sensor.radiometry import photons_per_radiance

    native = get_preset(name)
    width_px = check_int("width_px", width_px, 32, native.width)
    camera = native.scaled(width_px)
    lo, hi = (float(v) for v in exposure_range_s)
    check_range("exposure_range_s", lo, 1e-6, 0.1, unit="s")
    check_range("exposure_range_s", hi, lo, 0.1, unit="s")
    iso = camera.base_iso if iso is None else camera.check_iso(iso)
    per_s = float(np.sum(photons_per_radiance(camera, 1.0) * np.asarray(
        camera.quantum_efficiency)) / 3)
    exposure = float(np.clip(AUTO_EXPOSURE_FILL * camera.saturation_capacity_e(iso)
                             / (led.radiance * per_s), lo, hi))
    return CameraSetup(name=name, camera=camera, exposure_range_s=(lo, hi), exposure_s=exposure,
                       iso=float(iso))


@dataclass(frozen=True)
class Poses:
    """Sampled phone poses: ``points_m`` (P, 2) floor points, ``world_from_camera`` (P, Q, 4, 4)
    and the draws (P, Q) that made them."""

    points_m: np.ndarray
    world_from_camera: np.ndarray
    draws: dict
    seed: int

    @property
    def shape(self) -> tuple:
        return self.world_from_camera.shape[:2]


def draw_poses(room: Room, *, grid_step_m: float, poses_per_point: int, seed: int,
               hand: HandHeld = HandHeld()) -> Poses:
    """``poses_per_point`` hand-held poses at each point of a ``grid_step_m`` floor grid."""
    from vlcsim.population.rooms import look_up_pose

    check_range("grid_step_m", grid_step_m, 0.05, 10.0, unit="m")
    q = check_int("poses_per_point", poses_per_point, 1, 1000)
    points = floor_grid(room, grid_step_m)
    rng = np.random.default_rng(check_int("seed", seed, 0))
    d = hand.draw(rng, (len(points), q))
    poses = np.empty((len(points), q, 4, 4))
    for i, (x, y) in enumerate(points):
        for j in range(q):
            poses[i, j] = look_up_pose((x, y, d["height_m"][i, j]), tilt_deg=d["tilt_deg"][i, j],
                                       azimuth_deg=d["azimuth_deg"][i, j], yaw_deg=d["yaw_deg"][i, j])
    return Poses(points_m=points, world_from_camera=poses, draws=d, seed=int(seed))


def outline_m(positions_m: np.ndarray, diameter_m: float) -> np.ndarray:
    """``(N, K, 3)`` outline points of horizontal discs at ``positions_m`` (N, 3)."""
    a = 2 * np.pi * np.arange(OUTLINE_POINTS) / OUTLINE_POINTS
    ring = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], -1) * diameter_m / 2
    return np.asarray(positions_m, float)[:, None, :] + ring[None]


@dataclass(frozen=True)
class Prediction:
    """One pose, one camera. Per LED (N,): ``in_view`` (some of it in the frame), ``whole``
    (all of it), ``found`` (a blob the detector finds and names: see the module doc),
    ``rows``/``cols`` (px, of a whole blob), ``periods``, ``snr_db`` (NaN where not tested),
    ``decodable``, ``centre_px`` (N, 2). The fix: ``method`` (``"pnp"``, ``"ekf"`` or
    ``"none"``), ``error_m`` (predicted RMS, ``inf`` without a fix) and ``frame_error_m`` (the
    single frame's fix: PnP's, or with 1–2 tags the position from them with the IMU's
    orientation and height — what one rendered frame checks)."""

    in_view: np.ndarray
    whole: np.ndarray
    found: np.ndarray
    rows: np.ndarray
    cols: np.ndarray
    periods: np.ndarray
    snr_db: np.ndarray
    decodable: np.ndarray
    centre_px: np.ndarray
    method: str
    error_m: float
    frame_error_m: float = math.inf


class Model:
    """The predictive model for one room, LED model, camera setups and plan rows (caches the
    tone model's SNR per blob size and the EKF figure per camera)."""

    def __init__(self, room: Room, setups, *, led: LedModel = LedModel(),
                 plan_rows: int = DEFAULT_PLAN_ROWS):
        self.room, self.setups, self.led = room, list(setups), led
        self.plan_rows = check_int("plan_rows", plan_rows, 8, 4096)
        self.min_rows = max(self.plan_rows, MEASURED_MIN_ROWS)
        self._snr: dict = {}
        self._ekf: dict = {}

    # -- the tone model's SNR of a blob ------------------------------------------------------
    def snr_db(self, setup: CameraSetup, frequency_hz: float, rows: float, cols: float) -> float:
        """Predicted SNR (dB) of a tag at ``frequency_hz`` whose blob is an ellipse of ``rows`` ×
        ``cols`` px (sizes binned by :data:`SNR_SIZE_BIN`), at the setup's exposure and ISO."""
        qr = round(math.log(max(rows, 1.0)) / math.log1p(SNR_SIZE_BIN))
        qc = round(math.log(max(cols, 1.0)) / math.log1p(SNR_SIZE_BIN))
        key = (setup.name, float(frequency_hz), qr, qc)
        if key not in self._snr:
            r, c = math.exp(qr * math.log1p(SNR_SIZE_BIN)), math.exp(qc * math.log1p(SNR_SIZE_BIN))
            self._snr[key] = ellipse_snr_db(setup, self.led, frequency_hz, r, c)
        return self._snr[key]

    # -- the one-LED + IMU EKF's figure -------------------------------------------------------
    def ekf_error_m(self, setup: CameraSetup, frequency_hz: float) -> float:
        """Steady-state RMS position error (m) of the thesis EKF with one LED at ``frequency_hz``
        overhead at the ceiling (see :func:`ekf_error_m`)."""
        key = (setup.name, float(frequency_hz))
        if key not in self._ekf:
            self._ekf[key] = ekf_error_m(setup, self.room.mount_z_m, self.led, frequency_hz)
        return self._ekf[key]

    # -- poses -------------------------------------------------------------------------------
    def predict(self, setup: CameraSetup, world_from_camera, positions_m, frequencies_hz
                ) -> Prediction:
        """The :class:`Prediction` for one pose (see the module doc)."""
        return self.predict_many(setup, np.asarray(world_from_camera, float)[None], positions_m,
                                 frequencies_hz)[0]

    def predict_many(self, setup: CameraSetup, world_from_camera, positions_m, frequencies_hz
                     ) -> list[Prediction]:
        """:class:`Prediction` of each pose of ``world_from_camera`` (S, 4, 4)."""
        cam = setup.camera
        pos = np.asarray(positions_m, float)
        freqs = np.asarray(frequencies_hz, float)
        n = len(pos)
        pts = np.concatenate([pos, outline_m(pos, self.led.diameter_m).reshape(-1, 3)])
        poses = np.asarray(world_from_camera, float).reshape(-1, 4, 4)
        projected = [project_points(pts, pose, cam, lens=False) for pose in poses]
        px = np.stack([p for p, _ in projected])            # (S, M, 2)
        depth = np.stack([d for _, d in projected])         # (S, M)
        centre = px[:, :n]
        ring = px[:, n:].reshape(len(poses), n, OUTLINE_POINTS, 2)
        ring_depth = depth[:, n:].reshape(len(poses), n, OUTLINE_POINTS)
        m = EDGE_MARGIN_PX
        front = np.all(ring_depth > 1e-6, axis=-1) & (depth[:, :n] > 1e-6)
        with np.errstate(invalid="ignore"):
            whole = front & np.all((ring[..., 0] >= m) & (ring[..., 0] <= cam.width - 1 - m)
                                   & (ring[..., 1] >= m) & (ring[..., 1] <= cam.height - 1 - m),
                                   axis=-1)
            u = np.clip(ring[..., 0], 0, cam.width - 1)
            v = np.clip(ring[..., 1], 0, cam.height - 1)
            seen_rows, seen_cols = np.ptp(v, axis=-1), np.ptp(u, axis=-1)
            visible = front & (seen_rows > 0) & (seen_cols > 0)
        seen_rows = np.where(visible, seen_rows, 0.0)
        seen_cols = np.where(visible, seen_cols, 0.0)
        # a blob the detector finds and names (its visible part, cut or not): ≥ 12 rows,
        # ≥ 2.5 band periods and a predicted SNR ≥ 14 dB
        found = visible & (seen_rows >= MEASURED_MIN_ROWS) & (
            seen_rows * freqs * cam.row_time_s >= MIN_PERIODS)
        for i, k in zip(*np.nonzero(found), strict=True):
            found[i, k] = self.snr_db(setup, freqs[k], seen_rows[i, k],
                                      max(seen_cols[i, k], 1.0)) >= SNR_THRESHOLD_DB
        rows = np.where(whole, np.ptp(ring[..., 1], axis=-1), 0.0)
        cols = np.where(whole, np.ptp(ring[..., 0], axis=-1), 0.0)
        periods = rows * freqs * cam.row_time_s
        snr = np.full(rows.shape, np.nan)
        tested = whole & (rows >= self.min_rows) & (periods >= MIN_PERIODS)
        for i, k in zip(*np.nonzero(tested), strict=True):
            snr[i, k] = self.snr_db(setup, freqs[k], rows[i, k], cols[i, k])
        with np.errstate(invalid="ignore"):
            ok = tested & (snr >= SNR_THRESHOLD_DB)
        same = (freqs[:, None] == freqs[None, :]) & ~np.eye(n, dtype=bool)
        ambiguous = (found.astype(float) @ same.T.astype(float)) > 0
        decodable = ok & ~ambiguous
        out = []
        for i, pose in enumerate(poses):
            d = decodable[i]
            bias = polygon_centroid(ring[i, d]) - centre[i, d]
            method, error, frame = self.error(setup, pose, pos[d], rows[i, d], cols[i, d],
                                              freqs[d], bias_px=bias)
            out.append(Prediction(in_view=visible[i], whole=whole[i], found=found[i],
                                  rows=rows[i], cols=cols[i],
                                  periods=periods[i], snr_db=snr[i], decodable=d,
                                  centre_px=centre[i], method=method, error_m=error,
                                  frame_error_m=frame))
        return out

    def error(self, setup: CameraSetup, world_from_camera, positions_m, rows, cols,
              frequencies_hz, *, bias_px=None) -> tuple[str, float, float]:
        """``(method, predicted RMS error m, the single frame's RMS error m)`` from the decodable
        LEDs (see the module doc); ``bias_px`` (L, 2): each blob centroid's offset from the
        image of the LED's centre (perspective), propagated as a bias."""
        count = len(positions_m)
        if count == 0:
            return "none", math.inf, math.inf
        bias = np.zeros((count, 2)) if bias_px is None else np.asarray(bias_px, float)
        period = 1.0 / (np.asarray(frequencies_hz, float) * setup.camera.row_time_s)
        if count >= 3:
            sigma = np.array([blob_sigma_px(r, c, p, self.led.duty, refined=True)
                              for r, c, p in zip(rows, cols, period, strict=True)])
            e = fix_error_m(world_from_camera, positions_m, setup.camera, sigma, bias)
            if math.isfinite(e):
                return "pnp", e, e
        use = slice(0, min(count, 2))
        sigma = np.array([blob_sigma_px(r, c, p, self.led.duty, refined=True)
                          for r, c, p in zip(rows[use], cols[use], period[use], strict=True)])
        frame = fix_error_m(world_from_camera, positions_m[use], setup.camera, sigma, bias[use],
                            rotation_axes="", position_axes="xy" if len(sigma) == 1 else "xyz")
        return "ekf", self.ekf_error_m(setup, float(np.median(frequencies_hz))), frame


def polygon_centroid(points_px) -> np.ndarray:
    """``(..., 2)`` area centroids (px) of closed polygons ``(..., K, 2)`` (the shoelace sums)."""
    p = np.asarray(points_px, float)
    q = np.roll(p, -1, axis=-2)
    cross = p[..., 0] * q[..., 1] - q[..., 0] * p[..., 1]
    area = cross.sum(-1) / 2
    with np.errstate(invalid="ignore", divide="ignore"):
        cx = ((p[..., 0] + q[..., 0]) * cross).sum(-1) / (6 * area)
        cy = ((p[..., 1] + q[..., 1]) * cross).sum(-1) / (6 * area)
    return np.stack([cx, cy], -1)


def fix_error_m(world_from_camera, positions_m, camera, sigma_px, bias_px, *,
                rotation_axes: str = "xyz", position_axes: str = "xyz") -> float:
    """RMS position error (m) of the least-squares fix: ``√(tr Σ + |b|²)`` with ``Σ`` the first-
    order covariance (:func:`~vlcsim.positioning.uncertainty.position_covariance`) and ``b`` the
    position shift the centroid biases ``bias_px`` cause through the same solver gain
    ``(JᵀJ)⁻¹Jᵀ`` (:func:`~vlcsim.positioning.uncertainty.pose_jacobian`); ``inf`` where the
    fix is not determined."""
    cov = position_covariance(world_from_camera, positions_m, camera, sigma_px,
                              rotation_axes=rotation_axes, position_axes=position_axes)
    if not np.all(np.isfinite(cov)):
        return math.inf
    jac = pose_jacobian(world_from_camera, positions_m, camera, rotation_axes=rotation_axes,
                        position_axes=position_axes)
    shift = np.linalg.solve(jac.T @ jac, jac.T @ np.asarray(bias_px, float).ravel())
    b = shift[len(rotation_axes):]
    return float(np.sqrt(max(np.trace(cov), 0.0) + b @ b))


def blob_sigma_px(rows: float, cols: float, period_rows: float, duty: float, *,
                  refined: bool) -> tuple[float, float]:
    """``(σ_x, σ_y)`` (px) of a tag blob's centroid by the centroid σ model
    (:func:`centroid_sigma_px`): its floor, plus — unless ``refined`` — the expected hidden-edge
    term of a mask centroid: each end of the blob lies in a dark band with probability
    ``1 − duty``, hidden within the band's ``(1 − duty)·period_rows`` rows. The planner's discs
    take ``refined``: the detector fits an ellipse to a disc's lit rows' edges, whose centroid a
    hidden edge does not bias (the σ model's rule), and the chain's PnP places the hidden edges of
    a mask centroid from the mapped LED's size."""
    plain = np.array(centroid_sigma_px(blob_detection(rows, cols)))
    if refined:
        return float(plain[0]), float(plain[1])
    w = (1.0 - duty) * period_rows
    hidden = np.array(centroid_sigma_px(blob_detection(rows, cols, hidden_rows=w)))
    var = plain ** 2 + (1.0 - duty) * (hidden ** 2 - plain ** 2)
    return float(np.sqrt(var[0])), float(np.sqrt(var[1]))


def blob_detection(rows: float, cols: float, *, hidden_rows: float | None = None):
    """A stand-in for a :class:`vlcsim.detect.Detection` of an ellipse blob of ``rows`` × ``cols``
    px (mask centroid, readout along y), for :func:`centroid_sigma_px`: no hidden edge, or both
    readout ends hidden within ``hidden_rows``."""
    edges, hidden = None, ()
    if hidden_rows is not None:
        edges, hidden = ((0.0, float(hidden_rows)), (0.0, float(hidden_rows))), (True, True)
    return SimpleNamespace(centroid_method="mask", bbox_px=(0.0, 0.0, float(cols), float(rows)),
                           area_px=math.pi / 4 * rows * cols, readout_edges_px=edges,
                           readout_edges_hidden=hidden, readout_axis=0)


def ellipse_snr_db(setup: CameraSetup, led: LedModel, frequency_hz: float, rows: float,
                   cols: float) -> float:
    """:func:`vlcsim.population.dataset.predicted_snr_db` of a tag whose blob is a uniform ellipse
    of ``rows`` × ``cols`` px at the LED's core radiance, alone on a dark ceiling, at the setup's
    exposure and ISO (phase 0; the image is the blob's box)."""
    from vlcsim.population.dataset import predicted_snr_db
    from vlcsim.waveforms import Square

    h, w = int(math.ceil(rows)) + 2, int(math.ceil(cols)) + 2
    y, x = np.mgrid[0:h, 0:w]
    mask = (((y - (h - 1) / 2) / (rows / 2)) ** 2 + ((x - (w - 1) / 2) / (cols / 2)) ** 2) <= 1.0
    image = np.full((h, w, 3), led.radiance, dtype=np.float64)
    basis = SimpleNamespace(leds={"T": image}, ambient=np.zeros_like(image))
    wave = {"T": Square(frequency_hz=float(frequency_hz), duty=led.duty)}
    timing = setup.camera.rolling_shutter(exposure_s=setup.exposure_s)
    snr = predicted_snr_db(SimpleNamespace(led_id="T"), basis, wave, mask, camera=setup.camera,
                           timing=timing, iso=setup.iso)
    return -math.inf if snr is None else float(snr)


@functools.lru_cache(maxsize=64)
def _ekf_rms(camera: str, z_m: float, sigma_px: float) -> float:
    from vlcsim.positioning.montecarlo import MonteCarloConfig, run_monte_carlo

    result = run_monte_carlo(MonteCarloConfig(
        trials=EKF_TRIALS, duration_s=EKF_DURATION_S, seed=0, camera=camera,
        led_positions_m=((0.0, 0.0, z_m),), pixel_sigma_px=sigma_px, blocked_s=()))
    err = result.position_error_m[:, len(result.t_s) // 2:]
    return float(np.sqrt(np.mean(np.sum(err ** 2, axis=-1))))


def ekf_error_m(setup: CameraSetup, led_z_m: float, led: LedModel, frequency_hz: float) -> float:
    """Steady-state RMS position error (m) of the thesis EKF (one LED + IMU, BMI160 noise, 10 fps
    camera, 100 Hz IMU; :func:`vlcsim.positioning.montecarlo.run_monte_carlo`, :data:`EKF_TRIALS`
    × :data:`EKF_DURATION_S` s, seed 0, the second half's RMS) with the LED at ``led_z_m`` and the
    centroid σ of its blob seen from the walk's height (:func:`blob_sigma_px`: the floor, the
    RMS of both axes), in the native camera's pixels."""
    native = get_preset(setup.name)
    scale = native.width / setup.camera.width
    distance = max(led_z_m - EKF_WALK_HEIGHT_M, 0.1)
    d_px = setup.camera.fy_px * led.diameter_m / distance
    period = 1.0 / (float(frequency_hz) * setup.camera.row_time_s)
    sx, sy = blob_sigma_px(d_px, d_px, period, led.duty, refined=True)
    sigma = math.sqrt((sx ** 2 + sy ** 2) / 2) * scale
    return _ekf_rms(setup.name, round(float(led_z_m), 4), round(float(sigma), 4))


@dataclass(frozen=True)
class CameraMap:
    """One camera over the sampled poses (P, Q): tags in view, decodable tags, predicted error
    (m, ``inf`` without a fix) and the fix method (0 none, 1 EKF, 2 PnP)."""

    name: str
    in_view: np.ndarray
    decodable: np.ndarray
    error_m: np.ndarray
    method: np.ndarray

    def summary(self, target_error_m: float) -> dict:
        e = self.error_m.ravel()
        p90 = float(np.percentile(e, 90, method="higher"))
        fixed = e[np.isfinite(e)]
        return {"coverage_fraction": float(np.mean(e <= target_error_m)),
                "fix_fraction": float(np.mean(np.isfinite(e))),
                "pnp_fraction": float(np.mean(self.method == 2)),
                "p90_position_error_m": p90,
                "p90_position_error_with_fix_m": float(np.percentile(fixed, 90, method="higher"))
                if fixed.size else math.inf,
                "median_position_error_m": float(np.percentile(e, 50, method="higher")),
                "mean_tags_in_view": float(self.in_view.mean()),
                "mean_decodable_tags": float(self.decodable.mean())}


@dataclass(frozen=True)
class Evaluation:
    """A layout evaluated: per camera maps, the co-visibility weights (N, N), and the summary."""

    maps: dict
    covisibility: np.ndarray
    target_error_m: float
    summary: dict = field(default_factory=dict)


def evaluate(model: Model, poses: Poses, positions_m, frequencies_hz, *,
             target_error_m: float) -> Evaluation:
    """Every camera at every sampled pose (:meth:`Model.predict`); the summary per camera and
    overall: ``coverage_fraction`` the worst camera's, ``p90_position_error_m`` the worst
    camera's (``inf`` where more than 10% of its poses have no fix),
    ``p90_position_error_with_fix_m`` the worst camera's over its poses with a fix and
    ``fix_fraction`` the worst camera's share of poses with a fix."""
    target = check_positive("target_error_m", target_error_m, "m")
    pos = np.asarray(positions_m, float)
    n = len(pos)
    shape = poses.shape
    maps = {}
    covis = np.zeros((n, n))
    for s in model.setups:
        in_view, dec = np.zeros(shape, int), np.zeros(shape, int)
        err, meth = np.full(shape, math.inf), np.zeros(shape, int)
        preds = model.predict_many(s, poses.world_from_camera.reshape(-1, 4, 4), pos,
                                   frequencies_hz)
        for flat, p in enumerate(preds):
            i, j = np.unravel_index(flat, shape)
            in_view[i, j], dec[i, j] = int(p.in_view.sum()), int(p.decodable.sum())
            err[i, j] = p.error_m
            meth[i, j] = METHODS.index(p.method)
            covis += np.outer(p.found, p.found)
        maps[s.name] = CameraMap(name=s.name, in_view=in_view, decodable=dec, error_m=err,
                                 method=meth)
    per = {k: m.summary(target) for k, m in maps.items()}
    summary = {"coverage_fraction": min(v["coverage_fraction"] for v in per.values()),
               "p90_position_error_m": max(v["p90_position_error_m"] for v in per.values()),
               "p90_position_error_with_fix_m": max(v["p90_position_error_with_fix_m"]
                                                    for v in per.values()),
               "fix_fraction": min(v["fix_fraction"] for v in per.values()),
               "per_camera": per}
    return Evaluation(maps=maps, covisibility=covis, target_error_m=target, summary=summary)


def check_cameras(text: str) -> list[str]:
    """The ``--cameras`` list ``P1,P2,…`` (each a preset or camera file), at least one."""
    names = [c.strip() for c in str(text).split(",") if c.strip()]
    if not names:
        raise ParameterError("cameras", text, "a comma-separated list of camera presets")
    for c in names:
        get_preset(c)
    if len(set(names)) != len(names):
        raise ParameterError("cameras", text, "distinct camera names")
    return names
