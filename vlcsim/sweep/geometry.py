"""Ground-truth image geometry of a scene's LEDs: pinhole projection of centres and boxes."""

from __future__ import annotations

import numpy as np

from vlcsim.camera import CameraPreset
from vlcsim.positioning.geometry import project_points


def project_leds(leds, world_from_camera: np.ndarray, camera: CameraPreset) -> dict:
    """``{led_id: (centre_px (2,), bbox_px (4,) or None, in_front)}`` by pinhole projection.

    The renderer is an undistorted pinhole, so no lens distortion is applied. The box bounds the
    projected corners of the LED's world bounding box (x0, y0, x1, y1), clipped to the image.
    """
    out = {}
    for led in leds:
        half = np.asarray(led.size_m) / 2
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        pts = np.vstack([led.centre_m, led.centre_m + corners * half])
        pixels, depth = project_points(pts, world_from_camera, camera, lens=False)
        u, v = pixels[:, 0], pixels[:, 1]
        front = bool(np.all(depth > 1e-9))
        box = None
        if front:
            x0, x1 = np.clip([u[1:].min(), u[1:].max() + 1], 0, camera.width)
            y0, y1 = np.clip([v[1:].min(), v[1:].max() + 1], 0, camera.height)
            box = (float(x0), float(y0), float(x1), float(y1)) if x1 > x0 and y1 > y0 else None
        out[led.led_id] = (np.array([u[0], v[0]]), box, front)
    return out
