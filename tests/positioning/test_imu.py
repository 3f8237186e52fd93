"""IMU simulation: exact trajectory derivatives, sensor models, noise density, camera frames."""

import numpy as np
import pytest
from scipy.signal import welch

from vlcsim.camera import get_preset
from vlcsim.errors import ParameterError
from vlcsim.positioning.imu import (
    EARTH_FIELD_UT,
    ImuNoise,
    SinusoidSum,
    Trajectory,
    handheld_walk,
    ideal_imu,
    rolling_pixels,
    simulate_camera,
    simulate_imu,
)
from vlcsim.positioning.quaternion import skew


def test_sinusoid_sum_derivatives_match_finite_differences():
    f = SinusoidSum(1.0, 0.3, (0.5, 0.2), (1.1, 7.0), (0.2, 1.0))
    t, h = np.linspace(0, 10, 57), 1e-5
    # Central differences: truncation h²·|f‴|/6 ≈ 1e-9 (h = 1e-5, the 7 rad/s term).
    assert np.allclose(f(t, 1), (f(t + h) - f(t - h)) / (2 * h), rtol=0, atol=1e-8)
    assert np.allclose(f(t, 2), (f(t + h, 1) - f(t - h, 1)) / (2 * h), rtol=0, atol=1e-7)


def test_walk_states_are_consistent_derivatives_and_start_at_rest():
    walk = handheld_walk()
    t, h = np.array([0.7, 2.0, 3.9, 4.5, 17.3, 63.0]), 1e-5
    s, sp, sm = walk.sample(t), walk.sample(t + h), walk.sample(t - h)
    assert np.allclose(s.velocity_m_s, (sp.position_m - sm.position_m) / (2 * h), rtol=0,
                       atol=1e-7)
    assert np.allclose(s.acceleration_m_s2, (sp.velocity_m_s - sm.velocity_m_s) / (2 * h), rtol=0,
                       atol=1e-6)
    # Body rate: R^T dR/dt = ⌊ω×⌋.
    rdot = (sp.world_from_body - sm.world_from_body) / (2 * h)
    omega_hat = np.swapaxes(s.world_from_body, -1, -2) @ rdot
    assert np.allclose(omega_hat, skew(s.angular_velocity_rad_s), rtol=0, atol=1e-7)
    rest = walk.sample([0.0])
    assert np.allclose(rest.velocity_m_s, 0) and np.allclose(rest.acceleration_m_s2, 0)
    assert np.allclose(rest.angular_velocity_rad_s, 0)


def test_ideal_accelerometer_of_a_level_phone_reads_plus_g_and_mag_reads_the_field():
    z = SinusoidSum()
    still = Trajectory(z, z, SinusoidSum(1.0), z, z, z).sample([0.0, 1.0])
    gyro, accel, mag = ideal_imu(still)
    assert np.allclose(gyro, 0) and np.allclose(accel, [0, 0, 9.80665])
    assert np.allclose(mag, EARTH_FIELD_UT)


def test_noise_has_the_configured_density_and_discrete_sigma():
    rate = 200.0
    noise = ImuNoise(accel_density_m_s2_rt_hz=0.002, gyro_density_rad_s_rt_hz=1.5e-4,
                     gyro_bias_sigma_rad_s=0.01)
    sa, sg = noise.discrete_sigma(rate)
    assert sa == pytest.approx(0.002 * np.sqrt(rate)) and sg == pytest.approx(1.5e-4 * 14.1421356)
    z = SinusoidSum()
    truth = Trajectory(z, z, SinusoidSum(1.0), z, z, z).sample(np.arange(4000) / rate)
    imu = simulate_imu(truth, rate_hz=rate, noise=noise, trials=8,
                       rng=np.random.default_rng(3))
    acc_noise = imu.accel_m_s2 - np.array([0, 0, 9.80665])
    # 96 000 samples: the sample σ is within 0.23% (1 SE) of σ_d; allow 4.4 SE.
    assert np.std(acc_noise) == pytest.approx(sa, rel=0.01)
    # Two-sided PSD of white noise = σ_c² (the σ_d = σ_c·√rate convention); measured −0.23%.
    _, psd = welch(acc_noise, fs=rate, axis=-2, nperseg=256, return_onesided=False)
    assert np.mean(psd) == pytest.approx(0.002**2, rel=0.01)
    gyro_white = imu.gyro_rad_s - imu.gyro_bias_rad_s[:, None]
    assert np.std(gyro_white) == pytest.approx(sg, rel=0.01)
    assert np.allclose(imu.gyro_rad_s.mean(1), imu.gyro_bias_rad_s, atol=4 * sg / np.sqrt(4000))
    again = simulate_imu(truth, rate_hz=rate, noise=noise, trials=8,
                         rng=np.random.default_rng(3))
    assert np.array_equal(again.accel_m_s2, imu.accel_m_s2)


def test_camera_frames_visibility_blocking_and_pixel_noise():
    z = SinusoidSum()
    # Level phone 1.6 m under LED 0; LED 1 far outside the field of view.
    truth = Trajectory(z, z, SinusoidSum(1.2), z, z, z).sample(np.arange(0, 2, 0.1))
    leds = [[0.0, 0.06, 2.8], [5.0, 0.0, 2.8]]
    cam = get_preset("generic640")
    frames = simulate_camera(truth, leds, camera=cam, pixel_sigma_px=2.0, blocked_s=[(1.0, 1.5)],
                             trials=400, rng=np.random.default_rng(0))
    assert not frames.visible[:, 1].any()
    assert frames.visible[:10, 0].all() and not frames.visible[10:15, 0].any()
    # The camera sits 6 cm from the IMU along body y: the LED at y = 0.06 is on its axis.
    assert np.allclose(frames.true_pixels[0, 0], [cam.cx_px, cam.cy_px], atol=1e-9)
    err = frames.pixels[:, :10, 0] - frames.true_pixels[:10, 0]
    assert np.std(err) == pytest.approx(2.0, rel=0.03)   # 8000 draws: 1 SE = 0.8%
    assert np.isnan(frames.pixels[:, 12]).all()


def test_rolling_shutter_led_time_is_its_rows_mid_exposure():
    """Row v of a frame starting at t_f is exposed over [t_f + v·τ_row, t_f + v·τ_row + τ_exp]:
    each LED is seen at the middle, t_f + v·τ_row + τ_exp/2. A phone at rest, so the rows do
    not depend on the times: LED 0 on the camera's axis (row c_y), LED 1 off it."""
    z = SinusoidSum()
    still = Trajectory(z, z, SinusoidSum(1.2), z, z, z)
    cam = get_preset("generic640")
    starts, row_time, exposure = np.array([0.0, 0.1, 0.25]), 3e-5, 4e-3
    px, times, _ = rolling_pixels(still, starts, [[0.0, 0.06, 2.8], [0.3, -0.4, 2.8]], camera=cam,
                                  row_time_s=row_time, exposure_s=exposure)
    assert np.allclose(px[:, 0], [cam.cx_px, cam.cy_px], rtol=0, atol=1e-9)
    rows = px[..., 1]
    assert 0 < rows.min() and rows.max() < cam.height - 1 and np.ptp(rows[0]) > 50
    expected = starts[:, None] + rows * row_time + exposure / 2
    assert np.allclose(times, expected, rtol=0, atol=1e-12)


def test_bad_inputs_raise_parameter_error():
    with pytest.raises(ParameterError):
        ImuNoise(accel_density_m_s2_rt_hz=-1)
    with pytest.raises(ParameterError):
        handheld_walk(radius_m=0)
