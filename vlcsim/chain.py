"""The mission's chain on one frame: radiance → sensor → detector → position, with ground truth.

:func:`process_frame` takes a rendered (or basis-composed) radiance and runs the later stages; it
is the one implementation used by the demo, the experiments and every sweep point.
:func:`run_chain` renders a scene first. Gravity for PnP comes from the true pose, as an
accelerometer would give it.

A square LED's edge along the readout axis can fall in a dark band, where no detector sees it; the
detector says where each edge can be (``Detection.readout_edges_px``). With a map that knows the
LEDs' sizes, the first pose predicts each LED's projected extent L along the readout axis, which
picks the edges inside their intervals (:func:`vlcsim.detect.blobs.fit_extent`); the centroids of
the LEDs with a hidden edge move to the middle of those edges and PnP is solved again
(:data:`REFINE_ITERATIONS` times).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from vlcsim.camera import CameraPreset
from vlcsim.detect import Detection, detect
from vlcsim.detect.blobs import fit_extent
from vlcsim.detect.spectrum import SNR_THRESHOLD_DB
from vlcsim.positioning.geometry import project_points
from vlcsim.positioning.static import PoseSolution, solve_pose_from_detections
from vlcsim.render import Frame, render
from vlcsim.scene import Scene, load_scene
from vlcsim.sensor import SensorOutput, apply_sensor
from vlcsim.waveforms import tag_frequencies

#: Detected LEDs PnP needs without a known orientation.
MIN_LEDS_FOR_PNP = 3

#: Pose → hidden-edge centroids → pose rounds with a sized LED map.
REFINE_ITERATIONS = 3


@dataclass(frozen=True)
class ChainResult:
    """What one frame gives: the sensor output, the detections and, where solved, the pose.

    ``position_error_m`` and ``orientation_error_rad`` compare the pose with the true
    ``world_from_camera`` (4×4, OpenCV camera frame); they are ``None`` without a pose or truth.
    ``refined_centroids_px`` ``{led_id: (x, y)}``: the centroids PnP used instead of the
    detector's, for the LEDs whose hidden readout edges were placed from their projected size.
    ``jpeg`` (bytes) and ``developed`` (its decoded 8-bit RGB, what the detector saw): the
    phone's JPEG when the frame went through an ISP.
    """

    sensor: SensorOutput
    detections: list[Detection]
    pose: PoseSolution | None = None
    true_world_from_camera: np.ndarray | None = None
    position_error_m: float | None = None
    orientation_error_rad: float | None = None
    frame: Frame | None = None
    refined_centroids_px: dict = field(default_factory=dict)
    jpeg: bytes | None = None
    developed: np.ndarray | None = None

    @property
    def image(self) -> np.ndarray:
        """The encoded camera image (what a phone saves: the decoded JPEG after an ISP)."""
        return self.sensor.image if self.developed is None else self.developed


def rotation_angle_rad(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad) of the rotation between two 3×3 rotation matrices."""
    rel = np.asarray(a)[:3, :3].T @ np.asarray(b)[:3, :3]
    return float(np.arccos(np.clip((np.trace(rel) - 1) / 2, -1.0, 1.0)))


def process_frame(radiance: np.ndarray, *, camera: CameraPreset, exposure_s: float,
                  waveforms: dict, iso: float | None = None, seed: int = 0, bayer: bool = False,
                  detect_options: dict | None = None,
                  snr_threshold_db: float = SNR_THRESHOLD_DB, leds=None,
                  world_from_camera: np.ndarray | None = None,
                  solve_pose: bool = True, isp=None,
                  sensor_engine: str = "numpy",
                  origin_px: tuple | None = None) -> ChainResult:
    """Expose ``radiance`` (W·sr⁻¹·m⁻², (H, W, C)), detect its tags and solve the camera pose.

    Parameters
    ----------
    camera, exposure_s, iso, seed, bayer
        Sensor settings (:func:`vlcsim.sensor.apply_sensor`); ``seed`` seeds the temporal noise.
    waveforms : dict
        ``led_id → Waveform`` of the frame; the tag tones among them are the detector's candidates.
    detect_options, snr_threshold_db
        Extra keyword arguments for :func:`vlcsim.detect.detect` (its default decision is the
        CFAR rule), and the decision level (dB) of its thesis rule (``decision="snr"``).
    leds : list of LedInfo, optional
        LEDs with their world positions (the map PnP solves against); their luminaires' outlines
        tell the detector which LEDs are rectangles (``detect(outlines=…)``).
    world_from_camera : array (4, 4), optional
        The true camera pose: gives gravity to PnP and the errors of the result.
    solve_pose : bool
        Solve the pose when ≥ 3 mapped LEDs are detected.
    isp : vlcsim.isp.IspSettings, optional
        Develop the Bayer raw into the phone's JPEG (:func:`vlcsim.isp.phone_jpeg`) and detect
        on the decoded JPEG, as on a phone's photo (``bayer`` is then implied).
    sensor_engine : {"numpy", "drjit"}
        The sensor implementation (:func:`vlcsim.sensor.apply_sensor`'s ``engine``).
    origin_px : (row, column), optional
        ``radiance`` is the window of the sensor that starts there (``sensor_engine="drjit"``:
        it is exposed exactly as in the full frame); the detections are returned in full-frame
        pixels.
    """
    jpeg = developed = None
    if isp is None:
        sensed = apply_sensor(radiance, camera=camera, exposure_s=exposure_s, iso=iso, seed=seed,
                              bayer=bayer, engine=sensor_engine, origin_px=origin_px)
        image = sensed.image
    else:
        from vlcsim.isp import phone_jpeg

        sensed = apply_sensor(radiance, camera=camera, exposure_s=exposure_s, iso=iso, seed=seed,
                              output="raw", bayer=True, engine=sensor_engine,
                              origin_px=origin_px)
        jpeg, developed = phone_jpeg(sensed.raw_dn, settings=isp, bayer_pattern=camera.bayer_pattern,
                                     black_level_dn=sensed.black_level_dn,
                                     white_level_dn=sensed.white_level_dn)
        image = developed
    candidates = tag_frequencies(waveforms)
    options = {"outlines": {led.led_id: led.luminaire.shape for led in leds or []
                            if led.luminaire is not None}} | (detect_options or {})
    if origin_px is not None:  # the window is that crop of the camera's frame
        options["crop_px"] = (origin_px[1], origin_px[0], image.shape[1], image.shape[0])
    detections = detect(image, camera=camera, candidates_hz=candidates,
                        snr_threshold_db=snr_threshold_db, **options) if candidates else []
    if origin_px is not None:
        detections = [d.shifted(origin_px[1], origin_px[0]) for d in detections]
    truth = None if world_from_camera is None else np.asarray(world_from_camera, np.float64)
    result = ChainResult(sensor=sensed, detections=detections, true_world_from_camera=truth,
                         jpeg=jpeg, developed=developed)
    mapped = {led.led_id: led for led in (leds or []) if led.centre_m is not None}
    found = [d for d in detections if d.led_id in mapped]
    if not solve_pose or len(found) < MIN_LEDS_FOR_PNP:
        return result
    gravity = None if truth is None else truth[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    pose, refined = solve_refined_pose(found, mapped, camera, gravity=gravity)
    errors = {}
    if truth is not None:
        errors = {"position_error_m": float(np.linalg.norm(pose.position_m - truth[:3, 3])),
                  "orientation_error_rad": rotation_angle_rad(truth, pose.world_from_camera)}
    return ChainResult(sensor=sensed, detections=detections, pose=pose,
                       true_world_from_camera=truth, refined_centroids_px=refined, jpeg=jpeg,
                       developed=developed, **errors)


def solve_refined_pose(detections, leds: dict, camera: CameraPreset, *, gravity=None
                       ) -> tuple[PoseSolution, dict]:
    """PnP on ``detections`` against ``leds`` (``{led_id: LedInfo}``), then up to
    :data:`REFINE_ITERATIONS` re-solves with the centroids :func:`refine_hidden_edges` places
    from each LED's projected size; returns the pose and ``{led_id: (x, y)}`` of the refined
    centroids. ``gravity`` is world up in the camera frame (any scale), as an accelerometer gives.
    """
    positions = {k: led.centre_m for k, led in leds.items()}
    centroids = [(d.led_id, d.centroid_px) for d in detections]
    pose = solve_pose_from_detections(centroids, positions, camera, gravity=gravity)
    refined = {}
    for _ in range(REFINE_ITERATIONS):
        refined = refine_hidden_edges(detections, leds, pose.world_from_camera, camera)
        if not refined:
            break
        pose = solve_pose_from_detections([(i, refined.get(i, c)) for i, c in centroids],
                                          positions, camera, gravity=gravity)
    return pose, refined


def projected_extent_px(led, world_from_camera: np.ndarray, camera: CameraPreset, *,
                        axis: int) -> tuple[float, float]:
    """``(length, offset)`` (px) along image axis ``axis`` (0: y, 1: x) of ``led``'s box
    (``centre_m ± size_m/2``, world axes) projected by the camera at ``world_from_camera`` (4×4):
    its extent, and where its centre's image lies from the middle of that extent (perspective)."""
    corners = led.centre_m + led.size_m / 2 * (2 * np.array(list(np.ndindex(2, 2, 2))) - 1)
    uv, _ = project_points(np.vstack([corners, led.centre_m]), world_from_camera, camera)
    coord = uv[:, 1 - axis]
    low, high = coord[:-1].min(), coord[:-1].max()
    return float(high - low), float(coord[-1] - (low + high) / 2)


def refine_hidden_edges(detections, leds: dict, world_from_camera: np.ndarray,
                        camera: CameraPreset) -> dict:
    """``{led_id: (x, y)}``: the centroids of the mask-centred detections with a hidden readout
    edge, placed along the readout axis from the edges that fit the LED's projected extent at
    ``world_from_camera`` (:func:`projected_extent_px`, :func:`fit_extent`): their middle plus
    the projected centre's offset from it. LEDs without a size, or whose extent does not fit
    their edges' intervals, keep the detector's."""
    out = {}
    for d in detections:
        led = leds.get(d.led_id)
        if (led is None or led.size_m is None or d.centroid_method != "mask"
                or d.readout_edges_px is None or not any(d.readout_edges_hidden)):
            continue
        axis = d.readout_axis
        length, offset = projected_extent_px(led, world_from_camera, camera, axis=axis)
        edges = fit_extent(d.readout_edges_px, length)
        if edges is None:
            continue
        centroid = list(d.centroid_px)
        centroid[1 - axis] = (edges[0] + edges[1]) / 2 + offset
        out[d.led_id] = tuple(centroid)
    return out


def run_chain(scene, *, camera: CameraPreset, exposure_s: float, iso: float | None = None,
              spp: int = 16, seed: int = 0, strategy: str = "single-pass",
              radiance_scale: float = 1.0, progress: bool = False) -> ChainResult:
    """Render ``scene`` (name, path or loaded :class:`Scene`) and run :func:`process_frame` on it.

    ``radiance_scale`` dims the radiance before the sensor (a neutral-density filter); the render
    uses ``seed`` and the sensor ``seed + 1``.
    """
    if not isinstance(scene, Scene):
        scene = load_scene(scene, camera=camera, spp=spp)
    frame = render(scene, spp=spp, seed=seed, exposure_s=exposure_s, strategy=strategy,
                   progress=progress)
    waveforms = {led.led_id: led.waveform for led in scene.leds}
    result = process_frame(frame.radiance * np.float32(radiance_scale), camera=scene.camera,
                           exposure_s=exposure_s, waveforms=waveforms, iso=iso, seed=seed + 1,
                           leds=scene.leds, world_from_camera=scene.world_from_camera)
    return replace(result, frame=frame)
