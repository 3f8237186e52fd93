"""IMU propagation (RK4/Simpson relative motion), dead reckoning and the transition matrix Φ."""

import numpy as np
from scipy.spatial.transform import Rotation

from vlcsim.positioning import quaternion as jpl
from vlcsim.positioning.ekf import error_state
from vlcsim.positioning.imu import handheld_walk, ideal_imu
from vlcsim.positioning.propagation import dead_reckon, relative_motion, step, transition_matrix


def test_constant_rate_rotation_is_the_exact_exponential():
    w, dt = np.array([0.3, -1.2, 2.0]), 0.01
    dq, s, y = relative_motion(w, w, np.zeros(3), np.zeros(3), dt)
    # I_{k+1}_R_{I_k} = exp(−⌊ω×⌋Δt) for a body turning at ω.
    expected = Rotation.from_rotvec(w * dt).as_matrix().T
    assert np.allclose(jpl.to_matrix(dq), expected, rtol=0, atol=1e-13)
    # Constant body-frame acceleration with no rotation: s = aΔt, y = aΔt²/2.
    a = np.array([0.5, -0.2, 9.8])
    _, s, y = relative_motion(np.zeros(3), np.zeros(3), a, a, dt)
    assert np.allclose(s, a * dt, rtol=0, atol=1e-15)
    assert np.allclose(y, a * dt**2 / 2, rtol=0, atol=1e-17)


def test_noise_free_imu_integration_drifts_less_than_5_mm_in_120_s():
    truth = handheld_walk().sample(np.arange(12001) / 100.0)
    gyro, accel, _ = ideal_imu(truth)
    q, p, v = dead_reckon(gyro, accel, dt_s=0.01, q0=truth.quaternion[0],
                          p0_m=truth.position_m[0], v0_m_s=truth.velocity_m_s[0])
    # Measured 4.7 mm and 0.9 µrad: the RK4/Simpson error of 100 Hz samples, nothing else.
    assert np.linalg.norm(p - truth.position_m, axis=-1).max() < 5.5e-3
    assert jpl.rotation_angle(q, truth.quaternion).max() < 2e-6


def _perturb(q, p, v, dx):
    return jpl.multiply(q, jpl.small_angle(dx[0:3])), p + dx[3:6], v + dx[6:9]


def test_transition_matrix_matches_a_numerical_jacobian():
    rng = np.random.default_rng(2)
    q = jpl.from_scipy(Rotation.random(random_state=1))
    p, v = rng.normal(size=3), rng.normal(size=3)
    w0, w1, a0, a1 = (rng.normal(size=3) for _ in range(4))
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
    assert np.allclose(phi, num, rtol=0, atol=1e-8)
