"""Extended Kalman filter: IMU propagation + LED image measurements (thesis §4.6, Eq. 4.26–4.46).

State ``x = [I_q_G, G_p_I, G_v_I]`` (JPL quaternion, position, velocity), error state
``x̃ = [δθ, δp, δv]`` (9) with the *global-frame* angle error of Eq. 4.42–4.43:
``δq = q̂⁻¹ ⊗ q ≈ [½ δθ, 1]``, i.e. ``G_R_I = (I + ⌊δθ×⌋) G_R̂_I``; ``δp = p − p̂``, ``δv = v − v̂``.

Propagation: :mod:`vlcsim.positioning.propagation` (RK4/Simpson) for the mean, Φ of Eq. 4.45 and
white-noise ``Q_d`` for the covariance. Update: each visible LED with known ``G_p_L`` gives its
normalized (undistorted) image coordinates ``z = (x/z, y/z)`` of ``C_p = C_R_I I_R_G (p_L − p) +
C_p_I`` (Eq. 4.11), Jacobian (Eq. 4.46, with the rotation to the camera written out)::

    H = J_π(C_p) · C_R_I · I_R̂_G · [⌊(p_L − p̂)×⌋, −I₃, 0₃],   J_π = 1/z [[1, 0, −x/z], [0, 1, −y/z]]

All LEDs seen in a frame are stacked into one update, so one-LED and multi-LED operation are the
same code; frames without LEDs leave the propagated estimate as is. The covariance update is the
Joseph form. Everything is batched over a leading trial axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vlcsim.camera import CameraPreset
from vlcsim.positioning import quaternion as jpl
from vlcsim.positioning.geometry import FRONT_CAMERA, Extrinsics, distort, undistort
from vlcsim.positioning.propagation import process_noise, relative_motion, step, transition_matrix


@dataclass(frozen=True)
class FilterState:
    """Batched filter state: ``q`` (N, 4), ``p_m`` (N, 3), ``v_m_s`` (N, 3), ``cov`` (N, 9, 9)."""

    q: np.ndarray
    p_m: np.ndarray
    v_m_s: np.ndarray
    cov: np.ndarray


def measurement_model(state: FilterState, led_positions_m: np.ndarray,
                      extrinsics: Extrinsics = FRONT_CAMERA):
    """Predicted normalized coordinates (N, L, 2) and Jacobians H (N, L, 2, 9) of LEDs (L, 3),
    or of each trial's own LEDs (N, L, 3)."""
    imu_from_world = jpl.to_matrix(state.q)                              # I_R_G  (N, 3, 3)
    cam_from_world = extrinsics.camera_from_imu @ imu_from_world         # C_R_G  (N, 3, 3)
    leds = np.asarray(led_positions_m, dtype=float)
    rel = (leds if leds.ndim == 3 else leds[None]) - state.p_m[:, None]  # p_L − p̂ (N, L, 3)
    pc = np.einsum("nij,nlj->nli", cam_from_world, rel) + extrinsics.imu_in_camera_m
    x, y, z = pc[..., 0], pc[..., 1], pc[..., 2]
    zeros = np.zeros_like(z)
    j_proj = np.stack([np.stack([1 / z, zeros, -x / z**2], -1),
                       np.stack([zeros, 1 / z, -y / z**2], -1)], -2)    # (N, L, 2, 3)
    d_pc = np.concatenate([cam_from_world[:, None] @ jpl.skew(rel),
                           np.broadcast_to(-cam_from_world[:, None], rel.shape + (3,)),
                           np.zeros(rel.shape + (3,))], -1)              # (N, L, 3, 9)
    return pc[..., :2] / z[..., None], j_proj @ d_pc


def update(state: FilterState, led_positions_m: np.ndarray, pixels: np.ndarray, *,
           camera: CameraPreset, pixel_sigma_px: float,
           extrinsics: Extrinsics = FRONT_CAMERA):
    """EKF update with the centroids ``pixels`` (N, L, 2) of the LEDs ``led_positions_m`` (L, 3).

    The pixel noise ``σ_px`` is mapped to normalized coordinates through the inverse Jacobian of
    the distortion at each point. Returns ``(state, innovations (N, 2L), S (N, 2L, 2L))``.
    """
    n, leds = pixels.shape[0], pixels.shape[1]
    z = undistort(pixels, camera)
    _, jac = distort(z, camera, jacobian=True)
    jinv = np.linalg.inv(jac)
    r_blocks = pixel_sigma_px**2 * jinv @ np.swapaxes(jinv, -1, -2)      # (N, L, 2, 2)
    r = np.zeros((n, 2 * leds, 2 * leds))
    for i in range(leds):
        r[:, 2 * i:2 * i + 2, 2 * i:2 * i + 2] = r_blocks[:, i]
    z_hat, h = measurement_model(state, led_positions_m, extrinsics)
    innov = (z - z_hat).reshape(n, 2 * leds)
    h = h.reshape(n, 2 * leds, 9)
    ph = state.cov @ np.swapaxes(h, -1, -2)
    s = h @ ph + r
    gain = np.swapaxes(np.linalg.solve(s, np.swapaxes(ph, -1, -2)), -1, -2)
    dx = np.einsum("nij,nj->ni", gain, innov)
    a = np.eye(9) - gain @ h
    cov = a @ state.cov @ np.swapaxes(a, -1, -2) + gain @ r @ np.swapaxes(gain, -1, -2)
    q = jpl.normalize(jpl.multiply(state.q, jpl.small_angle(dx[:, 0:3])))
    new = FilterState(q, state.p_m + dx[:, 3:6], state.v_m_s + dx[:, 6:9],
                      0.5 * (cov + np.swapaxes(cov, -1, -2)))
    return new, innov, s


@dataclass(frozen=True)
class FilterRun:
    """Estimates at the camera frame times ``t_s`` (F,): ``q`` (N, F, 4), ``p_m``, ``v_m_s``
    (N, F, 3), ``cov`` (N, F, 9, 9) after the frame's update, and ``leds_used`` (F,)."""

    t_s: np.ndarray
    q: np.ndarray
    p_m: np.ndarray
    v_m_s: np.ndarray
    cov: np.ndarray
    leds_used: np.ndarray


def run_filter(initial: FilterState, *, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray,
               imu_rate_hz: float, frame_pixels: np.ndarray, frame_visible: np.ndarray,
               frame_stride: int, led_positions_m: np.ndarray, camera: CameraPreset,
               pixel_sigma_px: float, accel_density_m_s2_rt_hz: float,
               gyro_density_rad_s_rt_hz: float, extrinsics: Extrinsics = FRONT_CAMERA
               ) -> FilterRun:
    """Run the EKF over IMU samples (N, K, 3) and camera frames every ``frame_stride`` samples.

    ``frame_pixels`` (N, F, L, 2) and ``frame_visible`` (F, L) are frame ``f``'s centroids, taken
    at IMU sample ``f·frame_stride``; frame 0 (at the initial state) is used too.
    """
    dt = 1.0 / imu_rate_hz
    qd = process_noise(accel_density_m_s2_rt_hz=accel_density_m_s2_rt_hz,
                       gyro_density_rad_s_rt_hz=gyro_density_rad_s_rt_hz, dt_s=dt)
    # Without bias states the relative motions depend on the samples only: all at once.
    dq, s_all, y_all = relative_motion(gyro_rad_s[:, :-1], gyro_rad_s[:, 1:],
                                       accel_m_s2[:, :-1], accel_m_s2[:, 1:], dt)
    frames = frame_visible.shape[0]
    n = initial.q.shape[0]
    out_q, out_p = np.empty((n, frames, 4)), np.empty((n, frames, 3))
    out_v, out_cov = np.empty((n, frames, 3)), np.empty((n, frames, 9, 9))
    used = frame_visible.sum(-1)
    state = initial
    for f in range(frames):
        if f > 0:
            q, p, v, cov = state.q, state.p_m, state.v_m_s, state.cov
            for k in range((f - 1) * frame_stride, f * frame_stride):
                q, p, v, rot = step(q, p, v, dq[:, k], s_all[:, k], y_all[:, k], dt)
                phi = transition_matrix(rot, s_all[:, k], y_all[:, k], dt)
                cov = phi @ cov @ np.swapaxes(phi, -1, -2) + qd
            state = FilterState(q, p, v, cov)
        seen = np.flatnonzero(frame_visible[f])
        if seen.size:
            state, _, _ = update(state, led_positions_m[seen], frame_pixels[:, f, seen],
                                 camera=camera, pixel_sigma_px=pixel_sigma_px,
                                 extrinsics=extrinsics)
        out_q[:, f], out_p[:, f], out_v[:, f], out_cov[:, f] = (state.q, state.p_m, state.v_m_s,
                                                                state.cov)
    return FilterRun(np.arange(frames) * frame_stride * dt, out_q, out_p, out_v, out_cov, used)


def error_state(q_true: np.ndarray, p_true: np.ndarray, v_true: np.ndarray, q_est: np.ndarray,
                p_est: np.ndarray, v_est: np.ndarray) -> np.ndarray:
    """``[δθ, δp, δv]`` (…, 9) of an estimate w.r.t. the truth (true = estimate ⊕ error)."""
    dq = jpl.normalize(jpl.multiply(jpl.conjugate(q_est), q_true))
    # δθ = 2·atan2(|v|, q4)·v/|v| (exact angle–axis; 2·δq_vec to first order)
    norm = np.linalg.norm(dq[..., :3], axis=-1, keepdims=True)
    angle = 2 * np.arctan2(norm, dq[..., 3:])
    with np.errstate(invalid="ignore", divide="ignore"):
        dtheta = np.where(norm > 1e-12, angle * dq[..., :3] / norm, 2 * dq[..., :3])
    return np.concatenate([dtheta, p_true - p_est, v_true - v_est], -1)
