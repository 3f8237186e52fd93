"""The planner's model: one LED overhead covers the field-of-view footprint, PnP's predicted
covariance is the Monte Carlo spread of PnP with perturbed centroids, the decode rule's parts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vlcsim.plan.model import (
    EDGE_MARGIN_PX,
    HandHeld,
    LedModel,
    Model,
    blob_detection,
    camera_setup,
    draw_poses,
    evaluate,
    polygon_centroid,
)
from vlcsim.plan.room import floor_grid, parse_room
from vlcsim.population.rooms import look_up_pose
from vlcsim.positioning.static import solve_pnp
from vlcsim.positioning.uncertainty import centroid_sigma_px, project

LED = LedModel()


@pytest.fixture(scope="module")
def pixel4():
    return camera_setup("pixel4", width_px=320, exposure_range_s=(5e-5, 2e-4), led=LED)


def test_hand_held_draws_are_seeded_and_bounded():
    a = HandHeld().draw(np.random.default_rng(3), (50, 4))
    b = HandHeld().draw(np.random.default_rng(3), (50, 4))
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert a["height_m"].min() >= 0.9 and a["height_m"].max() <= 1.6
    assert a["tilt_deg"].min() >= 0 and a["tilt_deg"].max() <= 40
    # the Rayleigh's mean σ·√(π/2) (the clip at 40° = 3.3σ removes 0.4% of the mass)
    assert abs(a["tilt_deg"].mean() - 12 * math.sqrt(math.pi / 2)) < 1.5


@pytest.mark.slow
def test_single_led_overhead_covers_the_field_of_view_footprint(pixel4):
    """A camera looking straight up at 1.25 m under one LED at 2.99 m: the poses whose fix is
    available are those whose whole disc images inside the frame less the edge margin, i.e. the
    floor points inside the rectangle |Δx_world| ≤ d·((H−1)/2 − m)/f_y − r (image y is world +x
    for this pose), |Δy_world| ≤ d·((W−1)/2 − m)/f_x − r of the field-of-view closed form."""
    room = parse_room("4x4x3")
    led_m = np.array([[2.0, 2.0, room.mount_z_m]])
    model = Model(room, [pixel4], plan_rows=48)
    points = floor_grid(room, 0.05)
    h = 1.25
    poses = np.array([look_up_pose((x, y, h), tilt_deg=0.0, azimuth_deg=0.0, yaw_deg=0.0)
                      for x, y in points])
    preds = model.predict_many(pixel4, poses, led_m, [1500.0])
    covered = np.array([p.method == "ekf" for p in preds])
    cam, d, r = pixel4.camera, room.mount_z_m - h, LED.diameter_m / 2
    half_x = d * ((cam.height - 1) / 2 - EDGE_MARGIN_PX) / cam.fy_px - r
    half_y = d * ((cam.width - 1) / 2 - EDGE_MARGIN_PX) / cam.fx_px - r
    inside = (np.abs(points[:, 0] - 2.0) <= half_x) & (np.abs(points[:, 1] - 2.0) <= half_y)
    assert np.array_equal(covered, inside)
    # the coverage fraction is the footprint's area over the sampled floor's, to the grid's step
    floor_area = (4 - 0.6) ** 2
    area = 4 * half_x * half_y
    assert abs(covered.mean() - area / floor_area) < 4 * (half_x + half_y) * 0.05 / floor_area
    # with the fov's tangent: half-widths d·tan(fov/2) less the disc and the margin
    fov = np.radians([cam.fov_y_deg, cam.fov_x_deg])
    assert np.allclose([half_x, half_y], d * np.tan(fov / 2) - r, atol=d * 3 / cam.fx_px)


def test_decode_needs_rows_periods_and_a_unique_channel(pixel4):
    room = parse_room("6x6x3")
    model = Model(room, [pixel4], plan_rows=48)
    pose = look_up_pose((3.0, 3.0, 1.25), tilt_deg=0.0, azimuth_deg=0.0, yaw_deg=0.0)
    leds = np.array([[3.0, 3.0, 2.99]])
    p = model.predict(pixel4, pose, leds, [1500.0])
    rows = pixel4.camera.fy_px * LED.diameter_m / (2.99 - 1.25)
    assert p.decodable[0] and p.rows[0] == pytest.approx(rows, rel=0.01)
    assert p.periods[0] == pytest.approx(p.rows[0] * 1500.0 * pixel4.camera.row_time_s)
    # too few band periods: at 150 Hz the blob shows < 2.5 of them
    assert p.rows[0] * 150.0 * pixel4.camera.row_time_s < 2.5
    assert not model.predict(pixel4, pose, leds, [150.0]).decodable[0]
    # a second LED on the same channel in view makes both ambiguous; on another channel, not
    two = np.array([[3.0, 3.0, 2.99], [3.0, 2.3, 2.99]])
    assert model.predict(pixel4, pose, two, [1500.0, 1500.0]).decodable.sum() == 0
    assert model.predict(pixel4, pose, two, [1500.0, 2500.0]).decodable[0]


@pytest.mark.slow
def test_pnp_covariance_matches_the_monte_carlo_spread(pixel4):
    """At sampled poses with ≥ 3 decodable tags: PnP on the true image points perturbed by the
    centroid σ model's noise (400 draws each) spreads the camera centre as the predicted
    first-order covariance says (trace within 15%, each axis' σ within 20%)."""
    room = parse_room("3x3x3")
    leds = np.array([[x, y, 2.99] for x in (1.2, 1.8) for y in (1.2, 1.8)])
    model = Model(room, [pixel4], led=LedModel(diameter_m=0.2, intensity_cd=630.0), plan_rows=24)
    poses = draw_poses(room, grid_step_m=0.25, poses_per_point=1, seed=5)
    flat = poses.world_from_camera.reshape(-1, 4, 4)
    rng = np.random.default_rng(11)
    freqs = [800.0, 1500.0, 2300.0, 3100.0]
    checked = 0
    from vlcsim.positioning.uncertainty import position_covariance

    for pose in flat:
        p = model.predict(pixel4, pose, leds, freqs)
        if p.method != "pnp":
            continue
        use = leds[p.decodable]
        sigma = np.array([centroid_sigma_px(blob_detection(r, c)) for r, c in
                          zip(p.rows[p.decodable], p.cols[p.decodable], strict=True)])
        cov = position_covariance(pose, use, pixel4.camera, sigma)
        # the predicted error adds the perspective bias of the blobs' centroids to the noise
        assert p.error_m >= math.sqrt(np.trace(cov)) - 1e-12
        truth = project(pose, use, pixel4.camera)
        gravity = pose[:3, :3].T @ np.array([0.0, 0.0, 1.0])
        centres = []
        for _ in range(400):
            noisy = truth + rng.normal(size=truth.shape) * sigma
            centres.append(solve_pnp(noisy, use, pixel4.camera, up_in_camera=gravity).position_m)
        spread = np.cov(np.array(centres).T)
        assert np.trace(spread) == pytest.approx(np.trace(cov), rel=0.15)
        assert np.allclose(np.sqrt(np.diag(spread)), np.sqrt(np.diag(cov)), rtol=0.2)
        checked += 1
        if checked == 3:
            break
    assert checked == 3


def test_evaluation_is_seeded_and_counts_every_pose(pixel4):
    room = parse_room("4x4x3")
    model = Model(room, [pixel4], plan_rows=48)
    poses = draw_poses(room, grid_step_m=1.0, poses_per_point=2, seed=1)
    leds = np.array([[1.3, 1.3, 2.99], [2.7, 2.7, 2.99]])
    a = evaluate(model, poses, leds, [1500.0, 2500.0], target_error_m=10.0)
    b = evaluate(model, draw_poses(room, grid_step_m=1.0, poses_per_point=2, seed=1), leds,
                 [1500.0, 2500.0], target_error_m=10.0)
    m = a.maps["pixel4"]
    assert m.in_view.shape == poses.shape == (len(poses.points_m), 2)
    assert np.array_equal(m.error_m, b.maps["pixel4"].error_m)
    s = a.summary["per_camera"]["pixel4"]
    assert s["coverage_fraction"] == pytest.approx(np.mean(m.decodable > 0))
    assert np.all(m.decodable <= m.in_view)


def test_polygon_centroid_and_the_perspective_bias(pixel4):
    square = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)
    assert np.allclose(polygon_centroid(square + [3, 5]), [4, 6])
    a = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    ellipse = np.stack([10 + 7 * np.cos(a), -4 + 3 * np.sin(a)], -1)
    assert np.allclose(polygon_centroid(ellipse), [10, -4])
    room = parse_room("6x6x3")
    model = Model(room, [pixel4], plan_rows=48)
    led = np.array([[3.0, 3.0, 2.99]])
    # straight under the LED the disc images as a circle about its centre's image: no bias, and
    # the one-tag frame error is the noise alone; off to the side the disc's image centroid lies
    # off its centre's image (perspective) and the predicted frame error grows
    under = look_up_pose((3.0, 3.0, 1.25), tilt_deg=0.0, azimuth_deg=0.0, yaw_deg=0.0)
    aside = look_up_pose((3.0, 3.0, 1.25), tilt_deg=10.0, azimuth_deg=0.0, yaw_deg=0.0)
    p0, p1 = (model.predict(pixel4, pose, led, [1500.0]) for pose in (under, aside))
    ring = model.predict_many(pixel4, under[None], led, [1500.0])[0]
    assert p0.method == p1.method == "ekf"
    assert p1.frame_error_m > 1.5 * p0.frame_error_m
    assert ring.frame_error_m == pytest.approx(p0.frame_error_m)
