"""The EKF: measurement Jacobian (Eq. 4.46) and a noise-free run at numerical error."""

import numpy as np
from scipy.spatial.transform import Rotation

from vlcsim.camera import get_preset
from vlcsim.positioning import quaternion as jpl
from vlcsim.positioning.ekf import FilterState, error_state, measurement_model, run_filter
from vlcsim.positioning.imu import ImuNoise, handheld_walk, ideal_imu, simulate_camera


def _perturb(q, p, v, dx):
    return jpl.multiply(q, jpl.small_angle(dx[0:3])), p + dx[3:6], v + dx[6:9]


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
    assert np.allclose(hmat, num, rtol=0, atol=1e-9)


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
    # Measured 9.8e-5 m and 8.2e-7 rad: the integration error only, not the 0.1 m of P0.
    assert np.abs(err[:, 3:6]).max() < 1.2e-4
    assert np.abs(err[:, 0:3]).max() < 1e-6
