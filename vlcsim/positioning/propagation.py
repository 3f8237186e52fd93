"""IMU propagation (thesis §4.5.1, Eq. 4.15–4.25, 4.45): RK4 quaternion, Simpson accelerometer.

Between two IMU samples ``t_k`` and ``t_{k+1} = t_k + Δt`` the bias-corrected rates are taken to
change linearly. The relative rotation ``I_{k+1}_q_{I_k}`` integrates ``q̇ = ½ Ω(ω) q`` (Eq. 4.16)
with fourth-order Runge–Kutta on each of four sub-steps of ``Δt/4``; its intermediate results give
``I_k_R_{I_τ}`` at τ = ¼, ½, 1, with which Simpson's rule gives (Eq. 4.24–4.25)::

    s_k = Δt/6 · (a_0 + 4 R_½ a_½ + R_1 a_1)
    y_k = Δt²/18 · (a_0 + 4 R_¼ a_¼ + R_½ a_½) + Δt/6 · s_k

and the state moves as (Eq. 4.18, 4.20, 4.22), with ``R = G_R_{I_k}``::

    q_{k+1} = I_{k+1}_q_{I_k} ⊗ q_k,  v_{k+1} = v_k + R s_k + g Δt,
    p_{k+1} = p_k + v_k Δt + R y_k + ½ g Δt².

Every function is batched over leading axes (trials, steps).
"""

from __future__ import annotations

import numpy as np

from vlcsim.positioning import quaternion as jpl
from vlcsim.positioning.geometry import GRAVITY_M_S2


def relative_motion(gyro0_rad_s: np.ndarray, gyro1_rad_s: np.ndarray, accel0_m_s2: np.ndarray,
                    accel1_m_s2: np.ndarray, dt_s: float):
    """``(Δq, s_k, y_k)`` over one IMU interval from bias-corrected samples at its two ends.

    ``Δq = I_{k+1}_q_{I_k}`` (..., 4); ``s_k`` (m/s) and ``y_k`` (m) are in the frame ``I_k``.
    """
    w0, w1 = np.asarray(gyro0_rad_s, float), np.asarray(gyro1_rad_s, float)
    h = dt_s / 4

    def rate(fraction):  # linear interpolation of ω over [t_k, t_{k+1}]
        return (1 - fraction) * w0 + fraction * w1

    q = np.zeros(w0.shape[:-1] + (4,))
    q[..., 3] = 1.0
    quarters = []
    for slot in range(4):
        wa, wm, wb = rate(slot / 4), rate((slot + 0.5) / 4), rate((slot + 1) / 4)
        k1 = 0.5 * jpl.omega_times(wa, q)
        k2 = 0.5 * jpl.omega_times(wm, q + 0.5 * h * k1)
        k3 = 0.5 * jpl.omega_times(wm, q + 0.5 * h * k2)
        k4 = 0.5 * jpl.omega_times(wb, q + h * k3)
        q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
        quarters.append(q)
    # I_k_R_{I_τ} = C(I_τ_q_{I_k})ᵀ at τ = ¼, ½, 1.
    r_q, r_h, r_1 = (np.swapaxes(jpl.to_matrix(quarters[i]), -1, -2) for i in (0, 1, 3))
    a0, a1 = np.asarray(accel0_m_s2, float), np.asarray(accel1_m_s2, float)
    a_q, a_h = 0.75 * a0 + 0.25 * a1, 0.5 * (a0 + a1)
    rot = np.einsum
    s = dt_s / 6 * (a0 + 4 * rot("...ij,...j->...i", r_h, a_h) + rot("...ij,...j->...i", r_1, a1))
    y = (dt_s**2 / 18 * (a0 + 4 * rot("...ij,...j->...i", r_q, a_q)
                          + rot("...ij,...j->...i", r_h, a_h)) + dt_s / 6 * s)
    return quarters[3], s, y


def step(q: np.ndarray, p: np.ndarray, v: np.ndarray, dq: np.ndarray, s: np.ndarray,
         y: np.ndarray, dt_s: float):
    """One propagation step of ``(q, p, v)`` with a precomputed ``(Δq, s, y)``.

    Returns ``(q, p, v, R)`` at ``t_{k+1}``, with ``R = G_R_{I_k}`` (needed by Φ).
    """
    rot = np.swapaxes(jpl.to_matrix(q), -1, -2)
    v_new = v + np.einsum("...ij,...j->...i", rot, s) + GRAVITY_M_S2 * dt_s
    p_new = (p + v * dt_s + np.einsum("...ij,...j->...i", rot, y)
             + 0.5 * GRAVITY_M_S2 * dt_s**2)
    q_new = jpl.multiply(dq, q)
    return q_new / np.linalg.norm(q_new, axis=-1, keepdims=True), p_new, v_new, rot


def dead_reckon(gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray, *, dt_s: float, q0: np.ndarray,
                p0_m: np.ndarray, v0_m_s: np.ndarray):
    """Integrate IMU samples (..., K, 3) from an initial state; returns ``(q, p, v)`` (..., K, ·).

    The relative motions of all intervals are computed at once (they depend on the samples only),
    then chained in time.
    """
    dq, s, y = relative_motion(gyro_rad_s[..., :-1, :], gyro_rad_s[..., 1:, :],
                               accel_m_s2[..., :-1, :], accel_m_s2[..., 1:, :], dt_s)
    k = gyro_rad_s.shape[-2]
    qs = np.empty(gyro_rad_s.shape[:-1] + (4,))
    ps, vs = np.empty(gyro_rad_s.shape), np.empty(gyro_rad_s.shape)
    q, p, v = (np.broadcast_to(np.asarray(a, float), b.shape[:-2] + (b.shape[-1],)).copy()
               for a, b in ((q0, qs), (p0_m, ps), (v0_m_s, vs)))
    qs[..., 0, :], ps[..., 0, :], vs[..., 0, :] = q, p, v
    for i in range(k - 1):
        q, p, v, _ = step(q, p, v, dq[..., i, :], s[..., i, :], y[..., i, :], dt_s)
        qs[..., i + 1, :], ps[..., i + 1, :], vs[..., i + 1, :] = q, p, v
    return qs, ps, vs


def transition_matrix(world_from_imu: np.ndarray, s: np.ndarray, y: np.ndarray,
                      dt_s: float) -> np.ndarray:
    """Error-state transition Φ (Eq. 4.45) for ``[δθ, δp, δv]`` (global-frame angle error).

    ``world_from_imu`` is ``G_R_{I_k}`` (..., 3, 3); ``s``, ``y`` from :func:`relative_motion`.
    """
    shape = world_from_imu.shape[:-2]
    phi = np.broadcast_to(np.eye(9), shape + (9, 9)).copy()
    phi[..., 3:6, 0:3] = -jpl.skew(np.einsum("...ij,...j->...i", world_from_imu, y))
    phi[..., 3:6, 6:9] = dt_s * np.eye(3)
    phi[..., 6:9, 0:3] = -jpl.skew(np.einsum("...ij,...j->...i", world_from_imu, s))
    return phi


def process_noise(*, accel_density_m_s2_rt_hz: float, gyro_density_rad_s_rt_hz: float,
                  dt_s: float) -> np.ndarray:
    """Discrete process noise ``Q_d`` (9×9) of ``[δθ, δp, δv]`` over ``Δt`` for white noise.

    Angle: ``σ_g² Δt``; velocity: ``σ_a² Δt``; position: ``σ_a² Δt³/3``, position–velocity
    ``σ_a² Δt²/2`` (white acceleration integrated once and twice; isotropic, so the rotation to
    the world frame drops out). Couplings of gyro noise into p, v are O(σ_g² Δt²) and left out.
    """
    ga, gg = accel_density_m_s2_rt_hz**2, gyro_density_rad_s_rt_hz**2
    q = np.zeros((9, 9))
    eye = np.eye(3)
    q[0:3, 0:3] = gg * dt_s * eye
    q[3:6, 3:6] = ga * dt_s**3 / 3 * eye
    q[3:6, 6:9] = q[6:9, 3:6] = ga * dt_s**2 / 2 * eye
    q[6:9, 6:9] = ga * dt_s * eye
    return q
