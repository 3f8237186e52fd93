"""The whole chain on the bundled office scene: render → sensor → detect → PnP."""

import numpy as np

from vlcsim.pipeline import run_chain
from vlcsim.render import resolve_camera


def test_office_chain_identifies_every_led_and_fixes_the_camera():
    camera = resolve_camera("iphone6", 320)
    res = run_chain("office", camera=camera, exposure_s=1 / 8000, spp=4, seed=3)
    scene_leds = {led["id"]: led for led in res["frame"].metadata["leds"]}
    found = {d.led_id: d for d in res["detections"]}
    assert set(found) == set(scene_leds)  # each LED once, by its own frequency
    cam_from_world = np.linalg.inv(np.array(res["frame"].metadata["world_from_camera"]))
    for led_id, d in found.items():
        assert d.frequency_hz == scene_leds[led_id]["waveform"]["frequency_hz"]
        assert d.snr_db >= 14.0
        p = cam_from_world[:3, :3] @ np.array(scene_leds[led_id]["centre_m"]) + cam_from_world[:3, 3]
        expected = camera.camera_matrix @ (p / p[2])
        # Bands can hide an LED's first/last rows: the bias is at most half a dark band.
        assert np.hypot(*(np.array(d.centroid_px) - expected[:2])) < 4.0
    assert res["position_error_m"] < 0.1
    assert res["orientation_error_rad"] < 0.05
