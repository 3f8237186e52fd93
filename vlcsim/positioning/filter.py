"""The improved EKF: IMU biases, χ² gating, rolling-shutter measurement times, IMU–camera offset.

State ``x = [I_q_G, G_p_I, G_v_I, b_g, b_a, t_d]``; error state (global-frame angle error, as in
:mod:`vlcsim.positioning.ekf`)::

    x̃ = [δθ (0:3), δp (3:6), δv (6:9), δb_g (9:12), δb_a (12:15), δt_d (15)]

with 9 (thesis: no biases), 15 (biases) or 16 (biases and the time offset) dimensions. Options
(:class:`FilterOptions`, :data:`FILTERS` maps ``"thesis"`` and ``"improved"`` to them):

* **Biases**: samples are corrected by the estimated biases before integration
  (``ω = ω_m − b̂_g``, ``a = a_m − b̂_a``); the biases are random walks (density
  ``bias_walk_*``, default tiny: constant biases) with the prior σ of :class:`ImuNoise`. Their
  first-order couplings over an interval of length h, with ``R = G_R_{I_k}``::

      Φ_θ,bg = −R h,   Φ_v,ba = −R h,   Φ_p,ba = −R h²/2,
      Φ_v,bg = ⌊(R s)×⌋ R h/2,   Φ_p,bg = ⌊(R y)×⌋ R h/3

  (R of the bias blocks taken halfway through the interval; checked numerically in the tests)

* **Rolling shutter**: an LED whose centroid lies on image row ``v`` of frame ``f`` (stamp
  ``t_f`` = exposure start of row 0) was seen at ``t_f + v·τ_row + τ_exp/2`` (``timing="rolling"``);
  ``timing="frame"`` takes every LED at ``t_f`` (the thesis). The filter propagates the IMU to each
  LED's own time (linear interpolation of the samples inside an interval) and updates LED by LED.
* **Time offset**: the true time of a camera stamp is ``t + t_d``; the filter propagates to
  ``t + t̂_d`` and ``∂z/∂t_d = J_π C_R_I (−⌊ω×⌋ I_R_G (p_L − p) − I_R_G v)``.
* **Gating**: an LED whose innovation has Mahalanobis distance ``νᵀS⁻¹ν`` above
  ``χ²₂(gate_probability)`` is rejected (for that trial); the default 1 − 1e-9 (41.4, a 6.4σ
  innovation) rejects wrong ids and gross centroid errors. An LED gated in
  ``max_gated_frames`` consecutive frames is accepted again: a wrong id is sporadic, a
  persistent disagreement means the filter drifted.
* **Iterated update** (``update_iterations``, Bell & Cathey 1993): the LED update is
  relinearised at its own result, ``x_{i+1} = x̂ ⊕ K_i (z − h(x_i) + H_i (x_i ⊖ x̂))``, K_i and H_i
  at ``x_i``; the covariance uses the last H (a 0.1 m prior against 0.1 px centroids is far
  from linear).
* **Outline centroids** (``outline_centroids``, with ``Frames.led_outlines_m``): a detector
  measures the centroid of the LED's image, which perspective moves off the image of its centre
  (the projection is not affine): the filter predicts the area centroid of the projected outline
  polygon, with the centre's Jacobian (the shift varies slowly with the pose).
* **Pixel locking** (``min_shift_px``, ``max_hold_s``; off by default): a centroid's error is
  a function of the blob's sub-pixel position, so the errors of two centroids of an LED that
  barely moved are correlated, while the filter takes every measurement as independent: a phone
  at rest would fuse the same error every frame. A centroid is fused only once it lies
  ``min_shift_px`` from the last one fused for that LED in that trial, or ``max_hold_s`` after
  it; the others are counted in ``Run.held``.

Why each option, with the numbers measured: ``docs/positioning.md`` §The improved filter.
* **Magnetometer** (optional, at each frame stamp): ``m = I_R_G m_G + n``, ``H_θ = I_R̂_G ⌊m_G×⌋``.

Everything is batched over trials; each trial has its own LED times, so the state carries its own
time ``t_s`` (N,).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from vlcsim.camera import CameraPreset
from vlcsim.errors import ParameterError, check_choice, check_int, check_non_negative, check_range
from vlcsim.positioning import quaternion as jpl
from vlcsim.positioning.ekf import FilterState, measurement_model
from vlcsim.positioning.geometry import FRONT_CAMERA, Extrinsics, distort, undistort
from vlcsim.positioning.imu import EARTH_FIELD_UT
from vlcsim.positioning.propagation import relative_motion, step

TIMINGS = ("frame", "rolling")


@dataclass(frozen=True)
class FilterOptions:
    """What the filter estimates and how it models the camera (see the module docstring).

    ``gate_probability`` None: no gating; ``max_gated_frames``: consecutive gated frames after
    which an LED is accepted again. ``min_shift_px``/``max_hold_s``: fuse an LED's centroid only
    once it has moved that far from the last one fused (or that long after it; None: every
    centroid; see the module docstring). ``bias_walk_*``: random-walk densities of the biases
    (per √s·√Hz units: m/s²/√s, rad/s/√s). ``magnetometer_sigma_ut`` None: no magnetometer.
    """

    estimate_biases: bool = True
    estimate_time_offset: bool = False
    timing: str = "rolling"
    gate_probability: float | None = 1 - 1e-9
    bias_walk_accel: float = 1e-6
    bias_walk_gyro: float = 1e-7
    magnetometer_sigma_ut: float | None = None
    max_gated_frames: int = 3
    update_iterations: int = 3
    outline_centroids: bool = True
    min_shift_px: float | None = None
    max_hold_s: float = 1.0

    def __post_init__(self):
        check_choice("timing", self.timing, TIMINGS)
        if self.estimate_time_offset and not self.estimate_biases:
            raise ParameterError("estimate_time_offset", True, "estimate_biases=True as well "
                                 "(the 16-state layout)")
        if self.gate_probability is not None:
            check_range("gate_probability", self.gate_probability, 0.5, 1 - 1e-12)
        check_non_negative("bias_walk_accel", self.bias_walk_accel)
        check_non_negative("bias_walk_gyro", self.bias_walk_gyro)
        check_int("max_gated_frames", self.max_gated_frames, 1)
        check_int("update_iterations", self.update_iterations, 1, 20)
        if self.min_shift_px is not None:
            check_range("min_shift_px", self.min_shift_px, 0.0, 100.0, unit="px")
        check_range("max_hold_s", self.max_hold_s, 0.0, 1e4, unit="s")
        if self.magnetometer_sigma_ut is not None:
            check_range("magnetometer_sigma_ut", self.magnetometer_sigma_ut, 1e-6, 1e3, unit="µT")

    @property
    def dim(self) -> int:
        """Error-state dimension (9, 15 or 16)."""
        return 9 + 6 * self.estimate_biases + self.estimate_time_offset


#: The two named configurations: the thesis's (9 states, frame time, no gating) and the improved.
FILTERS = {
    "thesis": FilterOptions(estimate_biases=False, timing="frame", gate_probability=None,
                            update_iterations=1, outline_centroids=False),
    "improved": FilterOptions(),
}


def filter_options(name_or_options) -> FilterOptions:
    """:class:`FilterOptions` from a name of :data:`FILTERS` or as given."""
    if isinstance(name_or_options, FilterOptions):
        return name_or_options
    return FILTERS[check_choice("filter", name_or_options, FILTERS)]


@dataclass
class State:
    """Batched mean, covariance (N, D, D) and the time ``t_s`` (N,) the state refers to."""

    q: np.ndarray
    p_m: np.ndarray
    v_m_s: np.ndarray
    bg: np.ndarray
    ba: np.ndarray
    td_s: np.ndarray
    cov: np.ndarray
    t_s: np.ndarray


@dataclass(frozen=True)
class Imu:
    """IMU samples (N, K, 3) at ``t0_s + k / rate_hz`` and the noise densities the filter
    assumes (per √Hz) plus the magnetometer samples (N, K, 3) if any."""

    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    rate_hz: float
    accel_density: float
    gyro_density: float
    mag_ut: np.ndarray | None = None
    t0_s: float = 0.0


@dataclass(frozen=True)
class Frames:
    """Camera measurements: frame stamps ``t_s`` (F,) (exposure start of row 0), centroids
    ``pixels`` (N, F, L, 2) with NaN where an LED was not measured, the LEDs' world positions
    (L, 3), the camera, its row time and exposure (s) and the pixel σ the filter assumes: one
    value, or ``(σ_x, σ_y)`` across and along the readout axis (columns, rows).
    ``led_outlines_m`` (L, K, 3): each LED's outline vertices in the world (NaN rows: none,
    a point LED), for measurements that are centroids of the LED's image."""

    t_s: np.ndarray
    pixels: np.ndarray
    led_positions_m: np.ndarray
    camera: CameraPreset
    row_time_s: float
    exposure_s: float
    pixel_sigma_px: float | tuple
    led_outlines_m: np.ndarray | None = None


@dataclass(frozen=True)
class Run:
    """Estimates after each frame's updates, taken at ``t_s`` (N, F): ``q``, ``p_m``, ``v_m_s``,
    ``bg``, ``ba``, ``td_s``, ``cov`` (N, F, D, D); ``used`` (N, F) LEDs used, ``held`` (N, F) LEDs
    not fused for pixel locking (``FilterOptions.min_shift_px``), ``gated`` (N, F) LEDs
    rejected; ``nis`` (N, F, L) each LED's ``νᵀS⁻¹ν`` (NaN where not measured)."""

    t_s: np.ndarray
    q: np.ndarray
    p_m: np.ndarray
    v_m_s: np.ndarray
    bg: np.ndarray
    ba: np.ndarray
    td_s: np.ndarray
    cov: np.ndarray
    used: np.ndarray
    gated: np.ndarray
    nis: np.ndarray
    held: np.ndarray


def initial_state(q, p_m, v_m_s, cov, *, t_s: float = 0.0, bg=None, ba=None, td_s=None) -> State:
    """A :class:`State` (biases and offset default to 0)."""
    n = np.asarray(q).shape[0]
    zeros = np.zeros((n, 3))
    return State(np.asarray(q, float), np.asarray(p_m, float), np.asarray(v_m_s, float),
                 zeros.copy() if bg is None else np.asarray(bg, float),
                 zeros.copy() if ba is None else np.asarray(ba, float),
                 np.zeros(n) if td_s is None else np.asarray(td_s, float),
                 np.asarray(cov, float).copy(), np.full(n, float(t_s)))


def _interp(samples: np.ndarray, k: np.ndarray, frac: np.ndarray) -> np.ndarray:
    rows = np.arange(samples.shape[0])
    return (1 - frac)[:, None] * samples[rows, k] + frac[:, None] * samples[rows, k + 1]


def transition(rot: np.ndarray, s: np.ndarray, y: np.ndarray, h: np.ndarray, dim: int,
               rot_mid: np.ndarray | None = None):
    """Φ (N, D, D) over intervals ``h`` (N,) with ``rot = G_R_{I_k}``; see the module docstring.

    The bias blocks use ``rot_mid`` (default ``rot``), the rotation halfway through the interval
    (``(G_R_{I_k} + G_R_{I_k+1})/2`` to O(ω²h²)): with ``rot`` they are off by O(ω h).
    """
    mid = rot if rot_mid is None else rot_mid
    n = h.shape[0]
    phi = np.broadcast_to(np.eye(dim), (n, dim, dim)).copy()
    rs, ry = np.einsum("nij,nj->ni", rot, s), np.einsum("nij,nj->ni", rot, y)
    hh = h[:, None, None]
    phi[:, 3:6, 0:3] = -jpl.skew(ry)
    phi[:, 3:6, 6:9] = hh * np.eye(3)
    phi[:, 6:9, 0:3] = -jpl.skew(rs)
    if dim >= 15:
        phi[:, 0:3, 9:12] = -mid * hh
        phi[:, 6:9, 9:12] = jpl.skew(rs) @ mid * hh / 2
        phi[:, 3:6, 9:12] = jpl.skew(ry) @ mid * hh / 3
        phi[:, 6:9, 12:15] = -mid * hh
        phi[:, 3:6, 12:15] = -mid * hh**2 / 2
    return phi


def noise(h: np.ndarray, dim: int, imu: Imu, options: FilterOptions) -> np.ndarray:
    """Discrete process noise (N, D, D) over intervals ``h`` (N,) (white noise, bias walks)."""
    ga, gg = imu.accel_density**2, imu.gyro_density**2
    hh = h[:, None, None]
    eye = np.eye(3)
    q = np.zeros((h.shape[0], dim, dim))
    q[:, 0:3, 0:3] = gg * hh * eye
    q[:, 3:6, 3:6] = ga * hh**3 / 3 * eye
    q[:, 3:6, 6:9] = q[:, 6:9, 3:6] = ga * hh**2 / 2 * eye
    q[:, 6:9, 6:9] = ga * hh * eye
    if dim >= 15:
        q[:, 9:12, 9:12] = options.bias_walk_gyro**2 * hh * eye
        q[:, 12:15, 12:15] = options.bias_walk_accel**2 * hh * eye
    return q


def propagate_to(state: State, target_s: np.ndarray, imu: Imu, options: FilterOptions) -> State:
    """Propagate every trial from ``state.t_s`` to ``max(state.t_s, target_s)`` (N,).

    Each trial steps to its next IMU sample (or its target) at a time; samples are linearly
    interpolated inside an interval and corrected by the estimated biases.
    """
    dim = state.cov.shape[-1]
    last = imu.gyro_rad_s.shape[1] - 2
    target = np.maximum(state.t_s, target_s)
    rate = imu.rate_hz
    while np.any(state.t_s < target - 1e-12):
        pos = (state.t_s - imu.t0_s) * rate
        k = np.clip(np.floor(pos + 1e-9).astype(int), 0, last)
        end = np.minimum(target, imu.t0_s + (k + 1) / rate)
        h = np.maximum(end - state.t_s, 0.0)
        f0, f1 = pos - k, (end - imu.t0_s) * rate - k
        w0 = _interp(imu.gyro_rad_s, k, f0) - state.bg
        w1 = _interp(imu.gyro_rad_s, k, f1) - state.bg
        a0 = _interp(imu.accel_m_s2, k, f0) - state.ba
        a1 = _interp(imu.accel_m_s2, k, f1) - state.ba
        dq, s, y = relative_motion(w0, w1, a0, a1, h[:, None])
        q, p, v, rot = step(state.q, state.p_m, state.v_m_s, dq, s, y, h[:, None])
        mid = 0.5 * (rot + np.swapaxes(jpl.to_matrix(q), -1, -2))
        phi = transition(rot, s, y, h, dim, mid)
        cov = phi @ state.cov @ np.swapaxes(phi, -1, -2) + noise(h, dim, imu, options)
        state = State(q, p, v, state.bg, state.ba, state.td_s, cov, end)
    return state


def _rate_at(state: State, imu: Imu) -> np.ndarray:
    """Bias-corrected body rate ω (N, 3) at the state's time."""
    pos = (state.t_s - imu.t0_s) * imu.rate_hz
    k = np.clip(np.floor(pos + 1e-9).astype(int), 0, imu.gyro_rad_s.shape[1] - 2)
    return _interp(imu.gyro_rad_s, k, pos - k) - state.bg


def _correct(state: State, dx: np.ndarray, cov: np.ndarray) -> State:
    dim = cov.shape[-1]
    q = jpl.normalize(jpl.multiply(state.q, jpl.small_angle(dx[:, 0:3])))
    bg, ba, td = state.bg, state.ba, state.td_s
    if dim >= 15:
        bg, ba = bg + dx[:, 9:12], ba + dx[:, 12:15]
    if dim == 16:
        td = td + dx[:, 15]
    return State(q, state.p_m + dx[:, 3:6], state.v_m_s + dx[:, 6:9], bg, ba, td,
                 0.5 * (cov + np.swapaxes(cov, -1, -2)), state.t_s)


def kalman(state: State, innov: np.ndarray, h: np.ndarray, r: np.ndarray, mask: np.ndarray,
           gate: float | None, force: np.ndarray | None = None):
    """Joseph-form update where ``mask`` (N,) and the gate (or ``force`` (N,)) allow; returns
    ``(state, nis, accepted)``."""
    dim = state.cov.shape[-1]
    ph = state.cov @ np.swapaxes(h, -1, -2)
    s = h @ ph + r
    innov = np.where(mask[:, None], innov, 0.0)
    nis = np.einsum("ni,ni->n", innov, np.linalg.solve(s, innov[..., None])[..., 0])
    passed = nis <= gate if gate is not None else np.ones_like(mask)
    accepted = mask & (passed | (False if force is None else force))
    gain = np.swapaxes(np.linalg.solve(s, np.swapaxes(ph, -1, -2)), -1, -2)
    gain = np.where(accepted[:, None, None], gain, 0.0)
    dx = np.einsum("nij,nj->ni", gain, innov)
    a = np.eye(dim) - gain @ h
    cov = a @ state.cov @ np.swapaxes(a, -1, -2) + gain @ r @ np.swapaxes(gain, -1, -2)
    return _correct(state, dx, cov), np.where(mask, nis, np.nan), accepted


def _led_model(state: State, led_m: np.ndarray, imu: Imu, extrinsics: Extrinsics,
               outline_m: np.ndarray | None = None):
    """Each trial's predicted normalized coordinates (N, 2) of its LED ``led_m`` (N, 3) and the
    Jacobian H (N, 2, D) at ``state``; with ``outline_m`` (N, K, 3) the coordinates are those of
    the centroid of the outline's image (trials whose outline is NaN keep the centre's)."""
    n, dim = state.q.shape[0], state.cov.shape[-1]
    nine = FilterState(state.q, state.p_m, state.v_m_s, state.cov[:, :9, :9])
    z_hat, h9 = measurement_model(nine, led_m[:, None], extrinsics)
    h = np.zeros((n, 2, dim))
    h[..., :9] = h9[:, 0]
    if dim == 16:
        imu_from_world = jpl.to_matrix(state.q)
        rel = led_m - state.p_m
        omega = _rate_at(state, imu)
        d_imu = (-np.cross(omega, np.einsum("nij,nj->ni", imu_from_world, rel))
                 - np.einsum("nij,nj->ni", imu_from_world, state.v_m_s))
        d_cam = d_imu @ extrinsics.camera_from_imu.T
        pc = np.einsum("nij,nj->ni", extrinsics.camera_from_imu @ imu_from_world, rel) \
            + extrinsics.imu_in_camera_m
        x, yy, zz = pc[:, 0], pc[:, 1], pc[:, 2]
        h[:, 0, 15] = d_cam[:, 0] / zz - x * d_cam[:, 2] / zz**2
        h[:, 1, 15] = d_cam[:, 1] / zz - yy * d_cam[:, 2] / zz**2
    z = z_hat[:, 0]
    if outline_m is not None:
        with np.errstate(invalid="ignore", divide="ignore"):       # NaN rows: point LEDs
            centroid = outline_centroid(state, outline_m, extrinsics)
        z = np.where(np.isfinite(outline_m[:, :1, 0]), centroid, z)
    return z, h


def outline_centroid(state: State, outline_m: np.ndarray, extrinsics: Extrinsics = FRONT_CAMERA
                     ) -> np.ndarray:
    """Normalized coordinates (N, 2) of the area centroid of each trial's outline polygon
    ``outline_m`` (N, K, 3, world) as the camera at ``state`` images it (the shoelace formula;
    normalized coordinates are an affine map of pixels, which keeps centroids)."""
    cam_from_world = extrinsics.camera_from_imu @ jpl.to_matrix(state.q)
    pc = np.einsum("nij,nkj->nki", cam_from_world, outline_m - state.p_m[:, None]) \
        + extrinsics.imu_in_camera_m
    u, v = pc[..., 0] / pc[..., 2], pc[..., 1] / pc[..., 2]
    u1, v1 = np.roll(u, -1, -1), np.roll(v, -1, -1)
    cross = u * v1 - u1 * v
    area6 = 3 * cross.sum(-1)
    return np.stack([((u + u1) * cross).sum(-1) / area6, ((v + v1) * cross).sum(-1) / area6], -1)


def _difference(a: State, b: State) -> np.ndarray:
    """The error-state vector ``a ⊖ b`` (N, D), the inverse of :func:`_correct`."""
    dq = jpl.multiply(jpl.conjugate(b.q), a.q)
    parts = [2 * dq[:, :3] / dq[:, 3:], a.p_m - b.p_m, a.v_m_s - b.v_m_s]
    dim = b.cov.shape[-1]
    if dim >= 15:
        parts += [a.bg - b.bg, a.ba - b.ba]
    if dim == 16:
        parts.append((a.td_s - b.td_s)[:, None])
    return np.concatenate(parts, -1)


def measurement_noise(pixels: np.ndarray, frames: Frames) -> tuple[np.ndarray, np.ndarray]:
    """Normalized coordinates (N, 2) of centroids ``pixels`` (N, 2) and their covariance
    (N, 2, 2): ``J⁻¹ diag(σ_x², σ_y²) J⁻ᵀ`` with J the distortion's Jacobian (px per unit)."""
    z = undistort(pixels, frames.camera)
    _, jac = distort(z, frames.camera, jacobian=True)
    jinv = np.linalg.inv(jac)
    sigma = np.broadcast_to(np.asarray(frames.pixel_sigma_px, dtype=float), (2,))
    return z, jinv @ np.diag(sigma**2) @ np.swapaxes(jinv, -1, -2)


def led_update(state: State, led_m: np.ndarray, pixels: np.ndarray, mask: np.ndarray, *,
               frames: Frames, imu: Imu, options: FilterOptions,
               extrinsics: Extrinsics = FRONT_CAMERA, force: np.ndarray | None = None,
               outline_m: np.ndarray | None = None):
    """Update with one LED per trial, at ``led_m`` (3,) or each trial's own (N, 3), with its
    centroids ``pixels`` (N, 2) where ``mask`` (N,); ``force`` (N,) accepts it whatever the gate
    says; ``outline_m`` (N, K, 3) its outline (used with ``options.outline_centroids``). The gate
    and the returned NIS use the first linearisation; with ``options.update_iterations`` > 1 the
    update is iterated (see the module docstring)."""
    n = state.q.shape[0]
    led_m = np.broadcast_to(np.asarray(led_m, dtype=float), (n, 3))
    z, r = measurement_noise(np.where(mask[:, None], pixels, frames.camera.cx_px), frames)
    outline_m = outline_m if options.outline_centroids else None
    z_hat, h = _led_model(state, led_m, imu, extrinsics, outline_m)
    gate = None if options.gate_probability is None else chi2.ppf(options.gate_probability, 2)
    new, nis, accepted = kalman(state, z - z_hat, h, r, mask, gate, force)
    for _ in range(options.update_iterations - 1):
        dx = _difference(new, state)
        z_i, h_i = _led_model(new, led_m, imu, extrinsics, outline_m)
        new = kalman(state, z - z_i + np.einsum("nij,nj->ni", h_i, dx), h_i, r, accepted,
                     None)[0]
    return new, nis, accepted


def mag_update(state: State, mag_ut: np.ndarray, sigma_ut: float, *,
               earth_field_ut=EARTH_FIELD_UT) -> State:
    """Magnetometer update with samples (N, 3) in µT."""
    n, dim = state.q.shape[0], state.cov.shape[-1]
    imu_from_world = jpl.to_matrix(state.q)
    field_m = np.asarray(earth_field_ut, float)
    h = np.zeros((n, 3, dim))
    h[..., 0:3] = imu_from_world @ jpl.skew(field_m)
    innov = mag_ut - imu_from_world @ field_m
    r = np.broadcast_to(sigma_ut**2 * np.eye(3), (n, 3, 3))
    return kalman(state, innov, h, r, np.ones(n, bool), None)[0]


def run(initial: State, imu: Imu, frames: Frames, *, options: FilterOptions | str = "improved",
        extrinsics: Extrinsics = FRONT_CAMERA, record_delay_s: float | None = None) -> Run:
    """Filter every frame in order: each LED at its own time, then record at ``t_f +
    record_delay_s`` (default: the frame's readout, so every timing records at the same times).
    """
    options = filter_options(options)
    if initial.cov.shape[-1] != options.dim:
        raise ParameterError("initial.cov", initial.cov.shape, f"(N, {options.dim}, "
                             f"{options.dim}) for these filter options")
    cam = frames.camera
    delay = cam.height * frames.row_time_s + frames.exposure_s \
        if record_delay_s is None else record_delay_s
    n, nf, nl = frames.pixels.shape[:3]
    out = {k: [] for k in ("t_s", "q", "p_m", "v_m_s", "bg", "ba", "td_s", "cov")}
    used, gated, held = (np.zeros((n, nf), int) for _ in range(3))
    nis = np.full((n, nf, nl), np.nan)
    streak = np.zeros((n, nl), int)              # consecutive frames each LED was gated
    trials = np.arange(n)
    fused_px = np.full((n, nl, 2), np.nan)       # each LED's last fused centroid and its time
    fused_s = np.full((n, nl), -np.inf)
    state = initial
    use_mag = options.magnetometer_sigma_ut is not None
    if use_mag and imu.mag_ut is None:
        raise ParameterError("imu.mag_ut", None, "magnetometer samples (magnetometer on)")
    for f, t_f in enumerate(frames.t_s):
        px = frames.pixels[:, f]
        seen = np.isfinite(px).all(-1)                                   # (N, L)
        if options.min_shift_px is not None:
            moved = ~(np.linalg.norm(px - fused_px, axis=-1) < options.min_shift_px)
            hold = seen & ~moved & (t_f - fused_s < options.max_hold_s)
            held[:, f] = hold.sum(1)
            seen &= ~hold
        offset = (px[..., 1] * frames.row_time_s + frames.exposure_s / 2
                  if options.timing == "rolling" else np.zeros((n, nl)))
        times = t_f + np.nan_to_num(offset) + state.td_s[:, None]
        if use_mag:
            state = propagate_to(state, np.full(n, t_f) + state.td_s, imu, options)
            k = np.clip(np.round((state.t_s - imu.t0_s) * imu.rate_hz).astype(int), 0,
                        imu.mag_ut.shape[1] - 1)
            state = mag_update(state, imu.mag_ut[np.arange(n), k], options.magnetometer_sigma_ut)
        # Each trial takes its own LEDs in its own time order (trials see different LEDs when
        # detections differ): update j uses every trial's j-th earliest LED.
        ranked = np.argsort(np.where(seen, times, np.inf), axis=1, kind="stable")
        for j in range(int(seen.sum(1).max(initial=0))):
            led = ranked[:, j]
            mask = seen[trials, led]
            target = np.where(mask, times[trials, led], state.t_s)
            state = propagate_to(state, target, imu, options)
            state, nis_j, ok = led_update(
                state, frames.led_positions_m[led], px[trials, led], mask, frames=frames, imu=imu,
                options=options, extrinsics=extrinsics,
                force=streak[trials, led] >= options.max_gated_frames,
                outline_m=None if frames.led_outlines_m is None else frames.led_outlines_m[led])
            hit = (trials[mask], led[mask])
            nis[hit[0], f, hit[1]] = nis_j[mask]
            fused = (trials[ok], led[ok])
            fused_px[fused], fused_s[fused] = px[fused], t_f
            used[:, f] += ok
            gated[:, f] += mask & ~ok
            streak[hit] = np.where(ok[mask], 0, streak[hit] + 1)
        state = propagate_to(state, np.full(n, t_f + delay), imu, options)
        for key in out:
            out[key].append(getattr(state, key))
    stacked = {k: np.stack(v, 1) for k, v in out.items()}
    return Run(used=used, gated=gated, nis=nis, held=held, **stacked)
