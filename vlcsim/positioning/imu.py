"""IMU and camera-frame simulation for positioning: analytic trajectories, sensor samples, noise.

Trajectories are sums of sinusoids in position and in Z-Y-X Euler angles
(``G_R_I = Rz(yaw) Ry(pitch) Rx(roll)``), so velocity, acceleration and the body angular rate are
exact closed forms and ideal gyroscope/accelerometer samples carry no numerical error.

Sensor models (thesis Eq. 4.13–4.14, 4.8), in the body (IMU) frame of
:mod:`vlcsim.positioning.geometry` (world z up, ``g = (0, 0, −9.80665)``)::

    gyro   ω_m = ω + b_g + n_g
    accel  a_m = I_R_G (a − g) + b_a + n_a
    mag    m_m = I_R_G m_G + n_m

White noise: a continuous density σ_c (per √Hz) sampled at ``rate_hz`` has discrete standard
deviation ``σ_d = σ_c · √rate_hz`` (the convention of the thesis §4.5.2: BMI160 accelerometer
180 µg/√Hz → 0.0018 m/s²/√Hz → 0.018 m/s² at 100 Hz; gyroscope 0.007 °/s/√Hz →
1.22e-4 rad/s/√Hz → 1.22e-3 rad/s). Biases are constant per trial, drawn from N(0, σ_b²).

Camera frames: at ``rate_hz`` (10 fps by default) every LED is projected with the true pose; it
is *visible* when it lies in front of the camera, images inside the frame, and the frame is not in
a *blocked* interval (a hand over the camera). Measured centroids add N(0, σ_px²) per axis.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vlcsim.camera import CameraPreset, get_preset
from vlcsim.errors import ParameterError, check_int, check_non_negative, check_positive
from vlcsim.positioning import quaternion as jpl
from vlcsim.positioning.geometry import (
    FRONT_CAMERA,
    GRAVITY_M_S2,
    Extrinsics,
    in_view,
    led_in_camera,
    project,
)

STANDARD_GRAVITY_M_S2 = 9.80665
#: Earth's field (µT) in the world frame (x east, y north, z up), about that of Riverside, CA.
EARTH_FIELD_UT = np.array([0.0, 23.5, -39.5])


@dataclass(frozen=True)
class SinusoidSum:
    """``f(t) = offset + rate·t + Σ_i A_i sin(w_i t + φ_i)`` with exact derivatives.

    ``amplitudes``, ``angular_rates_rad_s`` and ``phases_rad`` are equal-length tuples.
    """

    offset: float = 0.0
    rate: float = 0.0
    amplitudes: tuple = ()
    angular_rates_rad_s: tuple = ()
    phases_rad: tuple = ()

    def __call__(self, t_s: np.ndarray, order: int = 0) -> np.ndarray:
        """The ``order``-th time derivative (0, 1 or 2) at ``t_s``."""
        t = np.asarray(t_s, dtype=float)
        a = np.asarray(self.amplitudes, dtype=float)
        w = np.asarray(self.angular_rates_rad_s, dtype=float)
        arg = np.multiply.outer(t, w) + np.asarray(self.phases_rad, dtype=float)
        if order == 0:
            return self.offset + self.rate * t + (a * np.sin(arg)).sum(-1)
        if order == 1:
            return self.rate + (a * w * np.cos(arg)).sum(-1)
        if order == 2:
            return -(a * w**2 * np.sin(arg)).sum(-1)
        raise ParameterError("order", order, "0, 1 or 2")


@dataclass(frozen=True)
class TrajectorySamples:
    """True states at ``t_s`` (K,): positions/velocities/accelerations (K, 3) in the world (m,
    m/s, m/s²), ``world_from_body`` ``G_R_I`` (K, 3, 3), JPL ``quaternion`` ``I_q_G`` (K, 4) and
    the body angular rate ``angular_velocity_rad_s`` (K, 3) in the body frame."""

    t_s: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    acceleration_m_s2: np.ndarray
    world_from_body: np.ndarray
    quaternion: np.ndarray
    angular_velocity_rad_s: np.ndarray


@dataclass(frozen=True)
class Trajectory:
    """A 6-DoF body trajectory: three :class:`SinusoidSum` positions and Z-Y-X Euler angles."""

    x: SinusoidSum
    y: SinusoidSum
    z: SinusoidSum
    yaw: SinusoidSum
    pitch: SinusoidSum
    roll: SinusoidSum
    start_ramp_s: float = 0.0

    def warp(self, t_s: np.ndarray):
        """Time warp ``(τ, τ', τ'')`` that starts the motion from rest.

        Over ``[0, start_ramp_s]`` the pace ``τ'`` rises as the quintic smoothstep
        ``10u³ − 15u⁴ + 6u⁵`` (u = t/ramp), so velocity, acceleration, angular rate and angular
        acceleration are all zero at t = 0 (the phone is held steady, as the thesis's
        initialization asks); afterwards ``τ = t − ramp/2``.
        """
        t = np.asarray(t_s, dtype=float)
        ramp = self.start_ramp_s
        if ramp <= 0:
            return t, np.ones_like(t), np.zeros_like(t)
        u = np.clip(t / ramp, 0.0, 1.0)
        inside = t < ramp
        tau = np.where(inside, ramp * u**4 * (2.5 - 3 * u + u**2), t - ramp / 2)
        pace = np.where(inside, u**3 * (10 - 15 * u + 6 * u**2), 1.0)
        dpace = np.where(inside, 30 * u**2 * (1 - u) ** 2 / ramp, 0.0)
        return tau, pace, dpace

    def sample(self, t_s) -> TrajectorySamples:
        """Exact states at the times ``t_s`` (s)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        tau, pace, dpace = self.warp(t)
        axes = (self.x, self.y, self.z)
        pos = np.stack([c(tau) for c in axes], -1)
        vel = np.stack([c(tau, 1) * pace for c in axes], -1)
        acc = np.stack([c(tau, 2) * pace**2 + c(tau, 1) * dpace for c in axes], -1)
        psi, theta, phi = self.yaw(tau), self.pitch(tau), self.roll(tau)
        dpsi, dtheta, dphi = (a(tau, 1) * pace for a in (self.yaw, self.pitch, self.roll))
        cps, sps, cth, sth, cph, sph = (np.cos(psi), np.sin(psi), np.cos(theta), np.sin(theta),
                                        np.cos(phi), np.sin(phi))
        rot = np.stack([
            np.stack([cps * cth, cps * sth * sph - sps * cph, cps * sth * cph + sps * sph], -1),
            np.stack([sps * cth, sps * sth * sph + cps * cph, sps * sth * cph - cps * sph], -1),
            np.stack([-sth, cth * sph, cth * cph], -1)], -2)
        # Body rate of Rz(ψ)Ry(θ)Rx(φ): ω_b = [φ̇ − ψ̇ sθ, θ̇ cφ + ψ̇ cθ sφ, −θ̇ sφ + ψ̇ cθ cφ].
        omega = np.stack([dphi - dpsi * sth, dtheta * cph + dpsi * cth * sph,
                          -dtheta * sph + dpsi * cth * cph], -1)
        quat = jpl.from_matrix(np.swapaxes(rot, -1, -2))
        return TrajectorySamples(t, pos, vel, acc, rot, quat, omega)


def handheld_walk(*, centre_m=(0.0, 0.0), height_m: float = 1.2, radius_m: float = 0.55,
                  loop_period_s: float = 40.0, step_frequency_hz: float = 1.8,
                  start_ramp_s: float = 4.0) -> Trajectory:
    """A smooth hand-held walk around the vertical through ``centre_m`` (an LED), screen up.

    The phone circles at ``radius_m`` (modulated by ±0.35 m so the LED leaves the view now and
    then), bobs ±2 cm at the step frequency, its heading follows the loop, and it tilts by about
    ±2° (pitch/roll/yaw wobble at 0.08–0.27 Hz, distinct frequencies). Tilt is kept gentle
    because the thesis's linear interpolation of IMU samples has a second-order rectified
    ("sculling") error ∝ Δt²·ω²·A²: ±3° step sway at 1.8 Hz alone would drift ~2 cm in 2 min at
    100 Hz even with a perfect IMU (docs/positioning.md). It starts from rest and speeds up
    over ``start_ramp_s`` (see :meth:`Trajectory.warp`).
    """
    radius_m = check_positive("radius_m", radius_m, "m")
    height_m = check_positive("height_m", height_m, "m")
    w = 2 * np.pi / check_positive("loop_period_s", loop_period_s, "s")
    ws = 2 * np.pi * check_positive("step_frequency_hz", step_frequency_hz, "Hz")
    cx, cy = (float(c) for c in centre_m)
    return Trajectory(
        x=SinusoidSum(cx, 0.0, (radius_m, 0.35, 0.05), (w, 2.7 * w, 0.9), (np.pi / 2, 0.3, 1.0)),
        y=SinusoidSum(cy, 0.0, (radius_m, 0.25, 0.04), (w, 3.3 * w, 0.7), (0.0, 1.1, 2.0)),
        z=SinusoidSum(height_m, 0.0, (0.02, 0.06), (ws, 0.25), (0.0, 0.5)),
        yaw=SinusoidSum(np.pi, w, (0.04,), (0.5,), (0.0,)),
        pitch=SinusoidSum(0.0, 0.0, (0.04,), (0.9,), (0.4,)),
        roll=SinusoidSum(0.0, 0.0, (0.03,), (1.7,), (2.0,)),
        start_ramp_s=check_non_negative("start_ramp_s", start_ramp_s, "s"),
    )


@dataclass(frozen=True)
class ImuNoise:
    """Sensor noise: white-noise densities, per-trial constant bias σ, magnetometer σ.

    Defaults are the BMI160 (thesis §4.5.2): accelerometer 180 µg/√Hz, gyroscope
    0.007 °/s/√Hz, no bias (calibrated), magnetometer 0.3 µT per sample.
    """

    accel_density_m_s2_rt_hz: float = 180e-6 * STANDARD_GRAVITY_M_S2
    gyro_density_rad_s_rt_hz: float = float(np.radians(0.007))
    accel_bias_sigma_m_s2: float = 0.0
    gyro_bias_sigma_rad_s: float = 0.0
    mag_sigma_ut: float = 0.3

    def __post_init__(self):
        for name in ("accel_density_m_s2_rt_hz", "gyro_density_rad_s_rt_hz",
                     "accel_bias_sigma_m_s2", "gyro_bias_sigma_rad_s", "mag_sigma_ut"):
            check_non_negative(name, getattr(self, name))

    def discrete_sigma(self, rate_hz: float) -> tuple[float, float]:
        """Per-sample σ ``(accel m/s², gyro rad/s)`` at ``rate_hz``: ``σ_d = σ_c·√rate``."""
        root = np.sqrt(check_positive("rate_hz", rate_hz, "Hz"))
        return self.accel_density_m_s2_rt_hz * root, self.gyro_density_rad_s_rt_hz * root

    @classmethod
    def noise_free(cls) -> ImuNoise:
        """An ideal IMU."""
        return cls(0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ImuData:
    """IMU samples for ``trials`` runs at the times ``t_s`` (K,): ``gyro_rad_s``,
    ``accel_m_s2``, ``mag_ut`` (N, K, 3) and the true per-trial biases (N, 3)."""

    t_s: np.ndarray
    rate_hz: float
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    mag_ut: np.ndarray
    gyro_bias_rad_s: np.ndarray
    accel_bias_m_s2: np.ndarray


def ideal_imu(truth: TrajectorySamples, *, earth_field_ut=EARTH_FIELD_UT):
    """Noise-free ``(gyro, accel, mag)`` samples (K, 3) from the exact derivatives."""
    body_from_world = np.swapaxes(truth.world_from_body, -1, -2)
    accel = np.einsum("kij,kj->ki", body_from_world, truth.acceleration_m_s2 - GRAVITY_M_S2)
    mag = np.einsum("kij,j->ki", body_from_world, np.asarray(earth_field_ut, dtype=float))
    return truth.angular_velocity_rad_s, accel, mag


def simulate_imu(truth: TrajectorySamples, *, rate_hz: float, noise: ImuNoise = ImuNoise(),
                 trials: int = 1, rng: np.random.Generator,
                 earth_field_ut=EARTH_FIELD_UT) -> ImuData:
    """Noisy IMU samples at the times of ``truth`` (sampled at ``rate_hz``) for ``trials`` runs."""
    trials = check_int("trials", trials, 1)
    gyro0, accel0, mag0 = ideal_imu(truth, earth_field_ut=earth_field_ut)
    sa, sg = noise.discrete_sigma(rate_hz)
    shape = (trials,) + gyro0.shape
    bg = rng.normal(0.0, noise.gyro_bias_sigma_rad_s, (trials, 3))
    ba = rng.normal(0.0, noise.accel_bias_sigma_m_s2, (trials, 3))
    gyro = gyro0 + bg[:, None] + rng.normal(0.0, sg, shape)
    accel = accel0 + ba[:, None] + rng.normal(0.0, sa, shape)
    mag = mag0 + rng.normal(0.0, noise.mag_sigma_ut, shape)
    return ImuData(truth.t_s, float(rate_hz), gyro, accel, mag, bg, ba)


@dataclass(frozen=True)
class CameraFrames:
    """LED observations: frame times ``t_s`` (F,), ``visible`` (F, L) bool, measured centroids
    ``pixels`` (N, F, L, 2) (NaN where not visible) and the noise-free ``true_pixels`` (F, L, 2)."""

    t_s: np.ndarray
    visible: np.ndarray
    pixels: np.ndarray
    true_pixels: np.ndarray
    led_positions_m: np.ndarray
    pixel_sigma_px: float


def simulate_camera(truth: TrajectorySamples, led_positions_m, *,
                    camera: CameraPreset | None = None, extrinsics: Extrinsics = FRONT_CAMERA,
                    pixel_sigma_px: float = 4.0, blocked_s=(), trials: int = 1,
                    rng: np.random.Generator, margin_px: float = 2.0) -> CameraFrames:
    """Camera frames at the times of ``truth``: which LEDs are in view, and noisy centroids.

    ``blocked_s`` is a sequence of ``(start_s, end_s)`` intervals in which nothing is seen.
    """
    camera = camera or get_preset("generic640")
    trials = check_int("trials", trials, 1)
    pixel_sigma_px = check_non_negative("pixel_sigma_px", pixel_sigma_px, "px")
    leds = np.atleast_2d(np.asarray(led_positions_m, dtype=float))
    if leds.shape[-1] != 3:
        raise ParameterError("led_positions_m", leds.shape, "an (L, 3) array of positions in m")
    pts = led_in_camera(truth.world_from_body, truth.position_m, leds, extrinsics)
    true_px = project(pts, camera)
    visible = in_view(true_px, pts, camera, margin_px=margin_px)
    for start, end in blocked_s:
        visible &= ~((truth.t_s >= start) & (truth.t_s < end))[:, None]
    noisy = true_px[None] + rng.normal(0.0, pixel_sigma_px, (trials,) + true_px.shape)
    noisy = np.where(visible[None, ..., None], noisy, np.nan)
    return CameraFrames(truth.t_s, visible, noisy, np.where(visible[..., None], true_px, np.nan),
                        leds, pixel_sigma_px)


@dataclass(frozen=True)
class Scenario:
    """A positioning scenario: trajectory, LEDs, camera, rates and blocked intervals."""

    trajectory: Trajectory = field(default_factory=handheld_walk)
    led_positions_m: np.ndarray = field(default_factory=lambda: np.array([[0.0, 0.0, 2.8]]))
    camera: CameraPreset = field(default_factory=lambda: get_preset("generic640"))
    extrinsics: Extrinsics = FRONT_CAMERA
    imu_rate_hz: float = 100.0
    camera_rate_hz: float = 10.0
    blocked_s: tuple = ((30.0, 33.0), (75.0, 79.0))


def line_walk(*, centre_m=(0.0, 0.0), height_m: float = 1.2, speed_m_s: float = 1.0,
              amplitude_m: float = 1.0, heading_rad: float = 0.0, step_frequency_hz: float = 1.8,
              start_ramp_s: float = 2.0) -> Trajectory:
    """Walking back and forth along x through ``centre_m`` with peak speed ``speed_m_s``, screen up.

    ``x = cx + A sin(ω t)`` with ``ω = speed / A`` (mean speed 2/π of the peak), a ±5 cm sway in y,
    a ±2 cm bob at the step frequency, a constant heading and ±1–2° tilt wobble. For the
    rolling-shutter comparison: at 1 m/s a frame's readout spans centimetres of travel.
    """
    speed = check_positive("speed_m_s", speed_m_s, "m/s")
    amp = check_positive("amplitude_m", amplitude_m, "m")
    w = speed / amp
    ws = 2 * np.pi * check_positive("step_frequency_hz", step_frequency_hz, "Hz")
    cx, cy = (float(c) for c in centre_m)
    return Trajectory(
        x=SinusoidSum(cx, 0.0, (amp,), (w,), (0.0,)),
        y=SinusoidSum(cy, 0.0, (0.05,), (0.5 * w,), (0.3,)),
        z=SinusoidSum(check_positive("height_m", height_m, "m"), 0.0, (0.02,), (ws,), (0.0,)),
        yaw=SinusoidSum(float(heading_rad), 0.0, (0.03,), (0.4,), (0.0,)),
        pitch=SinusoidSum(0.0, 0.0, (0.02,), (0.9,), (0.4,)),
        roll=SinusoidSum(0.0, 0.0, (0.02,), (1.3,), (2.0,)),
        start_ramp_s=check_non_negative("start_ramp_s", start_ramp_s, "s"),
    )


@dataclass(frozen=True)
class RollingFrames:
    """Rolling-shutter LED observations: frame stamps ``t_s`` (F,) (exposure start of row 0 on
    the camera clock), the true times ``led_time_s`` (F, L) each LED was seen (its row's
    mid-exposure on the IMU clock), ``visible`` (F, L), noisy ``pixels`` (N, F, L, 2) (NaN where not
    visible) and ``true_pixels`` (F, L, 2)."""

    t_s: np.ndarray
    led_time_s: np.ndarray
    visible: np.ndarray
    pixels: np.ndarray
    true_pixels: np.ndarray
    led_positions_m: np.ndarray
    pixel_sigma_px: float


def rolling_pixels(trajectory, frame_start_s, led_positions_m, *, camera: CameraPreset,
                   row_time_s: float, exposure_s: float, extrinsics: Extrinsics = FRONT_CAMERA,
                   iterations: int = 4):
    """Where and when each LED images on a rolling-shutter camera: ``(pixels (F, L, 2), times
    (F, L), points in the camera (F, L, 3))``.

    Row ``v`` of a frame starting at ``t_f`` is exposed around ``t_f + v·τ_row + τ_exp/2``; the
    LED's row depends on the pose at that time, so the fixed point is iterated (the change per
    iteration is ``|dv/dt|·τ_row`` ≈ 1e-3 of the previous one for hand-held motion).
    """
    leds = np.atleast_2d(np.asarray(led_positions_m, dtype=float))
    t_f = np.asarray(frame_start_s, dtype=float)
    times = np.broadcast_to(t_f[:, None] + exposure_s / 2, t_f.shape + (leds.shape[0],)).copy()
    for _ in range(iterations):
        s = trajectory.sample(times.reshape(-1))
        pts = np.einsum("kji,kj->ki", s.world_from_body,
                        np.repeat(leds[None], t_f.size, 0).reshape(-1, 3) - s.position_m)
        pts = (pts @ extrinsics.camera_from_imu.T + extrinsics.imu_in_camera_m).reshape(
            times.shape + (3,))
        px = project(pts, camera)
        row = np.clip(np.nan_to_num(px[..., 1], nan=0.0), 0, camera.height - 1)
        times = t_f[:, None] + row * row_time_s + exposure_s / 2
    return px, times, pts


def simulate_rolling_camera(trajectory, frame_start_s, led_positions_m, *,
                            camera: CameraPreset | None = None, row_time_s: float,
                            exposure_s: float, extrinsics: Extrinsics = FRONT_CAMERA,
                            pixel_sigma_px: float = 4.0, blocked_s=(), trials: int = 1,
                            time_offset_s: float = 0.0, rng: np.random.Generator,
                            margin_px: float = 2.0) -> RollingFrames:
    """:func:`simulate_camera` for a rolling shutter: each LED is projected with the pose at its
    own row's time. The camera clock lags the IMU's by ``time_offset_s``: a frame stamped ``t``
    starts at ``t + time_offset_s``."""
    camera = camera or get_preset("generic640")
    trials = check_int("trials", trials, 1)
    stamps = np.asarray(frame_start_s, dtype=float)
    px, times, pts = rolling_pixels(trajectory, stamps + time_offset_s, led_positions_m,
                                    camera=camera, row_time_s=row_time_s, exposure_s=exposure_s,
                                    extrinsics=extrinsics)
    visible = in_view(px, pts, camera, margin_px=margin_px)
    for start, end in blocked_s:
        visible &= ~((stamps >= start) & (stamps < end))[:, None]
    noisy = px[None] + rng.normal(0.0, pixel_sigma_px, (trials,) + px.shape)
    noisy = np.where(visible[None, ..., None], noisy, np.nan)
    return RollingFrames(stamps, times, visible, noisy,
                         np.where(visible[..., None], px, np.nan),
                         np.atleast_2d(np.asarray(led_positions_m, float)), pixel_sigma_px)
