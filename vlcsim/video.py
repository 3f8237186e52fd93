"""Rendered video of a moving phone: rolling-shutter frames, labels, IMU and ground truth.

A sequence renders frame ``k`` at its own frame start ``t_k = k·τ_frame`` (``τ_frame = 1/fps``, the
blanking ``τ_frame − rows·τ_row`` included) with the camera moving during readout: each row
gets the pose at its mid-exposure time (``render(camera_pose=…)``). Motion blur within a row's
exposure (``blur_samples`` S > 1) is rendered in one pass: each row holds S poses, at the centres
of S equal slices of its exposure, and every ray takes one at random (``render(pose_samples=S)``,
the scene loaded with an open shutter); the LED's modulation is integrated over the whole window
exactly, as without blur.
The IMU stream comes from the same trajectory (:mod:`vlcsim.positioning.imu`).

Trajectories are the body (IMU, Android axes) pose in the world (z up), timestamped:

* TUM: ``timestamp tx ty tz qx qy qz qw`` (s, m, Hamilton quaternion, world_from_body), spaces,
  ``#`` comments;
* EuRoC ground truth: ``#timestamp [ns], p_x, p_y, p_z, q_w, q_x, q_y, q_z[, …]``, commas.

They are interpolated by a C² cubic spline in position and :class:`scipy.spatial.transform.
RotationSpline` in orientation, so velocity, acceleration and the body rate (hence ideal IMU
samples) are exact derivatives of the poses the renderer uses. The analytic walks of
:mod:`vlcsim.positioning.imu` serve as well.

Output folder (format ``vlcsim-video`` v1, validated by :func:`validate`)::

    DIR/manifest.json        format, version, config, provenance, timing, LEDs, biases, files + SHA-256
    DIR/frames/000000.png    camera image (the sensor's 8-bit output)
    DIR/exr/000000.exr       optional linear radiance
    DIR/labels/000000.json   frame start, per LED: id, centre_m, projected centroid_px at its own
                             row time, row time, visible; the detections; world_from_camera at rows 0
                             and last
    DIR/imu.csv              t_s, gyro (rad/s), accel (m/s²), mag (µT): the simulated IMU
    DIR/groundtruth.tum      body poses at the IMU times (TUM)
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path, PurePosixPath

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from vlcsim.errors import (
    ParameterError,
    check_choice,
    check_int,
    check_numbers,
    check_range,
    check_value,
)
from vlcsim.folders import OutputFolder, Record, Series, config_key, inside, unexpected_files
from vlcsim.positioning import quaternion as jpl
from vlcsim.positioning.geometry import FRONT_CAMERA, Extrinsics, distort, world_from_camera
from vlcsim.positioning.imu import (
    EARTH_FIELD_UT,
    ImuNoise,
    TrajectorySamples,
    handheld_walk,
    line_walk,
    rolling_pixels,
    simulate_imu,
)

FORMAT = "vlcsim-video"
VERSION = 1
WALKS = {"loop": handheld_walk, "line": line_walk}
IMAGE_FORMATS = ("png", "jpg")

#: Displacement (px) beyond which two centroids of one LED have independent errors (pixel
#: locking; the measured correlation by shift: ``docs/video.md`` §Numbers).
PIXEL_LOCKING_SHIFT_PX = 0.5


# ----------------------------------------------------------------------------- trajectories
@dataclass(frozen=True)
class SplineTrajectory:
    """Timestamped body poses interpolated with exact derivatives (see the module docstring)."""

    t_s: np.ndarray
    position_m: np.ndarray
    world_from_body: Rotation

    def __post_init__(self):
        t = np.asarray(self.t_s, float)
        if t.ndim != 1 or t.size < 4 or not np.all(np.diff(t) > 0):
            raise ParameterError("trajectory", f"{t.size} poses", "at least 4 poses with strictly "
                                 "increasing timestamps")
        object.__setattr__(self, "_pos", CubicSpline(t, np.asarray(self.position_m, float)))
        object.__setattr__(self, "_rot", RotationSpline(t, self.world_from_body))

    @property
    def span_s(self) -> tuple[float, float]:
        return float(self.t_s[0]), float(self.t_s[-1])

    def sample(self, t_s) -> TrajectorySamples:
        """States at ``t_s`` (inside the span), as :meth:`Trajectory.sample`."""
        t = np.atleast_1d(np.asarray(t_s, float))
        lo, hi = self.span_s
        if t.size and (t.min() < lo - 1e-9 or t.max() > hi + 1e-9):
            raise ParameterError("t_s", f"[{t.min():g}, {t.max():g}]",
                                 f"times inside the trajectory's [{lo:g}, {hi:g}] s")
        rot = self._rot(t).as_matrix()
        return TrajectorySamples(t, self._pos(t), self._pos(t, 1), self._pos(t, 2), rot,
                                 jpl.from_matrix(np.swapaxes(rot, -1, -2)), self._rot(t, 1))


def read_trajectory(path) -> SplineTrajectory:
    """A TUM (spaces) or EuRoC (commas, ns, w first) trajectory file, read and checked by
    :func:`vlcsim.positioning.trajectory.read_trajectory_rows`."""
    from vlcsim.positioning.trajectory import read_trajectory_rows

    rows = read_trajectory_rows(path)
    return SplineTrajectory(rows.t_s, rows.position_m, Rotation.from_quat(rows.quaternion_xyzw))


def write_tum(path, t_s: np.ndarray, position_m: np.ndarray, world_from_body: np.ndarray) -> None:
    """Body poses in TUM format (atomically)."""
    from vlcsim.io import atomic_path

    quat = Rotation.from_matrix(world_from_body).as_quat()
    rows = np.column_stack([t_s, position_m, quat])
    with atomic_path(path) as tmp:
        np.savetxt(tmp, rows, fmt="%.9f", header="timestamp tx ty tz qx qy qz qw", comments="# ")


def camera_pose(trajectory, extrinsics: Extrinsics = FRONT_CAMERA):
    """``t_s → world_from_camera`` (4×4, OpenCV camera) of a body trajectory."""
    def pose(t_s: float) -> np.ndarray:
        s = trajectory.sample([t_s])
        return world_from_camera(s.world_from_body[0], s.position_m[0], extrinsics)
    return pose


# ----------------------------------------------------------------------------- sequences
@dataclass(frozen=True)
class VideoConfig:
    """A rendered sequence (units in the names; ``walk`` or ``trajectory`` sets the motion).

    ``walk`` is ``"loop"`` (:func:`handheld_walk` around ``walk_centre_m``) or ``"line"``
    (:func:`line_walk` at ``walk_speed_m_s``); ``trajectory`` a TUM/EuRoC file replaces it.
    ``radiance_scale`` dims the radiance before the sensor (the office panels saturate the default
    ISO). ``image_format`` ``"png"`` saves the sensor's 8-bit image, ``"jpg"`` the phone's JPEG
    through the ISP preset ``isp`` (default: the camera's, else ``neutral``), which the detector
    then reads. Frame k starts at ``start_s + k/fps`` (a later start skips the walk's start from
    rest; the IMU starts at ``start_s`` too). ``seed`` seeds the render (frame k: seed + k),
    the sensor and the IMU noise.
    """

    scene: str = "office"
    camera: str | None = None
    width: int = 160
    height: int = 120
    spp: int = 4
    fps: float = 10.0
    frames: int = 30
    start_s: float = 0.0
    exposure_s: float | None = None
    iso: float | None = None
    radiance_scale: float = 0.1
    blur_samples: int = 1
    walk: str = "loop"
    walk_centre_m: tuple = (2.0, 2.0)
    walk_speed_m_s: float = 1.0
    trajectory: str | None = None
    imu_rate_hz: float = 100.0
    noise: ImuNoise = field(default_factory=ImuNoise)
    seed: int = 0
    exr: bool = False
    image_format: str = "png"
    isp: str | None = None

    def __post_init__(self):
        """Every field type- and range-checked (one-line :class:`ParameterError` naming it);
        numbers are stored as ``int``/``float``, the walk centre as a tuple."""
        from vlcsim.render.limits import MAX_SPP

        def put(name, value):
            object.__setattr__(self, name, value)

        def text(name, value, optional=False):
            if not (value is None and optional) and (not isinstance(value, str) or not value):
                raise ParameterError(name, value, "a non-empty string" + (" (or none)"
                                                                          if optional else ""))

        text("scene", self.scene)
        text("camera", self.camera, optional=True)
        text("trajectory", self.trajectory, optional=True)
        text("walk", self.walk)
        for name, low, high in (("width", 8, 4096), ("height", 8, 4096), ("spp", 1, MAX_SPP),
                                ("frames", 1, 100_000), ("blur_samples", 1, 64),
                                ("seed", 0, 2**31 - 1)):
            put(name, check_value(name, getattr(self, name), "integer", low, high))
        put("fps", check_value("fps", self.fps, "number", 0.1, 1000.0, unit="Hz"))
        put("start_s", check_value("start_s", self.start_s, "number", 0.0, 1e5, unit="s"))
        if self.exposure_s is not None:
            put("exposure_s", check_value("exposure_s", self.exposure_s, "number", 0.0, 10.0,
                                          unit="s", low_open=True))
        if self.iso is not None:
            put("iso", check_value("iso", self.iso, "number", 1.0, 1e6))
        put("radiance_scale", check_value("radiance_scale", self.radiance_scale, "number", 0.0,
                                          1e6, low_open=True))
        put("walk_centre_m", tuple(check_numbers("walk_centre_m", self.walk_centre_m, 2,
                                                 "number", -1e3, 1e3, unit="m")))
        put("walk_speed_m_s", check_value("walk_speed_m_s", self.walk_speed_m_s, "number", 0.0,
                                          100.0, unit="m/s", low_open=True))
        put("imu_rate_hz", check_value("imu_rate_hz", self.imu_rate_hz, "number", 1.0, 10_000.0,
                                       unit="Hz"))
        if not isinstance(self.noise, ImuNoise):
            raise ParameterError("noise", self.noise, "an ImuNoise (a [video.noise] table)")
        if not isinstance(self.exr, bool):
            raise ParameterError("exr", self.exr, "true or false")
        check_choice("image_format", self.image_format, IMAGE_FORMATS)
        if self.isp is not None:
            from vlcsim.isp import ISP_PRESETS

            text("isp", self.isp, optional=True)
            if self.image_format != "jpg":
                raise ParameterError("isp", self.isp, "only with image_format='jpg' (the phone's "
                                     "ISP)")
            check_choice("isp", self.isp, sorted(ISP_PRESETS))
        if self.trajectory is None and self.walk not in WALKS:
            raise ParameterError("walk", self.walk, "one of " + ", ".join(WALKS))

    @classmethod
    def from_dict(cls, raw: dict) -> VideoConfig:
        """From a ``[video]`` table (TOML): unknown keys refused, every value type- and
        range-checked (booleans must be TOML booleans); errors name ``video.KEY``."""
        if not isinstance(raw, dict):
            raise ParameterError("video", raw, "a [video] table")
        known = {f for f in cls.__dataclass_fields__ if f != "noise"}
        unknown = sorted(set(raw) - known - {"noise"})
        if unknown:
            raise ParameterError(f"video.{unknown[0]}", raw[unknown[0]], "one of " + ", ".join(
                sorted(known | {"noise"})))
        kw = {k: v for k, v in raw.items() if k != "noise"}
        if "noise" in raw:
            kw["noise"] = _noise_from_dict(raw["noise"])
        try:
            return cls(**kw)
        except ParameterError as err:
            raise ParameterError(f"video.{err.name}", err.value, err.expected) from None

    def motion(self):
        """The body trajectory."""
        if self.trajectory is not None:
            return read_trajectory(self.trajectory)
        if self.walk == "line":
            return line_walk(centre_m=self.walk_centre_m, speed_m_s=self.walk_speed_m_s)
        return handheld_walk(centre_m=self.walk_centre_m)


def _noise_from_dict(raw) -> ImuNoise:
    """An :class:`ImuNoise` from a ``[video.noise]`` table (unknown keys refused, each value a
    finite number >= 0)."""
    if not isinstance(raw, dict):
        raise ParameterError("video.noise", raw, "a [video.noise] table")
    fields = sorted(ImuNoise.__dataclass_fields__)
    for k in raw:
        if k not in fields:
            raise ParameterError(f"video.noise.{k}", raw[k], "one of " + ", ".join(fields))
    return ImuNoise(**{k: check_value(f"video.noise.{k}", v, "number", 0.0)
                       for k, v in raw.items()})


def loop_centres(runs: int, spread_m: float, *, centre_m=(2.0, 2.0), seed: int = 2026) -> list:
    """``runs`` loop centres ``(x, y)`` in m, uniform in a disc of radius ``spread_m`` about
    ``centre_m`` (seeded): independent runs for a Monte Carlo over rendered sequences, whose
    centroid errors depend on the pose, so runs on one trajectory would share them."""
    check_int("runs", runs, 1)
    check_range("spread_m", spread_m, 0.0, 100.0, unit="m")
    rng = np.random.default_rng(seed)
    radius, angle = spread_m * np.sqrt(rng.uniform(size=runs)), rng.uniform(0, 2 * np.pi, runs)
    return [(float(centre_m[0] + r * np.cos(a)), float(centre_m[1] + r * np.sin(a)))
            for r, a in zip(radius, angle, strict=True)]


def load_config(path) -> VideoConfig:
    """A TOML file with a ``[video]`` table."""
    from vlcsim.sweep.config import read_config

    raw = read_config(path)
    if not isinstance(raw.get("video"), dict):
        raise ParameterError("video", raw.get("video"), "a [video] table")
    return VideoConfig.from_dict(raw["video"])


@dataclass(frozen=True)
class Sequence:
    """A rendered sequence in memory: frame starts ``t_s`` (F,), LED ids and positions,
    ``detected`` centroids (F, L, 2) (NaN: not detected), labelled ``true_pixels`` (F, L, 2),
    ``led_time_s`` (F, L), ``visible`` (F, L), ``border`` (F, L) (the detected blob touches the
    image border, so the frame cuts it), the per-frame ``labels`` and ``images``, the IMU,
    the IMU's truth at its times and the camera timing; ``led_outlines_m`` (L, K, 3) the LEDs'
    outlines (:func:`outline_array`) and ``true_centroids_px`` (F, L, 2) the centroids of their
    images at the LED's own time (what a detector measures; perspective moves it off
    ``true_pixels``, the image of the centre; NaN where not visible or without outline)."""

    config: VideoConfig
    t_s: np.ndarray
    led_ids: list
    led_positions_m: np.ndarray
    detected: np.ndarray
    true_pixels: np.ndarray
    led_time_s: np.ndarray
    visible: np.ndarray
    border: np.ndarray
    labels: list
    images: list
    radiance: list
    imu: object
    truth: TrajectorySamples
    camera: object
    row_time_s: float
    exposure_s: float
    led_outlines_m: np.ndarray | None = None
    true_centroids_px: np.ndarray | None = None
    jpegs: list | None = None


def image_centroids_px(motion, times_s: np.ndarray, outlines_m: np.ndarray | None,
                       camera) -> np.ndarray | None:
    """Pixels (F, L, 2) of the centroids of the LEDs' outline images (:func:`outline_array`),
    each at its own time ``times_s`` (F, L), the camera on ``motion``'s pose."""
    if outlines_m is None:
        return None
    from vlcsim.positioning.filter import initial_state, outline_centroid

    out = np.full(times_s.shape + (2,), np.nan)
    for i in range(times_s.shape[1]):
        s = motion.sample(times_s[:, i])
        state = initial_state(s.quaternion, s.position_m, s.velocity_m_s,
                              np.zeros((times_s.shape[0], 9, 9)))
        with np.errstate(invalid="ignore", divide="ignore"):
            z = outline_centroid(state, np.repeat(outlines_m[i][None], times_s.shape[0], 0))
        out[:, i] = distort(z, camera)
    return out


def outline_array(leds) -> np.ndarray | None:
    """The outlines of ``leds`` (:class:`vlcsim.scene.LedInfo`) as one array (L, K, 3): shorter
    ones padded with their last vertex (a zero-area edge), NaN for an LED without one; ``None``
    when none has one."""
    outlines = [led.outline_m for led in leds]
    k = max((len(o) for o in outlines if o is not None), default=0)
    if not k:
        return None
    out = np.full((len(outlines), k, 3), np.nan)
    for i, o in enumerate(outlines):
        if o is not None:
            out[i] = np.concatenate([o, np.repeat(o[-1:], k - len(o), 0)])
    return out


def _timing(cam, cfg: VideoConfig):
    frame_s = 1.0 / cfg.fps
    readout = cam.height * cam.row_time_s
    if readout > frame_s:
        raise ParameterError("fps", cfg.fps, f"at most {1 / readout:.4g} Hz (the readout of "
                             f"{cam.height} rows takes {readout * 1e3:.3g} ms)")
    return cam.rolling_shutter(exposure_s=cfg.exposure_s, blanking_s=frame_s - readout)


#: Bytes a kept frame holds per pixel until the sequence is written: its float32 RGB radiance
#: (12), its 8-bit RGB image (3) and, for a JPEG video, the phone's JPEG (at most 3 more).
KEPT_BYTES_PER_PIXEL = 3 * 4 + 3 * 2


def check_sequence_memory(camera, frames: int) -> None:
    """Refuse a sequence whose kept frames (:data:`KEPT_BYTES_PER_PIXEL` each pixel, the whole
    sequence held until it is written) would not fit in the memory available now."""
    from vlcsim.render.limits import available_bytes

    need, have = frames * camera.width * camera.height * KEPT_BYTES_PER_PIXEL, available_bytes()
    if need > have:
        raise ParameterError("frames", frames, f"a sequence whose frames fit in memory ({frames} "
                             f"frames of {camera.width}x{camera.height} need about "
                             f"{need / 2**30:.3g} GiB, {have / 2**30:.3g} GiB available; "
                             f"at most {int(have // (camera.width * camera.height * KEPT_BYTES_PER_PIXEL))})")


def render_sequence(config: VideoConfig, *, keep_images: bool = True,
                    progress: bool = False) -> Sequence:
    """Render, expose and detect every frame; simulate the IMU (see the module docstring)."""
    from tqdm import tqdm

    from vlcsim.chain import process_frame
    from vlcsim.render import render, resolve_camera
    from vlcsim.scene import load_scene

    cfg = config
    cam = resolve_camera(cfg.camera, cfg.width, cfg.height)
    timing = _timing(cam, cfg)
    motion = cfg.motion()
    duration = cfg.frames / cfg.fps
    if isinstance(motion, SplineTrajectory) and motion.span_s[1] < cfg.start_s + duration:
        raise ParameterError("frames", cfg.frames, f"at most {int(motion.span_s[1] * cfg.fps)} "
                             f"at {cfg.fps:g} fps (the trajectory lasts {motion.span_s[1]:g} s)")
    if keep_images:
        check_sequence_memory(cam, cfg.frames)
    start = cfg.start_s
    scene = load_scene(cfg.scene, camera=cam, spp=cfg.spp, motion_blur=cfg.blur_samples > 1)
    leds = [led for led in scene.leds if led.centre_m is not None]
    positions = np.array([led.centre_m for led in leds])
    waveforms = {led.led_id: led.waveform for led in scene.leds}
    pose = camera_pose(motion)
    t_f = start + np.arange(cfg.frames) * timing.frame_period_s
    px, times, pts = rolling_pixels(motion, t_f, positions, camera=cam,
                                    row_time_s=timing.row_time_s, exposure_s=timing.exposure_s)
    from vlcsim.positioning.geometry import in_view

    visible = in_view(px, pts, cam)
    outlines = outline_array(leds)
    centroids = image_centroids_px(motion, times, outlines, cam)
    if centroids is not None:
        centroids = np.where(visible[..., None], centroids, np.nan)
    detected = np.full((cfg.frames, len(leds), 2), np.nan)
    border = np.zeros((cfg.frames, len(leds)), bool)
    labels, images, radiance = [], [], []
    index = {led.led_id: i for i, led in enumerate(leds)}
    isp = None
    if cfg.image_format == "jpg":
        from vlcsim.isp import ISP_PRESETS, get_isp

        isp = get_isp(cfg.isp or (cam.name if cam.name in ISP_PRESETS else "neutral"))
    jpegs = [] if isp is not None and keep_images else None
    for k in tqdm(range(cfg.frames), disable=not progress, desc="video", unit="frame"):
        rad = render(scene, exposure_s=timing.exposure_s, blanking_s=timing.blanking_s, t0_s=start,
                     frame_index=k, seed=(cfg.seed + k) % 2**31, camera_pose=pose,
                     pose_samples=cfg.blur_samples).radiance
        result = process_frame(rad * np.float32(cfg.radiance_scale), camera=cam,
                               exposure_s=timing.exposure_s, waveforms=waveforms, iso=cfg.iso,
                               seed=(cfg.seed + 7919 * (k + 1)) % 2**31, leds=scene.leds,
                               solve_pose=False, isp=isp)
        for d in result.detections:
            if d.led_id in index:
                detected[k, index[d.led_id]] = d.centroid_px
                x0, y0, x1, y1 = d.bbox_px
                border[k, index[d.led_id]] = x0 <= 0 or y0 <= 0 or x1 >= cam.width \
                    or y1 >= cam.height
        labels.append({
            "frame": k, "frame_start_s": float(t_f[k]),
            "world_from_camera_first_last_row": [pose(float(t_f[k] + timing.exposure_s / 2)).tolist(),
                                                 pose(float(t_f[k] + (cam.height - 1)
                                                            * timing.row_time_s
                                                            + timing.exposure_s / 2)).tolist()],
            "leds": [{"led_id": led.led_id, "centre_m": led.centre_m.tolist(),
                      "centroid_px": px[k, i].tolist() if visible[k, i] else None,
                      "image_centroid_px": (centroids[k, i].tolist() if centroids is not None
                                            and visible[k, i] else None),
                      "time_s": float(times[k, i]), "visible": bool(visible[k, i])}
                     for i, led in enumerate(leds)],
            "detections": [{"led_id": d.led_id, "centroid_px": list(d.centroid_px),
                            "bbox_px": list(d.bbox_px), "snr_db": float(d.snr_db),
                            "frequency_hz": float(d.frequency_hz)} for d in result.detections],
        })
        if keep_images:
            images.append(result.image)
            radiance.append(rad)
            if jpegs is not None:
                jpegs.append(result.jpeg)
    # IMU over the whole sequence (and the last frame's readout) at imu_rate_hz.
    n_imu = int(np.ceil((duration + 2 * timing.frame_period_s) * cfg.imu_rate_hz))
    if isinstance(motion, SplineTrajectory):
        n_imu = min(n_imu, int(np.floor((motion.span_s[1] - start) * cfg.imu_rate_hz)) + 1)
    t_imu = start + np.arange(n_imu) / cfg.imu_rate_hz
    truth = motion.sample(t_imu)
    imu = simulate_imu(truth, rate_hz=cfg.imu_rate_hz, noise=cfg.noise,
                       rng=np.random.default_rng(cfg.seed))
    return Sequence(cfg, t_f, [led.led_id for led in leds], positions, detected,
                    np.where(visible[..., None], px, np.nan), times, visible, border, labels, images,
                    radiance, imu, truth, cam, timing.row_time_s, timing.exposure_s,
                    outlines, centroids, jpegs)


def _sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def video_record(config: VideoConfig) -> Record:
    """Every file a video of ``config`` may hold (its folder's record)."""
    n = (config.frames,)
    series = [Series(f"frames/{{}}.{config.image_format}", n, width=6),
              Series("labels/{}.json", n, width=6)]
    if config.exr:
        series.append(Series("exr/{}.exr", n, width=6))
    return Record(kind=FORMAT, key=config_key(asdict(config)),
                  files=frozenset({"manifest.json", "imu.csv", "groundtruth.tum"}),
                  series=tuple(series))


def write_video(config: VideoConfig, out, *, progress: bool = False,
                overwrite: bool = False) -> dict:
    """Render the sequence into ``out`` (see the module docstring); returns the manifest.

    ``out`` is locked while the run writes it (:class:`vlcsim.folders.OutputFolder`): a folder
    holding a previous run's output is refused unless ``overwrite``, which — once the sequence
    is rendered — first removes exactly that run's recorded files (so no stale frame of a longer
    video remains); a folder holding a file vlcsim did not write is refused, naming it.
    """
    out = Path(out)
    with OutputFolder(out, FORMAT, overwrite=overwrite) as folder:
        seq = render_sequence(config, progress=progress)
        folder.start(video_record(config))
        return _write_video(config, out, seq)


def _write_video(config: VideoConfig, out: Path, seq: Sequence) -> dict:
    from vlcsim.dataset import _provenance
    from vlcsim.io import atomic_path, write_exr, write_png

    files = {}
    for k, lab in enumerate(seq.labels):
        name = f"{k:06d}"
        image_path = out / "frames" / f"{name}.{config.image_format}"
        if seq.jpegs is not None:
            image_path.parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(image_path) as tmp:
                tmp.write_bytes(seq.jpegs[k])
        else:
            write_png(image_path, seq.images[k])
        lab["image"] = f"frames/{image_path.name}"
        lab["image_sha256"] = _sha256(image_path)
        if config.exr:
            write_exr(out / "exr" / f"{name}.exr", seq.radiance[k],
                      {"frame": k, "radiance_unit": "W sr^-1 m^-2"})
            lab["exr"] = f"exr/{name}.exr"
            lab["exr_sha256"] = _sha256(out / lab["exr"])
        lab_path = out / "labels" / f"{name}.json"
        _write_json(lab_path, lab)
        files[f"labels/{name}.json"] = _sha256(lab_path)
    imu = seq.imu
    with atomic_path(out / "imu.csv") as tmp:
        np.savetxt(tmp, np.column_stack([imu.t_s, imu.gyro_rad_s[0], imu.accel_m_s2[0],
                                         imu.mag_ut[0]]), fmt="%.9g", delimiter=",",
                   header="t_s,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,accel_x_m_s2,accel_y_m_s2,"
                          "accel_z_m_s2,mag_x_ut,mag_y_ut,mag_z_ut", comments="")
    write_tum(out / "groundtruth.tum", seq.truth.t_s, seq.truth.position_m,
              seq.truth.world_from_body)
    for f in ("imu.csv", "groundtruth.tum"):
        files[f] = _sha256(out / f)
    cfg = asdict(config)
    manifest = {
        "format": FORMAT, "version": VERSION, "config": cfg, "provenance": _provenance(None),
        "camera": seq.camera.to_dict(), "row_time_s": seq.row_time_s,
        "exposure_s": seq.exposure_s, "frame_period_s": 1.0 / config.fps,
        "extrinsics": {"camera_from_imu": FRONT_CAMERA.camera_from_imu.tolist(),
                       "imu_in_camera_m": FRONT_CAMERA.imu_in_camera_m.tolist()},
        "earth_field_ut": EARTH_FIELD_UT.tolist(),
        "leds": [{"led_id": i, "centre_m": p.tolist()}
                 for i, p in zip(seq.led_ids, seq.led_positions_m, strict=True)],
        "imu_bias": {"gyro_rad_s": imu.gyro_bias_rad_s[0].tolist(),
                     "accel_m_s2": imu.accel_bias_m_s2[0].tolist()},
        "frames": len(seq.labels), "files": files,
    }
    _write_json(out / "manifest.json", manifest)
    return manifest


def _write_json(path, obj) -> None:
    from vlcsim.io import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=1, sort_keys=True) + "\n")


def validate(path) -> list[str]:
    """Problems found in a video folder (empty: intact): manifest format/version, every listed
    file present with its SHA-256, every frame image present with its checksum and size, every
    path inside the folder (no ``..``, no absolute path, no symlink out of it), and no file the
    manifest does not list (a stale frame of a longer video). A malformed manifest or label file
    is a problem, not a crash."""
    from vlcsim.dataset import read_manifest

    out = Path(path)
    manifest, problems = read_manifest(out, FORMAT, VERSION)
    if problems:
        return problems
    files, cam = manifest.get("files"), manifest.get("camera")
    if not isinstance(files, dict) or len([f for f in files if f.startswith("labels/")]) \
            != manifest.get("frames"):
        return ["manifest.json: malformed ('files' must list every frame's labels)"]
    if not isinstance(cam, dict) or not all(isinstance(cam.get(k), int) and cam[k] > 0
                                            for k in ("width", "height")):
        return ["manifest.json: malformed ('camera' must hold its width and height)"]
    problems, expected = [], {"manifest.json"}
    for rel, sha in files.items():
        try:
            f = inside(out, rel, what="file")
        except ParameterError as err:
            problems.append(f"manifest.json: {err}")
            continue
        expected.add(PurePosixPath(rel).as_posix())
        frame = PurePosixPath(rel).stem if rel.startswith("labels/") else None
        before = len(problems)
        if not f.is_file():
            problems.append(f"{rel}: missing")
        elif _sha256(f) != sha:
            problems.append(f"{rel}: checksum mismatch (corrupted or modified)")
        elif frame is not None:
            try:
                problems += _validate_frame(out, json.loads(f.read_text()), cam, rel, expected)
            except (KeyError, TypeError, AttributeError, ValueError) as err:
                problems.append(f"{rel}: malformed ({type(err).__name__}: {err})")
        if frame is not None and len(problems) > before:  # a damaged frame's files: not stale
            expected.update({f"frames/{frame}.{x}" for x in IMAGE_FORMATS} | {f"exr/{frame}.exr"})
    return problems + unexpected_files(out, expected)


def _validate_frame(out: Path, lab: dict, cam: dict, source: str, expected: set) -> list[str]:
    from vlcsim.dataset import check_labelled_files

    return check_labelled_files(out, lab, ("image", "exr"), images=("image",),
                                size=(cam["width"], cam["height"]), source=source,
                                expected=expected)


# ----------------------------------------------------------------------------- evaluation
def centroid_errors(sequences) -> dict:
    """The detector's centroid error (detected − labelled image centroid of the LED's outline at
    its own time, px; the image of its centre without an outline) on rendered frames:
    bias, σ and RMS across (x) and along (y) the readout axis, the RMS and a robust σ (1.4826 × the
    median absolute deviation, both axes pooled: the core of a heavy-tailed error), overall and
    per band count (the blob's height in LED periods: ``rows·τ_row·f``, rounded). Blobs cut by
    the image border are left out (the evaluator drops them too). ``filter_sigma_px`` is the
    measurement σ for the filter: the RMS across and along (at least 0.05 px each);
    ``perspective_shift_rms_px`` the RMS (across, along) of the image centroid's offset from the
    image of the centre on the same detections; ``correlation_by_shift`` the correlation
    (across, along) of the errors of two centroids of one LED 1–4 frames apart, by how far the
    LED's image moved between them (pixel locking, :data:`PIXEL_LOCKING_SHIFT_PX`)."""
    rows, shifts, pairs = [], [], []
    for seq in sequences:
        reference = seq.true_pixels if seq.true_centroids_px is None else np.where(
            np.isfinite(seq.true_centroids_px), seq.true_centroids_px, seq.true_pixels)
        err = np.where((seq.visible & ~seq.border)[..., None], seq.detected, np.nan) - reference
        for lag in range(1, 5):
            shift = np.linalg.norm(reference[lag:] - reference[:-lag], axis=-1)
            ok = np.isfinite(err[lag:, :, 0]) & np.isfinite(err[:-lag, :, 0])
            pairs.append(np.c_[shift[ok], err[:-lag][ok], err[lag:][ok]])
        for k, lab in enumerate(seq.labels):
            for d in lab["detections"]:
                if d["led_id"] not in seq.led_ids:
                    continue
                i = seq.led_ids.index(d["led_id"])
                if not seq.visible[k, i] or seq.border[k, i]:
                    continue
                e = np.asarray(d["centroid_px"]) - reference[k, i]
                bands = (d["bbox_px"][3] - d["bbox_px"][1]) * seq.row_time_s * d["frequency_hz"]
                rows.append((e[0], e[1], bands))
                shifts.append(reference[k, i] - seq.true_pixels[k, i])
    if not rows:
        return {"detections": 0}
    arr = np.array(rows)

    def stats(a):
        dev = np.concatenate([a[:, 0] - np.median(a[:, 0]), a[:, 1] - np.median(a[:, 1])])
        return {"n": int(len(a)), "robust_sigma_px": float(1.4826 * np.median(np.abs(dev))),
                "bias_across_px": float(a[:, 0].mean()),
                "bias_along_px": float(a[:, 1].mean()), "sigma_across_px": float(a[:, 0].std()),
                "sigma_along_px": float(a[:, 1].std()),
                "rms_across_px": float(np.sqrt(np.mean(a[:, 0] ** 2))),
                "rms_along_px": float(np.sqrt(np.mean(a[:, 1] ** 2))),
                "rms_px": float(np.sqrt(np.mean(a[:, 0] ** 2 + a[:, 1] ** 2) / 2))}

    per = {}
    for b in np.unique(np.round(arr[:, 2])):
        sel = np.round(arr[:, 2]) == b
        if sel.sum() >= 3:
            per[f"{int(b)}"] = stats(arr[sel])
    overall = stats(arr)
    return {"detections": int(len(arr)), **overall, "by_band_count": per,
            "filter_sigma_px": [max(overall["rms_across_px"], 0.05),
                                max(overall["rms_along_px"], 0.05)],
            "perspective_shift_rms_px": np.sqrt(np.mean(np.square(shifts), 0)).tolist(),
            "correlation_by_shift": _correlation_by_shift(np.concatenate(pairs))}


#: Image displacement bins (px) of :func:`centroid_errors`' ``correlation_by_shift``.
SHIFT_BINS_PX = (0.0, 0.1, 0.25, 0.5, 1.0, 2.0, np.inf)


def _correlation_by_shift(pairs: np.ndarray) -> list:
    """``[{shift_px: [lo, hi], n, across, along}]`` from rows ``(shift, e1x, e1y, e2x, e2y)``."""
    out = []
    for lo, hi in zip(SHIFT_BINS_PX[:-1], SHIFT_BINS_PX[1:], strict=True):
        sel = pairs[(pairs[:, 0] >= lo) & (pairs[:, 0] < hi)]
        if len(sel) < 10:
            continue
        corr = [float(np.corrcoef(sel[:, 1 + a], sel[:, 3 + a])[0, 1]) for a in (0, 1)]
        out.append({"shift_px": [lo, None if np.isinf(hi) else hi], "n": int(len(sel)),
                    "across": corr[0], "along": corr[1]})
    return out


def evaluate_sequences(sequences, *, filter: str = "improved", timing: str | None = None,
                       pixel_sigma_px: float | tuple, source: str = "rendered", seed: int = 0,
                       min_shift_px: float | None | str = "auto",
                       sigma_position0_m: float = 0.1, sigma_angle0_rad: float = 1e-3,
                       drop_border: bool = True):
    """The EKF over rendered sequences (one trial each, each on its own trajectory; they share
    the camera, the frame times and the IMU rate).

    ``drop_border``: detections whose blob touches the image border are not used (the cut blob's
    centroid is off by up to half its size: 1.5–4.6 px measured, 10σ at 0.5 px, too many for the
    gate when the LED is new and its innovation covariance still large).

    ``source="rendered"``: the detector's centroids; ``"projected"``: the labelled projections
    plus N(0, σ²) on the same detections (the Monte Carlo's measurement model, side by side).
    With ``"rendered"`` the filter predicts the centroids of the LEDs' outlines' images (the
    detector measures those), with ``"projected"`` the centres' images. ``min_shift_px``: the
    filter's pixel-locking rule (:class:`vlcsim.positioning.filter.FilterOptions`); ``"auto"``:
    :data:`PIXEL_LOCKING_SHIFT_PX` for rendered centroids, none for projected (white) ones.
    ``pixel_sigma_px``: the filter's σ (and the projected noise's), one value or
    ``(σ_x, σ_y)`` across and along the readout axis.
    Returns a :class:`vlcsim.positioning.montecarlo.MonteCarloResult`.
    """
    from vlcsim.positioning import filter as fl
    from vlcsim.positioning.montecarlo import (
        MonteCarloConfig,
        evaluate,
        extra_summary,
        initial_filter_state,
        run_errors,
    )

    seq0 = sequences[0]
    cfg = seq0.config
    for s in sequences[1:]:
        if (s.camera != seq0.camera or not np.array_equal(s.t_s, seq0.t_s)
                or s.config.imu_rate_hz != cfg.imu_rate_hz or s.config.noise != cfg.noise
                or not np.array_equal(s.led_positions_m, seq0.led_positions_m)):
            raise ParameterError("sequences", f"{len(sequences)} sequences", "sequences sharing "
                                 "the camera, frame times, IMU rate and noise, and the LEDs")
    rng = np.random.default_rng(seed)
    sigma = np.broadcast_to(np.asarray(pixel_sigma_px, dtype=float), (2,))
    detected = raw = np.stack([s.detected for s in sequences])
    if drop_border:
        detected = np.where(np.stack([s.border for s in sequences])[..., None], np.nan, detected)
    if source == "projected":
        truth_px = np.stack([s.true_pixels for s in sequences])
        pixels = np.where(np.isfinite(detected), truth_px + rng.normal(0, 1, truth_px.shape)
                          * sigma, np.nan)
    elif source == "rendered":
        pixels = detected
    else:
        raise ParameterError("source", source, "rendered or projected")
    n = len(sequences)
    mc = MonteCarloConfig(trials=n, duration_s=max(cfg.frames / cfg.fps, 0.1), seed=seed,
                          imu_rate_hz=cfg.imu_rate_hz, camera_rate_hz=cfg.fps,
                          pixel_sigma_px=float(sigma.max()), camera="iphone6",
                          led_positions_m=tuple(map(tuple, seq0.led_positions_m)), noise=cfg.noise,
                          sigma_position0_m=sigma_position0_m, sigma_angle0_rad=sigma_angle0_rad,
                          blocked_s=(), filter=filter, timing=timing)
    initial = initial_filter_state(mc, [s.truth for s in sequences], rng, t_s=cfg.start_s)
    imu = fl.Imu(np.concatenate([s.imu.gyro_rad_s for s in sequences]),
                 np.concatenate([s.imu.accel_m_s2 for s in sequences]), cfg.imu_rate_hz,
                 cfg.noise.accel_density_m_s2_rt_hz, cfg.noise.gyro_density_rad_s_rt_hz,
                 mag_ut=np.concatenate([s.imu.mag_ut for s in sequences]), t0_s=cfg.start_s)
    frames = fl.Frames(seq0.t_s, pixels, seq0.led_positions_m, seq0.camera, seq0.row_time_s,
                       seq0.exposure_s, tuple(sigma.tolist()),
                       seq0.led_outlines_m if source == "rendered" else None)
    if min_shift_px == "auto":
        min_shift_px = PIXEL_LOCKING_SHIFT_PX if source == "rendered" else None
    options = replace(mc.options, min_shift_px=min_shift_px)
    run = fl.run(initial, imu, frames, options=options)
    err, extra = run_errors([s.config.motion() for s in sequences], run,
                            gyro_bias=np.concatenate([s.imu.gyro_bias_rad_s for s in sequences]),
                            accel_bias=np.concatenate([s.imu.accel_bias_m_s2 for s in sequences]))
    result = evaluate(mc, seq0.t_s, np.isfinite(pixels[..., 0]).sum(-1).max(0), err,
                      run.cov[..., :9, :9])
    result.summary["gated_fraction"] = float(run.gated.sum() / max(1, (run.used + run.gated).sum()))
    result.summary["held_fraction"] = float(run.held.sum() / max(1, (run.used + run.gated
                                                                     + run.held).sum()))
    result.summary["detected_fraction_of_visible"] = float(
        np.isfinite(raw[..., 0]).sum() / max(1, sum(s.visible.sum() for s in sequences)))
    result.summary["border_dropped_fraction"] = float(
        1 - np.isfinite(detected[..., 0]).sum() / max(1, np.isfinite(raw[..., 0]).sum()))
    if extra is not None:
        result.summary.update(extra_summary(extra, run.cov))
    return result


# ----------------------------------------------------------------------------- rendered Monte Carlo
#: Radius (m) of the disc the loop centres of :func:`render_trials` are drawn from.
LOOP_SPREAD_M = 0.3
#: The filter's pixel σ (px) when no detection measured one (:attr:`RenderedTrials.pixel_sigma_px`).
FALLBACK_PIXEL_SIGMA_PX = 0.5


def render_trials(trials: int, *, frames: int, spp: int, seed: int = 0, walk: str = "loop",
                  spread_m: float = LOOP_SPREAD_M, centres_seed: int = 2026,
                  **video) -> list[Sequence]:
    """``trials`` independent office videos of ``frames`` frames (:func:`render_sequence`, images
    not kept): trial ``r`` has render/sensor/IMU seed ``seed + 1000·r`` (+1 for the line walk, so
    that a loop and a line of one seed differ); a loop runs around its own centre
    (:func:`loop_centres` of ``spread_m``, seeded ``centres_seed``), since the detector's
    centroid error depends on the pose and runs on one trajectory would share it. ``video``:
    further :class:`VideoConfig` fields (``walk_speed_m_s``…)."""
    check_choice("walk", walk, WALKS)
    trials = check_int("trials", trials, 1)
    centres = (loop_centres(trials, spread_m, seed=centres_seed) if walk == "loop"
               else [None] * trials)
    offset = 0 if walk == "loop" else 1
    return [render_sequence(VideoConfig(
        frames=frames, spp=spp, seed=seed + 1000 * r + offset, walk=walk,
        **({} if centre is None else {"walk_centre_m": centre}), **video), keep_images=False)
        for r, centre in enumerate(centres)]


@dataclass
class RenderedTrials:
    """Rendered sequences for the EKF, with the one pixel-σ rule of the rendered Monte Carlo:
    the filter's σ is the detector's measured centroid RMS across and along the readout axis
    (:func:`centroid_errors`' ``filter_sigma_px``, at least 0.05 px each;
    :data:`FALLBACK_PIXEL_SIGMA_PX` without a detection). Used by ``vlcsim position --source
    rendered``, the ``ekf_improved`` report entry and ``experiments/ekf_rendered.py``."""

    sequences: list
    centroid_errors: dict = field(init=False)

    def __post_init__(self):
        self.centroid_errors = centroid_errors(self.sequences)

    @property
    def pixel_sigma_px(self) -> tuple:
        """``(σ_across, σ_along)`` (px) the filter is given."""
        measured = self.centroid_errors.get("filter_sigma_px")
        return tuple(measured) if measured else (FALLBACK_PIXEL_SIGMA_PX,) * 2

    def evaluate(self, *, pixel_sigma_px=None, **options):
        """:func:`evaluate_sequences` with :attr:`pixel_sigma_px` unless ``pixel_sigma_px`` is
        given; ``options`` are its other keywords (``filter``, ``timing``, ``source``…)."""
        sigma = self.pixel_sigma_px if pixel_sigma_px is None else pixel_sigma_px
        return evaluate_sequences(self.sequences, pixel_sigma_px=sigma, **options)
