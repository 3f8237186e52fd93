"""The improved EKF: the thesis options reproduce the thesis filter, Φ with bias states, biases
and time offset recovered within 3σ, a filter told 2× or ½× the pixel σ fails the NEES check,
gating rejects wrong ids, the rolling-shutter timing beats the frame time at 1 m/s, and yaw with
one LED (unobservable) against a second LED or the magnetometer."""

from dataclasses import replace

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.positioning import filter as fl
from vlcsim.positioning import quaternion as jpl
from vlcsim.positioning.ekf import FilterState, error_state, run_filter
from vlcsim.positioning.imu import ImuNoise, handheld_walk, simulate_camera, simulate_imu
from vlcsim.positioning.montecarlo import run_monte_carlo
from vlcsim.positioning.propagation import relative_motion

from .test_montecarlo import BASE, consistent

CAMERA = get_preset("generic640")
GRID = ((0.0, 0.0, 2.8), (1.2, 0.0, 2.8), (0.0, 1.2, 2.8), (1.2, 1.2, 2.8))
BIASED = ImuNoise(accel_bias_sigma_m_s2=0.02, gyro_bias_sigma_rad_s=2e-3)


def _inputs(trials=4, duration_s=10.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration_s * 100) + 1) / 100.0
    walk = handheld_walk()
    truth = walk.sample(t)
    imu = simulate_imu(truth, rate_hz=100.0, trials=trials, rng=rng)
    frame_truth = walk.sample(t[::10])
    frames = simulate_camera(frame_truth, np.array([[0.0, 0.0, 2.8]]), camera=CAMERA,
                             pixel_sigma_px=4.0, trials=trials, rng=rng)
    sig0 = np.repeat([1e-3, 0.1, 0.02], 3)
    e0 = rng.normal(size=(trials, 9)) * sig0
    q0 = jpl.normalize(jpl.multiply(truth.quaternion[0], jpl.conjugate(jpl.small_angle(e0[:, :3]))))
    p0 = np.broadcast_to(np.diag(sig0**2), (trials, 9, 9)).copy()
    return truth, imu, frame_truth, frames, (q0, truth.position_m[0] - e0[:, 3:6],
                                             truth.velocity_m_s[0] - e0[:, 6:9], p0)


def test_thesis_options_reproduce_the_thesis_filter():
    _, imu, frame_truth, frames, (q0, p0, v0, c0) = _inputs()
    noise = ImuNoise()
    old = run_filter(FilterState(q0, p0, v0, c0), gyro_rad_s=imu.gyro_rad_s,
                     accel_m_s2=imu.accel_m_s2, imu_rate_hz=100.0, frame_pixels=frames.pixels,
                     frame_visible=frames.visible, frame_stride=10,
                     led_positions_m=frames.led_positions_m, camera=CAMERA, pixel_sigma_px=4.0,
                     accel_density_m_s2_rt_hz=noise.accel_density_m_s2_rt_hz,
                     gyro_density_rad_s_rt_hz=noise.gyro_density_rad_s_rt_hz)
    new = fl.run(fl.initial_state(q0, p0, v0, c0),
                 fl.Imu(imu.gyro_rad_s, imu.accel_m_s2, 100.0, noise.accel_density_m_s2_rt_hz,
                        noise.gyro_density_rad_s_rt_hz),
                 fl.Frames(frame_truth.t_s, frames.pixels, frames.led_positions_m, CAMERA, 0.0,
                           0.0, 4.0), options="thesis", record_delay_s=0.0)
    assert np.allclose(new.p_m, old.p_m, rtol=0, atol=1e-12)
    assert np.allclose(new.cov, old.cov, rtol=0, atol=1e-14)


def test_transition_with_bias_states_matches_a_numerical_jacobian():
    """Φ of one 10 ms interval against finite differences of the nominal propagation."""
    truth, imu, _, _, _ = _inputs(trials=1)
    k = 300
    dim = 15
    imu1 = fl.Imu(imu.gyro_rad_s, imu.accel_m_s2, 100.0, 0.0, 0.0, t0_s=0.0)
    opts = fl.FilterOptions(bias_walk_accel=0.0, bias_walk_gyro=0.0)

    def prop(dx):
        q = jpl.multiply(truth.quaternion[k:k + 1], jpl.small_angle(dx[None, 0:3]))
        s = fl.State(q, truth.position_m[k:k + 1] + dx[3:6], truth.velocity_m_s[k:k + 1] + dx[6:9],
                     dx[None, 9:12], dx[None, 12:15], np.zeros(1), np.zeros((1, dim, dim)),
                     np.array([k / 100.0]))
        return fl.propagate_to(s, np.array([(k + 1) / 100.0]), imu1, opts)

    ref = prop(np.zeros(dim))
    eps = 1e-6
    num = np.zeros((dim, dim))
    for i in range(dim):
        d = np.zeros(dim)
        d[i] = eps
        out = []
        for sign in (1, -1):
            p = prop(sign * d)
            e9 = error_state(ref.q, ref.p_m, ref.v_m_s, p.q, p.p_m, p.v_m_s)[0]
            out.append(np.concatenate([-e9, p.bg[0] - ref.bg[0], p.ba[0] - ref.ba[0]]))
        num[:, i] = (out[0] - out[1]) / (2 * eps)
    g, acc = imu.gyro_rad_s[0, k:k + 2], imu.accel_m_s2[0, k:k + 2]
    dq, sk, yk = relative_motion(g[0], g[1], acc[0], acc[1], 0.01)
    rot, rot1 = (jpl.to_matrix(truth.quaternion[i]).T for i in (k, k + 1))
    phi = fl.transition(rot[None], sk[None], yk[None], np.array([0.01]), dim,
                        0.5 * (rot + rot1)[None])[0]
    # The bias blocks are first order: Φ_θ,bg, Φ_v,ba (size h = 1e-2) within 1e-7 (the mid
    # rotation here comes from the true, not the noisy, rate).
    assert np.allclose(phi[:, :9], num[:, :9], rtol=0, atol=1e-9)
    assert np.allclose(phi[0:3, 9:12], num[0:3, 9:12], rtol=0, atol=1e-7)
    assert np.allclose(phi[6:9, 12:15], num[6:9, 12:15], rtol=0, atol=1e-7)
    # Every 3×3 block within 0.5% of its own size (the numerical block's largest entry), a zero
    # block within 1e-9: the small blocks Φ_v,bg (size 5.6e-4), Φ_p,ba (h²/2 = 5e-5) and Φ_p,bg
    # (size 1.9e-6) are off by 0.17%, 0.03% and 0.17%, so a 1% error in any block fails. (An
    # absolute tolerance would pass a 50% error in Φ_p,bg.)
    for i in range(0, dim, 3):
        for j in range(0, dim, 3):
            expected = num[i:i + 3, j:j + 3]
            error = np.abs(phi[i:i + 3, j:j + 3] - expected).max()
            assert error <= 5e-3 * np.abs(expected).max() + 1e-9, (i, j, error)


@pytest.mark.parametrize("scale", [2.0, 0.5])
def test_filter_told_a_wrong_pixel_sigma_fails_the_nees_check(scale):
    """Told 2× the pixel σ the position NEES is too small (1.3), told ½× too large (8.7)."""
    assert not consistent(run_monte_carlo(replace(BASE, filter_pixel_sigma_px=4.0 * scale)))


@pytest.fixture(scope="module")
def biased():
    return run_monte_carlo(replace(BASE, filter="improved", led_positions_m=GRID, noise=BIASED,
                                   blocked_s=()))


@pytest.mark.slow
def test_biases_are_recovered_within_3_sigma(biased):
    s = biased.summary
    assert s["bias_within_3sigma_fraction"] >= 0.97
    # 6-dof bias NEES of a consistent estimate: mean 6 (20 trials: 99% of means in [3.9, 8.5]).
    assert 3.9 <= s["bias_nees_mean_6dof"] <= 8.5
    # Recovered, not just the prior: every final σ well below the prior.
    assert max(s["final_gyro_bias_sigma_rad_s"]) < 0.5 * BIASED.gyro_bias_sigma_rad_s
    assert max(s["final_accel_bias_sigma_m_s2"]) < 0.5 * BIASED.accel_bias_sigma_m_s2
    assert consistent(biased)


def test_thesis_filter_is_inconsistent_with_biases():
    assert not consistent(run_monte_carlo(replace(BASE, led_positions_m=GRID, noise=BIASED,
                                                  blocked_s=())))


LINE = replace(BASE, led_positions_m=GRID, walk="line", pixel_sigma_px=0.5, blocked_s=(),
               row_time_s=CAMERA.row_time_s, exposure_s=1e-3, filter="improved")


@pytest.mark.slow
def test_rolling_shutter_timing_beats_the_frame_time_at_1_m_s():
    """generic640 (33 ms readout), 4 LEDs at 0.5 px, 1 m/s: the frame-time model misplaces an LED
    by up to 33 mm of travel; after 10 s its max error is 3× the RS model's (68 vs 21 mm), its
    NEES 489 (RS: 4.1) and it gates 3% of the LEDs (RS: none)."""
    rolling = run_monte_carlo(LINE).summary
    frame = run_monte_carlo(replace(LINE, timing="frame")).summary
    assert rolling["rmse_position_m"] < 0.8 * frame["rmse_position_m"]
    assert (rolling["max_position_error_after_10s_m"]
            < 0.5 * frame["max_position_error_after_10s_m"])
    assert rolling["nees_position_mean"] < 6 < 50 < frame["nees_position_mean"]
    assert rolling["gated_fraction"] < 0.005 < frame["gated_fraction"]


@pytest.mark.slow
def test_time_offset_is_recovered():
    s = run_monte_carlo(replace(LINE, time_offset_s=0.02, estimate_time_offset=True,
                                trials=8)).summary
    assert s["time_offset_error_rmse_s"] < 3 * s["final_time_offset_sigma_s"] < 0.01


@pytest.mark.slow
def test_gating_rejects_a_wrong_id():
    """A frame whose LED pixels belong to another LED (a false id) is gated, not absorbed."""
    _, imu, frame_truth, frames, (q0, p0, v0, c0) = _inputs()
    noise = ImuNoise()
    two = np.array([[0.0, 0.0, 2.8], [5.0, 5.0, 2.8]])
    px = np.concatenate([frames.pixels, np.full(frames.pixels.shape, np.nan)], axis=2)
    px[:, 60, 1] = px[:, 60, 0]          # frame 60 reports LED 0's blob also as LED 1
    args = (fl.Imu(imu.gyro_rad_s, imu.accel_m_s2, 100.0, noise.accel_density_m_s2_rt_hz,
                   noise.gyro_density_rad_s_rt_hz),
            fl.Frames(frame_truth.t_s, px, two, CAMERA, 0.0, 0.0, 4.0))
    opts = fl.FilterOptions(estimate_biases=False, timing="frame")
    gated = fl.run(fl.initial_state(q0, p0, v0, c0), *args, options=opts)
    open_ = fl.run(fl.initial_state(q0, p0, v0, c0), *args,
                   options=replace(opts, gate_probability=None))
    assert gated.gated[:, 60].tolist() == [1] * 4 and gated.gated.sum() == 4
    assert np.all(np.isnan(gated.nis[:, :60, 1]))
    jump = lambda r: np.linalg.norm(r.p_m[:, 60] - r.p_m[:, 59], axis=-1)  # noqa: E731
    assert np.all(jump(open_) > 10 * jump(gated))


@pytest.mark.slow
def test_one_led_yaw_sigma_grows_and_a_second_led_or_the_magnetometer_bounds_it():
    """Initial angle σ 20 mrad: with one LED the yaw σ stays near its prior (19.8 → 17.7 mrad:
    only the 0.1 m position prior, seen from 0.55 m, says anything about yaw), a second LED 1.2 m
    away or the magnetometer (0.3 µT against a 46 µT field) bring it down to a few mrad."""
    short = replace(BASE, trials=4, blocked_s=(), filter="improved", sigma_angle0_rad=0.02)
    one = run_monte_carlo(short)
    yaw = one.angle_sigma_rad[:, :, 2].mean(0)
    roll_pitch = one.angle_sigma_rad[:, -1, :2].mean()
    assert yaw[-1] > 0.8 * yaw[0] and yaw[-1] > 20 * roll_pitch
    two = run_monte_carlo(replace(short, led_positions_m=((0.0, 0.0, 2.8), (1.2, 0.0, 2.8))))
    mag = run_monte_carlo(replace(short, magnetometer=True))
    for other in (two, mag):
        assert other.angle_sigma_rad[:, -1, 2].mean() < 0.25 * yaw[-1]


def test_a_trial_does_not_depend_on_what_the_other_trials_detect():
    """Trials are independent: each takes its own LEDs in its own row order. Trial 1 misses
    one LED; trial 0, identical otherwise, must end exactly where it ends alone (the old order,
    by the trials' mean time, put an LED that some trial missed last, so trial 0 updated it up
    to a readout late: NIS in the hundreds at 0.01 px on the office loop)."""
    from vlcsim.positioning.imu import line_walk, simulate_rolling_camera

    rng = np.random.default_rng(3)
    walk = line_walk(speed_m_s=1.0)
    t = np.arange(301) / 100.0
    imu = simulate_imu(walk.sample(t), rate_hz=100.0, rng=rng)
    stamps = t[:-10:10]
    frames = simulate_rolling_camera(walk, stamps, GRID, camera=CAMERA,
                                     row_time_s=CAMERA.row_time_s, exposure_s=1e-3,
                                     pixel_sigma_px=0.1, rng=rng)
    seen = frames.visible.sum(0) > 0
    rows = np.nanmean(frames.pixels[0][:, seen, 1], 0)
    early = int(np.flatnonzero(seen)[np.argmin(rows)])          # the LED read first
    assert frames.visible[:, seen].all(-1).sum() >= 5           # frames with ≥ 2 LEDs in view
    truth = walk.sample(t[:1])
    cov = np.diag(np.repeat([1e-6, 1e-4, 1e-4], 3) ** 2)

    def run(pixels):
        n = pixels.shape[0]
        initial = fl.initial_state(np.repeat(truth.quaternion, n, 0),
                                   np.repeat(truth.position_m, n, 0),
                                   np.repeat(truth.velocity_m_s, n, 0),
                                   np.broadcast_to(cov, (n, 9, 9)))
        noise = ImuNoise()
        return fl.run(initial, fl.Imu(np.repeat(imu.gyro_rad_s, n, 0),
                                      np.repeat(imu.accel_m_s2, n, 0), 100.0,
                                      noise.accel_density_m_s2_rt_hz,
                                      noise.gyro_density_rad_s_rt_hz),
                      fl.Frames(stamps, pixels, np.asarray(GRID), CAMERA, CAMERA.row_time_s,
                                1e-3, 0.1),
                      options=fl.FilterOptions(estimate_biases=False))

    alone = run(frames.pixels)
    pair = np.repeat(frames.pixels, 2, 0)
    pair[1, :, early] = np.nan
    both = run(pair)
    assert np.abs(both.p_m[0] - alone.p_m[0]).max() < 1e-9     # rounding only (old: mm)
    assert np.nanmax(both.nis[0]) < 30                          # exact measurements at 0.1 px


def _one_led_update(iterations: int, sigma_px=0.1):
    """One update, 0.1 m position prior, 0.1 px: the state, its prior and the pieces of the MAP
    cost ``J(δ) = δᵀP⁻¹δ + (z − h(x̂ ⊕ δ))ᵀR⁻¹(…)``."""
    rng = np.random.default_rng(5)
    truth = handheld_walk().sample(np.array([3.0]))
    led = np.array([0.0, 0.0, 2.8])
    sig0 = np.repeat([1e-3, 0.1, 0.02], 3)
    cov = np.diag(sig0**2)[None]
    e0 = rng.normal(size=9) * sig0
    prior = fl.initial_state(jpl.multiply(truth.quaternion, jpl.small_angle(e0[None, :3])),
                             truth.position_m + e0[3:6], truth.velocity_m_s + e0[6:9], cov,
                             t_s=3.0)
    frames = fl.Frames(np.zeros(1), np.zeros((1, 1, 1, 2)), led[None], CAMERA, 0.0, 0.0, sigma_px)
    z_true = fl._led_model(fl.initial_state(truth.quaternion, truth.position_m, truth.velocity_m_s,
                                            cov), led[None], None, fl.FRONT_CAMERA)[0]
    pixels = np.array([[CAMERA.fx_px * z_true[0, 0] + CAMERA.cx_px,
                        CAMERA.fy_px * z_true[0, 1] + CAMERA.cy_px]])
    opts = fl.FilterOptions(estimate_biases=False, gate_probability=None,
                            update_iterations=iterations)
    post, _, _ = fl.led_update(prior, led, pixels, np.ones(1, bool), frames=frames, imu=None,
                               options=opts)
    z, r = fl.measurement_noise(pixels, frames)

    def cost(delta):
        x = fl._correct(prior, delta[None], prior.cov)
        res = z - fl._led_model(x, led[None], None, fl.FRONT_CAMERA)[0]
        return float(delta @ np.linalg.solve(cov[0], delta) + res[0] @ np.linalg.solve(r[0], res[0]))

    return prior, post, cost


def test_iterated_update_reaches_the_maximum_a_posteriori_estimate():
    """Iterated (Gauss–Newton) LED update: converged, its result is a stationary point of the MAP
    cost (gradient ≈ 0); the default 3 passes are there to 1e-9 of the cost, while the single
    linearisation of a 0.1 m prior against a 0.1 px centroid stops far from it (cost 95.8 against
    1.41 here)."""
    results = {}
    for iterations in (1, 3, 10):
        prior, post, cost = _one_led_update(iterations)
        delta = fl._difference(post, prior)[0]
        eps = 1e-7
        grad = np.array([(cost(delta + eps * e) - cost(delta - eps * e)) / (2 * eps)
                         for e in np.eye(9)])
        results[iterations] = (cost(delta), np.abs(grad * np.sqrt(np.diag(prior.cov[0]))).max())
    assert results[10][1] < 1e-6                # scaled gradient (per prior σ)
    assert abs(results[3][0] - results[10][0]) < 1e-9
    assert results[1][0] > 10 * results[10][0]
    assert fl.FILTERS["improved"].update_iterations == 3


def test_measurement_noise_is_sigma_across_and_along_the_readout_axis():
    """Without distortion R = diag(σ_x²/f_x², σ_y²/f_y²) in normalized coordinates."""
    frames = fl.Frames(np.zeros(1), np.zeros((1, 1, 1, 2)), np.zeros((1, 3)), CAMERA, 0.0, 0.0,
                       (0.1, 0.25))
    _, r = fl.measurement_noise(np.array([[100.0, 200.0]]), frames)
    assert np.allclose(r[0], np.diag([(0.1 / CAMERA.fx_px) ** 2, (0.25 / CAMERA.fy_px) ** 2]),
                       rtol=1e-12, atol=0)


def test_outline_centroid_is_the_centroid_of_the_projected_trapezoid():
    """A square tilted by α about the camera's x axis images as an isosceles trapezoid, whose
    centroid lies h(b + 2a)/(3(a + b)) above its base b (a the other parallel side, h the
    height), not at the image of the square's centre (v = 0); face-on they coincide."""
    from vlcsim.positioning.geometry import Extrinsics

    ident = Extrinsics(np.eye(3), np.zeros(3))
    state = fl.initial_state(np.array([[0.0, 0.0, 0.0, 1.0]]), np.zeros((1, 3)), np.zeros((1, 3)),
                             np.eye(9)[None])
    s, depth = 0.15, 1.8
    for alpha in (0.0, 0.3, 0.7):
        c, sn = np.cos(alpha), np.sin(alpha)
        square = np.array([(-s, -s * c, depth - s * sn), (s, -s * c, depth - s * sn),
                           (s, s * c, depth + s * sn), (-s, s * c, depth + s * sn)])
        a, b = 2 * s / (depth + s * sn), 2 * s / (depth - s * sn)
        v_top, v_base = s * c / (depth + s * sn), -s * c / (depth - s * sn)
        h = v_top - v_base
        expected = v_base + h * (b + 2 * a) / (3 * (a + b))
        got = fl.outline_centroid(state, square[None], ident)[0]
        assert got == pytest.approx([0.0, expected], abs=1e-15)
        assert (abs(expected) > 1e-3) == (alpha > 0)       # 1e-3 ≈ 0.14 px at fx = 136 px


def test_pixel_locking_rule_fuses_a_still_led_once_per_hold_and_a_moving_one_always():
    """A phone at rest sees one LED at a fixed pixel (10 fps, 3 s): with ``min_shift_px`` only
    one centroid per ``max_hold_s`` is fused (the others repeat the same pixel-locked error); an
    LED whose image moves by more than ``min_shift_px`` per frame is fused every frame."""
    rng = np.random.default_rng(2)
    n_frames, led = 30, np.array([0.3, 0.2, 2.8])
    truth = handheld_walk(start_ramp_s=100.0).sample(np.zeros(1))     # at rest at t = 0
    imu = fl.Imu(np.zeros((1, 400, 3)), np.broadcast_to(
        -jpl.to_matrix(truth.quaternion)[0] @ np.array([0.0, 0.0, -9.80665]), (1, 400, 3)),
        100.0, 1e-3, 1e-4)
    cov = np.diag(np.repeat([1e-3, 0.01, 0.01], 3) ** 2)[None]
    z = fl._led_model(fl.initial_state(truth.quaternion, truth.position_m, truth.velocity_m_s,
                                       cov), led[None], None, fl.FRONT_CAMERA)[0][0]
    still = np.array([CAMERA.fx_px * z[0] + CAMERA.cx_px, CAMERA.fy_px * z[1] + CAMERA.cy_px])
    pixels = (still + rng.normal(0, 0.05, (n_frames, 2)))[None, :, None, :]
    moving = pixels + np.arange(n_frames)[None, :, None, None] * np.array([1.0, 0.0])
    opts = fl.FilterOptions(estimate_biases=False, gate_probability=None, min_shift_px=0.5,
                            max_hold_s=1.0)
    runs = {}
    for name, px in (("still", pixels), ("moving", moving)):
        frames = fl.Frames(np.arange(n_frames) / 10.0, np.array(px), led[None], CAMERA, 0.0, 0.0,
                           0.1)
        runs[name] = fl.run(fl.initial_state(truth.quaternion, truth.position_m,
                                             truth.velocity_m_s, cov), imu, frames, options=opts)
    still_run, moving_run = runs["still"], runs["moving"]
    assert still_run.used.sum() == 3 and still_run.held.sum() == n_frames - 3
    assert np.flatnonzero(still_run.used[0]).tolist() == [0, 10, 20]
    assert moving_run.used.sum() == n_frames and moving_run.held.sum() == 0


def _at_rest(n_samples=400):
    """A phone at rest at t = 0 (the walk's start), its ideal IMU and a 9-state covariance."""
    truth = handheld_walk(start_ramp_s=100.0).sample(np.zeros(1))
    accel = -jpl.to_matrix(truth.quaternion)[0] @ np.array([0.0, 0.0, -9.80665])
    imu = fl.Imu(np.zeros((1, n_samples, 3)), np.broadcast_to(accel, (1, n_samples, 3)), 100.0,
                 1e-3, 1e-4)
    cov = np.diag(np.repeat([1e-3, 0.01, 0.01], 3) ** 2)[None]
    return truth, imu, cov


def test_rolling_shutter_update_time_is_the_rows_mid_exposure(monkeypatch):
    """Row v of a frame stamped t_f (exposure start of row 0) is exposed over [t_f + v·τ_row,
    t_f + v·τ_row + τ_exp]: the filter updates each LED at the middle of that window,
    t_f + v·τ_row + τ_exp/2 (τ_exp = 4 ms here, so dropping τ_exp/2 is 2 ms off)."""
    truth, imu, cov = _at_rest()
    times = []
    original = fl.led_update

    def spy(state, *args, **kwargs):
        times.append(state.t_s.copy())
        return original(state, *args, **kwargs)

    monkeypatch.setattr(fl, "led_update", spy)
    stamps, rows, exposure = np.array([0.1, 0.3]), np.array([400.5, 100.25]), 4e-3
    pixels = np.stack([np.full(2, CAMERA.cx_px), rows], -1)[None, None].repeat(2, 1)
    frames = fl.Frames(stamps, pixels, np.array([[0.3, 0.2, 2.8], [0.0, 0.0, 2.8]]), CAMERA,
                       CAMERA.row_time_s, exposure, 1.0)
    fl.run(fl.initial_state(truth.quaternion, truth.position_m, truth.velocity_m_s, cov), imu,
           frames, options=fl.FilterOptions(estimate_biases=False, gate_probability=None))
    expected = stamps[:, None] + np.sort(rows) * CAMERA.row_time_s + exposure / 2   # row order
    assert np.allclose(np.concatenate(times), expected.ravel(), rtol=0, atol=1e-12)


def test_gate_threshold_is_the_chi2_quantile_of_an_image_point():
    """An LED's centroid has 2 degrees of freedom: the gate accepts it iff its NIS ≤
    χ²⁻¹(level; 2). At levels just below and just above χ²(NIS; 2) it is gated and accepted;
    another dof moves the threshold past the NIS at one of them (4 dof: χ²⁻¹ = 8.3 > NIS = 5)."""
    from scipy.stats import chi2

    truth, _, cov = _at_rest()
    led = np.array([0.3, 0.2, 2.8])
    state = fl.initial_state(truth.quaternion, truth.position_m, truth.velocity_m_s, cov)
    z = fl._led_model(state, led[None], None, fl.FRONT_CAMERA)[0][0]
    frames = fl.Frames(np.zeros(1), np.zeros((1, 1, 1, 2)), led[None], CAMERA, 0.0, 0.0, 1.0)

    def update(level, offset_px):
        pixel = np.array([[CAMERA.fx_px * z[0] + CAMERA.cx_px + offset_px,
                           CAMERA.fy_px * z[1] + CAMERA.cy_px]])
        opts = fl.FilterOptions(estimate_biases=False, gate_probability=level,
                                update_iterations=1)
        _, nis, ok = fl.led_update(state, led, pixel, np.ones(1, bool), frames=frames, imu=None,
                                   options=opts)
        return float(nis[0]), bool(ok[0])

    # Scale the offset so that the NIS is 5 (it is quadratic in the offset).
    offset = 1.0 * np.sqrt(5.0 / update(None, 1.0)[0])
    nis = update(None, offset)[0]
    assert nis == pytest.approx(5.0, rel=1e-9)
    assert update(chi2.cdf(0.999 * nis, 2), offset) == (pytest.approx(nis), False)
    assert update(chi2.cdf(1.001 * nis, 2), offset) == (pytest.approx(nis), True)
