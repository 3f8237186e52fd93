"""IMU propagation, EKF Jacobians, noise-free filter and a small Monte Carlo consistency check."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vlcsim.camera import get_preset
from vlcsim.positioning import quaternion as jpl
from vlcsim.positioning.ekf import FilterState, error_state, measurement_model, run_filter
from vlcsim.positioning.imu import ImuNoise, handheld_walk, ideal_imu, simulate_camera
from vlcsim.positioning.montecarlo import MonteCarloConfig, run_monte_carlo
from vlcsim.positioning.propagation import (
    dead_reckon,
    relative_motion,
    step,
    transition_matrix,
)

RNG = np.random.default_rng(2)


def test_constant_rate_rotation_is_the_exact_exponential():
    w, dt = np.array([0.3, -1.2, 2.0]), 0.01
    dq, s, y = relative_motion(w, w, np.zeros(3), np.zeros(3), dt)
    # I_{k+1}_R_{I_k} = exp(−⌊ω×⌋Δt) for a body turning at ω.
    expected = Rotation.from_rotvec(w * dt).as_matrix().T
    assert np.allclose(jpl.to_matrix(dq), expected, atol=1e-13)
    # Constant body-frame acceleration with no rotation: s = aΔt, y = aΔt²/2.
    a = np.array([0.5, -0.2, 9.8])
    _, s, y = relative_motion(np.zeros(3), np.zeros(3), a, a, dt)
    assert np.allclose(s, a * dt) and np.allclose(y, a * dt**2 / 2)


def test_noise_free_imu_integration_drifts_less_than_1_cm_in_120_s():
    truth = handheld_walk().sample(np.arange(12001) / 100.0)
    gyro, accel, _ = ideal_imu(truth)
    q, p, v = dead_reckon(gyro, accel, dt_s=0.01, q0=truth.quaternion[0],
                          p0_m=truth.position_m[0], v0_m_s=truth.velocity_m_s[0])
    assert np.linalg.norm(p - truth.position_m, axis=-1).max() < 0.01
    assert jpl.rotation_angle(q, truth.quaternion).max() < 1e-5


def _perturb(q, p, v, dx):
    return jpl.multiply(q, jpl.small_angle(dx[0:3])), p + dx[3:6], v + dx[6:9]


def test_transition_matrix_matches_a_numerical_jacobian():
    q = jpl.from_scipy(Rotation.random(random_state=1))
    p, v = RNG.normal(size=3), RNG.normal(size=3)
    w0, w1, a0, a1 = (RNG.normal(size=3) for _ in range(4))
    dt = 0.01
    dq, s, y = relative_motion(w0, w1, a0, a1, dt)
    q1, p1, v1, rot = step(q, p, v, dq, s, y, dt)
    phi = transition_matrix(rot, s, y, dt)
    num, h = np.zeros((9, 9)), 1e-6
    for i in range(9):
        dx = np.zeros(9)
        dx[i] = h
        qa, pa, va, _ = step(*_perturb(q, p, v, dx), dq, s, y, dt)
        qb, pb, vb, _ = step(*_perturb(q, p, v, -dx), dq, s, y, dt)
        num[:, i] = (error_state(qa, pa, va, q1, p1, v1)
                     - error_state(qb, pb, vb, q1, p1, v1)) / (2 * h)
    assert np.allclose(phi, num, atol=1e-7)


def test_measurement_jacobian_matches_a_numerical_jacobian():
    leds = np.array([[0.2, 0.1, 2.8], [-0.3, 0.4, 2.8]])
    q = jpl.from_scipy(Rotation.from_rotvec([[0.1, -0.05, 0.3]]))  # phone nearly level
    state = FilterState(q, np.array([[0.1, -0.2, 1.2]]), np.zeros((1, 3)), np.eye(9)[None])
    z0, hmat = measurement_model(state, leds)
    num, h = np.zeros((1, 2, 2, 9)), 1e-6
    for i in range(9):
        dx = np.zeros(9)
        dx[i] = h
        plus = FilterState(*_perturb(state.q, state.p_m, state.v_m_s, dx), state.cov)
        minus = FilterState(*_perturb(state.q, state.p_m, state.v_m_s, -dx), state.cov)
        num[..., i] = (measurement_model(plus, leds)[0] - measurement_model(minus, leds)[0]) / (
            2 * h)
    assert np.all(np.abs(z0) < 0.6)  # both LEDs in view
    assert np.allclose(hmat, num, atol=1e-7)


def test_noise_free_ekf_stays_at_numerical_error():
    rate, stride, duration = 100.0, 10, 20.0
    t = np.arange(int(duration * rate) + 1) / rate
    truth = handheld_walk().sample(t)
    gyro, accel, _ = ideal_imu(truth)
    cam = get_preset("generic640")
    leds = np.array([[0.0, 0.0, 2.8]])
    frame_truth = handheld_walk().sample(t[::stride])
    frames = simulate_camera(frame_truth, leds, camera=cam, pixel_sigma_px=0.0, trials=1,
                             rng=np.random.default_rng(0))
    noise = ImuNoise()
    p0 = np.diag(np.repeat([1e-3, 0.1, 0.02], 3) ** 2)[None]
    initial = FilterState(truth.quaternion[:1], truth.position_m[:1], truth.velocity_m_s[:1], p0)
    run = run_filter(initial, gyro_rad_s=gyro[None], accel_m_s2=accel[None], imu_rate_hz=rate,
                     frame_pixels=frames.pixels, frame_visible=frames.visible,
                     frame_stride=stride, led_positions_m=leds, camera=cam, pixel_sigma_px=4.0,
                     accel_density_m_s2_rt_hz=noise.accel_density_m_s2_rt_hz,
                     gyro_density_rad_s_rt_hz=noise.gyro_density_rad_s_rt_hz)
    err = error_state(frame_truth.quaternion, frame_truth.position_m, frame_truth.velocity_m_s,
                      run.q[0], run.p_m[0], run.v_m_s[0])
    assert np.abs(err[:, 3:6]).max() < 1e-4      # m: integration error only, not 0.1 m
    assert np.abs(err[:, 0:3]).max() < 1e-6      # rad


def test_small_monte_carlo_is_consistent_and_reproducible():
    cfg = MonteCarloConfig(trials=12, duration_s=20.0, seed=4, blocked_s=((8.0, 10.0),))
    res = run_monte_carlo(cfg)
    s = res.summary
    assert s["trials"] == 12 and s["duration_s"] == pytest.approx(20.0)
    assert 0.0 < s["frames_with_led_fraction"] < 1.0      # includes the blocked gap
    # The filter corrects the 0.1 m initial error well below its initial size…
    assert s["final_position_error_rmse_m"] < 0.1
    # …and is consistent: average NEES near its dimension (3), errors inside ±3σ.
    assert 1.5 < s["nees_position_mean"] < 5.0
    assert s["position_within_3sigma_fraction"] > 0.97
    # During the blocked gap the covariance grows (propagation only).
    gap = (res.t_s > 8.0) & (res.t_s < 10.0)
    before = np.searchsorted(res.t_s, 8.0) - 1
    assert res.position_sigma_m[:, gap].max() > res.position_sigma_m[:, before].max()
    again = run_monte_carlo(replace(cfg))
    assert again.summary == s
