"""Monte Carlo evaluation of the LED + IMU EKF, vectorized across trials (thesis §4.6.3).

All trials share one true trajectory (:func:`vlcsim.positioning.imu.handheld_walk`) and LED layout; each trial
draws its own IMU noise, pixel noise and initial error (from the initial covariance ``P0``), all
from one seeded generator. Metrics follow the OpenVINS evaluation: per-step RMSE across trials,
average NEES per step with its two-sided 95% χ² band (``χ²_{0.025, 0.975}(N·d) / N`` for N
trials, d = 3), the fraction of steps whose average NEES lies in the band, and the fraction of
error components inside ±3σ.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np
from scipy.stats import chi2

from vlcsim.camera import get_preset
from vlcsim.errors import ParameterError, check_int, check_positive, check_range
from vlcsim.positioning import quaternion as jpl
from vlcsim.positioning.ekf import FilterState, error_state, run_filter
from vlcsim.positioning.geometry import FRONT_CAMERA
from vlcsim.positioning.imu import (
    ImuNoise,
    handheld_walk,
    line_walk,
    simulate_camera,
    simulate_imu,
    simulate_rolling_camera,
)

WALKS = ("loop", "line")

DEFAULT_LEDS_M = ((0.0, 0.0, 2.8),)

#: Memory a Monte Carlo may plan to use; larger settings are refused before any work (bytes).
MEMORY_LIMIT_BYTES = 4 * 2**30
#: Peak bytes per trial and IMU sample, and per trial and camera frame (measured 0.89 kB and
#: 0.4 kB with 100 Hz IMU, 10 fps; rounded up).
BYTES_PER_SAMPLE, BYTES_PER_FRAME = 1024, 1024
#: LED coordinates are bounded so that positions keep millimetre resolution in float64 (m).
MAX_COORDINATE_M = 1e4


@dataclass(frozen=True)
class MonteCarloConfig:
    """The evaluated setting; defaults are the thesis's (one LED, 50 × 120 s, σ = 4 px, 10 fps,
    100 Hz, BMI160, initial position σ = 0.1 m). Angles in rad, positions in m.

    ``noise`` is the simulated IMU; ``filter_noise`` the one the filter assumes (``None``: the
    same, a well-tuned filter; another value mis-tunes it, for consistency checks);
    ``filter_pixel_sigma_px`` likewise for the pixel σ.

    ``filter`` names a configuration of :data:`vlcsim.positioning.filter.FILTERS` (``"thesis"``:
    9 states, frame time; ``"improved"``: biases, gating, rolling-shutter times) and ``timing``
    overrides its measurement timing (``"frame"``/``"rolling"``). The simulated camera is a
    rolling shutter with ``row_time_s`` (0: global shutter, every LED at the frame time) and
    ``exposure_s``; its clock lags the IMU's by ``time_offset_s`` (estimated when
    ``estimate_time_offset``). ``walk`` is ``"loop"`` (:func:`handheld_walk` around the first
    LED) or ``"line"`` (:func:`line_walk` at ``walk_speed_m_s``). ``magnetometer``: heading
    updates at each frame.
    """

    trials: int = 50
    duration_s: float = 120.0
    seed: int = 0
    imu_rate_hz: float = 100.0
    camera_rate_hz: float = 10.0
    pixel_sigma_px: float = 4.0
    camera: str = "generic640"
    led_positions_m: tuple = DEFAULT_LEDS_M
    noise: ImuNoise = field(default_factory=ImuNoise)
    filter_noise: ImuNoise | None = None
    sigma_position0_m: float = 0.1
    sigma_velocity0_m_s: float = 0.02
    sigma_angle0_rad: float = 1e-3
    blocked_s: tuple = ((30.0, 33.0), (75.0, 79.0))
    filter: str = "thesis"
    timing: str | None = None
    filter_pixel_sigma_px: float | None = None
    row_time_s: float = 0.0
    exposure_s: float = 0.0
    time_offset_s: float = 0.0
    estimate_time_offset: bool = False
    sigma_time_offset0_s: float = 0.01
    walk: str = "loop"
    walk_speed_m_s: float = 1.0
    magnetometer: bool = False

    def __post_init__(self):
        from vlcsim.errors import check_choice
        from vlcsim.positioning.filter import FILTERS, TIMINGS

        check_choice("filter", self.filter, FILTERS)
        if self.timing is not None:
            check_choice("timing", self.timing, TIMINGS)
        check_choice("walk", self.walk, WALKS)
        check_range("row_time_s", self.row_time_s, 0.0, 1e-2, unit="s")
        check_range("exposure_s", self.exposure_s, 0.0, 1.0, unit="s")
        check_range("time_offset_s", self.time_offset_s, -0.5, 0.5, unit="s")
        check_range("sigma_time_offset0_s", self.sigma_time_offset0_s, 1e-6, 0.5, unit="s")
        check_range("walk_speed_m_s", self.walk_speed_m_s, 1e-3, 10.0, unit="m/s")
        object.__setattr__(self, "trials", check_int("trials", self.trials, 1))
        check_int("seed", self.seed, 0)
        check_positive("imu_rate_hz", self.imu_rate_hz, "Hz")
        check_positive("camera_rate_hz", self.camera_rate_hz, "Hz")
        ratio = self.imu_rate_hz / self.camera_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ParameterError("camera_rate_hz", self.camera_rate_hz,
                                 f"a divisor of imu_rate_hz={self.imu_rate_hz:g}")
        if not check_positive("duration_s", self.duration_s, "s") >= 1.0 / self.camera_rate_hz:
            raise ParameterError("duration_s", self.duration_s,
                                 f"a value >= {1 / self.camera_rate_hz:g} s (one frame interval)")
        camera = get_preset(self.camera)
        # Below 1e-3 px the stacked innovation covariance of several LEDs is singular in float64;
        # above the image diagonal a centroid carries no information.
        diagonal = float(np.hypot(camera.width, camera.height))
        check_range("pixel_sigma_px", self.pixel_sigma_px, 1e-3, diagonal,
                    unit=f"px (up to the {camera.name} image diagonal)")
        if self.filter_pixel_sigma_px is not None:
            check_range("filter_pixel_sigma_px", self.filter_pixel_sigma_px, 1e-3, diagonal,
                        unit="px")
        # P0 must be positive definite (NEES); the angle error is a small rotation.
        check_range("sigma_position0_m", self.sigma_position0_m, 1e-6, 10.0, unit="m")
        check_range("sigma_velocity0_m_s", self.sigma_velocity0_m_s, 1e-6, 10.0, unit="m/s")
        check_range("sigma_angle0_rad", self.sigma_angle0_rad, 1e-9, 0.5, unit="rad")
        try:
            leds = np.asarray(self.led_positions_m, dtype=float)
        except (TypeError, ValueError):
            leds = np.empty(0)
        if leds.ndim != 2 or leds.shape[1] != 3 or not leds.size \
                or not np.all(np.abs(leds) <= MAX_COORDINATE_M):
            raise ParameterError("led_positions_m", self.led_positions_m,
                                 f"a non-empty list of (x, y, z) positions in m, each coordinate "
                                 f"in [-{MAX_COORDINATE_M:g}, {MAX_COORDINATE_M:g}]")
        self._check_memory()

    @property
    def estimated_bytes(self) -> float:
        """Peak memory of :func:`run_monte_carlo` for this setting, estimated before any work."""
        per_second = (BYTES_PER_SAMPLE * self.imu_rate_hz
                      + (BYTES_PER_FRAME + 64 * len(self.led_positions_m)) * self.camera_rate_hz)
        return per_second * self.duration_s * self.trials

    def _check_memory(self) -> None:
        """Refuse a run whose estimated peak exceeds :data:`MEMORY_LIMIT_BYTES`."""
        if self.estimated_bytes <= MEMORY_LIMIT_BYTES:
            return
        per_trial_second = self.estimated_bytes / (self.duration_s * self.trials)
        budget = f"memory limit {MEMORY_LIMIT_BYTES / 2**30:g} GiB"
        max_trials = int(MEMORY_LIMIT_BYTES // (per_trial_second * self.duration_s))
        if max_trials >= 1:
            raise ParameterError("trials", self.trials,
                                 f"an integer in [1, {max_trials}] for duration_s="
                                 f"{self.duration_s:g} ({budget})")
        max_duration = MEMORY_LIMIT_BYTES / (per_trial_second * self.trials)
        raise ParameterError("duration_s", self.duration_s,
                             f"a value in [{1 / self.camera_rate_hz:g}, {max_duration:.4g}] s for "
                             f"trials={self.trials} ({budget})")

    def to_dict(self) -> dict:
        """Plain dict, with the discrete noise σ added."""
        d = asdict(self)
        sa, sg = self.noise.discrete_sigma(self.imu_rate_hz)
        d["noise"]["accel_discrete_sigma_m_s2"] = sa
        d["noise"]["gyro_discrete_sigma_rad_s"] = sg
        d["led_positions_m"] = [list(map(float, p)) for p in self.led_positions_m]
        d["blocked_s"] = [list(b) for b in self.blocked_s]
        return d

    @property
    def options(self):
        """The filter's :class:`~vlcsim.positioning.filter.FilterOptions`."""
        from vlcsim.positioning.filter import FILTERS

        opts = FILTERS[self.filter]
        changes = {"timing": self.timing} if self.timing else {}
        if self.estimate_time_offset:
            changes |= {"estimate_biases": True, "estimate_time_offset": True}
        if self.magnetometer:
            changes["magnetometer_sigma_ut"] = self.noise.mag_sigma_ut
        return replace(opts, **changes)

    def trajectory(self):
        """The true trajectory (around / through the first LED)."""
        centre = tuple(np.asarray(self.led_positions_m, float)[0, :2])
        if self.walk == "line":
            return line_walk(centre_m=centre, speed_m_s=self.walk_speed_m_s)
        return handheld_walk(centre_m=centre)


@dataclass(frozen=True)
class MonteCarloResult:
    """Per-frame errors and statistics. Arrays over frames have length F; per-trial ones (N, F, ·).

    ``position_error_m``/``angle_error_rad`` are true − estimate (world frame), ``*_sigma`` the
    filter's 1σ, ``nees_*`` the trial-averaged NEES, ``nees_band`` its 95% interval.
    """

    config: MonteCarloConfig
    t_s: np.ndarray
    leds_visible: np.ndarray
    position_error_m: np.ndarray
    angle_error_rad: np.ndarray
    position_sigma_m: np.ndarray
    angle_sigma_rad: np.ndarray
    rmse_position_m: np.ndarray
    rmse_angle_rad: np.ndarray
    nees_position: np.ndarray
    nees_orientation: np.ndarray
    nees_band: tuple
    summary: dict


def _nees(err: np.ndarray, cov: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", err, np.linalg.solve(cov, err[..., None])[..., 0])


@dataclass(frozen=True)
class _Draws:
    """What both filter paths start from: the seeded generator (after the IMU's draws), the
    camera, the LEDs (L, 3), the IMU samples per frame, the IMU times (whole frames), the
    trajectory, its truth at those times and the simulated IMU."""

    rng: np.random.Generator
    camera: object
    leds: np.ndarray
    stride: int
    t_imu: np.ndarray
    trajectory: object
    truth: object
    imu: object


def _draw(config: MonteCarloConfig) -> _Draws:
    rng = np.random.default_rng(config.seed)
    stride = round(config.imu_rate_hz / config.camera_rate_hz)
    n_steps = int(round(config.duration_s * config.imu_rate_hz))
    n_steps -= n_steps % stride
    t_imu = np.arange(n_steps + 1) / config.imu_rate_hz
    trajectory = config.trajectory()
    truth = trajectory.sample(t_imu)
    imu = simulate_imu(truth, rate_hz=config.imu_rate_hz, noise=config.noise,
                       trials=config.trials, rng=rng)
    return _Draws(rng, get_preset(config.camera), np.asarray(config.led_positions_m, dtype=float),
                  stride, t_imu, trajectory, truth, imu)


def run_monte_carlo(config: MonteCarloConfig = MonteCarloConfig()) -> MonteCarloResult:
    """Simulate ``config.trials`` runs, filter them all at once and compute the statistics."""
    if (config.filter != "thesis" or config.row_time_s or config.time_offset_s
            or config.estimate_time_offset or config.magnetometer or config.timing == "rolling"):
        return _run_general(config)
    d = _draw(config)
    rng, camera, leds, stride, truth, imu = d.rng, d.camera, d.leds, d.stride, d.truth, d.imu
    frame_idx = np.arange(0, len(d.t_imu), stride)
    frame_truth = type(truth)(*(getattr(truth, f)[frame_idx] for f in truth.__dataclass_fields__))
    frames = simulate_camera(frame_truth, leds, camera=camera, extrinsics=FRONT_CAMERA,
                             pixel_sigma_px=config.pixel_sigma_px, blocked_s=config.blocked_s,
                             trials=config.trials, rng=rng)
    sig0 = _initial_sigma(config)
    p0 = np.diag(sig0**2)
    e0 = rng.normal(size=(config.trials, 9)) * sig0       # true = estimate ⊕ e0
    q0 = jpl.multiply(truth.quaternion[0], jpl.conjugate(jpl.small_angle(e0[:, 0:3])))
    initial = FilterState(jpl.normalize(q0), truth.position_m[0] - e0[:, 3:6],
                          truth.velocity_m_s[0] - e0[:, 6:9],
                          np.broadcast_to(p0, (config.trials, 9, 9)).copy())
    assumed = config.noise if config.filter_noise is None else config.filter_noise
    run = run_filter(initial, gyro_rad_s=imu.gyro_rad_s,
                     accel_m_s2=imu.accel_m_s2, imu_rate_hz=config.imu_rate_hz,
                     frame_pixels=frames.pixels, frame_visible=frames.visible,
                     frame_stride=stride, led_positions_m=leds, camera=camera,
                     pixel_sigma_px=_filter_sigma(config),
                     accel_density_m_s2_rt_hz=assumed.accel_density_m_s2_rt_hz,
                     gyro_density_rad_s_rt_hz=assumed.gyro_density_rad_s_rt_hz)
    err = error_state(frame_truth.quaternion[None], frame_truth.position_m[None],
                      frame_truth.velocity_m_s[None], run.q, run.p_m, run.v_m_s)
    return evaluate(config, run.t_s, frames.visible.sum(-1), err, run.cov)


def _initial_sigma(config: MonteCarloConfig) -> np.ndarray:
    return np.repeat([config.sigma_angle0_rad, config.sigma_position0_m,
                      config.sigma_velocity0_m_s], 3)


def _filter_sigma(config: MonteCarloConfig) -> float:
    return (config.pixel_sigma_px if config.filter_pixel_sigma_px is None
            else config.filter_pixel_sigma_px)


#: Smallest prior bias σ the filter assumes (m/s², rad/s) when the simulated biases are zero:
#: the bias covariance stays positive definite.
MIN_BIAS_SIGMA = (1e-4, 1e-6)


def initial_filter_state(config: MonteCarloConfig, truth0, rng: np.random.Generator, *,
                         t_s: float = 0.0):
    """Initial :class:`~vlcsim.positioning.filter.State` = truth ⊕ N(0, P0) per trial, biases and
    time offset estimated as 0 with their prior σ (the filter's noise model). ``truth0``: samples
    whose first entry is the truth shared by all trials, or a list of each trial's samples."""
    from vlcsim.positioning.filter import initial_state

    opts = config.options
    sig = list(_initial_sigma(config))
    assumed = config.noise if config.filter_noise is None else config.filter_noise
    if opts.estimate_biases:
        sig += [max(assumed.gyro_bias_sigma_rad_s, MIN_BIAS_SIGMA[1])] * 3
        sig += [max(assumed.accel_bias_sigma_m_s2, MIN_BIAS_SIGMA[0])] * 3
    if opts.estimate_time_offset:
        sig.append(config.sigma_time_offset0_s)
    sig = np.asarray(sig)
    e0 = rng.normal(size=(config.trials, 9)) * sig[:9]
    first = (lambda name: np.stack([getattr(s, name)[0] for s in truth0])) \
        if isinstance(truth0, list | tuple) else (lambda name: getattr(truth0, name)[0])
    q0 = jpl.multiply(first("quaternion"), jpl.conjugate(jpl.small_angle(e0[:, 0:3])))
    cov = np.broadcast_to(np.diag(sig**2), (config.trials, sig.size, sig.size))
    return initial_state(jpl.normalize(q0), first("position_m") - e0[:, 3:6],
                         first("velocity_m_s") - e0[:, 6:9], cov, t_s=t_s)


def run_errors(trajectory, run, *, gyro_bias=None, accel_bias=None, time_offset_s=0.0):
    """Errors of a :class:`~vlcsim.positioning.filter.Run` against ``trajectory`` at each
    recorded time: ``(err (N, F, 9), extra (N, F, 6 or 7) or None)``, extra = bias (gyro, accel)
    and time-offset errors when the run estimates them. ``trajectory``: one for all trials or a
    list of each trial's."""
    n, f = run.t_s.shape
    if isinstance(trajectory, list | tuple):
        samples = [tr.sample(run.t_s[i]) for i, tr in enumerate(trajectory)]
        q, p, v = (np.stack([getattr(s, k) for s in samples])
                   for k in ("quaternion", "position_m", "velocity_m_s"))
    else:
        truth = trajectory.sample(run.t_s.reshape(-1))
        q, p, v = (truth.quaternion.reshape(n, f, 4), truth.position_m.reshape(n, f, 3),
                   truth.velocity_m_s.reshape(n, f, 3))
    err = error_state(q, p, v, run.q, run.p_m, run.v_m_s)
    dim = run.cov.shape[-1]
    if dim < 15:
        return err, None
    extra = [np.asarray(gyro_bias)[:, None] - run.bg, np.asarray(accel_bias)[:, None] - run.ba]
    if dim == 16:
        extra.append((time_offset_s - run.td_s)[..., None])
    return err, np.concatenate(extra, -1)


def extra_summary(extra: np.ndarray, cov: np.ndarray) -> dict:
    """Bias / time-offset consistency at the last step: fraction of components within 3σ, the
    per-trial NEES of the 6 bias components, their final σ."""
    c = cov[:, -1, 9:, 9:]
    e = extra[:, -1]
    sig = np.sqrt(np.diagonal(c, axis1=-2, axis2=-1))
    out = {"bias_within_3sigma_fraction": float(np.mean(np.abs(e[:, :6]) <= 3 * sig[:, :6])),
           "bias_nees_mean_6dof": float(_nees(e[:, :6], c[:, :6, :6]).mean()),
           "final_gyro_bias_sigma_rad_s": sig[:, 0:3].mean(0).tolist(),
           "final_accel_bias_sigma_m_s2": sig[:, 3:6].mean(0).tolist()}
    if e.shape[-1] == 7:
        out |= {"time_offset_error_rmse_s": float(np.sqrt(np.mean(e[:, 6] ** 2))),
                "final_time_offset_sigma_s": float(sig[:, 6].mean())}
    return out


def _run_general(config: MonteCarloConfig) -> MonteCarloResult:
    """The general path: rolling-shutter camera, :func:`vlcsim.positioning.filter.run`."""
    from vlcsim.positioning import filter as fl

    d = _draw(config)
    rng, camera, leds, stride, trajectory, imu = (d.rng, d.camera, d.leds, d.stride, d.trajectory,
                                                  d.imu)
    # Frames stamped on the camera clock; the last one's readout must end inside the IMU data.
    stamps = d.t_imu[:-stride:stride] if len(d.t_imu) > 1 else d.t_imu[:1]
    frames = simulate_rolling_camera(trajectory, stamps, leds, camera=camera,
                                     row_time_s=config.row_time_s, exposure_s=config.exposure_s,
                                     pixel_sigma_px=config.pixel_sigma_px,
                                     blocked_s=config.blocked_s, trials=config.trials,
                                     time_offset_s=config.time_offset_s, rng=rng)
    initial = initial_filter_state(config, d.truth, rng)
    assumed = config.noise if config.filter_noise is None else config.filter_noise
    run = fl.run(initial,
                 fl.Imu(imu.gyro_rad_s, imu.accel_m_s2, config.imu_rate_hz,
                        assumed.accel_density_m_s2_rt_hz, assumed.gyro_density_rad_s_rt_hz,
                        mag_ut=imu.mag_ut),
                 fl.Frames(stamps, frames.pixels, leds, camera, config.row_time_s,
                           config.exposure_s, _filter_sigma(config)),
                 options=config.options)
    err, extra = run_errors(trajectory, run, gyro_bias=imu.gyro_bias_rad_s,
                            accel_bias=imu.accel_bias_m_s2, time_offset_s=config.time_offset_s)
    result = evaluate(config, stamps, frames.visible.sum(-1), err, run.cov[..., :9, :9])
    result.summary["gated_fraction"] = float(run.gated.sum() / max(1, (run.used + run.gated).sum()))
    if extra is not None:
        result.summary.update(extra_summary(extra, run.cov))
    return result


def evaluate(config: MonteCarloConfig, t_s: np.ndarray, leds_visible: np.ndarray,
             err: np.ndarray, cov: np.ndarray) -> MonteCarloResult:
    """Statistics of errors ``err`` (N, F, 9) against filter covariances ``cov`` (N, F, 9, 9)."""
    n = err.shape[0]
    e_th, e_p = err[..., 0:3], err[..., 3:6]
    c_th, c_p = cov[..., 0:3, 0:3], cov[..., 3:6, 3:6]
    sig_th = np.sqrt(np.diagonal(c_th, axis1=-2, axis2=-1))
    sig_p = np.sqrt(np.diagonal(c_p, axis1=-2, axis2=-1))
    nees_p = _nees(e_p, c_p).mean(0)
    nees_th = _nees(e_th, c_th).mean(0)
    band = (float(chi2.ppf(0.025, 3 * n) / n), float(chi2.ppf(0.975, 3 * n) / n))
    rmse_p = np.sqrt((np.linalg.norm(e_p, axis=-1) ** 2).mean(0))
    rmse_th = np.sqrt((np.linalg.norm(e_th, axis=-1) ** 2).mean(0))
    norm_p, norm_th = np.linalg.norm(e_p, axis=-1), np.linalg.norm(e_th, axis=-1)
    in_band = lambda x: float(np.mean((x >= band[0]) & (x <= band[1])))  # noqa: E731
    yaw_nees = (e_th[..., 2] ** 2 / c_th[..., 2, 2]).mean(0)
    summary = {
        "trials": n,
        "duration_s": float(t_s[-1]),
        "frames": int(t_s.size),
        "frames_with_led_fraction": float(np.mean(leds_visible > 0)),
        "max_position_error_m": float(norm_p.max()),
        "max_position_error_after_10s_m": (float(norm_p[:, t_s >= 10].max())
                                           if np.any(t_s >= 10) else None),
        "final_position_error_rmse_m": float(rmse_p[-1]),
        "rmse_position_m": float(np.sqrt(np.mean(rmse_p**2))),
        "max_orientation_error_rad": float(norm_th.max()),
        "rmse_orientation_rad": float(np.sqrt(np.mean(rmse_th**2))),
        "final_orientation_error_rmse_rad": float(rmse_th[-1]),
        "nees_band": list(band),
        "nees_position_mean": float(nees_p.mean()),
        "nees_orientation_mean": float(nees_th.mean()),
        "nees_yaw_mean_1dof": float(yaw_nees.mean()),
        "nees_position_in_band_fraction": in_band(nees_p),
        "nees_orientation_in_band_fraction": in_band(nees_th),
        "position_within_3sigma_fraction": float(np.mean(np.abs(e_p) <= 3 * sig_p)),
        "orientation_within_3sigma_fraction": float(np.mean(np.abs(e_th) <= 3 * sig_th)),
        "final_yaw_sigma_rad": float(np.sqrt(c_th[:, -1, 2, 2]).mean()),
        "final_roll_pitch_sigma_rad": float(np.sqrt(c_th[:, -1, 0, 0] + c_th[:, -1, 1, 1]).mean()
                                            / np.sqrt(2)),
    }
    return MonteCarloResult(config, t_s, leds_visible, e_p, e_th, sig_p, sig_th, rmse_p,
                            rmse_th, nees_p, nees_th, band, summary)


def format_report(result: MonteCarloResult) -> str:
    """The human-readable configuration, per-step RMSE (every 10 s) and summary."""
    cfg, s = result.config, result.summary
    sa, sg = cfg.noise.discrete_sigma(cfg.imu_rate_hz)
    lines = [
        "configuration",
        f"  trials × duration     {cfg.trials} × {cfg.duration_s:g} s, seed {cfg.seed}",
        f"  IMU                   {cfg.imu_rate_hz:g} Hz; accel {cfg.noise.accel_density_m_s2_rt_hz:.3e}"
        f" m/s²/√Hz → σ_d {sa:.3e} m/s²; gyro {cfg.noise.gyro_density_rad_s_rt_hz:.3e}"
        f" rad/s/√Hz → σ_d {sg:.3e} rad/s (σ_d = σ_c·√rate)",
        f"  biases (σ)            accel {cfg.noise.accel_bias_sigma_m_s2:g} m/s², gyro "
        f"{cfg.noise.gyro_bias_sigma_rad_s:g} rad/s ("
        + ("estimated" if cfg.options.estimate_biases else "not estimated") + f"); filter {cfg.filter}",
        f"  camera                {cfg.camera}, {cfg.camera_rate_hz:g} fps, pixel σ "
        f"{cfg.pixel_sigma_px:g} px, LEDs {len(cfg.led_positions_m)}",
        f"  blocked intervals     {list(cfg.blocked_s)} s; frames with an LED "
        f"{100 * s['frames_with_led_fraction']:.1f}%",
        f"  initial σ             angle {cfg.sigma_angle0_rad:g} rad, position "
        f"{cfg.sigma_position0_m:g} m, velocity {cfg.sigma_velocity0_m_s:g} m/s (per axis)",
        "",
        "   t (s)  LEDs  RMSE pos (m)  RMSE ori (rad)  NEES pos  NEES ori",
    ]
    every = max(1, int(round(10 * cfg.camera_rate_hz)))
    for i in sorted({*range(0, result.t_s.size, every), result.t_s.size - 1}):
        lines.append(f"  {result.t_s[i]:6.1f}  {result.leds_visible[i]:4d}  "
                     f"{result.rmse_position_m[i]:12.4f}  {result.rmse_angle_rad[i]:14.2e}  "
                     f"{result.nees_position[i]:8.2f}  {result.nees_orientation[i]:8.2f}")
    lo, hi = result.nees_band
    lines += [
        "",
        f"max position error      {s['max_position_error_m']:.4f} m (after 10 s: "
        + (f"{after:.4f} m" if (after := s["max_position_error_after_10s_m"]) is not None
           else "n/a") + "; thesis 0.1941 m)",
        f"RMSE position           {s['rmse_position_m']:.4f} m (final "
        f"{s['final_position_error_rmse_m']:.4f} m)",
        f"max orientation error   {s['max_orientation_error_rad']:.4f} rad (thesis 0.0018 rad);"
        f" final yaw σ {s['final_yaw_sigma_rad']:.2e} rad vs roll/pitch σ "
        f"{s['final_roll_pitch_sigma_rad']:.2e} rad",
        f"NEES position           mean {s['nees_position_mean']:.2f}, in 95% band "
        f"[{lo:.2f}, {hi:.2f}] on {100 * s['nees_position_in_band_fraction']:.1f}% of steps",
        f"NEES orientation        mean {s['nees_orientation_mean']:.2f}, in band on "
        f"{100 * s['nees_orientation_in_band_fraction']:.1f}% of steps (yaw alone, 1 dof: "
        f"{s['nees_yaw_mean_1dof']:.2f})",
        f"inside ±3σ              position {100 * s['position_within_3sigma_fraction']:.2f}%,"
        f" orientation {100 * s['orientation_within_3sigma_fraction']:.2f}% of components",
    ]
    return "\n".join(lines)


def plot_errors(result: MonteCarloResult, out_dir) -> list:
    """Thesis Fig. 4.16/4.17-style PNGs (error per axis, every trial, ±3σ) and NEES with its
    band; returns the written paths."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vlcsim.io import atomic_path

    out_dir = Path(out_dir)
    paths = []
    t = result.t_s
    for name, err, sig, unit in (("position", result.position_error_m, result.position_sigma_m,
                                  "m"),
                                 ("orientation", result.angle_error_rad, result.angle_sigma_rad,
                                  "rad")):
        fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        for i, ax in enumerate(axes):
            ax.plot(t, err[:, :, i].T, lw=0.4, alpha=0.5)
            bound = 3 * sig[:, :, i].mean(0)
            ax.plot(t, bound, "r--", t, -bound, "r--", lw=1.2)
            ax.set_ylabel(f"{'xyz'[i] if name == 'position' else 'δθ_' + 'xyz'[i]} ({unit})")
        axes[0].set_title(f"{name} error of {err.shape[0]} trials and ±3σ (red)")
        axes[-1].set_xlabel("t (s)")
        path = out_dir / f"ekf_{name}_error.png"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, format="png")
        plt.close(fig)
        paths.append(path)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(t, result.nees_position, lw=0.8, label="position NEES")
    ax.plot(t, result.nees_orientation, lw=0.8, label="orientation NEES")
    ax.axhspan(*result.nees_band, color="grey", alpha=0.3, label="95% χ² band")
    ax.set_yscale("log")
    ax.set_xlabel("t (s)")
    ax.legend(loc="upper right")
    path = out_dir / "ekf_nees.png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    paths.append(path)
    return paths
