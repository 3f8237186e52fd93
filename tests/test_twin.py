"""The luxapose_rig twin: layout and frequencies as specified, the render CLI's pose / ISP / raw
wiring, and (photos present) a native-timing window of one LED at the photo's PnP pose has the
real band period within 2 %, and the twin's band edges rise as fast as the photo's."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from vlcsim.errors import ParameterError
from vlcsim.report import twin
from vlcsim.scene import list_leds, parse_leds

INCH = 0.0254
W, L = 28 * INCH, 29 * INCH
EXPECTED = {"2000": (W / 2, L / 2), "2500": (-W / 2, L / 2), "3000": (-W / 2, -L / 2),
            "3500": (W / 2, -L / 2), "4000": (0.0, 0.0)}
ROOT = Path(__file__).resolve().parent.parent
REAL = twin.REAL

# Camera 1.26 m below the rig, looking straight up: OpenCV z forward = world +z, x right =
# world +x, hence y down = world +y (a right-handed frame): the rotation is the identity.
POSE = np.array([[1, 0, 0, 0.1], [0, 1, 0, -0.05], [0, 0, 1, 1.2], [0, 0, 0, 1]], float)


def test_twin_layout_and_frequencies():
    leds = {led.led_id: led for led in list_leds("luxapose_rig")}
    assert set(leds) == set(EXPECTED)
    for led_id, (x, y) in EXPECTED.items():
        led = leds[led_id]
        np.testing.assert_allclose(led.centre_m, (x, y, 2.46), atol=1e-4)
        # Domes: each silhouette disc faces the scene's camera position (default 0.72, 0.72, 1.77).
        towards = np.array([0.72, 0.72, 1.77]) - led.centre_m
        np.testing.assert_allclose(led.normal, towards / np.linalg.norm(towards), atol=1e-6)
        assert led.waveform.frequency_hz == float(led_id)
        assert led.luminaire.photometric and led.luminaire.beam.kind == "cosn"
    assert {led.led_id for led in parse_leds("luxapose_rig")} == set(EXPECTED)


def _vlcsim(*args):
    return subprocess.run([sys.executable, "-m", "vlcsim.cli", *args], capture_output=True,
                          text=True, cwd=ROOT)


@pytest.mark.slow
def test_render_cli_pose_jpeg_and_raw(tmp_path):
    """--world-from-camera puts the LEDs where cv2.projectPoints does; a .jpg goes through the
    camera's ISP (lumia1020: q 95); --raw writes the mosaic and its sidecar."""
    pose_file = tmp_path / "pose.json"
    pose_file.write_text(json.dumps(POSE.tolist()))
    out, raw = tmp_path / "twin.jpg", tmp_path / "twin_raw.png"
    r = _vlcsim("render", "luxapose_rig", "--camera", "lumia1020", "--width", "160", "--spp", "4",
                "--waveform", "constant", "--exposure-s", "60e-6", "--world-from-camera",
                str(pose_file), "--out", str(out), "--raw", str(raw))
    assert r.returncode == 0, r.stderr
    from vlcsim.camera import get_preset
    from vlcsim.io import read_image
    from vlcsim.isp import read_raw

    cam = get_preset("lumia1020").scaled(160)
    gray = read_image(out).mean(axis=2)
    inv = np.linalg.inv(POSE)
    centres = np.array([(x, y, 2.46) for x, y in EXPECTED.values()])
    proj, _ = cv2.projectPoints(centres, cv2.Rodrigues(inv[:3, :3])[0], inv[:3, 3],
                                cam.camera_matrix, np.zeros(5))
    assert np.median(gray) < 10
    for u, v in proj.reshape(-1, 2):  # each LED's blob is centred on its projection
        iu, iv = int(round(u)), int(round(v))
        patch = gray[iv - 6:iv + 7, iu - 6:iu + 7] - np.median(gray)
        yy, xx = np.mgrid[iv - 6:iv + 7, iu - 6:iu + 7]
        assert patch.max() > 30
        cu, cv = (patch * xx).sum() / patch.sum(), (patch * yy).sum() / patch.sum()
        assert np.hypot(cu - u, cv - v) < 1.0, (u, v, cu, cv)
    mosaic, side = read_raw(raw)
    assert mosaic.shape == (cam.height, cam.width) and side["cfa_pattern"] == cam.bayer_pattern
    assert side["black_level_dn"] == cam.black_level_dn


@pytest.mark.slow
@pytest.mark.parametrize("value", ["1,2,3", "1,0,0,0,0,1,0,0,0,0,1,0,0,0,0,2"])
def test_bad_pose_is_one_line(value, tmp_path):
    r = _vlcsim("render", "luxapose_rig", "--width", "160", "--world-from-camera", value,
                "--out", str(tmp_path / "x.png"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--world-from-camera" in r.stderr
    assert not (tmp_path / "x.png").exists()


@pytest.mark.slow
@pytest.mark.skipif(not (REAL / "small_blob.jpg").is_file(), reason="real photos absent")
def test_twin_window_has_the_real_band_period():
    """At the PnP pose of small_blob.jpg, the 4000 Hz LED's native-timing window: the band
    period of the twin's JPEG is the photo's within 2 %."""
    from vlcsim.camera import get_preset
    from vlcsim.io import read_image

    cam = get_preset("lumia1020")
    real = twin.sensor_view(read_image(REAL / "small_blob.jpg"))
    pose, found = twin.solve_pose(real, cam, list_leds("luxapose_rig"))
    assert np.linalg.norm(pose[:3, 3] - (0.72, 0.72, 1.77)) < 0.05
    det = next(d for d in found if d.led_id == "4000")
    x0, y0, w, h = twin.window(det, cam)
    sim, crop, _ = twin.render_window({}, pose, cam, (x0, y0, w, h), spp=2, seed=1)
    real_blob, sim_blob = twin.compare_led(real[y0:y0 + h, x0:x0 + w], sim, crop, "4000")
    assert sim_blob.period_px == pytest.approx(real_blob.period_px, rel=0.02)


@pytest.mark.slow
@pytest.mark.skipif(not (REAL / "small_blob.jpg").is_file(), reason="real photos absent")
def test_a_resized_photo_is_posed_and_compared_at_its_own_scale(tmp_path):
    """small_blob.jpg resized to half (pixel-area averaging): the PnP pose is the full-size one
    within 1 cm, the photo's band period is half the native 1/(f·τ_row) within 2 %, and the
    twin, rendered natively and resized alike, has the same period within 2 %."""
    from vlcsim.camera import get_preset
    from vlcsim.io import read_image

    half = cv2.resize(read_image(REAL / "small_blob.jpg"), (3856, 2176), interpolation=cv2.INTER_AREA)
    cv2.imwrite(str(tmp_path / "half.jpg"), half[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95])
    res = twin.twin_photo("half.jpg", folder=tmp_path, spp=2, seed=1, leds={"4000"})
    full = twin.solve_pose(twin.sensor_view(read_image(REAL / "small_blob.jpg")),
                           get_preset("lumia1020"), list_leds("luxapose_rig"))[0]
    assert np.linalg.norm(res["pose"][:3, 3] - full[:3, 3]) < 0.01
    period = res["leds"]["4000"]["period_px"]
    native_rows = 1 / (4000 * get_preset("lumia1020").row_time_s)
    assert period["real"] == pytest.approx(native_rows / 2, rel=0.02)
    assert period["sim"] == pytest.approx(period["real"], rel=0.02)
    x0, y0, w, h = res["leds"]["4000"]["window"]
    assert x0 + w <= 3856 and y0 + h <= 2176


@pytest.mark.slow
@pytest.mark.skipif(not (REAL / "small_blob.jpg").is_file(), reason="real photos absent")
def test_twin_band_edges_rise_as_fast_as_the_photos():
    """Over small_blob.jpg's five LEDs, the median 20 → 80 % rise of the band edges
    (``edge_width_s``) of the twin, exposed for two row times (``twin.EXPOSURE_S``), is the
    photo's within 8 %; exposed for the EXIF 60 µs (2.85 rows) it is 15 % slower."""
    assert twin.EXPOSURE_S == pytest.approx(2 * 21.03e-6, rel=1e-3)
    res = twin.twin_photo("small_blob.jpg", spp=2, seed=1)
    real = np.median([t["edge_width_s"]["real"] for t in res["leds"].values()])
    sim = np.median([t["edge_width_s"]["sim"] for t in res["leds"].values()])
    assert len(res["leds"]) == 5 and sim == pytest.approx(real, rel=0.08)


@pytest.mark.parametrize("centre", [(0.74, -0.49, 0.23), (-0.9, -0.8, 0.45)])
def test_three_led_pose_is_the_p3p_solution_whose_blob_sizes_fall_as_one_over_distance(centre):
    """Three LEDs: P3P has two exact solutions; blobs of alike LEDs (width ∝ 1/distance) from a
    known camera pick that camera (the other solution puts the LEDs at other distances)."""
    from types import SimpleNamespace

    from vlcsim.camera import get_preset

    cam = get_preset("lumia1020")
    leds = {i: np.array([*EXPECTED[i], 2.46]) for i in ("3000", "3500", "4000")}
    centre = np.array(centre)
    forward = np.array([0.0, 0.0, 2.46]) - centre
    z = forward / np.linalg.norm(forward)
    x = np.cross(z, [0.3, 1.0, 0.0])
    x /= np.linalg.norm(x)
    rot = np.column_stack([x, np.cross(z, x), z])  # world_from_camera rotation (OpenCV axes)
    found = []
    for led_id, p in leds.items():
        cam_p = rot.T @ (p - centre)
        u, v = cam.fx_px * cam_p[0] / cam_p[2] + cam.cx_px, cam.fy_px * cam_p[1] / cam_p[2] + cam.cy_px
        half = 0.5 * 0.04 * cam.fx_px / np.linalg.norm(p - centre)  # a 4 cm blob
        found.append(SimpleNamespace(led_id=led_id, centroid_px=(u, v), readout_axis=0,
                                     bbox_px=(u - half, v - half, u + half, v + half)))
    pose = twin.pick_p3p(found, leds, cam)
    np.testing.assert_allclose(pose[:3, 3], centre, atol=1e-3)
    np.testing.assert_allclose(pose[:3, :3], rot, atol=1e-5)


def test_an_led_detected_twice_keeps_its_strongest_detection(monkeypatch):
    """Five LEDs projected from a known pose, plus a weaker second blob of LED 3000 (a reflection)
    40 px away: the twin's pose is the true one (to 1 mm) and each LED is used once. Two LEDs
    (three blobs) are a one-line error: no pose."""
    from types import SimpleNamespace

    import vlcsim.detect
    from vlcsim.camera import get_preset

    cam = get_preset("lumia1020")
    centre = np.array([0.3, -0.2, 0.4])
    rot = cv2.Rodrigues(np.array([0.2, -0.1, 0.3]))[0]  # tilted from looking straight up (POSE)
    found = []
    for led_id, (x, y) in EXPECTED.items():
        c = rot.T @ (np.array([x, y, 2.46]) - centre)
        u, v = cam.fx_px * c[0] / c[2] + cam.cx_px, cam.fy_px * c[1] / c[2] + cam.cy_px
        found.append(SimpleNamespace(led_id=led_id, centroid_px=(u, v), snr_db=30.0, readout_axis=0,
                                     bbox_px=(u - 20, v - 20, u + 20, v + 20)))
        if led_id == "3000":
            found.append(SimpleNamespace(led_id=led_id, centroid_px=(u + 40, v), snr_db=18.0,
                                         readout_axis=0, bbox_px=(u + 20, v - 20, u + 60, v + 20)))
    monkeypatch.setattr(vlcsim.detect, "detect", lambda *a, **k: found)
    pose, used = twin.solve_pose(np.zeros((4352, 7712, 3), np.uint8), cam, list_leds("luxapose_rig"))
    assert sorted(d.led_id for d in used) == sorted(EXPECTED)
    assert all(d.snr_db == 30.0 for d in used)
    np.testing.assert_allclose(pose[:3, 3], centre, atol=1e-3)
    np.testing.assert_allclose(pose[:3, :3], rot, atol=1e-5)
    two = [d for d in found if d.led_id in ("3000", "4000")]  # three blobs, two LEDs: no pose
    monkeypatch.setattr(vlcsim.detect, "detect", lambda *a, **k: two)
    with pytest.raises(twin.TooFewLedsError, match="detected map LEDs"):
        twin.solve_pose(np.zeros((4352, 7712, 3), np.uint8), cam, list_leds("luxapose_rig"))


def test_jitter_draws_are_judged_at_their_median():
    """led_table over three draws: the twin's value is their median (a failed draw ignored), each
    draw is kept, and the criterion is judged at the median; draw 0 is the scene's own jitter
    table, draw k moves every LED's seed by 1000·k."""
    from types import SimpleNamespace

    names = twin.EXTRA_METRICS + tuple(c[0] for c in twin.CRITERIA)

    def blob(snr):
        return SimpleNamespace(**{**{m: 1.0 for m in names}, "snr_db": snr})

    table = twin.led_table(blob(30.0), [blob(24.0), blob(31.0), None, blob(33.5)])
    assert table["snr_db"]["sim"] == 31.0 and table["snr_db"]["pass"] is True
    assert table["snr_db"]["sim_draws"][:2] == [24.0, 31.0] and np.isnan(table["snr_db"]["sim_draws"][2])
    assert twin.led_table(blob(30.0), [blob(24.0), blob(26.5), blob(33.5)])["snr_db"]["pass"] is False
    assert "sim_draws" not in twin.led_table(blob(30.0), blob(31.0))["snr_db"]
    few = twin.led_table(blob(30.0), [blob(30.0), None, None])["snr_db"]  # measured once in three
    assert np.isnan(few["sim"]) and few["pass"] is False
    rig = list_leds("luxapose_rig")
    seeds = {led.led_id: led.waveform.jitter_seed for led in rig}
    assert twin.jitter_draw(rig, 0) == {f"led_{i}_jitter_seed": str(s) for i, s in seeds.items()}
    assert twin.jitter_draw(rig, 2) == {f"led_{i}_jitter_seed": str(s + 2000) for i, s in seeds.items()}
    assert twin.jitter_draw(rig, 2, {"led_3000_jitter_seed": "7"})["led_3000_jitter_seed"] == "2007"
    assert len(set(seeds.values())) == 5  # each driver its own table


def test_dark_code_criterion_is_3_codes_below_20_and_15_percent_above():
    """The dark patch's criterion (issue 10): below 20 codes within 3 codes, so a dark level off
    by 1 code passes and one off by 5 fails (either way); from 20 codes on within 15 %."""
    kind, tol = {name: (k, t) for name, k, t in twin.CRITERIA}["dark_code"]
    assert (kind, tol) == ("code", 0.15)
    for real in (0.0, 4.0, 12.0, 19.0):
        assert twin.passes(kind, tol, real, real + 1.0) and twin.passes(kind, tol, real, real - 1.0)
        assert twin.passes(kind, tol, real, real + 3.0)
        assert not twin.passes(kind, tol, real, real + 5.0)
        assert not twin.passes(kind, tol, real, real - 5.0)
    assert twin.passes(kind, tol, 100.0, 114.0) and not twin.passes(kind, tol, 100.0, 84.0)
    assert not twin.passes(kind, tol, 12.0, float("nan"))


def test_twin_photos_keeps_every_photo_under_its_name(tmp_path, monkeypatch):
    """``twin.twin_photos`` (experiments/twin_luxapose.py's loop): one entry per photo (by
    default every JPEG in the photos folder), keyed by the photo's name and holding that photo's
    LEDs (a µs metric's label once overwrote the name: both photos landed under one key, the last
    metric's). ``twin_photo`` is stubbed: no render, no photos needed."""
    def fake(name, **_):
        e = {"real": 3e-5, "sim": 2e-5, "pass": None}
        return {"pose": np.eye(4), "detected": [name[:4]],
                "leds": {name[:4]: {"window": [0, 0, 16, 16], "render_s": 0.0, "edge_width_s": e,
                                    "snr_db": {"real": 30.0, "sim": 29.0, "pass": True}}}}

    monkeypatch.setattr(twin, "twin_photo", fake)
    with pytest.raises(ParameterError, match="photos folder"):  # the photos are absent
        twin.resolve_photos(folder=tmp_path)
    for name in (*twin.PHOTOS, "other.jpg"):
        (tmp_path / name).touch()
    lines = []
    out = json.loads(json.dumps(twin.twin_photos(twin.resolve_photos(folder=tmp_path),
                                                 say=lines.append)))
    assert list(out["photos"]) == [*twin.PHOTOS, "other.jpg"]  # every JPEG there, bundled first
    assert all(list(out["photos"][n]["leds"]) == [n[:4]] for n in out["photos"])
    assert (out["criteria_met"], out["criteria_total"]) == (3, 3)
    assert lines[-1] == "criteria met: 3 of 3"
    one = twin.resolve_photos([tmp_path / "other.jpg"], folder=tmp_path)  # any photo of the rig
    assert list(twin.twin_photos(one, say=lines.append)["photos"]) == ["other.jpg"]


@pytest.fixture(scope="module")
def copies(tmp_path_factory):
    """Synthetic copies of small_blob.jpg (real photos present): resized to half, that copy
    rotated by 90° and 180°, a crop of the native photo off its centre, a 226×226 resize and the
    half copy rotated by 10°."""
    from vlcsim.io import read_image

    folder = tmp_path_factory.mktemp("copies")
    full = read_image(REAL / "small_blob.jpg")
    half = cv2.resize(full, (3856, 2176), interpolation=cv2.INTER_AREA)
    turn = cv2.getRotationMatrix2D((1928, 1088), 10, 1.0)
    made = {"half.jpg": half, "rot90.jpg": np.rot90(half), "rot180.jpg": half[::-1, ::-1],
            "crop.jpg": full[300:3900, 900:6300], "tiny.jpg": cv2.resize(full, (226, 226),
                                                                        interpolation=cv2.INTER_AREA),
            "rot10.jpg": cv2.warpAffine(half, turn, (3856, 2176))}
    for name, image in made.items():
        cv2.imwrite(str(folder / name), np.ascontiguousarray(image)[..., ::-1],
                    [cv2.IMWRITE_JPEG_QUALITY, 95])
    return folder


@pytest.mark.slow
@pytest.mark.skipif(not (REAL / "small_blob.jpg").is_file(), reason="real photos absent")
def test_any_copy_of_a_photo_is_posed_at_its_own_scale_or_skipped_with_its_reason(copies):
    """Resized, rotated by 90° or 180°, or cropped (at the native pixel scale, off centre): each
    is posed with the camera at its own pixels, every LED found, the camera within 2 cm of the
    full photo's (0.717, 0.723, 1.771) m; a 226×226 copy (no bands left) and a copy rotated by 10°
    (bands across the rows) are one-line errors that say how the photo was taken."""
    from vlcsim import twin as lib
    from vlcsim.camera import get_preset
    from vlcsim.errors import ParameterError

    cam, rig = get_preset("lumia1020"), list_leds("luxapose_rig")
    for name, how in (("half.jpg", "resized to 3856×2176"), ("rot90.jpg", "resized to 3856×2176"),
                      ("rot180.jpg", "resized"), ("crop.jpg", "5400×3600 crop")):
        posed = lib.pose_photo(copies / name, cam, rig, twin.FREQS)
        assert how in posed.how
        assert sorted(d.led_id for d in posed.detections) == sorted(EXPECTED)
        assert np.linalg.norm(posed.pose[:3, 3] - (0.717, 0.723, 1.771)) < 0.02, name
    for name, how in (("tiny.jpg", "226×226 crop"), ("rot10.jpg", "resized to 3856×2176")):
        with pytest.raises(ParameterError) as err:
            lib.pose_photo(copies / name, cam, rig, twin.FREQS)
        assert "\n" not in str(err.value) and how in str(err.value) and "three" in str(err.value)


@pytest.mark.slow
@pytest.mark.skipif(not (REAL / "small_blob.jpg").is_file(), reason="real photos absent")
def test_a_photo_that_cannot_be_posed_is_skipped_and_the_run_goes_on(copies, monkeypatch):
    """twin_photos over the 226×226 copy and the half copy (renders stubbed: a black window):
    the tiny one is an error entry said in one line, the half one is compared, and the summary
    line comes last; an unknown scene parameter still stops the run before any photo."""
    def black(params, pose, cam, win, **_):
        return np.zeros((win[3], win[2], 3), np.uint8), None, 0.0

    monkeypatch.setattr(twin, "render_window", black)
    lines = []
    out = twin.twin_photos([copies / "tiny.jpg", copies / "half.jpg"], draws=1, say=lines.append)
    assert "226×226" in out["photos"]["tiny.jpg"]["error"]
    assert lines[0].startswith("tiny.jpg: skipped: ") and "\n" not in lines[0]
    assert sorted(out["photos"]["half.jpg"]["leds"]) == sorted(EXPECTED)
    assert out["criteria_total"] == 5 * len(twin.CRITERIA) and lines[-1].startswith("criteria met:")
    with pytest.raises(ParameterError, match="params"):
        twin.twin_photos([copies / "half.jpg"], params={"no_such": "1"}, say=lines.append)


@pytest.mark.slow
def test_a_twin_window_whose_blob_is_visible_is_measured():
    """A near-axis view (camera on the floor at (0.05, 0.30, 0) m looking straight up): the 2000 Hz
    LED's native-timing window holds a visible blob (hundreds of pixels above 50 codes) only
    about 2.6 band periods tall, which the detector may name no candidate for; the twin's
    measurement, told the window's LED, measures it, at the band period 1/(f·τ_row) within 5 %."""
    from types import SimpleNamespace

    from vlcsim.camera import get_preset

    cam = get_preset("lumia1020")
    centre = np.array([0.05, 0.30, 0.0])
    pose = np.eye(4)
    pose[:3, 3] = centre
    c = np.array([W / 2, L / 2, 2.46]) - centre
    u, v = cam.fx_px * c[0] / c[2] + cam.cx_px, cam.fy_px * c[1] / c[2] + cam.cy_px
    half = 0.047 * cam.fx_px / np.linalg.norm(c)
    det = SimpleNamespace(bbox_px=(int(u - half), int(v - half), int(u + half), int(v + half)),
                          centroid_px=(u, v))
    rgb, crop, _ = twin.render_window({}, pose, cam, twin.window(det, cam), spp=2, seed=1)
    assert (rgb.mean(axis=2) > 50).sum() > 300
    blob = twin.measure_led(rgb, crop, "2000")
    assert blob is not None and blob.led_id == "2000"
    assert blob.period_px == pytest.approx(1 / (2000 * cam.row_time_s), rel=0.05)
    assert blob.diameter_10_px > 0 and np.isfinite(blob.bright_code)
