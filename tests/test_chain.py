"""The whole chain on the bundled office scene: render → sensor → detect → PnP, against the truth."""

import numpy as np
import pytest

from vlcsim.chain import process_frame, rotation_angle_rad, run_chain
from vlcsim.render import resolve_camera
from vlcsim.waveforms import waveform_from_dict


def projected_centres(res, camera):
    cam_from_world = np.linalg.inv(res.true_world_from_camera)
    out = {}
    for led in res.frame.metadata["leds"]:
        p = cam_from_world[:3, :3] @ np.array(led["centre_m"]) + cam_from_world[:3, 3]
        out[led["id"]] = (camera.camera_matrix @ (p / p[2]))[:2]
    return out


@pytest.fixture(scope="module")
def office_chain():
    camera = resolve_camera("iphone6", 480)
    # The panels saturate the default ISO at 1/1000 s: a 0.1 neutral-density filter keeps them linear.
    return camera, run_chain("office", camera=camera, exposure_s=camera.exposure_s, spp=4, seed=1,
                             radiance_scale=0.1)


def test_office_chain_identifies_every_led_by_its_own_frequency(office_chain):
    camera, res = office_chain
    scene_leds = {led["id"]: led for led in res.frame.metadata["leds"]}
    found = {d.led_id: d for d in res.detections}
    assert set(found) == set(scene_leds) and len(res.detections) == len(scene_leds)
    for led_id, d in found.items():
        assert d.frequency_hz == scene_leds[led_id]["waveform"]["frequency_hz"]
        assert d.snr_db >= 14.0


def test_office_chain_centroids_and_pose_within_millimetres(office_chain):
    camera, res = office_chain
    expected = projected_centres(res, camera)
    for d in res.detections:
        assert np.hypot(*(np.array(d.centroid_px) - expected[d.led_id])) < 0.5
    assert res.pose.method == "ippe"
    # Sub-pixel centroids at ~400 px focal length and 1.8 m: a few millimetres, not centimetres.
    assert res.position_error_m < 0.01
    assert res.orientation_error_rad < 0.002


def test_short_exposure_chain_fixes_the_camera():
    camera = resolve_camera("iphone6", 320)
    res = run_chain("office", camera=camera, exposure_s=1 / 8000, spp=4, seed=3)
    assert len(res.detections) == 4
    # Square panels: at 1/8000 s and 240 rows the 600 Hz panel's first ~5 rows fall in a dark band
    # and read at the ceiling's level, so no detector can see that edge: its mask centroid is
    # 2.5 px (half the hidden rows) low, 51 mm and 25 mrad of PnP error. The detector says which
    # edges are hidden and where they can be; the panels' size at the first pose places them
    # (0.07 px), and PnP solved again gives 11 mm and 5.5 mrad.
    (panel,) = [d for d in res.detections if d.frequency_hz == 600.0]
    assert panel.readout_edges_hidden[0] and np.hypot(*np.subtract(
        panel.centroid_px, projected_centres(res, camera)[panel.led_id])) > 2.0
    refined = res.refined_centroids_px[panel.led_id]
    assert np.hypot(*(np.array(refined) - projected_centres(res, camera)[panel.led_id])) < 0.3
    assert res.position_error_m < 0.02 and res.orientation_error_rad < 0.01


def test_ids_follow_the_frequencies_not_the_names(office_chain):
    """Swap two LEDs' declared frequencies: each id moves to the panel flickering at its frequency."""
    camera, res = office_chain
    waveforms = {led["id"]: waveform_from_dict(led["waveform"]) for led in res.frame.metadata["leds"]}
    a, b = sorted(waveforms)[:2]
    waveforms[a], waveforms[b] = waveforms[b], waveforms[a]
    swapped = process_frame(res.frame.radiance * np.float32(0.1), camera=camera,
                            exposure_s=camera.exposure_s, waveforms=waveforms, seed=2,
                            solve_pose=False)
    expected = projected_centres(res, camera)
    found = {d.led_id: np.array(d.centroid_px) for d in swapped.detections}
    assert np.hypot(*(found[a] - expected[b])) < 0.5 and np.hypot(*(found[b] - expected[a])) < 0.5
    assert swapped.pose is None


def test_rotation_angle_is_the_angle_of_the_relative_rotation():
    c, s = np.cos(0.3), np.sin(0.3)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    assert rotation_angle_rad(np.eye(3), rz) == pytest.approx(0.3, abs=1e-12)
    assert rotation_angle_rad(rz, rz) == pytest.approx(0.0, abs=1e-7)
