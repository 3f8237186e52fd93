"""Thesis Fig. 4.8–4.13: IMU propagation of position and quaternion, without and with noise.

The thesis propagated a real 100 Hz IMU recording (its ref. [30], about 2 minutes, with
stereophotogrammetric ground truth); vlcsim has no recording and uses its own smooth hand-held
walk (:func:`vlcsim.positioning.imu.handheld_walk`) sampled at 100 Hz. A noise-free IMU
(:func:`~vlcsim.positioning.imu.simulate_imu` with :meth:`ImuNoise.noise_free`) and the BMI160
noise of §4.5.2 (:class:`~vlcsim.positioning.imu.ImuNoise`, several trials) are dead-reckoned
from the true initial state (:func:`vlcsim.positioning.propagation.dead_reckon`, the thesis's
Eq. 4.18–4.22) and compared with the truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vlcsim.report.entry import Entry, command, pick, pyplot, row, save_figure

NAME = "imu_propagation"
TITLE = "Fig. 4.8–4.13 — IMU propagation with and without noise"
RATE_HZ = 100.0


def _components(fig_axes, t, truth, estimate, labels, title):
    for i, ax in enumerate(fig_axes):
        ax.plot(t, truth[:, i], "k-", lw=1.2, label="ground truth")
        ax.plot(t, estimate[:, i], "r--", lw=0.9, label="IMU propagation")
        ax.set_ylabel(labels[i])
    fig_axes[0].set_title(title, fontsize=10)
    fig_axes[0].legend(fontsize=7, loc="upper right")
    fig_axes[-1].set_xlabel("t (s)")


def run(scale: str, out_dir, seed: int = 0) -> Entry:
    """Dead-reckon ideal and noisy IMU data; figures and rows (see module doc)."""
    from vlcsim.positioning import quaternion as jpl
    from vlcsim.positioning.imu import ImuNoise, handheld_walk, ideal_imu, simulate_imu
    from vlcsim.positioning.propagation import dead_reckon

    duration_s, trials = pick(scale, (20.0, 5), (120.0, 50), (120.0, 50))
    t = np.arange(int(round(duration_s * RATE_HZ)) + 1) / RATE_HZ
    truth = handheld_walk().sample(t)
    rng = np.random.default_rng(seed)
    noise = ImuNoise()
    start = {"dt_s": 1.0 / RATE_HZ, "q0": truth.quaternion[0], "p0_m": truth.position_m[0],
             "v0_m_s": truth.velocity_m_s[0]}
    runs = {}
    for label, n_trials, imu_noise in (("noise-free", 1, ImuNoise.noise_free()),
                                       ("BMI160 noise", trials, noise)):
        imu = simulate_imu(truth, rate_hz=RATE_HZ, noise=imu_noise, trials=n_trials, rng=rng)
        q, p, _ = dead_reckon(imu.gyro_rad_s, imu.accel_m_s2, **start)
        runs[label] = (imu, q, p)
    gyro0, accel0, _ = ideal_imu(truth)
    imu_noisy = runs["BMI160 noise"][0]
    accel_sigma = float(np.std(imu_noisy.accel_m_s2 - accel0))
    gyro_sigma = float(np.std(imu_noisy.gyro_rad_s - gyro0))
    pos_err = {k: np.linalg.norm(p - truth.position_m, axis=-1) for k, (_, _, p) in runs.items()}
    ang_err = {k: jpl.rotation_angle(truth.quaternion, q) for k, (_, q, _) in runs.items()}

    plt = pyplot()
    figures = []
    for label, stem in (("noise-free", "fig4_8_4_9"), ("BMI160 noise", "fig4_10_4_11")):
        _, q, p = runs[label]
        fig, axes = plt.subplots(4, 2, figsize=(10, 8), sharex=True)
        _components(axes[:3, 0], t, truth.position_m, p[0], ["x (m)", "y (m)", "z (m)"],
                    f"position, {label} IMU")
        _components(axes[:, 1], t, truth.quaternion, q[0], ["q1", "q2", "q3", "q4"],
                    f"quaternion (JPL), {label} IMU")
        axes[3, 0].plot(t, pos_err[label].T, lw=0.6)
        axes[3, 0].set_ylabel("|position error| (m)")
        axes[3, 0].set_xlabel("t (s)")
        fig.tight_layout()
        figures.append(save_figure(fig, Path(out_dir) / f"{stem}.png"))
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    axes[0].plot(t, pos_err["BMI160 noise"].T, lw=0.6)
    axes[0].set_ylabel("position error (m)")
    axes[0].set_title(f"error propagation, {trials} noisy trials (Fig. 4.12, 4.13)", fontsize=10)
    axes[1].plot(t, ang_err["BMI160 noise"].T, lw=0.6)
    axes[1].set_ylabel("rotation angle error (rad)")
    axes[1].set_xlabel("t (s)")
    fig.tight_layout()
    figures.append(save_figure(fig, Path(out_dir) / "fig4_12_4_13.png"))

    sa_c, sg_c = noise.accel_density_m_s2_rt_hz, noise.gyro_density_rad_s_rt_hz
    data = ("the thesis propagated a real IMU recording, vlcsim a simulated walk: the errors "
            "depend on the trajectory and the draw")
    noisy_p, noisy_a = pos_err["BMI160 noise"], ang_err["BMI160 noise"]
    quarter = t.size // 4
    rows = [
        row("accelerometer noise per sample (measured σ)", 0.02, accel_sigma, "m/s²",
            f"§4.5.2, p. 75: BMI160 180 µg/√Hz = {sa_c:.2e} m/s²/√Hz (thesis rounds to 0.002) "
            "× √100 Hz"),
        row("gyroscope noise per sample (measured σ)", 0.0015, gyro_sigma, "rad/s",
            f"§4.5.2, p. 75: BMI160 0.007 °/s/√Hz = {sg_c:.2e} rad/s/√Hz (thesis rounds to "
            "0.00015) × √100 Hz"),
        row(f"noise-free IMU: largest position error over {duration_s:g} s", None,
            float(pos_err["noise-free"].max()), "m",
            "Fig. 4.8, p. 73: 'approximation error … negligible' (no number); "
            "the interpolation's sculling error on this walk"),
        row(f"noise-free IMU: largest rotation error over {duration_s:g} s", None,
            float(ang_err["noise-free"].max()), "rad", "Fig. 4.9, p. 73 (no number)"),
        row(f"noisy IMU: RMS position error at {duration_s:g} s", None,
            float(np.sqrt(np.mean(noisy_p[:, -1] ** 2))), "m",
            f"Fig. 4.12, p. 78: 'errors … diverge' (no number); {trials} trials; {data}"),
        row(f"noisy IMU: RMS rotation error at {duration_s:g} s", None,
            float(np.sqrt(np.mean(noisy_a[:, -1] ** 2))), "rad",
            f"Fig. 4.13, p. 79 (no number); {trials} trials"),
        row("noisy IMU: position error growth, end / quarter time", None,
            float(np.sqrt(np.mean(noisy_p[:, -1] ** 2)) / np.sqrt(np.mean(noisy_p[:, quarter] ** 2))),
            "×", "p. 75: errors diverge as time increases (white accel noise alone grows as "
            "t^1.5, 8×; tilt from gyro noise leaks gravity, t^2.5, 32×)"),
    ]
    return Entry(NAME, TITLE, figures, rows, command(NAME, scale, seed),
                 summary=f"hand-held walk, {duration_s:g} s at {RATE_HZ:g} Hz, {trials} noisy "
                         "trials, BMI160 noise")
