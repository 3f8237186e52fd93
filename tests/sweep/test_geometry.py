"""LED projection: the pinhole model u = fx·X/Z + cx, v = fy·Y/Z + cy."""

from __future__ import annotations

import numpy as np

from vlcsim.render import resolve_camera
from vlcsim.scene import LedInfo
from vlcsim.sweep.geometry import project_leds
from vlcsim.waveforms import Square


def test_projection_of_a_known_led():
    cam = resolve_camera("generic640", 160, 120)
    led = LedInfo(led_id="a", shape_id="a", waveform=Square(500.0),
                  centre_m=np.array([0.2, -0.1, 2.0]), size_m=np.array([0.1, 0.1, 0.0]))
    ((centre, box, front),) = project_leds([led], np.eye(4), cam).values()
    assert front
    np.testing.assert_allclose(centre, [cam.fx_px * 0.1 + cam.cx_px, -cam.fy_px * 0.05 + cam.cy_px],
                               rtol=1e-12)
    x0, y0, x1, y1 = box
    np.testing.assert_allclose([x1 - 1 - x0, y1 - 1 - y0], [cam.fx_px * 0.05, cam.fy_px * 0.05],
                               rtol=1e-12)
    behind = LedInfo(led_id="b", shape_id="b", waveform=Square(500.0),
                     centre_m=np.array([0.0, 0.0, -1.0]), size_m=np.array([0.1, 0.1, 0.0]))
    assert project_leds([behind], np.eye(4), cam)["b"][2] is False
