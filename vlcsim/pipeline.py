"""The whole chain on one frame: render → sensor → detect → position, with ground-truth errors."""

from __future__ import annotations

import numpy as np

from vlcsim.camera import CameraPreset


def run_chain(scene, *, camera: CameraPreset, exposure_s: float, iso: float | None = None,
              spp: int = 16, seed: int = 0, strategy: str = "single-pass") -> dict:
    """Render ``scene``, expose it, detect its LEDs by tag frequency and solve the camera pose.

    Returns the frame, the camera image, the detections and, where ≥ 3 LEDs (or fewer with the
    true orientation) are found, the pose solution with its position/orientation errors against
    the scene's camera pose. Gravity comes from the true pose, as an accelerometer would give it.
    """
    from vlcsim.detect import detect
    from vlcsim.positioning.static import solve_pose_from_detections
    from vlcsim.render import render
    from vlcsim.scene import Scene, load_scene
    from vlcsim.sensor import apply_sensor

    if not isinstance(scene, Scene):
        scene = load_scene(scene, camera=camera, spp=spp)
    frame = render(scene, spp=spp, seed=seed, exposure_s=exposure_s, strategy=strategy,
                   progress=True)
    sensed = apply_sensor(frame.radiance, camera=camera, exposure_s=exposure_s, iso=iso,
                          seed=seed + 1)
    candidates = {led.led_id: led.waveform.frequency_hz for led in scene.leds
                  if hasattr(led.waveform, "frequency_hz")}
    detections = detect(sensed.image, camera=camera,
                        candidates_hz=candidates) if candidates else []
    truth = scene.world_from_camera
    result = {"frame": frame, "image": sensed.image, "detections": detections, "pose": None,
              "true_position_m": truth[:3, 3]}
    positions = {led.led_id: led.centre_m for led in scene.leds}
    found = [(d.led_id, d.centroid_px) for d in detections if d.led_id in positions]
    if len(found) >= 3:
        up_in_camera = truth[:3, :3].T @ np.array([0.0, 0.0, 1.0])
        pose = solve_pose_from_detections(found, positions, camera, gravity=up_in_camera)
        rel = truth[:3, :3].T @ pose.world_from_camera[:3, :3]
        result.update(pose=pose,
                      position_error_m=float(np.linalg.norm(pose.position_m - truth[:3, 3])),
                      orientation_error_rad=float(np.arccos(np.clip((np.trace(rel) - 1) / 2,
                                                                    -1, 1))))
    return result
