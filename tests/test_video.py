"""Rendered video: trajectories (TUM/EuRoC) with exact derivatives, per-row poses and rolling-
shutter labels the detector agrees with, the manifest and its validation, detections → EKF."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vlcsim.errors import ParameterError
from vlcsim.positioning.imu import handheld_walk, ideal_imu
from vlcsim.video import (
    KEPT_BYTES_PER_PIXEL,
    RenderedTrials,
    VideoConfig,
    camera_pose,
    evaluate_sequences,
    loop_centres,
    read_trajectory,
    render_sequence,
    validate,
    write_tum,
    write_video,
)

WALK = handheld_walk(centre_m=(2.0, 2.0))


def _tum(tmp_path, rate_hz=100.0, duration_s=12.0):
    t = np.arange(int(duration_s * rate_hz) + 1) / rate_hz
    s = WALK.sample(t)
    path = tmp_path / "walk.tum"
    write_tum(path, t, s.position_m, s.world_from_body)
    return path, s


def test_tum_trajectory_reproduces_poses_and_imu(tmp_path):
    path, _ = _tum(tmp_path)
    traj = read_trajectory(path)
    t = np.linspace(5.0, 10.0, 37) + 0.003        # between the stored poses
    ref, got = WALK.sample(t), traj.sample(t)
    assert np.abs(got.position_m - ref.position_m).max() < 1e-7
    rot_err = (Rotation.from_matrix(got.world_from_body).inv()
               * Rotation.from_matrix(ref.world_from_body)).magnitude()
    assert rot_err.max() < 1e-7
    # Ideal IMU from the spline's derivatives: the cubic spline's second derivative errs by
    # ~h²·x⁗/12 = 1e-4·(2π·1.8 Hz)⁴·0.02 m/12 = 2.7e-3 m/s² on the 1.8 Hz bob (a sixth of the
    # BMI160's 0.018 m/s² per-sample σ); the rate is closer.
    g0, a0, _ = ideal_imu(ref)
    g1, a1, _ = ideal_imu(got)
    assert np.abs(a1 - a0).max() < 3e-3 and np.abs(g1 - g0).max() < 1e-4


def test_euroc_and_tum_agree(tmp_path):
    path, s = _tum(tmp_path, duration_s=2.0)
    rows = np.loadtxt(path)
    euroc = tmp_path / "gt.csv"
    with euroc.open("w") as f:
        f.write("#timestamp [ns],p_x,p_y,p_z,q_w,q_x,q_y,q_z\n")
        for r in rows:
            values = [float(r[i]) for i in (1, 2, 3, 7, 4, 5, 6)]
            f.write(f"{int(round((r[0] + 1400.0) * 1e9))}," + ",".join(map(repr, values)) + "\n")
    a, b = read_trajectory(path).sample([0.5, 1.5]), read_trajectory(euroc).sample([0.5, 1.5])
    assert np.allclose(a.position_m, b.position_m, rtol=0, atol=1e-6)
    assert np.allclose(a.world_from_body, b.world_from_body, rtol=0, atol=1e-6)


def test_bad_trajectory_is_one_line_error(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("1 2 3\n")
    with pytest.raises(ParameterError, match="trajectory"):
        read_trajectory(bad)


@pytest.fixture(scope="module")
def line_video():
    """Office, 160×120, 2 spp, 10 frames of the 1 m/s line walk through the room, from 3 s (after
    the 2 s start from rest); the LEDs image near row 92."""
    return render_sequence(VideoConfig(frames=10, spp=2, walk="line", walk_speed_m_s=1.0, seed=3,
                                       walk_centre_m=(2.0, 1.7), start_s=3.0))


@pytest.mark.slow
def test_frames_start_at_k_tau_frame_and_rows_see_their_own_pose(line_video):
    seq = line_video
    assert np.allclose(seq.t_s, 3.0 + np.arange(10) / 10.0, rtol=0, atol=1e-12)
    pose = camera_pose(seq.config.motion())
    lab = seq.labels[3]
    first, last = (np.array(m) for m in lab["world_from_camera_first_last_row"])
    # 119 rows × 0.258 ms = 30.7 ms of readout at up to 1 m/s: the rows' poses differ by cm.
    assert 0.005 < np.linalg.norm(last[:3, 3] - first[:3, 3]) < 0.04
    assert np.allclose(first, pose(3.3 + seq.exposure_s / 2), rtol=0, atol=1e-12)


def test_detections_match_the_rolling_shutter_labels(line_video):
    """The detector's centroids lie on the LED projected at its own row time (0.05–0.09 px off,
    blobs cut by the border aside), not on its projection at the frame start (row 92 is read
    24 ms later: 0.8–1.8 px at 0.7–1 m/s)."""
    from vlcsim.positioning.imu import rolling_pixels

    seq = line_video
    frame_px, _, _ = rolling_pixels(seq.config.motion(), seq.t_s, seq.led_positions_m,
                                    camera=seq.camera, row_time_s=0.0,
                                    exposure_s=seq.exposure_s)
    found = np.isfinite(seq.detected[..., 0]) & seq.visible & ~seq.border
    assert found.sum() >= 4
    rs = np.linalg.norm(seq.detected - seq.true_pixels, axis=-1)[found]
    gs = np.linalg.norm(seq.detected - frame_px, axis=-1)[found]
    assert np.median(rs) < 0.3 < 0.7 < np.median(gs)


def test_written_video_validates_and_corruption_is_found(tmp_path):
    cfg = VideoConfig(frames=2, spp=2, seed=1)
    manifest = write_video(cfg, tmp_path / "v")
    assert manifest["format"] == "vlcsim-video" and manifest["version"] == 1
    assert validate(tmp_path / "v") == []
    imu = np.loadtxt(tmp_path / "v" / "imu.csv", delimiter=",", skiprows=1)
    assert imu.shape[1] == 10 and np.allclose(np.diff(imu[:, 0]), 0.01)
    # Resting phone at t = 0: the accelerometer reads +g along the screen normal (to the noise).
    assert abs(imu[0, 6] - 9.80665) < 0.1
    lab = json.loads((tmp_path / "v" / "labels" / "000001.json").read_text())
    assert lab["frame_start_s"] == pytest.approx(0.1)
    (tmp_path / "v" / "frames" / "000001.png").write_bytes(b"broken")
    problems = validate(tmp_path / "v")
    assert len(problems) == 1 and "000001.png" in problems[0]


def test_rendered_detections_drive_the_filter(line_video):
    result = evaluate_sequences([line_video], pixel_sigma_px=0.5, filter="improved")
    s = result.summary
    # One to three LEDs at 0.5 px: the 0.1 m initial error is corrected within the 1 s.
    assert s["final_position_error_rmse_m"] < 0.05
    assert s["detected_fraction_of_visible"] > 0.3


def test_rendered_trials_use_one_pixel_sigma_rule(line_video):
    """The rendered Monte Carlo's σ is the measured centroid RMS across and along the readout
    axis (not the robust σ), and evaluating through RenderedTrials is evaluate_sequences."""
    trials = RenderedTrials([line_video])
    stats = trials.centroid_errors
    assert stats["detections"] > 5
    assert trials.pixel_sigma_px == (max(stats["rms_across_px"], 0.05),
                                     max(stats["rms_along_px"], 0.05))
    assert trials.pixel_sigma_px != (stats["robust_sigma_px"],) * 2
    ours = trials.evaluate(filter="improved", timing="frame").summary
    direct = evaluate_sequences([line_video], pixel_sigma_px=trials.pixel_sigma_px,
                                filter="improved", timing="frame").summary
    assert ours == direct


def test_render_trials_seeds_and_loop_centres(monkeypatch):
    """Trial r renders with seed + 1000·r (+1 on the line walk), each loop around its own centre."""
    import vlcsim.video as video

    monkeypatch.setattr(video, "render_sequence", lambda cfg, keep_images: cfg)
    loops = video.render_trials(3, frames=2, spp=1, seed=7, spread_m=0.2, centres_seed=11)
    assert [c.seed for c in loops] == [7, 1007, 2007]
    assert [c.walk_centre_m for c in loops] == loop_centres(3, 0.2, seed=11)
    lines = video.render_trials(2, frames=2, spp=1, seed=7, walk="line", walk_speed_m_s=0.5)
    assert [(c.seed, c.walk, c.walk_speed_m_s) for c in lines] == [(8, "line", 0.5),
                                                                   (1008, "line", 0.5)]


@pytest.mark.slow
def test_jpeg_video_saves_the_phone_jpeg_the_detector_read(tmp_path):
    """``image_format="jpg"``: every frame is the ISP's JPEG; decoding the saved file gives back
    the image the detector read, the LEDs are still found in it, and the video validates."""
    from vlcsim.io import read_image

    cfg = VideoConfig(frames=4, spp=2, seed=1, walk="line", image_format="jpg")
    manifest = write_video(cfg, tmp_path / "v")
    assert validate(tmp_path / "v") == []
    seq = render_sequence(cfg)
    for k in range(4):
        path = tmp_path / "v" / "frames" / f"{k:06d}.jpg"
        assert path.read_bytes()[:2] == b"\xff\xd8"
        assert np.array_equal(read_image(path), seq.images[k])
    # 13 of the 16 visible LEDs found in the JPEGs, each within 0.5 px of its labelled centroid.
    found = np.isfinite(seq.detected[..., 0])
    assert manifest["frames"] == 4 and found.sum() >= 0.6 * seq.visible.sum()
    assert np.abs(seq.detected - seq.true_centroids_px)[found].max() < 0.6
    with pytest.raises(ParameterError, match="image_format"):
        VideoConfig(image_format="bmp")
    with pytest.raises(ParameterError, match="isp"):
        VideoConfig(isp="lumia1020")


@pytest.fixture(scope="module")
def three_frames(tmp_path_factory):
    out = tmp_path_factory.mktemp("video") / "v3"
    write_video(VideoConfig(frames=3, spp=1, seed=1), out)
    return out


def test_a_rerun_is_refused_unless_overwrite_which_leaves_no_stale_frame(three_frames, tmp_path):
    """``--frames 2`` into a folder holding a 3-frame video: refused; with overwrite exactly the
    previous run's files go first, so no stale frame 2 remains, and the video validates."""
    import shutil

    out = tmp_path / "v"
    shutil.copytree(three_frames, out)
    with pytest.raises(ParameterError, match="pass --overwrite"):
        write_video(VideoConfig(frames=2, spp=1, seed=2), out)
    assert validate(out) == []
    write_video(VideoConfig(frames=2, spp=1, seed=2), out, overwrite=True)
    assert sorted(p.name for p in (out / "frames").iterdir()) == ["000000.png", "000001.png"]
    assert validate(out) == []
    shutil.copy(three_frames / "frames" / "000002.png", out / "frames" / "000005.png")
    assert validate(out) == ["frames/000005.png: not in the manifest (a stale or foreign file)"]


def test_a_video_into_a_busy_or_foreign_folder_is_refused(tmp_path):
    from vlcsim.folders import FolderLock

    busy = tmp_path / "busy"
    busy.mkdir()
    with FolderLock(busy), pytest.raises(ParameterError, match="no other vlcsim run"):
        write_video(VideoConfig(frames=1, spp=1), busy)
    home = tmp_path / "home"
    home.mkdir()
    (home / "thesis.pdf").write_bytes(b"%PDF")
    with pytest.raises(ParameterError, match="'thesis.pdf', which vlcsim did not write"):
        write_video(VideoConfig(frames=1, spp=1), home, overwrite=True)
    assert sorted(p.name for p in home.iterdir()) == ["thesis.pdf"]  # not even a lock file


@pytest.mark.parametrize("table, name", [
    ({"frames": "3"}, "video.frames"),
    ({"frames": 2.5}, "video.frames"),
    ({"frames": 0}, "video.frames"),
    ({"exr": "no"}, "video.exr"),
    ({"exr": 1}, "video.exr"),
    ({"fps": True}, "video.fps"),
    ({"fps": "10"}, "video.fps"),
    ({"radiance_scale": float("nan")}, "video.radiance_scale"),
    ({"exposure_s": -1e-3}, "video.exposure_s"),
    ({"iso": "100"}, "video.iso"),
    ({"walk_centre_m": [1.0]}, "video.walk_centre_m"),
    ({"walk_centre_m": "2,2"}, "video.walk_centre_m"),
    ({"walk_centre_m": [1.0, "x"]}, "video.walk_centre_m[1]"),
    ({"walk_speed_m_s": 0}, "video.walk_speed_m_s"),
    ({"scene": 3}, "video.scene"),
    ({"camera": ["a"]}, "video.camera"),
    ({"trajectory": 5}, "video.trajectory"),
    ({"walk": "run"}, "video.walk"),
    ({"image_format": ["png"]}, "video.image_format"),
    ({"image_format": "jpg", "isp": 5}, "video.isp"),
    ({"image_format": "jpg", "isp": "nokia3310"}, "video.isp"),
    ({"noise": 3}, "video.noise"),
    ({"noise": {"gyro": 1.0}}, "video.noise.gyro"),
    ({"noise": {"mag_sigma_ut": "0.3"}}, "video.noise.mag_sigma_ut"),
    ({"noise": {"mag_sigma_ut": -1.0}}, "video.noise.mag_sigma_ut"),
    ({"colour": "red"}, "video.colour"),
])
def test_bad_video_tables_are_one_line_errors_naming_the_key(table, name):
    with pytest.raises(ParameterError) as err:
        VideoConfig.from_dict(table)
    assert err.value.name == name and "\n" not in str(err.value)
    assert "expected" in str(err.value)


def test_good_video_tables_are_normalised():
    cfg = VideoConfig.from_dict({"frames": 2.0, "fps": 5, "walk_centre_m": [1, 2], "exr": True,
                                 "noise": {"mag_sigma_ut": 0}})
    assert cfg.frames == 2 and isinstance(cfg.frames, int) and cfg.fps == 5.0
    assert cfg.walk_centre_m == (1.0, 2.0) and cfg.exr is True and cfg.noise.mag_sigma_ut == 0


@pytest.mark.slow
def test_cli_bad_video_config_is_one_line_and_writes_nothing(tmp_path):
    import subprocess
    import sys

    cfg = tmp_path / "v.toml"
    cfg.write_text('[video]\nframes = 1\nspp = 1\nexr = "no"\n')
    res = subprocess.run([sys.executable, "-m", "vlcsim.cli", "video", "--config", str(cfg),
                          "--out", str(tmp_path / "v")], capture_output=True, text=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.strip().splitlines() == [res.stderr.strip()] and "video.exr" in res.stderr
    assert not (tmp_path / "v").exists()


@pytest.mark.parametrize("damage", ["list", "image_path", "no_camera", "sha_type"])
def test_validate_malformed_labels_is_a_problem_not_a_traceback(three_frames, tmp_path, damage):
    import hashlib
    import shutil

    from vlcsim.cli import main

    out = tmp_path / "v"
    shutil.copytree(three_frames, out)
    manifest = json.loads((out / "manifest.json").read_text())
    lab_path = out / "labels" / "000000.json"
    if damage == "list":
        lab_path.write_text("[1, 2]\n")
    elif damage == "image_path":
        lab = json.loads(lab_path.read_text())
        lab["image"] = "../../../../../../etc/passwd"
        lab_path.write_text(json.dumps(lab))
    elif damage == "sha_type":
        lab = json.loads(lab_path.read_text())
        lab["width"] = "wide"
        lab["image_sha256"] = ["not", "a", "hash"]
        lab_path.write_text(json.dumps(lab))
    else:
        del manifest["camera"]
    manifest["files"]["labels/000000.json"] = hashlib.sha256(lab_path.read_bytes()).hexdigest()
    (out / "manifest.json").write_text(json.dumps(manifest))
    problems = validate(out)
    assert problems and all("\n" not in p for p in problems)
    assert not [p for p in problems if "not in the manifest" in p]  # frame 0 is not stale
    assert main(["video", "--validate", str(out)]) == 1


def test_a_sequence_that_cannot_be_held_in_memory_is_refused_before_rendering(monkeypatch):
    # Every frame is kept (radiance float32 + 8-bit image) until the sequence is written: a
    # frame count whose frames exceed the memory available is refused, naming the most that fit.
    import vlcsim.render.limits as limits

    monkeypatch.setattr(limits, "available_bytes", lambda: 100 * 160 * 120 * KEPT_BYTES_PER_PIXEL)
    monkeypatch.setattr("vlcsim.scene.load_scene", lambda *a, **k: pytest.fail("rendered"))
    with pytest.raises(ParameterError, match=r"frames=101: .*at most 100\)"):
        render_sequence(VideoConfig(frames=101, spp=2, seed=1))
